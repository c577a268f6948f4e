"""Timers on the model's own spin: a ``final_spin`` burn with ``cutoff: timer`` lasts the time at which
the nominal, propagated by the closed form with the spin to second order, reaches its ``wz_final``.

Eq. (4) gives the first guess; it falls short by the second-order spin (4.2e-5 rad/s over the Galileo
spin-up). ``timed`` solves ``wz_end_i(T) = wz_final_i`` for every timed burn ``i`` at once by Newton's
method with eq. (4)'s Jacobian: the spin at a burn's end moves by ``Mz_j / Iz`` per second of any burn
``j`` up to it. Each step is one propagation of the nominal; the error falls by the ratio of the
second-order spin's slope to eq. (4)'s (1e-4 on the Galileo spin-up) per step. The nominal goes as a
chunk of copies at the run's chunk size, so the programs are those the run then calls.
"""

from dataclasses import replace

import numpy as np

from ..propagation.chain import propagate_columns
from .sampling import Plan, nominal_columns

STEPS = 3  # the residual after three steps is below 1e-12 rad/s on the examples (tests/test_timers.py)
TOLERANCE = 1e-9  # rad/s: a timed burn's nominal end spin within it of its target, or the plan is refused


def end_spins(plan: Plan, chunk_size: int, checkpoints: int) -> np.ndarray:
    """The nominal's spin at the end of each timed burn (rad/s), by the closed form."""
    out = propagate_columns(
        nominal_columns(plan, chunk_size), chunk_size=chunk_size, checkpoints=checkpoints, sequence=plan.sequence
    )
    return np.array([out[end][0] for _, end, _, _ in plan.timers])


def timed(plan: Plan, chunk_size: int, checkpoints: int = 8) -> Plan:
    """``plan`` with each timed burn's nominal duration (and the nominal ``t_f``) set so that the
    nominal ends the burn at its target spin."""
    timers = plan.timers
    if not timers:
        return plan
    nominal = plan.nominal_dict
    cols = nominal_columns(plan)
    slope = np.array([cols[torque][0] / cols["Iz"][0] for _, _, _, torque in timers])
    jacobian = np.tril(np.broadcast_to(slope, (len(timers), len(timers))))
    targets = np.array([target for _, _, target, _ in timers])
    for _ in range(STEPS):
        step = np.linalg.solve(jacobian, targets - end_spins(plan, chunk_size, checkpoints))
        for (duration, *_), dt in zip(timers, step):
            nominal[duration] += float(dt)
        derived = nominal_columns(replace(plan, nominal=tuple(nominal.items())))
        nominal.update({k: float(derived[k][0]) for k in plan.inputs})  # t_f, the total of a sequence
        plan = replace(plan, nominal=tuple(nominal.items()))
    residual = targets - end_spins(plan, chunk_size, checkpoints)
    for (duration, *_), miss in zip(timers, residual):
        if not abs(miss) <= TOLERANCE:
            raise ValueError(
                f"{duration}: the timer's burn does not reach its target spin by the closed form: "
                f"{miss:.3g} rad/s short after {STEPS} Newton steps (within {TOLERANCE} rad/s is the rule)"
            )
    return plan

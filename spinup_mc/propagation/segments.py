"""The few programs that serve every maneuver: one per kind of segment, whatever the phase.

A maneuver is chained on the host (``chain``) from segments, each a program of the case's state
row ``(wx, wy, wz, phi_x, phi_y, phi_z)`` to the row at its end:

* ``far``: a burn's stretch on one side of zero spin, out of the core (``longuski._far_start``,
  ``_far_end``), one program for each of the four choices ``series = (at_start, at_end)``, with the
  momentum outputs of its end row (it reads the maneuver's start row too);
* ``core``: a burn's stretch through zero spin, integrated on Chebyshev points;
* ``coast``: a torque-free coast;
* ``truth``: one phase of the numerical truth (diffrax), a burn or a coast;
* ``outputs``: the momentum outputs of a row (of the cases whose phase ends in another segment);
* ``gate``, ``pulse``, ``train``: a pulse train's coast to a gate (the wait, ``_gate``), one pulse (its
  gate, the coast to it and the pulse on the core, each in its own frame), and the whole train as a loop
  over its pulses on the device; a row then carries its phase's frame (``frames``) as 9 columns;
* ``errors``: a pulse's own errors (``model.noise``), which ``pulse`` and ``train`` draw inside.

Every program reads generic columns (``Ix, Iy, Iz``, the segment's torque ``Mx, My, Mz`` and its
``duration``), so a maneuver's phases and layouts share them: a 101-phase maneuver compiles what a
one-burn maneuver does. Each also returns ``tilt``, the largest ``max(|phi_x|, |phi_y|)`` at the tilt
checkpoints that fall inside it (``offsets``: times from its start, one row per case; ``inside``:
which of them are its own), 0 for none.
"""

from functools import partial

import jax.numpy as jnp
from jax import lax

from ..model import frames, truth
from ..model.arrays import shared
from ..model.attitude import dcm_rows, momentum_outputs
from ..model.coast import coast, coast_tilt
from ..model.columns import MOMENTUM, STATE
from ..model.inertia import principal_tilts
from ..model.longuski import CORE_NODES, body_constants, core_piece, far_piece, pulse_piece, start_state
from ..model.noise import KINDS as NOISE_KINDS
from ..model.noise import NO_PROBE, pulse_noise
from ..model.trig import wrapped
from .batching import over_cases
from .programs import Program


def _body(c, torque=True):
    m = (c["Mx"], c["My"], c["Mz"]) if torque else (0.0, 0.0, 0.0)
    return body_constants(c["Ix"], c["Iy"], c["Iz"], *m)


def _state(c, k):
    """The closed form's state ``(z, psi, wz, phi_z)`` of a row (``z = wx + i k wy``)."""
    return start_state(c["wx"] + 1j * k * c["wy"], c["phi_x"] + 1j * c["phi_y"], c["wz"], c["phi_z"])


def _row(state, tilt, k):
    z, psi, wz, phi_z = state
    return dict(zip(STATE, (z.real, z.imag / k, wz, psi.real, psi.imag, phi_z))) | {"tilt": tilt}


def _far_case(c, series, second_order):
    """A far segment, and the momentum outputs of its end row: most cases end a phase in one, so
    they need no ``outputs`` program of their own."""
    body = _body(c)
    args = (_state(c, body.k), c["duration"], c["offsets"], c["inside"])
    row = _row(*far_piece(body, *args, series, second_order), body.k)
    return row | _outputs_case({**c, **row})


def _core_case(c, second_order, points=CORE_NODES):
    body = _body(c)
    args = (_state(c, body.k), c["duration"], c["offsets"], c["inside"])
    return _row(*core_piece(body, *args, second_order, points), body.k)


def _coast_case(c, second_order):
    body = _body(c, torque=False)
    state = _state(c, body.k)
    return _row(coast(body, state, c["duration"], second_order), coast_tilt(body, state, c["duration"]), body.k)


def _truth_case(c, checkpoints, rtol):
    """One phase by the truth, saved at ``checkpoints`` even times (the last its end). With products
    of inertia (``Ixy, Ixz, Iyz``) it integrates the body frame with the full matrix, and ``tilt`` is
    that of the principal axes ``frame`` from the model's inertial frame ``start_frame``."""
    inertia = truth.inertia_of(c)
    torque = jnp.stack([c["Mx"], c["My"], c["Mz"]])
    w, phi = jnp.stack([c["wx"], c["wy"], c["wz"]]), jnp.stack([c["phi_x"], c["phi_y"], c["phi_z"]])
    ts = c["duration"] * (jnp.arange(1, checkpoints + 1) / checkpoints)
    hist = truth.integrate(inertia, torque, w, phi, ts, rtol=rtol)
    if "frame" in c:
        tilts = principal_tilts(tuple(hist[:, 3:].T), c["frame"].reshape(3, 3), c["start_frame"].reshape(3, 3))
    else:
        tilts = jnp.maximum(jnp.abs(hist[:, 3]), jnp.abs(hist[:, 4]))
    return dict(zip(STATE, hist[-1])) | {"tilt": jnp.max(tilts)}


def _outputs_case(c):
    inertia = jnp.stack([c["Ix"], c["Iy"], c["Iz"]])
    w, phi = jnp.stack([c["wx"], c["wy"], c["wz"]]), jnp.stack([c["phi_x"], c["phi_y"], c["phi_z"]])
    w0, phi0 = jnp.stack([c["wx0"], c["wy0"], c["wz0"]]), jnp.stack([c["phi_x0"], c["phi_y0"], c["phi_z0"]])
    return momentum_outputs(inertia, w, phi, w0, phi0)


GATE_STEPS = 2  # a step at the spin rate, then a secant step: more move a gate by < 1.1e-8 s (3e-9 rad of spin)
FRAME = tuple(f"frame_{i}" for i in range(9))  # a row's phase frame C_PN, row-major


def _sun_phase(c, row, seen):
    """``frames.sun_phase`` of the body at ``row`` (angles in the phase's frame), ``seen`` the reference
    direction in that frame (``C_PN reference``: a gate's steps share it); ``c["body"]``: the body axes
    in the model's, for principal axes that are not the body's."""
    r = frames.apply(dcm_rows(row["phi_x"], row["phi_y"], row["phi_z"]), seen)
    if "body" in c:
        r = frames.apply(frames.transposed(c["body"].reshape(3, 3)), r)
    return frames.sun_phase(r)


def _gate(c, row, frame, target, skip, reference, second_order):
    """The coast (s) from ``row`` until the sun phase reaches ``target`` (rad), ``skip`` gates later:
    from the spin, then ``GATE_STEPS`` secant steps on the coast's closed form (a nutating body's phase
    does not turn at the spin's rate: by up to the nutation, relative, so a step at the spin's rate
    alone gains only that factor)."""
    rate, sign = jnp.abs(row["wz"]), jnp.sign(row["wz"])
    seen = frames.apply(frame, reference)
    phase = _sun_phase(c, row, seen)
    wait = (jnp.mod((target - phase) * sign, 2 * jnp.pi) + 2 * jnp.pi * skip) / rate
    body = _body(c, torque=False)
    slope, last = rate, None  # d(phase)/d(wait), sign-free; (wait, miss) of the step before
    for _ in range(GATE_STEPS):
        end = _row(coast(body, _state(row, body.k), wait, second_order), 0.0, body.k)
        miss = wrapped((target - _sun_phase(c, end, seen)) * sign)
        if last is not None:
            moved = miss - last[1]
            step = jnp.where(wait == last[0], 1.0, wait - last[0])
            slope = jnp.where(jnp.abs(moved) > 0, -moved / step, slope)
        last = (wait, miss)
        wait = jnp.maximum(wait + miss / slope, 0.0)
    return wait


def _restarted(row, frame):
    """``row`` and ``frame`` as the next phase starts them (``frames.restart``)."""
    frame = frames.restart(row["phi_x"], row["phi_y"], row["phi_z"], frame)
    return row | {"phi_x": 0.0 * row["phi_x"], "phi_y": 0.0 * row["phi_y"]}, frame


def _local_tilt(row):
    return jnp.maximum(jnp.abs(row["phi_x"]), jnp.abs(row["phi_y"]))


def _pulse(c, row, frame, skip, noise, reference, second_order, points):
    """One pulse of a train from ``row`` in ``frame``: the coast to its gate (the spin phase ``fire_at``
    at the pulse's centre, so the gate leads it by half a pulse's spin) and the pulse of ``duration`` s,
    each starting in its own frame; the pulse on the core's ``points`` (``longuski.pulse_points``: a
    pulse turns the body by at most ``longuski.PULSE_PHASE``). ``noise``: the pulse's own errors
    (``model.noise.pulse_noise``), unknown to the gate's logic: it fires ``jitter`` s late, ``width_noise``
    s longer, its thrust ``1 + thrust_noise`` times the train's. ``(row, frame, tilt, wait, width)``:
    ``tilt`` the largest of the coast's bound and end and of the pulse's points (``longuski.pulse_piece``),
    each from its own frame."""
    wz_dot = c["Mz"] / c["Iz"]
    row, frame = _restarted(row, frame)
    ahead = 0.5 * c["duration"] * row["wz"] + 0.125 * wz_dot * c["duration"] ** 2
    wait = _gate(c, row, frame, c["fire_at"] - ahead, skip, reference, second_order)
    wait = jnp.maximum(wait + noise["jitter"], 0.0)
    free = _body(c, torque=False)
    state = _state(row, free.k)
    row = _row(coast(free, state, wait, second_order), coast_tilt(free, state, wait), free.k)
    tilt = jnp.maximum(row["tilt"], _local_tilt(row))
    row, frame = _restarted(row, frame)
    thrust = 1.0 + noise["thrust_noise"]
    body = _body(c | {k: thrust * c[k] for k in ("Mx", "My", "Mz")})
    width = jnp.maximum(c["duration"] + noise["width_noise"], 0.0)
    row = _row(*pulse_piece(body, _state(row, body.k), width, second_order, points), body.k)
    return row, frame, jnp.maximum(tilt, jnp.maximum(row["tilt"], _local_tilt(row))), wait, width


def _noise(c, j, noise):
    """Pulse ``j``'s errors (``model.noise``): ``c``'s key columns ``<kind>`` and its ``probe``; each drawn
    once (``arrays.shared``: copied into each of their users, the three cost a pulse about 0.19 us; once, 0.1)."""
    return shared(pulse_noise(noise, c, j, c.get("probe", NO_PROBE)))


def _start(c):
    """A program's start row and its frame (rows, ``frames``)."""
    return {k: c[k] for k in STATE}, frames.rows(c["frame"].reshape(3, 3))


def _ended(row, frame, tilt):
    return {k: row[k] for k in STATE} | dict(zip(FRAME, (v for r in frame for v in r))) | {"tilt": tilt}


def _gate_case(c, reference, second_order):
    """The wait for the gate at ``target`` (rad), ``skip`` gates later (the truth's gates)."""
    row, frame = _start(c)
    return {"wait": _gate(c, row, frame, c["target"], c["skip"], reference, second_order)}


def _pulse_case(c, noise, reference, second_order, points):
    """Pulse ``c["pulse"]`` of a train, with its ``wait`` for the gate, its ``width`` and its ``thrust``
    (the factor on the train's torque) for ``chain.expanded`` to write it out."""
    errors = _noise(c, c["pulse"].astype(jnp.int32), noise)
    row, frame, tilt, wait, width = _pulse(c, *_start(c), c["skip"], errors, reference, second_order, points)
    thrust = 1.0 + errors["thrust_noise"] + 0.0 * wait  # (a column also without noise)
    return _ended(row, frame, tilt) | {"wait": wait, "width": width, "thrust": thrust}


def _errors_case(c, noise):
    """Pulse ``c["pulse"]``'s errors (the truth's train, which fires each pulse on the host)."""
    return _noise(c, c["pulse"].astype(jnp.int32), noise)


def _train_case(c, noise, reference, second_order, points):
    """The whole train, ``count`` pulses (a column: one program for any count), ``every`` revolutions apart."""

    def step(j, carry):
        row, frame, tilt = carry
        skip = jnp.where(j == 0, 0.0, c["every"] - 1.0)
        row, frame, t, _, _ = _pulse(c, row, frame, skip, _noise(c, j, noise), reference, second_order, points)
        return {k: row[k] for k in STATE}, frame, jnp.maximum(tilt, t)

    row, frame = _start(c)
    return _ended(*lax.fori_loop(0, c["count"].astype(jnp.int32), step, (row, frame, 0.0 * row["wz"])))


def _unpack(x, columns):
    """The named columns of the packed matrix ``x`` (see ``buckets.pack``)."""
    out, i = {}, 0
    for name, width, boolean in columns:
        v = x[:, i] if width is None else x[:, i : i + width]
        out[name] = v > 0.5 if boolean else v
        i += 1 if width is None else width
    return out


def _over_cases(case, names=STATE + ("tilt",), cheap=False, idle=None):
    """``case`` over the cases of a packed matrix, as a ``Program``; its columns ``names`` back
    as one matrix (one copy from the devices). ``cheap``: any shape already built will do (its
    padding costs less than a compile, see ``buckets.run``); ``idle``: the columns' values that make
    a case of the padding cost nothing, in the program's blocks (``batching.over_cases``) and in the
    pieces ``buckets.run`` pads."""

    def program(x, columns, **static):
        out = over_cases(partial(case, **static), _unpack(x, columns), idle)
        return jnp.stack([out[k] for k in names], axis=1)

    program.__qualname__ = program.__name__ = case.__name__.strip("_").removesuffix("_case")
    program.__module__ = __name__
    program = Program(program, over_cases=True)
    program.names, program.cheap, program.idle = names, cheap, idle or {}
    return program


far = _over_cases(_far_case, STATE + ("tilt",) + MOMENTUM)  # far(x, columns, series=(bool, bool), second_order=bool)
core = _over_cases(_core_case)  # core(x, columns, second_order=bool, points=int)
coast_program = _over_cases(_coast_case, cheap=True)  # coast_program(x, columns, second_order=bool)
# truth_program(x, columns, checkpoints=int, rtol=float); a padded case of no duration takes no steps
truth_program = _over_cases(_truth_case, idle={"duration": 0.0})
outputs = _over_cases(_outputs_case, MOMENTUM, cheap=True)  # outputs(x, columns)
gate = _over_cases(_gate_case, ("wait",), cheap=True)  # gate(x, columns, reference=tuple, second_order=bool)
# pulse(x, columns, noise, reference, second_order, points); train(the same)
pulse = _over_cases(_pulse_case, STATE + FRAME + ("tilt", "wait", "width", "thrust"))
train = _over_cases(_train_case, STATE + FRAME + ("tilt",), idle={"count": 0.0})  # (no pulses)
errors = _over_cases(_errors_case, NOISE_KINDS, cheap=True)  # errors(x, columns, noise)
PROGRAMS = (far, core, coast_program, truth_program, outputs, gate, pulse, train, errors)


def built() -> int:
    """Programs built in this process (one per static arguments and shapes), all segments together."""
    return sum(p.cache_size() for p in PROGRAMS)

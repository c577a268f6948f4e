"""The DataFrame API: ``final_state`` and ``trajectory`` (and ``device_batch`` for array callers)."""

from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ..model import frames, inertia
from ..model.columns import (
    KERNEL_METHODS,
    METHOD_USED,
    OPTIONAL_INPUTS,
    OUTPUTS,
    PRINCIPAL_TILT,
    STATE,
    VALIDITY,
    method_used,
)
from ..model.inertia import mass_form
from ..model.longuski import Layout, case_layouts
from ..model.sequence import BURN, SINGLE_BURN, Sequence, at, start_spins
from ..model.truth import DEFAULT_RTOL
from ..model.validation import (
    ValidityLimits,
    as_columns,
    asymmetry_of,
    check_method,
    spin_phase_errors,
    validity,
)
from . import auto, kernels
from .chain import expanded, propagate_columns


def _to_frame(out, index=None, outputs=OUTPUTS):
    names = outputs + VALIDITY + ((METHOD_USED,) if METHOD_USED in out else ())
    return pd.DataFrame({name: np.asarray(out[name]) for name in names}, index=index, copy=False)  # no insert


def device_batch(cols: dict[str, np.ndarray], min_per_device: int = 256) -> dict:
    """Columns as JAX arrays, placed across the local devices when there are several (one per core
    by default, see ``spinup_mc/__init__.py``). ``kernels.propagate`` splits any batch that the
    devices divide itself; arrays placed beforehand save that copy at each call. Padded (with the
    last case) to a multiple of the device count; trim the outputs to ``len``."""
    devices = jax.local_devices()
    n = len(next(iter(cols.values())))
    if len(devices) < 2 or n < min_per_device * len(devices):
        return {k: jnp.asarray(v) for k, v in cols.items()}
    pad = -n % len(devices)
    sharding = NamedSharding(Mesh(np.array(devices), ("case",)), PartitionSpec("case"))
    return {k: jax.device_put(np.concatenate([v, np.repeat(v[-1:], pad)]), sharding) for k, v in cols.items()}


def final_state(
    cases,
    method="analytic",
    *,
    checkpoints=8,
    rtol=DEFAULT_RTOL,
    limits=ValidityLimits(),
    max_truth_fraction=1.0,
    sequence: Sequence = SINGLE_BURN,
    second_order=True,
):
    """Final state of every case: one row per case, columns ``sequence.outputs + VALIDITY + (method_used,)``.

    ``cases``: a DataFrame or a mapping of equal-length 1-D arrays with the columns
    ``Ix, Iy, Iz, Mx, My, Mz, wx0, wy0, wz0, t_f`` and optionally ``phi_x0, phi_y0, phi_z0``
    (SI units). ``method``: ``"analytic"`` (eqs. 5, 68-70), ``"bodewadt"`` (symmetric body with
    ``I_T = sqrt(Ix Iy)``), ``"numerical"`` (diffrax truth at ``rtol``) or ``"auto"``: analytic,
    and the numerical truth for the cases outside ``limits`` (``method_used`` says which); more
    than ``max_truth_fraction`` of them raises before any truth case is computed.

    ``sequence``: the phases of the maneuver (``Sequence.of(("spin_up", "burn"), ("coast", "coast"))``),
    whose columns replace ``Mx, My, Mz, t_f`` (see ``model.sequence``); the outputs then hold each
    phase's end too. ``second_order=False``: the closed form without the spin's second-order terms
    (``model.spin``), as eqs. (4)-(5), (68)-(70) stand.
    """
    check_method(method)
    if not (isinstance(checkpoints, int) and checkpoints >= 1):
        raise ValueError(f"checkpoints: must be a positive integer, got {checkpoints!r}")
    if not 0.0 <= max_truth_fraction <= 1.0:
        raise ValueError(f"max_truth_fraction: must be in [0, 1], got {max_truth_fraction!r}")
    cols = as_columns(cases, sequence)
    kernel_method = "analytic" if method == "auto" else method
    options = dict(checkpoints=checkpoints, rtol=rtol, limits=limits, sequence=sequence)
    out = propagate_columns(cols, method=kernel_method, second_order=second_order, **options)
    if method == "auto":
        out = auto.refine(cols, out, max_truth_fraction=max_truth_fraction, **options)
    else:
        out[METHOD_USED] = method_used(len(cols["Ix"]), method)
    index = cases.index if isinstance(cases, pd.DataFrame) else None
    return _to_frame(out, index, sequence._replace(mass=mass_form(cols)).outputs)


def _written_out(cols, sequence, method, checkpoints, rtol):
    """``(steps, columns, ends)``: the maneuver with its trains written out as each case's gates and
    pulses (``chain.expanded``, by ``method``'s own gates) and its outputs at the end of every step."""
    steps, out = sequence, cols
    if sequence.trains:
        steps, out = expanded(cols, sequence, method=method, checkpoints=checkpoints, rtol=rtol, reuse=True)
        out = as_columns(out, steps)
    ends = propagate_columns(out, sequence=steps, method=method, checkpoints=checkpoints, rtol=rtol, reuse=True)
    return steps, out, ends


def _step_ends(steps, ends, names):
    """``(steps, cases, names)``: ``names`` at the end of every step of ``steps``."""
    suffixes = [f"_at_{p.name}" for p in steps.phases[:-1]] + [""]
    return np.array([[ends[f"{k}{suffix}"] for k in names] for suffix in suffixes])


def h_path(cases, *, sequence: Sequence, method="analytic", checkpoints=8, rtol=DEFAULT_RTOL) -> np.ndarray:
    """The path of each case's unit H across the sky, ``(n, points, 3)`` in the maneuver's inertial
    frame: at the start and at the end of every phase, a train's gates and pulses written out
    (``chain.expanded``). H is constant through a coast, so the points of a train are its path."""
    check_method(method)
    cols = as_columns(cases, sequence)
    steps, _, ends = _written_out(cols, sequence, method, checkpoints, rtol)
    ends = np.moveaxis(_step_ends(steps, ends, ("hx", "hy", "hz")), 2, 0)
    return np.concatenate([inertia.start_direction(cols)[:, None], ends], axis=1)


def phase_ends(case, *, sequence: Sequence, method="analytic", rtol=DEFAULT_RTOL) -> pd.DataFrame:
    """One case's ``OUTPUTS`` at the end of every phase, a train's gates and pulses written out (by
    ``method``'s own gates): columns ``t`` (s), ``phase`` and the outputs, one row per phase end. The
    trajectory of a train, whose written-out phases are too many for ``trajectory``'s one program."""
    check_method(method, KERNEL_METHODS)
    cols = as_columns({k: v for k, v in _one_case(case).items() if k != "t_f"}, sequence)
    steps, out, ends = _written_out(cols, sequence, method, 8, rtol)
    values = _step_ends(steps, ends, OUTPUTS)[:, :, 0]
    frame = pd.DataFrame(values, columns=list(OUTPUTS))
    frame.insert(0, "phase", [p.name for p in steps.phases])
    frame.insert(0, "t", np.cumsum([out[p.duration][0] for p in steps.phases]))
    return frame


def _one_case(case):
    if isinstance(case, pd.DataFrame):
        if len(case) != 1:
            raise ValueError(f"case: a DataFrame must have exactly one row, got {len(case)}")
        case = case.iloc[0]
    if not isinstance(case, (Mapping, pd.Series)):
        raise ValueError(f"case: must be a mapping, Series or one-row DataFrame, got {type(case).__name__}")
    return {k: np.atleast_1d(np.asarray(v, dtype=np.float64)) for k, v in dict(case).items()}


def trajectory(
    case, t, method="analytic", *, rtol=DEFAULT_RTOL, limits=ValidityLimits(), sequence=SINGLE_BURN, second_order=True
):
    """Outputs of one case at the times ``t`` (s, increasing, >= 0): columns ``t``, ``OUTPUTS``,
    ``VALIDITY`` (``phi_xy_max`` is the running maximum). ``t_f`` may be omitted from ``case``; a
    case of a ``sequence`` of phases gives their durations, and ``t`` runs to their total at most.
    ``second_order=False`` (a single burn): eqs. (4)-(5), (68)-(70) as they stand."""
    check_method(method, KERNEL_METHODS)
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"t: must be a non-empty 1-D array of times, got shape {t.shape}")
    if not np.all(np.isfinite(t)) or t[0] < 0 or np.any(np.diff(t) <= 0):
        raise ValueError("t: times must be finite, >= 0 and strictly increasing")
    if sequence.trains:  # each case's own gates, written out
        cols = as_columns({k: v for k, v in _one_case(case).items() if k != "t_f"}, sequence)
        sequence, case = expanded(cols, sequence, method=method, rtol=rtol, second_order=second_order, reuse=True)
    options = dict(method=method, rtol=rtol, limits=limits, sequence=sequence, second_order=second_order)
    if mass_form(_one_case(case)):
        return _body_trajectory(case, t, **options)
    return _frame_trajectory(case, t, **options)


def _frame_trajectory(case, t, method, rtol, limits, sequence, second_order):
    """``trajectory`` in the frame ``case`` is given in (principal axes, or the truth of a body frame)."""
    if not sequence.single:
        return _sequence_trajectory(case, t, method, rtol, limits, sequence)
    raw = _one_case(case)
    raw["t_f"] = np.atleast_1d(t[-1] if t[-1] > 0 else 1.0)
    cols = as_columns(raw)
    params = {k: v[0] for k, v in cols.items()}  # NumPy into the program: no copy programs of its own
    options = dict(method=method, layout=_history_layout(cols), rtol=rtol, limits=limits, second_order=second_order)
    out = kernels.history(params, t, **options)
    frame = _to_frame(out)
    frame.insert(0, "t", t)
    return frame


def _history_layout(cols) -> Layout:
    """The layout of one burn (one case) that holds at every time of it: its own (``case_layouts``)
    over the whole burn, without the large-spin series (the times cut it anywhere)."""
    (layout,) = case_layouts(cols)[1]
    return layout._replace(series=(False, False))


def _body_trajectory(case, t, method, rtol, limits, sequence, second_order):
    """``trajectory`` of a case with products of inertia (``model.inertia``): the closed form in its
    principal axes, each row rotated back to the body frame; the truth in the body frame with the
    full matrix. ``phi_xy_max`` is of the principal axes, each phase's from its start, as in
    ``final_state``."""
    raw = _one_case(case)
    if sequence.single:
        raw["t_f"] = np.atleast_1d(t[-1] if t[-1] > 0 else 1.0)
    cols = as_columns({k: v for k, v in raw.items() if sequence.single or k != "t_f"}, sequence)
    principal = inertia.principal_frames(cols)
    model = {k: v for k, v in inertia.to_principal(cols, sequence.torques, principal).items() if k != "t_f"}
    if sequence.single:
        model["t_f"] = cols["t_f"]
    options = dict(method=method, rtol=rtol, limits=limits, sequence=sequence, second_order=second_order)
    each = {k: np.repeat(v, len(t)) for k, v in cols.items()}
    c_t = np.repeat(principal.c, len(t), axis=0)
    if method == "numerical":
        frame = _frame_trajectory(inertia.matrix_columns(cols), t, **options)
        w, phi = ([frame[k].to_numpy() for k in names] for names in (STATE[:3], STATE[3:]))
        for k, v in inertia.body_momentum(w, phi, each).items():
            frame[k] = v
        tilt = np.maximum.accumulate(inertia.principal_tilts(phi, c_t, c_t @ _phase_start_attitudes(cols, t, options)))
        asymmetry = np.full(len(t), asymmetry_of(dict(zip(("Ix", "Iy", "Iz"), principal.moments[0]))))
        spin_phase = 0.0 if sequence.single else _spin_phase(model, t, method, rtol, sequence)
        for k, v in validity(tilt, asymmetry, frame["spin_through_zero"].to_numpy(), spin_phase, limits).items():
            frame[k] = v
    else:
        frame = _frame_trajectory(model, t, **options)
        start = np.repeat(inertia.start_frame(cols, principal), len(t), axis=0)
        row = {k: frame[k].to_numpy() for k in STATE}
        row.update(zip(STATE[3:], frames.attitude(*(row[k] for k in STATE[3:]), start)))
        for k, v in inertia.to_body(row, each, inertia.Frames(np.repeat(principal.moments, len(t), 0), c_t)).items():
            frame[k] = v
    frame.insert(frame.columns.get_loc("nutation") + 1, PRINCIPAL_TILT, np.repeat(principal.tilt, len(t)))
    return frame


def _phase_start_attitudes(cols, t, options):
    """``C_BN`` ``(len(t), 3, 3)`` of the body at the start of the phase each time falls in, by the
    truth (``final_state``'s phase ends)."""
    sequence, angles = options["sequence"], [[cols[k] for k in OPTIONAL_INPUTS]]
    if not sequence.single:
        ends = propagate_columns(cols, sequence=sequence, method="numerical", rtol=options["rtol"], reuse=True)
        angles += [[ends[at(k, p.name)] for k in STATE[3:]] for p in sequence.phases[:-1]]
    starts = np.cumsum([0.0] + [cols[p.duration][0] for p in sequence.phases[:-1]])
    phase = np.maximum(np.searchsorted(starts, t, side="left") - 1, 0)
    phi = np.array(angles)[:, :, 0][phase]
    return frames.matrices(*phi.T)


def _sequence_trajectory(case, t, method, rtol, limits, sequence):
    cols = as_columns({k: v for k, v in _one_case(case).items() if k != "t_f"}, sequence)
    if t[-1] > cols["t_f"][0] * (1 + 1e-12):
        raise ValueError(f"t: runs past the end of the sequence (t_f = {cols['t_f'][0]!r} s)")
    layouts = tuple(
        _history_layout({**cols, "Mz": cols[phase.torque[2]], "wz0": spin, "t_f": cols[phase.duration]})
        if phase.kind == BURN
        else None
        for phase, spin in zip(sequence.phases, start_spins(cols, sequence))
    )
    params = {k: v[0] for k, v in cols.items()}
    spin_phase = _spin_phase(cols, t, method, rtol, sequence)
    out = kernels.sequence_history(params, t, spin_phase, method, sequence, layouts, rtol, limits)
    frame = _to_frame(out)
    frame.insert(0, "t", t)
    return frame


def _spin_phase(cols, t, method, rtol, sequence):
    """The estimated spin-angle error at the times ``t`` (``validation.spin_phase_errors``, from the
    phase ends that ``final_state`` gives): a burn's counts from that burn's start on, as the tilt
    counts from when it is reached."""
    ends = propagate_columns(cols, sequence=sequence, method=method, rtol=rtol, reuse=True)
    spins = [cols["wz0"]] + [ends[at("wz", p.name)] for p in sequence.phases[:-1]] + [ends["wz"]]
    starts = np.cumsum([0.0] + [cols[p.duration][0] for p in sequence.phases])
    out = np.zeros(len(t))
    for phase, start, error in zip(sequence.phases, starts, spin_phase_errors(cols, sequence, spins)):
        if phase.kind == BURN:
            out = np.where(t >= start, np.maximum(out, error[0]), out)
    return out

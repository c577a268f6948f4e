"""The DataFrame API: ``final_state`` and ``trajectory`` (and ``device_batch`` for array callers)."""

from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ..model import inertia
from ..model.columns import KERNEL_METHODS, METHOD_USED, OUTPUTS, PRINCIPAL_TILT, STATE, VALIDITY
from ..model.inertia import mass_form
from ..model.longuski import needs_core
from ..model.sequence import BURN, SINGLE_BURN, Sequence, at, start_spins
from ..model.truth import DEFAULT_RTOL
from ..model.validation import ValidityLimits, as_columns, check_method
from . import auto, chain, kernels
from .chain import propagate_columns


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
        out[METHOD_USED] = np.full(len(cols["Ix"]), method, dtype=object)
    index = cases.index if isinstance(cases, pd.DataFrame) else None
    return _to_frame(out, index, sequence._replace(mass=mass_form(cols)).outputs)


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
    general = needs_core(cols["wz0"], cols["Mz"] / cols["Iz"], np.array([t[-1]]))
    params = {k: v[0] for k, v in cols.items()}  # NumPy into the program: no copy programs of its own
    options = dict(method=method, general=general, rtol=rtol, limits=limits, second_order=second_order)
    out = kernels.history(params, t, **options)
    frame = _to_frame(out)
    frame.insert(0, "t", t)
    return frame


def _body_trajectory(case, t, method, rtol, limits, sequence, second_order):
    """``trajectory`` of a case with products of inertia (``model.inertia``): the closed form in its
    principal axes, each row rotated back to the body frame; the truth in the body frame with the
    full matrix. ``phi_xy_max`` is of the principal axes, as in ``final_state``."""
    raw = _one_case(case)
    if sequence.single:
        raw["t_f"] = np.atleast_1d(t[-1] if t[-1] > 0 else 1.0)
    cols = as_columns({k: v for k, v in raw.items() if sequence.single or k != "t_f"}, sequence)
    frames = inertia.principal_frames(cols)
    c_mn = inertia.start_frame(cols, frames)
    options = dict(method=method, rtol=rtol, limits=limits, sequence=sequence, second_order=second_order)
    each = {k: np.repeat(v, len(t)) for k, v in cols.items()}
    frames_t, c_mn_t = inertia.Frames(*(np.repeat(a, len(t), axis=0) for a in frames)), np.repeat(c_mn, len(t), 0)
    if method == "numerical":
        frame = _frame_trajectory(inertia.matrix_columns(cols), t, **options)
        w, phi = ([frame[k].to_numpy() for k in names] for names in (STATE[:3], STATE[3:]))
        for k, v in inertia.body_momentum(w, phi, each).items():
            frame[k] = v
        tilt = np.maximum.accumulate(inertia.principal_tilts(phi, frames_t.c, c_mn_t))
        frame["phi_xy_max"] = tilt
        frame["asymmetry"] = np.abs(np.subtract(*frames.moments[0, :2])) / np.sum(frames.moments[0, :2])
        frame["valid"] = (tilt <= limits.small_angle) & (frame["asymmetry"] <= limits.asymmetry)
        if not limits.allow_spin_through_zero:
            frame["valid"] &= ~frame["spin_through_zero"]
    else:
        model = inertia.to_principal(cols, sequence.torques, frames)
        frame = _frame_trajectory({k: v for k, v in model.items() if sequence.single or k != "t_f"}, t, **options)
        for k, v in inertia.to_body({k: frame[k].to_numpy() for k in STATE}, each, frames_t, c_mn_t).items():
            frame[k] = v
    frame.insert(frame.columns.get_loc("nutation") + 1, PRINCIPAL_TILT, np.repeat(frames.tilt, len(t)))
    return frame


def _sequence_trajectory(case, t, method, rtol, limits, sequence):
    cols = as_columns({k: v for k, v in _one_case(case).items() if k != "t_f"}, sequence)
    if t[-1] > cols["t_f"][0] * (1 + 1e-12):
        raise ValueError(f"t: runs past the end of the sequence (t_f = {cols['t_f'][0]!r} s)")
    generals = tuple(
        phase.kind == BURN and needs_core(spin, cols[phase.torque[2]] / cols["Iz"], cols[phase.duration])
        for phase, spin in zip(sequence.phases, start_spins(cols, sequence))
    )
    params = {k: v[0] for k, v in cols.items()}
    out = kernels.sequence_history(params, t, method, sequence, generals, rtol, limits)
    out["valid"] = np.asarray(out["valid"]) & _spin_phase_valid(cols, t, method, rtol, limits, sequence)
    frame = _to_frame(out)
    frame.insert(0, "t", t)
    return frame


def _spin_phase_valid(cols, t, method, rtol, limits, sequence):
    """``ValidityLimits.spin_phase`` at the times ``t``: a burn's estimated spin-angle error
    (``chain.spin_phase_errors``, from the phase ends that ``final_state`` gives) counts from that
    burn's start on, as the tilt counts from when it is reached."""
    ends = propagate_columns(cols, sequence=sequence, method=method, rtol=rtol, reuse=True)
    spins = [cols["wz0"]] + [ends[at("wz", p.name)] for p in sequence.phases[:-1]] + [ends["wz"]]
    starts = np.cumsum([0.0] + [cols[p.duration][0] for p in sequence.phases])
    ok = np.ones(len(t), dtype=bool)
    for phase, start, error in zip(sequence.phases, starts, chain.spin_phase_errors(cols, sequence, spins)):
        if phase.kind == BURN and error[0] > limits.spin_phase:
            ok &= t < start
    return ok

"""Array-level kernels: dicts of float64 arrays in, dicts of arrays out; jit/vmap compiled.

``propagate(params, method=...)`` takes the columns of ``columns.INPUTS`` as 1-D arrays of one
length and returns the columns of ``columns.OUTPUTS`` and ``columns.VALIDITY``: the whole maneuver
fused in one program per static layout, for array callers (differentiable: ``jax.jacfwd`` of
``final_case`` is the tests' reference for the linear covariance). It assumes validated input
(``validation.as_columns``). The pipelines and ``final_state`` chain the segment programs instead
(``chain``), which every phase and layout share. ``history`` and ``sequence_history`` give one
case over time (``trajectory``). Each device runs its share of the cases ``batching.BLOCK`` at a
time (``batching.over_cases``).
"""

from functools import partial

import jax
import jax.numpy as jnp

from ..model import truth
from ..model.attitude import momentum_outputs
from ..model.coast import coast, coast_tilt
from ..model.columns import PRODUCTS, TILTS
from ..model.longuski import Layout, body_constants, burn_piece, rates_and_angles, start_state
from ..model.sequence import BURN, COAST, SINGLE_BURN, at
from ..model.validation import ValidityLimits
from .batching import over_cases


def _inertia(p, symmetric):
    if symmetric:  # Bodewadt: the symmetric body with I_T = sqrt(Ix Iy) (eq. 15)
        i_t = jnp.sqrt(p["Ix"] * p["Iy"])
        return i_t, i_t, p["Iz"]
    return p["Ix"], p["Iy"], p["Iz"]


def _torque(p, phase):
    return [p[c] for c in phase.torque] if phase.kind == BURN else [0.0, 0.0, 0.0]


def _body(p, phase, symmetric):
    return body_constants(*_inertia(p, symmetric), *_torque(p, phase))


def _start(p, k):
    return start_state(p["wx0"] + 1j * k * p["wy0"], p["phi_x0"] + 1j * p["phi_y0"], p["wz0"], p["phi_z0"])


def _rows(state, k):
    """Rows ``(wx, wy, wz, phi_x, phi_y, phi_z)`` of closed-form states ``(z, psi, wz, phi_z)``."""
    z, psi, wz, phi_z = state
    return jnp.stack([z.real, z.imag / k, wz, psi.real, psi.imag, phi_z], axis=-1)


def _closed_form_history(p, ts, layout, symmetric, second_order=True):
    """Rows at times ``ts`` of a single burn from eqs. (5), (68)-(70)."""
    body = _body(p, SINGLE_BURN.phases[0], symmetric)
    general, series, fall, rise = layout
    z0, psi0, wz0, phi_z0 = _start(p, body.k)
    one = lambda t: rates_and_angles(body, wz0, z0, psi0, t, general, False, series, fall, rise, phi_z0, second_order)  # noqa: E731
    return _rows(jax.vmap(one)(ts), body.k)


def _closed_form_phase(p, phase, layout, state, ts, symmetric, second_order):
    """The state at the end of ``phase`` from ``state`` (exact), and the largest tilt inside it: at
    the tilt checkpoints ``ts`` of a burn (times from its start; approximate evaluations, each
    segment's start computed once for them and the end), the bound ``coast_tilt`` in a coast."""
    body = _body(p, phase, symmetric)
    duration = p[phase.duration]
    if phase.kind == COAST:
        return coast(body, state, duration, second_order), coast_tilt(body, state, duration)
    return burn_piece(body, state, duration, ts, Layout(*layout), second_order)


def _closed_form_ends(p, sequence, layouts, checkpoints, symmetric, second_order):
    """Rows at the end of every phase, chained, and the largest tilt of the checkpoints between."""
    k = body_constants(*_inertia(p, symmetric), 0.0, 0.0, 0.0).k
    state, ends, tilt = _start(p, k), [], _start_tilt(p)
    fractions = jnp.arange(1, checkpoints) / checkpoints  # interior tilt samples: a diagnostic,
    for phase, layout in zip(sequence.phases, layouts):  # so cheaper evaluations will do
        ts = p[phase.duration] * fractions
        state, inside = _closed_form_phase(p, phase, layout, state, ts, symmetric, second_order)
        ends.append(_rows(state, k))
        tilt = jnp.maximum(tilt, jnp.maximum(_tilt(ends[-1]), inside))
    return ends, tilt


def _truth_ends(p, sequence, checkpoints, rtol):
    """Rows at the end of every phase by the numerical truth, restarted at each phase boundary (the
    torque jumps there), and the largest tilt at the checkpoints of every phase."""
    inertia = jnp.stack([p["Ix"], p["Iy"], p["Iz"]])
    w, phi = jnp.stack([p["wx0"], p["wy0"], p["wz0"]]), jnp.stack([p["phi_x0"], p["phi_y0"], p["phi_z0"]])
    ends, tilt = [], _start_tilt(p)
    fractions = jnp.arange(1, checkpoints + 1) / checkpoints
    for phase in sequence.phases:
        hist = truth.integrate(inertia, jnp.stack(_torque(p, phase)), w, phi, p[phase.duration] * fractions, rtol=rtol)
        w, phi = hist[-1, :3], hist[-1, 3:]
        ends.append(hist[-1])
        tilt = jnp.maximum(tilt, jnp.max(_tilt(hist)))
    return ends, tilt


def _history(p, ts, method, layout, rtol, second_order=True):
    if method == "numerical":
        inertia = truth.inertia_of(p)
        torque = jnp.stack([p["Mx"], p["My"], p["Mz"]])
        w0, phi0 = jnp.stack([p["wx0"], p["wy0"], p["wz0"]]), jnp.stack([p["phi_x0"], p["phi_y0"], p["phi_z0"]])
        return truth.integrate(inertia, torque, w0, phi0, ts, rtol=rtol)
    return _closed_form_history(p, ts, layout, method == "bodewadt", second_order)


def _state_outputs(p, row):
    """The state and momentum columns of one state row."""
    inertia = jnp.stack([p["Ix"], p["Iy"], p["Iz"]])
    w0, phi0 = jnp.stack([p["wx0"], p["wy0"], p["wz0"]]), jnp.stack([p["phi_x0"], p["phi_y0"], p["phi_z0"]])
    out = dict(zip(("wx", "wy", "wz", "phi_x", "phi_y", "phi_z"), row))
    out.update(momentum_outputs(inertia, row[:3], row[3:], w0, phi0))
    return out


def _outputs(p, row, tilt_max, limits, crossed=None):
    """Output columns for one state row, given the largest small-angle tilt up to that time and
    whether the spin changed sign on the way (default: between the start and ``row``)."""
    out = _state_outputs(p, row)
    asymmetry = jnp.abs(p["Ix"] - p["Iy"]) / (p["Ix"] + p["Iy"])
    out["phi_xy_max"] = tilt_max
    out["asymmetry"] = asymmetry
    out["spin_through_zero"] = p["wz0"] * row[2] < 0 if crossed is None else crossed
    out["valid"] = (tilt_max <= limits.small_angle) & (asymmetry <= limits.asymmetry)
    if not limits.allow_spin_through_zero:
        out["valid"] = out["valid"] & ~out["spin_through_zero"]
    return out


def _tilt(rows):
    return jnp.maximum(jnp.abs(rows[..., 3]), jnp.abs(rows[..., 4]))


def _start_tilt(p):
    return jnp.maximum(jnp.abs(p["phi_x0"]), jnp.abs(p["phi_y0"]))


def _running_tilt(p, hist):
    return jnp.maximum(jax.lax.cummax(_tilt(hist)), _start_tilt(p))


def final_case(
    p,
    method,
    checkpoints,
    layout,
    rtol=truth.DEFAULT_RTOL,
    limits=ValidityLimits(),
    sequence=SINGLE_BURN,
    second_order=True,
):
    """The outputs of one case (scalar ``params``) through ``sequence`` under static layouts
    (``layout``: one ``Layout`` per phase, None for a coast; a single ``Layout`` for ``SINGLE_BURN``):
    ``OUTPUTS`` at the end, ``<output>_at_<phase>`` at the end of every other phase. ``second_order``:
    the closed form with the spin's second-order terms (``model.spin``), or as eqs. (4)-(5), (68)-(70)."""
    if method == "numerical":  # one integration per phase, saved at every checkpoint
        ends, tilt = _truth_ends(p, sequence, checkpoints, rtol)
    else:
        layouts = (layout,) if isinstance(layout, Layout) else layout
        ends, tilt = _closed_form_ends(p, sequence, layouts, checkpoints, method == "bodewadt", second_order)
    spins = [p["wz0"]] + [e[2] for e in ends]
    crossed = jnp.any(jnp.stack([a * b < 0 for a, b in zip(spins[:-1], spins[1:])]))
    out = _outputs(p, ends[-1], tilt, limits, crossed)
    for phase, row in zip(sequence.phases[:-1], ends[:-1]):
        out.update({at(k, phase.name): v for k, v in _state_outputs(p, row).items()})
    return out


_STATIC = ("method", "checkpoints", "general", "rtol", "limits", "series", "fall", "rise", "sequence", "layouts")
_STATIC += ("second_order",)


@partial(jax.jit, static_argnames=_STATIC)
def propagate(
    params,
    method="analytic",
    checkpoints=8,
    general=True,
    rtol=truth.DEFAULT_RTOL,
    limits=ValidityLimits(),
    series=(False, False),
    fall=True,
    rise=True,
    sequence=SINGLE_BURN,
    layouts=None,
    second_order=True,
):
    """Final state of every case. ``checkpoints``: evenly spaced times in each phase (the last is its
    end) at which the small-angle tilt is sampled for ``phi_xy_max``. ``general``, ``series``,
    ``fall`` and ``rise`` pick the closed form's layout of a single burn: pass
    ``**Layout.of(columns)._asdict()`` (the fastest one exact for every case; ``final_state`` groups
    the cases by their own layouts instead). A ``sequence`` of phases takes ``layouts``, one per
    phase (``sequence.phase_layouts``). ``second_order=False``: eqs. (4)-(5), (68)-(70) as they stand.
    Principal body axes only: products of inertia go through ``final_state``."""
    given = [k for k in PRODUCTS + TILTS if k in params]
    if given:  # (a static check: the keys of the dict, at trace time)
        raise ValueError(f"{given[0]}: propagate takes principal axes; pass products of inertia to final_state")
    if layouts is None:
        layouts = (Layout(general, tuple(series), fall, rise) if general else Layout(False, tuple(series)),)
    options = dict(method=method, checkpoints=checkpoints, rtol=rtol, limits=limits, sequence=sequence)
    options["second_order"] = second_order
    return over_cases(partial(final_case, layout=tuple(layouts), **options), params)


def _phase_starts(p, sequence):
    durations = [p[phase.duration] for phase in sequence.phases]
    return [sum(durations[:i], 0.0) for i in range(len(durations))], durations


def _closed_form_sequence_history(p, ts, sequence, generals, symmetric):
    """Rows at the times ``ts`` of a sequence: each the chain of every phase cut at its time."""
    k = body_constants(*_inertia(p, symmetric), 0.0, 0.0, 0.0).k
    starts, durations = _phase_starts(p, sequence)

    def one(t):
        state = _start(p, k)
        for phase, general, start, duration in zip(sequence.phases, generals, starts, durations):
            cut = {**p, phase.duration: jnp.clip(t - start, 0.0, duration)}
            layout = None if phase.kind == COAST else Layout(general) if general else Layout(False)
            state = _closed_form_phase(cut, phase, layout, state, jnp.zeros(0), symmetric, True)[0]
        return _rows(state, k)

    return jax.vmap(one)(ts)


def _truth_sequence_history(p, ts, sequence, rtol):
    """Rows at the times ``ts`` of a sequence by the truth, integrated phase by phase."""
    inertia = truth.inertia_of(p)
    w, phi = jnp.stack([p["wx0"], p["wy0"], p["wz0"]]), jnp.stack([p["phi_x0"], p["phi_y0"], p["phi_z0"]])
    starts, durations = _phase_starts(p, sequence)
    rows = None
    for phase, start, duration in zip(sequence.phases, starts, durations):
        local = jnp.concatenate([jnp.clip(ts - start, 0.0, duration), duration[None]])
        hist = truth.integrate(inertia, jnp.stack(_torque(p, phase)), w, phi, local, rtol=rtol)
        rows = hist[:-1] if rows is None else jnp.where((ts > start)[:, None], hist[:-1], rows)
        w, phi = hist[-1, :3], hist[-1, 3:]
    return rows


@partial(jax.jit, static_argnames=("method", "sequence", "generals", "rtol", "limits"))
def sequence_history(params, ts, method, sequence, generals, rtol=truth.DEFAULT_RTOL, limits=ValidityLimits()):
    """Outputs of one case (scalar params) of a ``sequence`` at the increasing times ``ts``;
    ``generals``: per phase, whether a burn comes near zero spin (``longuski.needs_core``)."""
    if method == "numerical":
        hist = _truth_sequence_history(params, ts, sequence, rtol)
    else:
        hist = _closed_form_sequence_history(params, ts, sequence, generals, method == "bodewadt")
    return jax.vmap(partial(_outputs, params, limits=limits))(hist, _running_tilt(params, hist))


@partial(jax.jit, static_argnames=("method", "general", "rtol", "limits", "second_order"))
def history(
    params, ts, method="analytic", general=True, rtol=truth.DEFAULT_RTOL, limits=ValidityLimits(), second_order=True
):
    """Outputs of one case (scalar params) at the increasing times ``ts``."""
    hist = _history(params, ts, method, Layout(general), rtol, second_order)
    return jax.vmap(partial(_outputs, params, limits=limits))(hist, _running_tilt(params, hist))

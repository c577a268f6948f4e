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

from ..model import frames, truth
from ..model.attitude import momentum_outputs
from ..model.coast import coast, coast_tilt
from ..model.columns import PRODUCTS, TILTS
from ..model.longuski import CORE_NODES, Layout, body_constants, burn_piece, rates_and_angles, start_state
from ..model.sequence import BURN, COAST, SINGLE_BURN, at
from ..model.validation import ValidityLimits, asymmetry_of, maneuver_validity, validity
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
    """The closed form's start state in the first phase's frame (``_start_frame``): untilted."""
    return start_state(p["wx0"] + 1j * k * p["wy0"], 0j, p["wz0"], p["phi_z0"])


def _start_frame(p):
    return frames.restart(p["phi_x0"], p["phi_y0"], p["phi_z0"])


def _restart(row, frame):
    """``(row, frame)`` of the next phase (``frames.restart``): the row untilted in its new frame."""
    return row.at[..., 3:5].set(0.0), frames.restart(row[..., 3], row[..., 4], row[..., 5], frame)


def _attitude(rows, frame):
    """Rows with their angles from the maneuver's inertial frame (``frames.attitude``)."""
    phi = frames.attitude(rows[..., 3], rows[..., 4], rows[..., 5], frame)
    return jnp.concatenate([rows[..., :3], jnp.stack(phi, axis=-1)], axis=-1)


def _restart_state(state, frame, k):
    """``_restart`` of a closed-form state ``(z, psi, wz, phi_z)``."""
    z, psi, wz, phi_z = state
    return (z, 0.0 * psi, wz, phi_z), frames.restart(psi.real, psi.imag, phi_z, frame)


def _rows(state, k):
    """Rows ``(wx, wy, wz, phi_x, phi_y, phi_z)`` of closed-form states ``(z, psi, wz, phi_z)``."""
    z, psi, wz, phi_z = state
    return jnp.stack([z.real, z.imag / k, wz, psi.real, psi.imag, phi_z], axis=-1)


def _closed_form_history(p, ts, layout, symmetric, second_order=True):
    """Rows at times ``ts`` of a single burn from eqs. (5), (68)-(70), in its frame."""
    body = _body(p, SINGLE_BURN.phases[0], symmetric)
    general, series, fall, rise, points = layout
    z0, psi0, wz0, phi_z0 = _start(p, body.k)
    one = lambda t: rates_and_angles(  # noqa: E731
        body, wz0, z0, psi0, t, general, False, series, fall, rise, phi_z0, second_order, points
    )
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
    """Rows at the end of every phase, chained, each phase in its own frame (``frames``), and the
    largest tilt of the checkpoints between, each from its phase's frame."""
    k = body_constants(*_inertia(p, symmetric), 0.0, 0.0, 0.0).k
    state, frame, ends, tilt = _start(p, k), _start_frame(p), [], 0.0
    fractions = jnp.arange(1, checkpoints) / checkpoints  # interior tilt samples: a diagnostic,
    for i, (phase, layout) in enumerate(zip(sequence.phases, layouts)):  # so cheaper evaluations will do
        if i:
            state, frame = _restart_state(state, frame, k)
        ts = p[phase.duration] * fractions
        state, inside = _closed_form_phase(p, phase, layout, state, ts, symmetric, second_order)
        row = _rows(state, k)
        ends.append(_attitude(row, frame))
        tilt = jnp.maximum(tilt, jnp.maximum(_tilt(row), inside))
    return ends, tilt


def _truth_ends(p, sequence, checkpoints, rtol):
    """Rows at the end of every phase by the numerical truth, restarted at each phase boundary (the
    torque jumps there) in the phase's frame, and the largest tilt at the checkpoints of every phase."""
    inertia = jnp.stack([p["Ix"], p["Iy"], p["Iz"]])
    row = jnp.stack([p["wx0"], p["wy0"], p["wz0"], 0.0 * p["phi_x0"], 0.0 * p["phi_y0"], p["phi_z0"]])
    frame, ends, tilt = _start_frame(p), [], 0.0
    fractions = jnp.arange(1, checkpoints + 1) / checkpoints
    for i, phase in enumerate(sequence.phases):
        if i:
            row, frame = _restart(row, frame)
        torque, ts = jnp.stack(_torque(p, phase)), p[phase.duration] * fractions
        hist = truth.integrate(inertia, torque, row[:3], row[3:], ts, rtol=rtol)
        row = hist[-1]
        ends.append(_attitude(row, frame))
        tilt = jnp.maximum(tilt, jnp.max(_tilt(hist)))
    return ends, tilt


def _history(p, ts, method, layout, rtol, second_order=True):
    """Rows of a single burn at the times ``ts``, in its frame (``_start_frame``)."""
    if method == "numerical":
        inertia = truth.inertia_of(p)
        torque = jnp.stack([p["Mx"], p["My"], p["Mz"]])
        w0, phi0 = jnp.stack([p["wx0"], p["wy0"], p["wz0"]]), jnp.stack([0.0 * p["phi_x0"], 0.0, p["phi_z0"]])
        return truth.integrate(inertia, torque, w0, phi0, ts, rtol=rtol)
    return _closed_form_history(p, ts, layout, method == "bodewadt", second_order)


def _state_outputs(p, row):
    """The state and momentum columns of one state row."""
    inertia = jnp.stack([p["Ix"], p["Iy"], p["Iz"]])
    w0, phi0 = jnp.stack([p["wx0"], p["wy0"], p["wz0"]]), jnp.stack([p["phi_x0"], p["phi_y0"], p["phi_z0"]])
    out = dict(zip(("wx", "wy", "wz", "phi_x", "phi_y", "phi_z"), row))
    out.update(momentum_outputs(inertia, row[:3], row[3:], w0, phi0))
    return out


def _outputs(p, row, tilt_max, spin_phase, limits):
    """Output columns for one state row of a history, given the largest tilt up to that time and the
    spin-angle error estimated by then (``validation.spin_phase_errors``)."""
    crossed = p["wz0"] * row[2] < 0
    return _state_outputs(p, row) | validity(tilt_max, asymmetry_of(p), crossed, spin_phase, limits)


def _tilt(rows):
    return jnp.maximum(jnp.abs(rows[..., 3]), jnp.abs(rows[..., 4]))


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
    out = _state_outputs(p, ends[-1]) | maneuver_validity(p, sequence, spins, tilt, limits)
    for phase, row in zip(sequence.phases[:-1], ends[:-1]):
        out.update({at(k, phase.name): v for k, v in _state_outputs(p, row).items()})
    return out


_STATIC = ("method", "checkpoints", "general", "rtol", "limits", "series", "fall", "rise", "sequence", "layouts")
_STATIC += ("second_order", "points")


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
    points=CORE_NODES,
):
    """Final state of every case. ``checkpoints``: evenly spaced times in each phase (the last is its
    end) at which the small-angle tilt is sampled for ``phi_xy_max``. ``general``, ``series``,
    ``fall``, ``rise`` and ``points`` pick the closed form's layout of a single burn: pass
    ``**Layout.of(columns)._asdict()`` (the fastest one exact for every case; ``final_state`` groups
    the cases by their own layouts instead). A ``sequence`` of phases takes ``layouts``, one per
    phase (``sequence.phase_layouts``). ``second_order=False``: eqs. (4)-(5), (68)-(70) as they stand.
    Principal body axes only: products of inertia go through ``final_state``."""
    given = [k for k in PRODUCTS + TILTS if k in params]
    if given:  # (static checks: the keys of the dict and the sequence, at trace time)
        raise ValueError(f"{given[0]}: propagate takes principal axes; pass products of inertia to final_state")
    if sequence.trains:
        raise ValueError("sequence: a pulse train waits for each case's own gates: pass it to final_state")
    if layouts is None:
        layouts = (Layout(general, tuple(series), fall, rise, points) if general else Layout(False, tuple(series)),)
    options = dict(method=method, checkpoints=checkpoints, rtol=rtol, limits=limits, sequence=sequence)
    options["second_order"] = second_order
    return over_cases(partial(final_case, layout=tuple(layouts), **options), params)


def _phase_starts(p, sequence):
    durations = [p[phase.duration] for phase in sequence.phases]
    return [sum(durations[:i], 0.0) for i in range(len(durations))], durations


def _closed_form_sequence_history(p, ts, sequence, layouts, symmetric):
    """Rows at the times ``ts`` of a sequence (each the chain of every phase cut at its time, each
    phase in its own frame), and the tilt at each from its phase's frame."""
    k = body_constants(*_inertia(p, symmetric), 0.0, 0.0, 0.0).k
    starts, durations = _phase_starts(p, sequence)

    def one(t):
        state, frame, tilt = _start(p, k), _start_frame(p), None
        for i, (phase, layout, start, duration) in enumerate(zip(sequence.phases, layouts, starts, durations)):
            if i:
                state, frame = _restart_state(state, frame, k)
            cut = {**p, phase.duration: jnp.clip(t - start, 0.0, duration)}
            state = _closed_form_phase(cut, phase, layout, state, jnp.zeros(0), symmetric, True)[0]
            local = _rows(state, k)
            tilt = _tilt(local) if i == 0 else jnp.where(t > start, _tilt(local), tilt)
        return _attitude(_rows(state, k), frame), tilt

    return jax.vmap(one)(ts)


def _truth_sequence_history(p, ts, sequence, rtol):
    """Rows at the times ``ts`` of a sequence by the truth, integrated phase by phase, each in its
    own frame, and the tilt at each from its phase's frame."""
    inertia = truth.inertia_of(p)
    row = jnp.stack([p["wx0"], p["wy0"], p["wz0"], 0.0 * p["phi_x0"], 0.0 * p["phi_y0"], p["phi_z0"]])
    frame, (starts, durations) = _start_frame(p), _phase_starts(p, sequence)
    rows = tilt = None
    for i, (phase, start, duration) in enumerate(zip(sequence.phases, starts, durations)):
        if i:
            row, frame = _restart(row, frame)
        local = jnp.concatenate([jnp.clip(ts - start, 0.0, duration), duration[None]])
        hist = truth.integrate(inertia, jnp.stack(_torque(p, phase)), row[:3], row[3:], local, rtol=rtol)
        here = ts > start
        rows = _attitude(hist[:-1], frame) if i == 0 else jnp.where(here[:, None], _attitude(hist[:-1], frame), rows)
        tilt = _tilt(hist[:-1]) if i == 0 else jnp.where(here, _tilt(hist[:-1]), tilt)
        row = hist[-1]
    return rows, tilt


@partial(jax.jit, static_argnames=("method", "sequence", "layouts", "rtol", "limits"))
def sequence_history(
    params, ts, spin_phase, method, sequence, layouts, rtol=truth.DEFAULT_RTOL, limits=ValidityLimits()
):
    """Outputs of one case (scalar params) of a ``sequence`` at the increasing times ``ts``;
    ``spin_phase``: the estimated spin-angle error at each (``validation.spin_phase_errors``, a burn's
    from its start on); ``layouts``: the case's own, one per phase (None for a coast)."""
    if method == "numerical":
        hist, tilt = _truth_sequence_history(params, ts, sequence, rtol)
    else:
        hist, tilt = _closed_form_sequence_history(params, ts, sequence, layouts, method == "bodewadt")
    return jax.vmap(partial(_outputs, params, limits=limits))(hist, jax.lax.cummax(tilt), spin_phase)


@partial(jax.jit, static_argnames=("method", "layout", "rtol", "limits", "second_order"))
def history(
    params, ts, method="analytic", layout=Layout(), rtol=truth.DEFAULT_RTOL, limits=ValidityLimits(), second_order=True
):
    """Outputs of one case (scalar params) at the increasing times ``ts`` under the static ``layout``
    (one exact for every time: ``case_layouts`` of the burn to the last)."""
    local = _history(params, ts, method, layout, rtol, second_order)
    hist = _attitude(local, _start_frame(params))
    return jax.vmap(partial(_outputs, params, spin_phase=0.0, limits=limits))(hist, jax.lax.cummax(_tilt(local)))

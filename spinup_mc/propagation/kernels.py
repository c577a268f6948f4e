"""Array-level kernels: dicts of float64 arrays in, dicts of arrays out; jit/vmap compiled.

``propagate(params, method=...)`` takes the columns of ``columns.INPUTS`` as 1-D arrays of one
length and returns the columns of ``columns.OUTPUTS`` and ``columns.VALIDITY``. It assumes
validated input (``validation.as_columns``); the pipeline calls it chunk by chunk with one shape.
Each device runs its share of the cases ``batching.BLOCK`` at a time (``batching.over_cases``).
"""

from functools import partial

import jax
import jax.numpy as jnp

from ..model import truth
from ..model.attitude import momentum_outputs
from ..model.longuski import Layout, body_constants, far_states, general_states, rates_and_angles
from ..model.validation import ValidityLimits
from .batching import over_cases
from .programs import Program


def _vectors(p):
    inertia = jnp.stack([p["Ix"], p["Iy"], p["Iz"]])
    torque = jnp.stack([p["Mx"], p["My"], p["Mz"]])
    w0 = jnp.stack([p["wx0"], p["wy0"], p["wz0"]])
    phi0 = jnp.stack([p["phi_x0"], p["phi_y0"], p["phi_z0"]])
    return inertia, torque, w0, phi0


def _setup(p, symmetric):
    ix, iy = p["Ix"], p["Iy"]
    if symmetric:  # Bodewadt: the symmetric body with I_T = sqrt(Ix Iy) (eq. 15)
        ix = iy = jnp.sqrt(p["Ix"] * p["Iy"])
    body = body_constants(ix, iy, p["Iz"], p["Mx"], p["My"], p["Mz"])
    return body, p["wx0"] + 1j * body.k * p["wy0"], p["phi_x0"] + 1j * p["phi_y0"]


def _rows(p, body, state, ts):
    z, psi, wz = state
    phi_z = p["phi_z0"] + p["wz0"] * ts + 0.5 * body.wz_dot * ts**2
    return jnp.stack([z.real, z.imag / body.k, wz, psi.real, psi.imag, phi_z], axis=-1)


def _closed_form_history(p, ts, layout, symmetric):
    """Rows ``(wx, wy, wz, phi_x, phi_y, phi_z)`` at times ``ts`` from eqs. (5), (68)-(70)."""
    body, z0, psi0 = _setup(p, symmetric)
    general, series, fall, rise = layout
    state = jax.vmap(lambda t: rates_and_angles(body, p["wz0"], z0, psi0, t, general, False, series, fall, rise))(ts)
    return _rows(p, body, state, ts)


def _final_and_checkpoints(p, ts, layout, symmetric):
    """Rows at ``t_f`` (exact) and at the tilt checkpoints ``ts`` (approximate), each segment's start
    computed once for both."""
    body, z0, psi0 = _setup(p, symmetric)
    general, series, fall, rise = layout
    if general:
        end, inner = general_states(body, p["wz0"], z0, psi0, p["t_f"], ts, fall, rise, series)
    else:
        end, inner = far_states(body, p["wz0"], z0, psi0, p["t_f"], ts, series)
    return _rows(p, body, tuple(v[None] for v in end), p["t_f"][None]), _rows(p, body, inner, ts)


def _history(p, ts, method, layout, rtol):
    if method == "numerical":
        inertia, torque, w0, phi0 = _vectors(p)
        return truth.integrate(inertia, torque, w0, phi0, ts, rtol=rtol)
    return _closed_form_history(p, ts, layout, method == "bodewadt")


def _outputs(p, row, tilt_max, limits):
    """Output columns for one state row, given the largest small-angle tilt up to that time."""
    inertia, _, w0, phi0 = _vectors(p)
    out = dict(zip(("wx", "wy", "wz", "phi_x", "phi_y", "phi_z"), row))
    out.update(momentum_outputs(inertia, row[:3], row[3:], w0, phi0))
    asymmetry = jnp.abs(p["Ix"] - p["Iy"]) / (p["Ix"] + p["Iy"])
    out["phi_xy_max"] = tilt_max
    out["asymmetry"] = asymmetry
    out["spin_through_zero"] = p["wz0"] * row[2] < 0
    out["valid"] = (tilt_max <= limits.small_angle) & (asymmetry <= limits.asymmetry)
    if not limits.allow_spin_through_zero:
        out["valid"] = out["valid"] & ~out["spin_through_zero"]
    return out


def _running_tilt(p, hist):
    tilt = jnp.maximum(jnp.abs(hist[:, 3]), jnp.abs(hist[:, 4]))
    start = jnp.maximum(jnp.abs(p["phi_x0"]), jnp.abs(p["phi_y0"]))
    return jnp.maximum(jax.lax.cummax(tilt), start)


def final_case(p, method, checkpoints, layout, rtol=truth.DEFAULT_RTOL, limits=ValidityLimits()):
    """The outputs of one case (scalar ``params``) under a static ``Layout``."""
    if method == "numerical":  # one integration, saved at every checkpoint
        hist = _history(p, p["t_f"] * jnp.arange(1, checkpoints + 1) / checkpoints, method, layout, rtol)
        return _outputs(p, hist[-1], _running_tilt(p, hist)[-1], limits)
    ts = p["t_f"] * jnp.arange(1, checkpoints) / checkpoints  # interior tilt samples: a diagnostic,
    if checkpoints > 1:  # so cheaper evaluations will do
        final, inner = _final_and_checkpoints(p, ts, layout, method == "bodewadt")
    else:
        final = _history(p, p["t_f"][None], method, layout, rtol)
    tilt = _running_tilt(p, final)[-1]
    if checkpoints > 1:
        tilt = jnp.maximum(tilt, _running_tilt(p, inner)[-1])
    return _outputs(p, final[-1], tilt, limits)


@partial(jax.jit, static_argnames=("method", "checkpoints", "general", "rtol", "limits", "series", "fall", "rise"))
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
):
    """Final state of every case. ``checkpoints``: evenly spaced times (the last is ``t_f``) at
    which the small-angle tilt is sampled for ``phi_xy_max``. ``general``, ``series``, ``fall`` and
    ``rise`` pick the closed form's layout: pass ``**Layout.of(columns)._asdict()`` (the fastest
    one exact for every case; ``final_state`` groups the cases by their own layouts instead)."""
    layout = Layout(general, tuple(series), fall, rise) if general else Layout(False, tuple(series))
    case = partial(final_case, method=method, checkpoints=checkpoints, layout=layout, rtol=rtol, limits=limits)
    return over_cases(case, params)


propagate_program = Program(propagate, over_cases=True)  # ``propagate``, traced once per machine


@partial(jax.jit, static_argnames=("method", "general", "rtol", "limits"))
def history(params, ts, method="analytic", general=True, rtol=truth.DEFAULT_RTOL, limits=ValidityLimits()):
    """Outputs of one case (scalar params) at the increasing times ``ts``."""
    hist = _history(params, ts, method, Layout(general), rtol)
    return jax.vmap(partial(_outputs, params, limits=limits))(hist, _running_tilt(params, hist))

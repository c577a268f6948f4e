"""Array-level kernels: dicts of float64 arrays in, dicts of arrays out; jit/vmap compiled.

``propagate(params, method=...)`` takes the columns of ``columns.INPUTS`` as 1-D arrays of one
length and returns the columns of ``columns.OUTPUTS`` and ``columns.VALIDITY``. It assumes
validated input (``validation.as_columns``); the pipeline calls it chunk by chunk with one shape.
"""

from functools import partial

import jax
import jax.numpy as jnp

from . import truth
from .attitude import momentum_outputs
from .longuski import body_constants, rates_and_angles
from .validation import ValidityLimits


def _vectors(p):
    inertia = jnp.stack([p["Ix"], p["Iy"], p["Iz"]])
    torque = jnp.stack([p["Mx"], p["My"], p["Mz"]])
    w0 = jnp.stack([p["wx0"], p["wy0"], p["wz0"]])
    phi0 = jnp.stack([p["phi_x0"], p["phi_y0"], p["phi_z0"]])
    return inertia, torque, w0, phi0


def _closed_form_history(p, ts, general, symmetric, approximate=False, series=(False, False)):
    """Rows ``(wx, wy, wz, phi_x, phi_y, phi_z)`` at times ``ts`` from eqs. (5), (68)-(70)."""
    ix, iy = p["Ix"], p["Iy"]
    if symmetric:  # Bodewadt: the symmetric body with I_T = sqrt(Ix Iy) (eq. 15)
        ix = iy = jnp.sqrt(p["Ix"] * p["Iy"])
    body = body_constants(ix, iy, p["Iz"], p["Mx"], p["My"], p["Mz"])
    z0 = p["wx0"] + 1j * body.k * p["wy0"]
    psi0 = p["phi_x0"] + 1j * p["phi_y0"]
    z, psi, wz = jax.vmap(
        lambda t: rates_and_angles(body, p["wz0"], z0, psi0, t, general, approximate, series))(ts)
    phi_z = p["phi_z0"] + p["wz0"] * ts + 0.5 * body.wz_dot * ts**2
    return jnp.stack([z.real, z.imag / body.k, wz, psi.real, psi.imag, phi_z], axis=-1)


def _history(p, ts, method, general, rtol, approximate=False, series=(False, False)):
    if method == "numerical":
        inertia, torque, w0, phi0 = _vectors(p)
        return truth.integrate(inertia, torque, w0, phi0, ts, rtol=rtol)
    return _closed_form_history(p, ts, general, method == "bodewadt", approximate, series)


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


def _final_case(p, method, checkpoints, general, rtol, limits, series):
    if method == "numerical":  # one integration, saved at every checkpoint
        hist = _history(p, p["t_f"] * jnp.arange(1, checkpoints + 1) / checkpoints, method, general, rtol)
        return _outputs(p, hist[-1], _running_tilt(p, hist)[-1], limits)
    final = _history(p, p["t_f"][None], method, general, rtol, series=series)
    tilt = _running_tilt(p, final)[-1]
    if checkpoints > 1:  # interior tilt samples: a diagnostic, so the cheap series will do
        ts = p["t_f"] * jnp.arange(1, checkpoints) / checkpoints
        inner = _history(p, ts, method, general, rtol, approximate=True, series=(series[0], False))
        tilt = jnp.maximum(tilt, _running_tilt(p, inner)[-1])
    return _outputs(p, final[-1], tilt, limits)


@partial(jax.jit, static_argnames=("method", "checkpoints", "general", "rtol", "limits", "series"))
def propagate(
    params,
    method="analytic",
    checkpoints=8,
    general=True,
    rtol=truth.DEFAULT_RTOL,
    limits=ValidityLimits(),
    series=(False, False),
):
    """Final state of every case. ``checkpoints``: evenly spaced times (the last is ``t_f``) at
    which the small-angle tilt is sampled for ``phi_xy_max``. ``general=False`` and ``series`` are
    the faster exact layouts for batches that allow them: pass ``**Layout.of(columns)._asdict()``."""
    case = partial(
        _final_case, method=method, checkpoints=checkpoints, general=general, rtol=rtol, limits=limits,
        series=(False, False) if general else series,
    )
    return jax.vmap(case)(params)


@partial(jax.jit, static_argnames=("method", "general", "rtol", "limits"))
def history(params, ts, method="analytic", general=True, rtol=truth.DEFAULT_RTOL, limits=ValidityLimits()):
    """Outputs of one case (scalar params) at the increasing times ``ts``."""
    hist = _history(params, ts, method, general, rtol)
    return jax.vmap(partial(_outputs, params, limits=limits))(hist, _running_tilt(params, hist))

"""Numerical truth for the direction cosine matrix: Euler's equations (1)-(3), ``A' = A W`` (16)
and the rate integrals (20), integrated together by diffrax (the reference for ``bodewadt``).

Integrating ``A`` itself, not Euler angles, has no gimbal lock; ``A`` (body -> inertial) starts at
the identity, so it equals ``C_BN^T`` of the project's 3-1-2 angles started at zero.
"""

import diffrax
import jax.numpy as jnp

from .bodewadt import skew
from .truth import DEFAULT_RTOL


def _rhs(t, y, args):
    inertia, torque = args
    w, a = y[:3], y[6:].reshape(3, 3)
    dw = (torque - jnp.cross(w, inertia * w)) / inertia  # (1)-(3)
    return jnp.concatenate([dw, w, (a @ skew(w)).ravel()])  # (20), (16)


def integrate_dcm(inertia, torque, w0, ts, rtol=DEFAULT_RTOL, max_steps=2**20):
    """``(w, abg, A)`` at the increasing times ``ts >= 0``, shapes ``(n, 3)``, ``(n, 3)``,
    ``(n, 3, 3)``; one case (``inertia``, ``torque``, ``w0`` shape (3,)), vmap-able."""
    y0 = jnp.concatenate([w0, jnp.zeros(3), jnp.eye(3).ravel()])
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_rhs),
        diffrax.Dopri8(),
        t0=0.0,
        t1=ts[-1],
        dt0=None,
        y0=y0,
        args=(inertia, torque),
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=1e-3 * rtol),
        max_steps=max_steps,
    )
    ys = sol.ys
    return ys[:, :3], ys[:, 3:6], ys[:, 6:].reshape(-1, 3, 3)

"""Numerical truth for the direction cosine matrix: Euler's equations (1)-(3), ``A' = A W`` (16)
and the rate integrals (20), integrated together by diffrax (the reference for ``bodewadt``).

Integrating ``A`` itself, not Euler angles, has no gimbal lock; ``A`` (body -> inertial) starts at
the identity, so it equals ``C_BN^T`` of the project's 3-1-2 angles started at zero.
"""

import jax.numpy as jnp

from .attitude import cross
from .truth import DEFAULT_RTOL, euler_rates, solve


def _rhs(t, y, args):
    """``y``: the rates, the rate integrals and ``A`` row by row, as 15 scalars (``truth.solve``)."""
    inertia, torque = args
    w, a = y[:3], [y[6 + 3 * i : 9 + 3 * i] for i in range(3)]
    a_w = [cross(r, w) for r in a]  # the rows of A [w x]
    return (*euler_rates(w, inertia, torque), *w, *(v for row in a_w for v in row))  # (1)-(3), (20), (16)


def integrate_dcm(inertia, torque, w0, ts, rtol=DEFAULT_RTOL, max_steps=2**20):
    """``(w, abg, A)`` at the increasing times ``ts >= 0``, shapes ``(n, 3)``, ``(n, 3)``,
    ``(n, 3, 3)``; one case (``inertia``, ``torque``, ``w0`` shape (3,)), vmap-able."""
    y0 = jnp.concatenate([w0, jnp.zeros(3), jnp.eye(3).ravel()])
    ys = solve(_rhs, y0, (inertia, torque), ts, rtol=rtol, max_steps=max_steps)
    return ys[:, :3], ys[:, 3:6], ys[:, 6:].reshape(-1, 3, 3)

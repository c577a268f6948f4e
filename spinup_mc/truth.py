"""Numerical truth: Euler's equations (1)-(3) with the exact 3-1-2 kinematics, by diffrax."""

import diffrax
import jax.numpy as jnp

from .attitude import kinematics_312

DEFAULT_RTOL = 1e-10


def rigid_body_rhs(t, y, args):
    """State ``y = (wx, wy, wz, phi_x, phi_y, phi_z)``; ``args = (inertia (3,), torque (3,))``."""
    inertia, torque = args
    w, phi = y[:3], y[3:]
    gyro = jnp.cross(w, inertia * w)  # w x (I w); Euler: I w' = M - w x I w
    return jnp.concatenate([(torque - gyro) / inertia, kinematics_312(phi, w)])


def integrate(inertia, torque, w0, phi0, ts, rtol=DEFAULT_RTOL, atol=None, max_steps=2**20):
    """States at the increasing times ``ts`` (``ts[0] >= 0``); one case, vmap-able.

    ``atol`` defaults to ``1e-3 * rtol`` (rad/s and rad; the states are O(1e-3..1e4)).
    """
    atol = 1e-3 * rtol if atol is None else atol
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(rigid_body_rhs),
        diffrax.Dopri8(),
        t0=0.0,
        t1=ts[-1],
        dt0=None,
        y0=jnp.concatenate([w0, phi0]),
        args=(inertia, torque),
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        max_steps=max_steps,
    )
    return sol.ys

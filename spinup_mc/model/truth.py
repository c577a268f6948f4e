"""Numerical truth: Euler's equations (1)-(3) with the exact 3-1-2 kinematics, by diffrax."""

import jax
import jax.numpy as jnp

from .attitude import cross, kinematics_312

DEFAULT_RTOL = 1e-10


def euler_rates(w, inertia, torque):
    """Eqs. (1)-(3), ``I w' = M - w x (I w)`` in principal axes, component by component (``w``: three
    rates, ``inertia``, ``torque``: three each; see ``solve`` for why components)."""
    iw = [inertia[k] * w[k] for k in range(3)]
    return tuple((torque[k] - c) / inertia[k] for k, c in enumerate(cross(w, iw)))


def inertia_of(c):
    """The truth's inertia of the columns ``c`` (one case): the principal moments ``Ix, Iy, Iz``, or
    with products of inertia ``Ixy, Ixz, Iyz`` the full matrix of the body frame."""
    if "Ixy" not in c:
        return jnp.stack([c["Ix"], c["Iy"], c["Iz"]])
    xy, xz, yz = c["Ixy"], c["Ixz"], c["Iyz"]
    return jnp.stack([jnp.stack([c["Ix"], xy, xz]), jnp.stack([xy, c["Iy"], yz]), jnp.stack([xz, yz, c["Iz"]])])


def full_euler_rates(w, j, j_inverse, torque):
    """``J w' = M - w x (J w)`` with the full inertia matrix ``J`` of the body frame."""
    c = cross(w, _times(j, w))
    return _times(j_inverse, [torque[k] - c[k] for k in range(3)])


def _times(m, v):
    """``m v`` of a 3x3 matrix and three components, as sums of products."""
    return tuple(m[i, 0] * v[0] + m[i, 1] * v[1] + m[i, 2] * v[2] for i in range(3))


def rigid_body_rhs(t, y, args):
    """State ``y = (wx, wy, wz, phi_x, phi_y, phi_z)``, its rates as a tuple; ``args = (inertia (3,),
    torque (3,))``, or ``(J (3, 3), J^-1, torque)`` for a body frame that is not principal."""
    w, phi = y[:3], y[3:]
    rates = euler_rates(w, *args) if len(args) == 2 else full_euler_rates(w, *args)
    return (*rates, *kinematics_312(phi, w))


def solve(rhs, y0, args, ts, rtol=DEFAULT_RTOL, atol=None, max_steps=2**20):
    """States ``(len(ts), k)`` of ``y' = rhs(t, y, args)`` at the increasing times ``ts`` (``ts[0] >= 0``)
    by diffrax Dopri8 with a PID step controller; ``atol`` defaults to ``1e-3 * rtol``. ``y0``: the ``k``
    initial values; ``rhs`` takes and returns the state as ``k`` scalars, so that under ``vmap`` each is
    a column of the batch, along which XLA's loops vectorise (a ``(k,)`` vector per case makes the batch
    ``(n, k)``, whose inner loops run ``k`` long: 1.4x the time a step on a bench of a coast).

    Integrated from each save time to the next (``lax.scan``), each segment saving its end: so
    there are no checks of save times, which diffrax makes with host callbacks, and the program
    can be stored (``propagation.programs``). A failed segment (``max_steps`` reached) gives NaN,
    and the segments after it take no steps."""
    import diffrax  # ~1 s to import: only where a truth is traced (a truth check, method=auto or numerical)

    atol = 1e-3 * rtol if atol is None else atol
    term, solver = diffrax.ODETerm(rhs), diffrax.Dopri8()
    controller = diffrax.PIDController(rtol=rtol, atol=atol)

    def segment(carry, t1):
        t0, y = carry
        t1 = jnp.where(jnp.isnan(y[0]), t0, t1)  # after a failure: no steps
        sol = diffrax.diffeqsolve(
            term,
            solver,
            t0=t0,
            t1=t1,
            dt0=None,
            y0=y,
            args=args,
            saveat=diffrax.SaveAt(t1=True),
            stepsize_controller=controller,
            max_steps=max_steps,
            throw=False,
        )
        ok = sol.result == diffrax.RESULTS.successful
        y1 = tuple(jnp.where(ok, v[-1], jnp.nan) for v in sol.ys)
        return (t1, y1), y1

    start = (jnp.zeros_like(ts[0]), tuple(y0[i] for i in range(len(y0))))
    return jnp.stack(jax.lax.scan(segment, start, ts)[1], axis=-1)


def integrate(inertia, torque, w0, phi0, ts, rtol=DEFAULT_RTOL, atol=None, max_steps=2**20):
    """Rates and 3-1-2 angles at the times ``ts``; one case, vmap-able (see ``solve``). ``inertia``:
    the principal moments (3,), or the full matrix (3, 3) of a body frame that is not principal."""
    args = (inertia, torque) if inertia.ndim == 1 else (inertia, jnp.linalg.inv(inertia), torque)
    return solve(rigid_body_rhs, jnp.concatenate([w0, phi0]), args, ts, rtol, atol, max_steps)

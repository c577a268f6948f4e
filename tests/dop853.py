"""An independent reference for maneuver sequences: Euler's equations and the exact 3-1-2 kinematics
integrated phase by phase by Hairer's DOP853 (``scipy.integrate.ode``'s ``dop853``, the Fortran code
that ``solve_ivp``'s DOP853 re-implements), restarted at every phase boundary where the torque jumps.

Nothing here comes from ``spinup_mc``: the attitude matrix and the angular momentum are written out
from the conventions of ``shared/paper/NOTES.md`` (``C_BN = R2(phi_y) R1(phi_x) R3(phi_z)``,
``H_N = C_BN^T diag(I) w``). ``inertia`` is the principal moments (3,) or, for a body frame that is not
principal, the full matrix ``J`` (3, 3): then ``J w' = M - w x (J w)`` and ``H_N = C_BN^T J w``.
"""

import math

import numpy as np
from scipy.integrate import ode, solve_ivp

RTOL, ATOL = 1e-12, 1e-15


def _full_rhs(j, torque):
    (a, b, c), (d, e, f), (g, h, i) = np.asarray(j, dtype=float).tolist()
    inv = np.linalg.inv(j).tolist()
    mx, my, mz = (float(m) for m in torque)
    cos, sin = math.cos, math.sin

    def rhs(_, y):
        wx, wy, wz, px, py, _ = y
        hx, hy, hz = a * wx + b * wy + c * wz, d * wx + e * wy + f * wz, g * wx + h * wy + i * wz
        r = (mx - (wy * hz - wz * hy), my - (wz * hx - wx * hz), mz - (wx * hy - wy * hx))  # M - w x (J w)
        dw = [inv[k][0] * r[0] + inv[k][1] * r[1] + inv[k][2] * r[2] for k in range(3)]
        cy, sy = cos(py), sin(py)
        dpz = (cy * wz - sy * wx) / cos(px)
        return [*dw, cy * wx + sy * wz, wy - sin(px) * dpz, dpz]

    return rhs


def _rhs(inertia, torque):
    if np.ndim(inertia) == 2:
        return _full_rhs(inertia, torque)
    ix, iy, iz = inertia
    mx, my, mz = (m / i for m, i in zip(torque, inertia))
    ax, ay, az = (iy - iz) / ix, (iz - ix) / iy, (ix - iy) / iz
    cos, sin = math.cos, math.sin

    def rhs(_, y):
        wx, wy, wz, px, py, _ = y
        cy, sy = cos(py), sin(py)
        dpz = (cy * wz - sy * wx) / cos(px)
        return [mx + ax * wy * wz, my + ay * wz * wx, mz + az * wx * wy, cy * wx + sy * wz, wy - sin(px) * dpz, dpz]

    return rhs


def phase_ends(inertia, phases, y0, rtol=RTOL, atol=ATOL):
    """The state ``(wx, wy, wz, phi_x, phi_y, phi_z)`` at the end of each of ``phases``, a list of
    ``(torque (3,), duration)`` (a coast has torque 0), from ``y0``; a phase of duration 0 is skipped."""
    y, ends = np.asarray(y0, dtype=float), []
    for torque, duration in phases:
        if duration > 0:
            solver = ode(_rhs(inertia, torque)).set_integrator("dop853", rtol=rtol, atol=atol, nsteps=10**8)
            solver.set_initial_value(y, 0.0)
            y = solver.integrate(duration)
            if not solver.successful():
                raise RuntimeError(f"DOP853 failed in a phase of {duration} s")
        ends.append(np.array(y))
    return ends


def dcm_312(phi_x, phi_y, phi_z):
    """``C_BN = R2(phi_y) R1(phi_x) R3(phi_z)``: frame rotations about 3, then 1, then 2."""

    def frame(axis, a):
        c, s = math.cos(a), math.sin(a)
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        m = np.eye(3)
        m[i, i], m[i, j], m[j, i], m[j, j] = c, s, -s, c
        return m

    return frame(1, phi_y) @ frame(0, phi_x) @ frame(2, phi_z)


def momentum(inertia, y):
    """``H_N`` (N m s) of the state ``y``."""
    h = np.asarray(inertia) @ y[:3] if np.ndim(inertia) == 2 else np.asarray(inertia) * np.asarray(y[:3])
    return dcm_312(*y[3:6]).T @ h


def direction(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def angle(u, v):
    """The angle between two vectors (rad), accurate when it is small."""
    return math.atan2(np.linalg.norm(np.cross(u, v)), np.dot(u, v))


def _ivp_rhs(inertia, torque):
    f = _rhs(inertia, torque)
    return lambda t, y: f(t, y)


def _sun_phase(y, reference):
    r = dcm_312(*y[3:]) @ np.asarray(reference)
    return np.arctan2(-r[1], r[0])


def train_end(c, i, train, name="tilt", reference=(1.0, 0.0, 0.0), errors=None):
    """``(state, waits)``: scipy's DOP853 (``solve_ivp``) through the pulse train ``name`` (``train``: its
    ``count`` and ``every``) of case ``i`` of the columns ``c``, from the case's rates, untilted: the coast
    to each gate by event location on the spin phase a sun sensor measures from ``reference``, then the pulse.
    ``errors``: each pulse's ``width_noise`` (s, added to its width), ``thrust_noise`` (its torque's factor
    less 1) and ``jitter`` (s, added to its wait), arrays of ``count``; none by default."""
    errors = errors or {}
    zero = np.zeros(train.count)
    dw, dthrust, jitter = (np.asarray(errors.get(k, zero)) for k in ("width_noise", "thrust_noise", "jitter"))
    inertia = (c["Ix"][i], c["Iy"][i], c["Iz"][i])
    torque = [c[f"torque_{a}_{name}"][i] for a in "xyz"]
    width, fire_at, wz_dot = c[f"width_{name}"][i], c[f"fire_at_{name}"][i], torque[2] / c["Iz"][i]
    y = np.array([c["wx0"][i], c["wy0"][i], c["wz0"][i], 0.0, 0.0, 0.0])
    waits = []
    for j in range(train.count):
        target = fire_at - (0.5 * width * y[2] + 0.125 * wz_dot * width**2)
        crossing = lambda t, y, target=target: np.sin(_sun_phase(y, reference) - target)  # noqa: E731
        crossing.direction = np.sign(y[2])
        skip = 0 if j == 0 else train.every - 1
        horizon = 2 * np.pi * (skip + 1.5) / abs(y[2])
        step = np.pi / (4 * abs(y[2]))  # (a spin about z alone is exact in one step: events inside it would go unseen)
        sol = solve_ivp(
            _ivp_rhs(inertia, [0, 0, 0]),
            (0, horizon),
            y,
            "DOP853",
            rtol=1e-12,
            atol=1e-15,
            events=crossing,
            max_step=step,
        )
        times = [t for t, s in zip(sol.t_events[0], sol.y_events[0]) if np.cos(_sun_phase(s, reference) - target) > 0]
        wait = max(times[skip] + jitter[j], 0.0)
        waits.append(wait)
        y = (
            solve_ivp(_ivp_rhs(inertia, [0, 0, 0]), (0, wait), y, "DOP853", rtol=1e-12, atol=1e-15).y[:, -1]
            if wait
            else y
        )
        fired = [(1.0 + dthrust[j]) * m for m in torque]
        pulse = max(width + dw[j], 0.0)
        y = solve_ivp(_ivp_rhs(inertia, fired), (0, pulse), y, "DOP853", rtol=1e-12, atol=1e-15).y[:, -1]
    return y, np.array(waits)

"""The diffrax truth against scipy's DOP853 on the same equations (independent integrator)."""

import numpy as np
from conftest import random_cases
from scipy.integrate import solve_ivp

import spinup_mc as sm
from spinup_mc.model.columns import STATE


def _scipy_reference(c, t):
    inertia = np.array([c["Ix"], c["Iy"], c["Iz"]])
    torque = np.array([c["Mx"], c["My"], c["Mz"]])

    def rhs(_, y):
        w, (px, py, _pz) = y[:3], y[3:]
        dw = (torque - np.cross(w, inertia * w)) / inertia
        dpz = (np.cos(py) * w[2] - np.sin(py) * w[0]) / np.cos(px)
        return np.concatenate([dw, [np.cos(py) * w[0] + np.sin(py) * w[2], w[1] - np.sin(px) * dpz, dpz]])

    y0 = [c["wx0"], c["wy0"], c["wz0"], c.get("phi_x0", 0.0), c.get("phi_y0", 0.0), c.get("phi_z0", 0.0)]
    sol = solve_ivp(rhs, (0, t[-1]), y0, method="DOP853", t_eval=t, rtol=1e-12, atol=1e-15)
    return sol.y.T


def _compare(case, rtol):
    """Largest error over the maneuver of each state, relative to that state's largest value."""
    t = np.linspace(0, case["t_f"], 50)
    ref = _scipy_reference(case, t)
    got = sm.trajectory(case, t, method="numerical", rtol=rtol)[list(STATE)].to_numpy()
    return np.max(np.abs(got - ref) / np.max(np.abs(ref), axis=0))


def test_truth_matches_scipy_galileo(galileo):
    assert _compare(galileo, rtol=1e-10) < 1e-8


def test_truth_matches_scipy_random():
    """Agreement to 1e-8 at rtol 1e-11; at the default rtol 1e-10 the small angles are good to 5e-8."""
    cases = random_cases(2, seed=3)
    for i in range(2):
        case = {k: v[i] for k, v in cases.items()}
        assert _compare(case, rtol=1e-11) < 1e-8
        assert _compare(case, rtol=1e-10) < 5e-8

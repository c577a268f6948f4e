"""Exact limits: symmetric body, no transverse excitation, constant spin (Mz = 0)."""

import numpy as np
import pytest
from conftest import random_cases
from dop853 import angle, direction, momentum
from scipy.integrate import solve_ivp
from scipy.linalg import expm

import spinup_mc as sm


def _linear_model_rhs(c):
    """The closed form's own equations: eq. (4) spin, linear Euler, small-angle 3-1-2 kinematics."""
    lam1, lam2 = (c["Iz"] - c["Iy"]) / c["Ix"], (c["Iz"] - c["Ix"]) / c["Iy"]
    cx, cy, wz_dot = c["Mx"] / c["Ix"], c["My"] / c["Iy"], c["Mz"] / c["Iz"]

    def rhs(t, y):
        wx, wy, px, py = y
        wz = c["wz0"] + wz_dot * t
        return [cx - lam1 * wz * wy, cy + lam2 * wz * wx, wx + wz * py, wy - wz * px]

    return rhs


def _row(c, i):
    return {k: v[i] for k, v in c.items()}


def test_symmetric_body_equals_bodewadt():
    cases = random_cases(16, seed=5)
    cases["Iy"] = cases["Ix"].copy()
    a, b = sm.final_state(cases), sm.final_state(cases, method="bodewadt")
    for col in sm.OUTPUTS:
        np.testing.assert_allclose(a[col], b[col], rtol=1e-12, atol=1e-15)


def test_bodewadt_momentum_is_that_of_the_own_inertia():
    """Bodewadt propagates the symmetric body I_T = sqrt(Ix Iy) (eq. 15), but H, its angle and the
    nutation are those of the case's own inertia at the end state it gives."""
    cases = random_cases(16, seed=5)  # Ix != Iy
    out = sm.final_state(cases, method="bodewadt")
    for i in range(16):
        inertia = [cases[k][i] for k in ("Ix", "Iy", "Iz")]
        end = [out[k][i] for k in ("wx", "wy", "wz", "phi_x", "phi_y", "phi_z")]
        start = [cases[k][i] for k in ("wx0", "wy0", "wz0", "phi_x0", "phi_y0", "phi_z0")]
        h, h0 = momentum(inertia, end), momentum(inertia, start)
        np.testing.assert_allclose([out[k][i] for k in ("hx", "hy", "hz")], direction(h), atol=1e-14)
        assert out["h_angle"][i] == pytest.approx(angle(h, h0), rel=1e-9, abs=1e-15)
        h_body = np.asarray(inertia) * end[:3]
        assert out["nutation"][i] == pytest.approx(np.arctan2(np.hypot(*h_body[:2]), abs(h_body[2])), rel=1e-9)


def test_no_transverse_excitation_gives_no_transverse_motion():
    cases = random_cases(8, seed=6)
    for k in ("Mx", "My", "wx0", "wy0", "phi_x0", "phi_y0"):
        cases[k] = np.zeros(8)
    out = sm.final_state(cases)
    for col in ("wx", "wy", "phi_x", "phi_y", "hx", "hy", "h_angle", "nutation"):
        assert np.all(np.abs(out[col]) < 1e-15), col


def test_constant_spin_matches_matrix_exponential():
    """Mz = 0: the linear model has constant coefficients; its exact solution is expm. (Untilted at the
    start: a start tilt goes into the phase's frame, ``model.frames``, and the linear model runs from 0.)"""
    cases = random_cases(6, seed=7)
    cases["Mz"] = cases["phi_x0"] = cases["phi_y0"] = np.zeros(6)
    out = sm.final_state(cases, second_order=False)  # the linear model is first order in the spin
    for i in range(6):
        c = _row(cases, i)
        lam1, lam2, wz = (c["Iz"] - c["Iy"]) / c["Ix"], (c["Iz"] - c["Ix"]) / c["Iy"], c["wz0"]
        m = np.zeros((5, 5))
        m[0, 1], m[1, 0], m[0, 4], m[1, 4] = -lam1 * wz, lam2 * wz, c["Mx"] / c["Ix"], c["My"] / c["Iy"]
        m[2, 0], m[2, 3], m[3, 1], m[3, 2] = 1.0, wz, 1.0, -wz
        y = expm(m * c["t_f"]) @ [c["wx0"], c["wy0"], c["phi_x0"], c["phi_y0"], 1.0]
        got = out.loc[i, ["wx", "wy", "phi_x", "phi_y"]].to_numpy(dtype=float)
        np.testing.assert_allclose(got, y[:4], rtol=1e-10, atol=1e-12 * np.max(np.abs(y[:4])))


def test_small_mz_tends_to_constant_spin():
    """No precision is lost as Mz -> 0: the departure from constant spin stays linear in Mz
    down to Mz = 1e-10 (rounding noise would break the proportionality)."""
    base = {k: np.repeat(v[:1], 5) for k, v in random_cases(1, seed=8).items()}
    base["Mz"] = np.array([0.0, 1e-4, 1e-6, 1e-8, 1e-10])
    out = sm.final_state(base)[["wx", "wy", "phi_x", "phi_y"]].to_numpy()
    err = np.max(np.abs(out[1:] - out[0]), axis=1) / np.max(np.abs(out[0]))
    slopes = err / base["Mz"][1:]
    np.testing.assert_allclose(slopes[1:], slopes[1], rtol=1e-3)
    assert err[-1] < 1e-8


@pytest.mark.parametrize(
    "change",
    [{}, {"Mz": -13.5}, {"wz0": 0.05}, {"wz0": 0.0}, {"wz0": -0.4}, {"Iz": 1500.0}, {"Iz": 1500.0, "Mz": -13.5}],
    ids=["spin-up", "spin-down-through-zero", "start-in-core", "from-rest", "reversal", "prolate", "prolate-down"],
)
def test_closed_form_solves_its_linear_model(galileo, change):
    """The integrals are exact: eqs. (5), (68)-(69) against DOP853 on the same linear equations (first
    order in the spin, ``second_order=False``)."""
    c = {**galileo, "wx0": 0.004, "wy0": -0.003, "t_f": 200.0, **change}  # untilted: see the test above
    sol = solve_ivp(
        _linear_model_rhs(c),
        (0, c["t_f"]),
        [c["wx0"], c["wy0"], 0.0, 0.0],
        method="DOP853",
        rtol=1e-13,
        atol=1e-16,
    )
    ref = sol.y[:, -1]
    cases = {k: [v] for k, v in c.items()}
    got = sm.final_state(cases, second_order=False).loc[0, ["wx", "wy", "phi_x", "phi_y"]].to_numpy(float)
    np.testing.assert_allclose(got[:2], ref[:2], rtol=0, atol=1e-10 * np.max(np.abs(ref[:2])))
    np.testing.assert_allclose(got[2:], ref[2:], rtol=0, atol=1e-10 * np.max(np.abs(ref[2:])))

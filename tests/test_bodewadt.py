"""Bodewadt's exp(U) (eqs. 16-20, 65-66) and its Cases 1-4 against independent references:
scipy.linalg.expm, and a DOP853 integration (rtol 1e-12) of Euler's equations (1)-(3) with A' = A W."""

import functools

import jax
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

import spinup_mc as sm
from spinup_mc.model import bodewadt as bw
from spinup_mc.model.attitude import dcm_312
from spinup_mc.model.dcm_truth import integrate_dcm

TIMES = np.array([0.0, 3.0, 7.5, 14.0, 20.0])


def euler_dcm_truth(inertia, torque, w0, ts):
    """Rates, their integrals (20) and A (body -> inertial) by DOP853 from Euler's equations
    (1)-(3) and A' = A [w x] (16)."""
    inertia, torque = np.asarray(inertia, float), np.asarray(torque, float)

    def rhs(_, y):
        w, a = y[:3], y[6:].reshape(3, 3)
        wx = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        return np.concatenate([(torque - np.cross(w, inertia * w)) / inertia, w, (a @ wx).ravel()])

    y0 = np.concatenate([np.asarray(w0, float), np.zeros(3), np.eye(3).ravel()])
    sol = solve_ivp(rhs, (0, ts[-1]), y0, t_eval=ts, method="DOP853", rtol=1e-12, atol=1e-14)
    assert sol.success
    return sol.y[:3].T, sol.y[3:6].T, sol.y[6:].T.reshape(-1, 3, 3)


@functools.cache
def _batched(case_fn, n_args):
    """One compiled, time-vectorised version per case function (shared by the subcases)."""
    return jax.jit(jax.vmap(case_fn, in_axes=(0,) + (None,) * n_args))


# Every check computes with compiled programs (op by op, each jnp call would be a program of its own).
_exp_u = jax.jit(bw.exp_u)
_skew = jax.jit(bw.skew)
_attitudes = jax.jit(jax.vmap(bw.attitude))
_errors = jax.jit(jax.vmap(lambda abg, a: bw.rotation_angle(bw.exp_u(abg), a)))
_residuals = jax.jit(jax.vmap(lambda w, abg: bw.commutation_residual(w, abg, True)))
_dcm_312 = jax.jit(jax.vmap(dcm_312))
_integrate_dcm = jax.jit(integrate_dcm, static_argnames="rtol")


def check_case(case_fn, args, inertia, torque, w0, valid):
    """Rates and integrals match the truth always; exp(U) matches it to 1e-9 iff the condition holds."""
    w_ref, abg_ref, a_ref = euler_dcm_truth(inertia, torque, w0, TIMES)
    w, abg = _batched(case_fn, len(args))(TIMES, *(np.asarray(a, dtype=float) for a in args))
    np.testing.assert_allclose(w, w_ref, rtol=0, atol=1e-10 * np.abs(w_ref).max())
    np.testing.assert_allclose(abg, abg_ref, rtol=0, atol=1e-10 * np.abs(abg_ref).max())
    err, residual = np.asarray(_errors(abg, a_ref)), np.asarray(_residuals(w, abg))
    if valid:
        assert err.max() < 1e-9, err
        assert residual.max() < 1e-12, residual
    else:
        assert err.max() > 1e-4, err  # measurably wrong, far above the truth's 1e-11
        assert residual.max() > 1e-3, residual
    return err


def test_exp_u_matches_expm_and_is_a_rotation():
    rng = np.random.default_rng(3)
    for scale in (1e-5, 1e-2, 0.7, 3.0, 40.0):
        v = rng.normal(size=3) * scale
        e = np.asarray(_exp_u(v))
        np.testing.assert_allclose(e, expm(np.asarray(_skew(v))), rtol=0, atol=1e-14 * max(1, scale))
        np.testing.assert_allclose(e.T @ e, np.eye(3), atol=1e-14)
        assert np.linalg.det(e) == pytest.approx(1.0, abs=1e-14)


def test_exp_u_no_nan_at_zero_angle():
    """nu -> 0: value is the identity and the gradient is the identity map of U (finite, no NaN)."""
    assert np.array_equal(np.asarray(_exp_u(np.zeros(3))), np.eye(3))
    jac = np.asarray(jax.jit(jax.jacfwd(bw.exp_u))(np.zeros(3)))
    jac_rev = np.asarray(jax.jit(jax.jacrev(bw.exp_u))(np.zeros(3)))
    assert np.all(np.isfinite(jac)) and np.all(np.isfinite(jac_rev))
    for i in range(3):  # d exp(U)/d v_i at 0 is skew(e_i)
        np.testing.assert_allclose(jac[..., i], np.asarray(_skew(np.eye(3)[i])), atol=1e-15)
        np.testing.assert_allclose(jac_rev[..., i], jac[..., i], atol=1e-15)
    # and the series branch joins the closed branch continuously at the switch (nu^2 = 1e-6)
    for nu in (0.999e-3, 1.001e-3):
        v = np.array([nu, 0.0, 0.0])
        np.testing.assert_allclose(_exp_u(v), expm(np.asarray(_skew(v))), atol=1e-16)


def test_functions_jit_and_vmap():
    abg = np.random.default_rng(0).normal(size=(7, 3))
    batched = np.asarray(jax.jit(jax.vmap(bw.exp_u))(abg))
    np.testing.assert_allclose(batched[4], _exp_u(abg[4]), atol=1e-15)
    ts = np.linspace(0.0, 5.0, 4)
    w, abg = jax.jit(jax.vmap(lambda t: bw.case2_constant_spin(t, 3.0, 4.0, 0.1, -0.2, 0.0, 0.0, 0.5)))(ts)
    assert w.shape == abg.shape == (4, 3)


IT, IZ = 2854.0, 4183.0


def test_case1_no_spin():
    """Eq. (38): exact iff Mx wy0 = My wx0 (w0 parallel to M, here also through w = 0)."""
    mx, my = -1.253, -1.494
    for (wx0, wy0), valid in (((0.0, 0.0), True), ((0.02, 0.02 * my / mx), True), ((0.02, 0.0), False)):
        assert (abs(float(bw.case1_condition(mx, my, wx0, wy0))) < 1e-15) == valid
        check_case(bw.case1_no_spin, (IT, mx, my, wx0, wy0), (IT, IT, IZ), (mx, my, 0.0), (wx0, wy0, 0.0), valid)


def test_case2_constant_spin():
    """Eqs. (47)-(48): exact only at the constant rates (e = f = 0); any nutation breaks it."""
    mx, my, wz0 = -1.253, -1.494, 0.33
    wx_c, wy_c = -my / ((IZ - IT) * wz0), mx / ((IZ - IT) * wz0)
    for (wx0, wy0), valid in (((wx_c, wy_c), True), ((0.0, 0.0), False), ((wx_c, wy_c + 1e-3), False)):
        cond = np.asarray(jax.jit(bw.case2_condition)(IT, IZ, mx, my, wx0, wy0, wz0))
        assert (np.abs(cond).max() < 1e-15) == valid
        check_case(
            bw.case2_constant_spin, (IT, IZ, mx, my, wx0, wy0, wz0), (IT, IT, IZ), (mx, my, 0.0), (wx0, wy0, wz0), valid
        )


def test_case3_linear_spin():
    """Eqs. (52)-(53): with the spin varying, only the trivial Mx = My = wx0 = wy0 = 0 is exact."""
    mz, wz0 = 13.5, 0.33
    for (mx, my, wx0), valid in (((0.0, 0.0, 0.0), True), ((-1.253, -1.494, 0.0), False), ((0.0, 0.0, 1e-3), False)):
        assert (np.abs(np.asarray(jax.jit(bw.case3_condition)(mx, my, wx0, 0.0))).max() == 0) == valid
        check_case(
            bw.case3_linear_spin,
            (IT, IZ, mx, my, mz, wx0, 0.0, wz0),
            (IT, IT, IZ),
            (mx, my, mz),
            (wx0, 0.0, wz0),
            valid,
        )


def test_case3_trivial_solution_angles():
    """Eqs. (54)-(56): with only a spin torque, phi_x, phi_y stay put and phi_z = Mz t^2/(2 Iz) + wz0 t."""
    mz, wz0 = 13.5, 0.33
    args = (IT, IZ, 0.0, 0.0, mz, 0.0, 0.0, wz0)
    _, abg = _batched(bw.case3_linear_spin, len(args))(TIMES, *(np.asarray(a) for a in args))
    a = _attitudes(abg)
    expected = np.swapaxes(np.asarray(_dcm_312(0 * TIMES, 0 * TIMES, 0.5 * mz / IZ * TIMES**2 + wz0 * TIMES)), 1, 2)
    np.testing.assert_allclose(a, expected, atol=1e-13)


def test_case4_kinetic_symmetry():
    """Eqs. (61)-(63): exact iff w0 x M = 0, including w0 antiparallel to M (spin through zero)."""
    i, m = 4183.0, np.array([-1.253, -1.494, 13.5])
    for w0, valid in ((0.02 * m, True), (-0.01 * m, True), (np.zeros(3), True), (np.array([0.0, 0.0, 0.33]), False)):
        assert (np.abs(np.asarray(jax.jit(bw.case4_condition)(m, w0))).max() < 1e-15) == valid
        check_case(
            bw.case4_kinetic_symmetry,
            (i, m, w0),
            (i, i, i),
            m,
            w0,
            valid,
        )


def test_galileo_exp_u_fails_with_exact_rates():
    """Table 1: even with the exact rates in U, exp(U) is off by about the tilt itself (Case 3 failure)."""
    from spinup_mc.galileo import GALILEO as g

    ts = np.linspace(0.0, 60.0, 7)
    inertia, torque = np.array([g["Ix"], g["Iy"], g["Iz"]]), np.array([g["Mx"], g["My"], g["Mz"]])
    w0 = np.array([g["wx0"], g["wy0"], g["wz0"]])
    _, abg_ref, a_ref = euler_dcm_truth(inertia, torque, w0, ts)
    w, abg, a = _integrate_dcm(inertia, torque, w0, ts, rtol=1e-12)
    np.testing.assert_allclose(a, a_ref, atol=1e-10)  # the diffrax DCM truth against scipy
    np.testing.assert_allclose(abg, abg_ref, rtol=0, atol=1e-10 * np.abs(abg_ref).max())
    err = np.asarray(_errors(abg, a))
    tilt = np.arccos(np.clip(a_ref[:, 2, 2], -1, 1))
    assert err.max() > 0.2 * tilt.max() > 0


def test_dcm_truth_is_the_transpose_of_the_312_truth():
    """A from A' = A W equals C_BN^T of the project's diffrax 3-1-2 truth (same convention)."""
    from spinup_mc.galileo import GALILEO as g

    ts = np.linspace(0.0, 30.0, 4)
    hist = sm.trajectory(g, ts, method="numerical")
    c_bn = np.asarray(_dcm_312(*(hist[c].to_numpy() for c in ("phi_x", "phi_y", "phi_z"))))
    inertia, torque = np.array([g["Ix"], g["Iy"], g["Iz"]]), np.array([g["Mx"], g["My"], g["Mz"]])
    _, _, a = _integrate_dcm(inertia, torque, np.array([g["wx0"], g["wy0"], g["wz0"]]), ts)
    np.testing.assert_allclose(a, np.swapaxes(c_bn, 1, 2), atol=1e-8)

"""3-1-2 conventions: the DCM against elementary rotations, the kinematics against the DCM."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from spinup_mc.model import trig
from spinup_mc.model.arrays import shared
from spinup_mc.model.attitude import dcm_312, kinematics_312


def _frame_rotation(angle, axis):
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(3)
    m[i, i] = m[j, j] = c
    m[i, j], m[j, i] = s, -s
    return m


def test_dcm_is_r2_r1_r3():
    for phi in np.random.default_rng(0).uniform(-1.5, 1.5, (10, 3)):
        expected = _frame_rotation(phi[1], 1) @ _frame_rotation(phi[0], 0) @ _frame_rotation(phi[2], 2)
        np.testing.assert_allclose(dcm_312(*phi), expected, atol=1e-15)


def test_kinematics_reproduce_the_body_rates():
    """C' = -[w x] C for C = C_BN: the angle rates must give back w."""
    rng = np.random.default_rng(1)
    rates = jax.jit(lambda phi, w: jax.jvp(lambda p: dcm_312(*p), (phi,), (jnp.stack(kinematics_312(phi, w)),)))
    for _ in range(5):
        phi, w = rng.uniform(-0.8, 0.8, 3), rng.normal(size=3)
        c, dc = rates(jnp.asarray(phi), jnp.asarray(w))
        skew = -np.asarray(dc) @ np.asarray(c).T
        np.testing.assert_allclose([skew[2, 1], skew[0, 2], skew[1, 0]], w, atol=1e-12)


@pytest.mark.parametrize("top", [1e-3, 1.0, 4.0, 1e3, 1.6e6, 1e9])
def test_the_vectorised_sine_and_cosine_are_libms_to_the_last_bits(top):
    """``trig.sincos`` (a polynomial after Cody and Waite's reduction) against NumPy's (libm's): within
    2.5e-16, and 3 ulp of the result, over uniform angles up to ``top``; exact at 0, NaN at inf and NaN."""
    x = np.random.default_rng(int(np.log10(top) + 10)).uniform(-top, top, 100_000)
    got = [np.asarray(v) for v in jax.jit(trig.sincos)(jnp.asarray(x))]
    for value, want in zip(got, (np.sin(x), np.cos(x))):
        error = np.abs(value - want)
        assert error.max() <= 2.5e-16
        assert np.all(error <= 3 * np.spacing(np.abs(want)))
    zero, inf, nan = (jax.jit(trig.sincos)(jnp.asarray(v)) for v in (0.0, np.inf, np.nan))
    assert (float(zero[0]), float(zero[1])) == (0.0, 1.0)
    assert np.all(np.isnan(np.asarray(inf))) and np.all(np.isnan(np.asarray(nan)))


def test_a_shared_value_is_the_value_bit_for_bit_and_so_is_its_derivative():
    """``arrays.shared`` (a fusion boundary: a division by a one XLA cannot fold) changes no finite value,
    not even the sign of zero, and its derivative is one; NumPy passes through. (Subnormals are left out:
    XLA's CPU arithmetic flushes them to zero, shared or not.)"""
    x = np.concatenate([np.random.default_rng(3).normal(0, 1e3, 1000), [-0.0, 0.0, -1.7e308, 1e-300]])
    got = np.asarray(jax.jit(shared)(jnp.asarray(x)))
    np.testing.assert_array_equal(got.view(np.int64), x.view(np.int64))
    np.testing.assert_array_equal(jax.jit(jax.vmap(jax.grad(shared)))(jnp.asarray(x[:1000])), np.ones(1000))
    assert shared(x) is x


def test_the_dcm_of_jax_angles_is_numpys():
    """The kernels' ``dcm_312`` (``trig.sincos``) is NumPy's to 1e-15, and its derivative the cosine's."""
    phi = np.random.default_rng(2).uniform(-40, 40, (3, 200))
    np.testing.assert_allclose(np.asarray(jax.jit(dcm_312)(*jnp.asarray(phi))), dcm_312(*phi), rtol=0, atol=1e-15)
    x = jnp.asarray(np.linspace(-7, 7, 101))
    slope = jax.jit(jax.vmap(jax.grad(lambda v: trig.sincos(v)[0])))  # jitted: one program, not op by op
    np.testing.assert_allclose(slope(x), np.cos(np.asarray(x)), atol=1e-15)

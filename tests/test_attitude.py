"""3-1-2 conventions: the DCM against elementary rotations, the kinematics against the DCM."""

import jax
import jax.numpy as jnp
import numpy as np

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
    for _ in range(5):
        phi, w = rng.uniform(-0.8, 0.8, 3), rng.normal(size=3)
        dphi = kinematics_312(jnp.asarray(phi), jnp.asarray(w))
        c, dc = jax.jvp(lambda p: dcm_312(*p), (jnp.asarray(phi),), (dphi,))
        skew = -np.asarray(dc) @ np.asarray(c).T
        np.testing.assert_allclose([skew[2, 1], skew[0, 2], skew[1, 0]], w, atol=1e-12)

"""The upper-half-plane Faddeeva function against SciPy's, and its derivative."""

import jax
import jax.numpy as jnp
import numpy as np
import scipy.special as ss

from spinup_mc.model.faddeeva import faddeeva_upper


def test_matches_scipy_on_the_upper_half_plane():
    rng = np.random.default_rng(0)
    radius = np.exp(rng.uniform(np.log(1e-3), np.log(1e4), 20000))
    z = radius * np.exp(1j * rng.uniform(0, np.pi, radius.size))
    got = np.asarray(faddeeva_upper(jnp.asarray(z)))
    assert np.max(np.abs(got - ss.wofz(z)) / np.abs(ss.wofz(z))) < 5e-13


def test_derivative_is_the_ode():
    z = jnp.asarray(1.3 + 0.7j)
    f = lambda x: faddeeva_upper(x + 0.7j)  # noqa: E731
    h = 1e-6
    fd = (ss.wofz(1.3 + h + 0.7j) - ss.wofz(1.3 - h + 0.7j)) / (2 * h)
    got = jax.jvp(f, (jnp.asarray(1.3 + 0j),), (jnp.asarray(1.0 + 0j),))[1]
    assert abs(got - fd) < 1e-8 * abs(fd)
    assert np.isfinite(complex(faddeeva_upper(z)))

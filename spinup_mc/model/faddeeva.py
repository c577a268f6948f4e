"""Faddeeva function ``w(z) = exp(-z^2) erfc(-i z)`` on the closed upper half plane, cheaply.

The steepest-descent nodes of ``fresnel.slow_convolutions`` all lie in ``Im z >= 0``, where no
reflection (and no ``exp(-z^2)``) is needed. There ``w`` is a rational function of
``Z = (L + i z) / (L - i z)``: with ``t = L tan(theta / 2)`` the function ``(L^2 + t^2) exp(-t^2)``
is a Fourier series in ``theta``, and its coefficients, computed once here, give
``w(z) = 2 p(Z) / (L - i z)^2 + 1 / (sqrt(pi) (L - i z))`` (Weideman's expansion). With 32 terms the
relative error is about 1e-13 (``tests/test_faddeeva.py`` checks it against SciPy).
"""

import jax
import jax.numpy as jnp
import numpy as np

_TERMS = 32


def _coefficients(n: int):
    scale = np.sqrt(n / np.sqrt(2.0))
    m = 2 * n
    theta = np.pi * np.arange(-m, m) / m
    with np.errstate(over="ignore", invalid="ignore"):
        t = scale * np.tan(theta / 2)
        f = np.where(np.abs(theta) < np.pi, np.exp(-(t**2)) * (scale**2 + t**2), 0.0)
    j = np.arange(1, n + 1)
    c = (f[None, :] * np.exp(-1j * j[:, None] * theta[None, :])).sum(axis=1).real / (2 * m)
    return scale, c[::-1].copy()  # highest power first, for Horner


_L, _C = _coefficients(_TERMS)
_RSQRT_PI = 1.0 / np.sqrt(np.pi)


@jax.custom_jvp
def faddeeva_upper_parts(x, y):
    """``(Re w, Im w)`` at ``z = x + i y``, ``y >= 0``, from real inputs: XLA vectorises real
    arithmetic on CPUs far better than complex."""
    dr, di = _L + y, -x  # d = L - i z
    den = dr * dr + di * di
    nr, ni = _L - y, x  # L + i z
    zr, zi = (nr * dr + ni * di) / den, (ni * dr - nr * di) / den  # Z = (L + i z) / d
    pr, pi = jnp.zeros_like(x), jnp.zeros_like(x)
    for c in _C:  # Horner
        pr, pi = pr * zr - pi * zi + c, pr * zi + pi * zr
    ir, ii = dr / den, -di / den  # 1 / d
    sr, si = ir * ir - ii * ii, 2.0 * ir * ii  # 1 / d^2
    return 2.0 * (pr * sr - pi * si) + _RSQRT_PI * ir, 2.0 * (pr * si + pi * sr) + _RSQRT_PI * ii


@faddeeva_upper_parts.defjvp
def _parts_jvp(primals, tangents):
    """``w' = -2 z w + 2 i / sqrt(pi)`` (the ODE of w), times ``dz = dx + i dy``."""
    (x, y), (dx, dy) = primals, tangents
    u, v = faddeeva_upper_parts(x, y)
    der, dei = -2.0 * (x * u - y * v), -2.0 * (x * v + y * u) + 2.0 * _RSQRT_PI
    return (u, v), (der * dx - dei * dy, der * dy + dei * dx)


def faddeeva_upper(z):
    """``w(z)`` for ``Im z >= 0`` (complex128), in real arithmetic (``faddeeva_upper_parts``)."""
    return jax.lax.complex(*faddeeva_upper_parts(jnp.real(z), jnp.imag(z)))

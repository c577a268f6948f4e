"""JAX's random keys and draws (threefry-2x32, float64), computed as ``jax.random`` computes them, bit
for bit, in straight-line code that XLA fuses: on a CPU, JAX lowers the hash's five rounds as a loop
over whole arrays, and a case's draws in the sampler cost twice what the same arithmetic costs
fused into one pass (``tests/test_sampling.py`` holds every function to ``jax.random``'s bits).

A key is its raw data, a pair ``(k1, k2)`` of uint32 arrays (``jax.random.key_data``'s two words, of
any shape: one key per case), so every function is elementwise and needs no ``vmap``.
"""

import numpy as np
from jax import lax
from jax import numpy as jnp

_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))
_PARITY = np.uint32(0x1BD11BDA)
_ONE_BITS = np.array(1.0).view(np.uint64)  # the bits of 1.0: a uniform's exponent
NORMAL_LOW = float(np.nextafter(-1.0, 0.0))  # jax.random.normal's uniform is in (-1, 1)


def _rotate_left(x, d: int):
    return (x << np.uint32(d)) | (x >> np.uint32(32 - d))


def hash2x32(k1, k2, x1, x2):
    """Threefry-2x32 with 20 rounds (Salmon et al. 2011) of the counter ``(x1, x2)`` under the key
    ``(k1, k2)``, all uint32: ``jax``'s ``threefry2x32_p``."""
    ks = (k1, k2, k1 ^ k2 ^ _PARITY)
    x1, x2 = x1 + ks[0], x2 + ks[1]
    for i in range(5):
        for r in _ROTATIONS[i % 2]:
            x1 = x1 + x2
            x2 = _rotate_left(x2, r) ^ x1
        x1 = x1 + ks[(i + 1) % 3]
        x2 = x2 + ks[(i + 2) % 3] + np.uint32(i + 1)
    return x1, x2


def _u32(x):
    return jnp.asarray(x).astype(jnp.uint32)


def key(seed):
    """``jax.random.key_data(jax.random.key(seed))`` of a seed below 2**32."""
    seed = _u32(seed)
    return jnp.zeros_like(seed), seed


def fold_in(key, data):
    """``jax.random.fold_in``: the key of ``data`` (below 2**32) under ``key``."""
    return hash2x32(key[0], key[1], np.uint32(0), _u32(data))


def bits64(key, index=0):
    """The 64 bits of element ``index`` of ``jax.random.bits(key, shape, uint64)`` (``index``: its
    flat position, below 2**32)."""
    hi, lo = hash2x32(key[0], key[1], np.uint32(0), _u32(index))
    return (hi.astype(jnp.uint64) << np.uint64(32)) | lo.astype(jnp.uint64)


def from_bits(bits, minval=0.0, maxval=1.0):
    """``jax.random.uniform``'s float64 in ``[minval, maxval)`` from its 64 ``bits``: the top 52 as
    the mantissa of a number in [1, 2), less 1, scaled (``minval`` and ``maxval`` broadcast)."""
    mantissa = (bits >> np.uint64(12)) | _ONE_BITS
    u = lax.bitcast_convert_type(mantissa, jnp.float64) - 1.0
    return jnp.maximum(minval, u * (maxval - minval) + minval)


def normal_of(u):
    """``jax.random.normal``'s value of its uniform ``u`` (``from_bits(bits, NORMAL_LOW, 1)``): sqrt(2) erfinv(u)."""
    return np.sqrt(2.0) * lax.erf_inv(u)

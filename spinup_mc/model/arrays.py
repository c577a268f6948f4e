"""The array module of some values: ``jax.numpy`` for JAX arrays and tracers (inside jit, vmap,
grad), NumPy otherwise, so that a map written once serves the jitted sampler and NumPy callers
(a linearisation's points) without op-by-op dispatch."""

import jax
import jax.numpy as jnp
import numpy as np


def array_module(*values):
    return jnp if any(isinstance(v, jax.Array) for v in values) else np

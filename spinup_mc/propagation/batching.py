"""``vmap`` over cases, run as the hardware likes it: split over the local devices, and on each in
steps of a fixed number of cases."""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec

BLOCK = 128  # cases per vectorised step: the step's temporaries stay in the core's cache


def _blocks(case, params, idle=None):
    """``vmap(case)`` over steps of exactly ``BLOCK`` cases, at least two (padded with the last case):
    every case then runs through the same compiled step whatever the batch size or the number of
    devices, so its numbers are the same bit for bit (XLA inlines a loop of one step and fuses it
    with its surroundings, and a step of another shape vectorises differently: both round otherwise).
    ``idle``: values of some of the ``params`` (a dict) that make a padded case cost nothing, for a
    case whose cost is its own (the truth's steps: a device's 128 cases of a 256-case truth check are
    padded to 256, which cost as much as they did)."""
    n = len(jax.tree.leaves(params)[0])
    if n == 0:
        return jax.vmap(case)(params)
    pad = max(-n % BLOCK, 2 * BLOCK - n)
    if pad:
        params = jax.tree.map(lambda v: jnp.concatenate([v, jnp.repeat(v[-1:], pad, axis=0)]), params)
        if idle:
            params = params | {k: params[k].at[n:].set(v) for k, v in idle.items()}
    return jax.tree.map(lambda v: v[:n], jax.lax.map(case, params, batch_size=BLOCK))


def case_mesh(n: int) -> Mesh | None:
    """The local devices as a mesh over ``n`` cases, when there are several and they divide ``n``."""
    devices = jax.local_devices()
    if len(devices) < 2 or n % len(devices):
        return None
    return Mesh(np.array(devices), ("case",))


def over_cases(case, params, idle=None):
    """``vmap(case)(params)`` computed ``BLOCK`` cases at a time (a vmap of the whole batch is
    memory-bound: every temporary is a batch-long array), and split over the local devices when
    there are several and they divide the batch (each device runs its share; no communication)."""
    mesh = case_mesh(len(jax.tree.leaves(params)[0]))
    if mesh is None:
        return _blocks(case, params, idle)
    spec = PartitionSpec("case")
    # check_vma=False: diffrax's error checks (lax.cond) inside the numerical truth need it
    blocks = partial(_blocks, case, idle=idle)
    return jax.shard_map(blocks, mesh=mesh, in_specs=spec, out_specs=spec, check_vma=False)(params)

"""Kernels traced once per machine: a jitted function's program stored with ``jax.export``.

JAX's persistent compilation cache skips XLA's compile, but every process still traces and lowers
each kernel before it can look the compile up (about 2 s for the closed form, more for its
Jacobian). ``Program`` stores the lowered program (StableHLO, serialised by ``jax.export``) beside
the compilation cache, keyed by everything that could change it: the function, its static
arguments, the argument shapes and dtypes, the device count, the versions of JAX, jaxlib and NumPy,
and the source of this package. A later process deserialises it and goes straight to the
(cached) compile. The exported program is the same StableHLO the direct call lowers to, so its
numbers are the same bit for bit (``tests/test_programs.py``).

A program that cannot be serialised (a host callback, such as equinox's run-time checks) runs as a
plain ``jax.jit`` of the same function, traced once per process; the package's kernels have none
(``model.truth.solve`` is written so that diffrax needs none).
"""

import hashlib
import importlib.metadata
import os
import threading
from functools import partial, update_wrapper
from pathlib import Path

import jax
import numpy as np
from jax import export
from jax.sharding import NamedSharding, PartitionSpec

from .batching import case_mesh

_PACKAGE = Path(__file__).resolve().parents[1]


def _source_digest() -> str:
    """Every module of the package: any edit gives new keys, so a stale program is never loaded."""
    digest = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        digest.update(path.relative_to(_PACKAGE).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


_VERSIONS = (jax.__version__, importlib.metadata.version("jaxlib"), np.__version__, _source_digest())


def code_digest() -> str:
    """The versions of JAX, jaxlib and NumPy and the package's source: what a stored result depends on."""
    return hashlib.sha256(repr(_VERSIONS).encode()).hexdigest()


def cache_path(name: str) -> Path | None:
    """``name`` inside JAX's compilation cache directory; None while that cache is off."""
    cache = jax.config.jax_compilation_cache_dir
    return Path(cache) / name if cache else None


def _case_sharding(args):
    """Cases split over the local devices, as ``batching.over_cases`` splits them (None: one device)."""
    mesh = case_mesh(len(jax.tree.leaves(args)[0]))
    return None if mesh is None else NamedSharding(mesh, PartitionSpec("case"))


class Program:
    """``fn(*args, **static)`` through its program, traced once per machine (see the module).
    ``over_cases``: the arguments' leading axis is the cases, split over the local devices."""

    def __init__(self, fn, over_cases: bool = False):
        self.fn, self.over_cases = fn, over_cases
        self.programs: dict[str, object] = {}  # key -> callable, for this process
        self._building = threading.Lock()  # threads that chain chunks build each program once
        update_wrapper(self, fn)

    def __call__(self, *args, **static):
        sharding = _case_sharding(args) if self.over_cases else None
        key = self._key(args, static, sharding)
        program = self.programs.get(key)
        if program is None:
            with self._building:
                program = self.programs.get(key) or self._program(key, args, static, sharding)
                self.programs[key] = program
        return program(*args)

    def cache_size(self) -> int:
        """Programs built in this process (one per static arguments and shapes)."""
        return len(self.programs)

    def _key(self, args, static, sharding) -> str:
        leaves, tree = jax.tree.flatten(args)
        shapes = [(np.shape(v), str(v.dtype if hasattr(v, "dtype") else np.asarray(v).dtype)) for v in leaves]
        devices = len(sharding.mesh.devices) if sharding is not None else 1
        parts = (self.fn.__module__, self.fn.__qualname__, sorted(static.items()), str(tree), shapes, devices)
        text = repr((parts, jax.default_backend(), _VERSIONS))
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    def _program(self, key, args, static, sharding):
        jitted = jax.jit(partial(self.fn, **static), in_shardings=sharding, out_shardings=sharding)
        folder = cache_path("exported")
        if folder is None:
            return jitted
        path = folder / f"{self.fn.__qualname__}-{key}.jaxexport"
        marker = path.with_suffix(".callback")
        if marker.exists():  # known not to serialise: trace it here, once
            return jitted
        exported = _load(path)
        if exported is None:
            try:
                exported = export.export(jitted)(*args)
            except NotImplementedError:  # a host callback: no program to store
                _store(marker, b"")
                return jitted
            _store(path, exported.serialize())
        return jax.jit(exported.call, in_shardings=sharding, out_shardings=sharding)


def _load(path):
    """The stored program, or None when there is none or it is damaged (its digest does not match)."""
    if not path.exists():
        return None
    data = path.read_bytes()
    digest, blob = data[:32], data[32:]
    if hashlib.sha256(blob).digest() != digest:
        return None
    return export.deserialize(bytearray(blob))


def _store(path, blob):
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}")
    tmp.write_bytes(hashlib.sha256(blob).digest() + bytes(blob))
    os.replace(tmp, path)  # atomic: concurrent shards never read half a file

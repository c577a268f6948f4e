"""Compilation paid once per machine: JAX's persistent compilation cache, and compile-time accounting.

The pipelines turn the cache on by default (``compilation_cache.enabled``, ``compilation_cache.dir``);
library users opt in with ``sm.enable_compilation_cache()`` (it takes effect for every later compile).
"""

import logging
import os
import threading
from pathlib import Path

import jax
from jax import monitoring
from jax._src import compilation_cache as _jax_cache
from jax._src.lru_cache import LRUCache
from jax.experimental.compilation_cache import compilation_cache

logging.getLogger("jax._src.compilation_cache").setLevel(logging.WARNING)  # no INFO line per reset
COMPILE_EVENTS = "/jax/core/compile/"  # tracing, lowering and backend compile (or cache retrieval)


class AtomicFileCache(LRUCache):
    """JAX's file cache with every entry written to a name of its own and renamed. JAX writes an
    entry in place and, with no size limit, without a lock: a process that reads it meanwhile (a
    test worker, a shard job on the same machine) loads half an executable and aborts."""

    def put(self, key: str, value: bytes) -> None:
        if self.eviction_enabled:  # JAX's lock already orders readers and writers
            return super().put(key, value)
        path = self.path / f"{key}-cache"
        if path.exists():
            return
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
        tmp.write_bytes(value)
        os.replace(tmp, path)


def _file_cache(path):
    """``jax._src.compilation_cache.get_file_cache``, with the atomic cache."""
    cache = AtomicFileCache(path, max_size=jax.config.jax_compilation_cache_max_size)
    if jax.config.jax_compilation_cache_check_contents:
        cache = _jax_cache.VerificationCache(cache)
    return cache, path


_jax_cache.get_file_cache = _file_cache  # JAX builds its cache through this when it first needs one


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/spinup_mc/jax`` (``~/.cache/spinup_mc/jax`` when it is not set)."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "spinup_mc" / "jax"


def enable_compilation_cache(directory: str | os.PathLike | None = None) -> Path:
    """Store every compiled kernel in ``directory`` (default ``default_cache_dir()``) and reuse it
    in later processes: a second run on the same machine skips XLA's compile. Returns the directory."""
    path = Path(directory).expanduser() if directory else default_cache_dir()
    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    compilation_cache.reset_cache()  # JAX decides once per process; a compile before this latched "no cache"
    return path


def disable_compilation_cache() -> None:
    jax.config.update("jax_compilation_cache_dir", None)
    compilation_cache.reset_cache()


def use_compilation_cache(enabled: bool = True, directory: str | os.PathLike | None = None) -> Path | None:
    """What every entry point calls first: the cache on (in ``directory``) or off, as the
    ``compilation_cache`` settings say; returns the directory in use."""
    if enabled:
        return enable_compilation_cache(directory)
    disable_compilation_cache()
    return None


class CompileTimer:
    """Seconds spent compiling (tracing, lowering, XLA or the persistent cache) while inside it."""

    def __init__(self):
        self.seconds = 0.0
        self._lock = threading.Lock()

    def _listen(self, event, duration, **_):
        if event.startswith(COMPILE_EVENTS):
            with self._lock:
                self.seconds += duration

    def __enter__(self):
        monitoring.register_event_duration_secs_listener(self._listen)
        return self

    def __exit__(self, *exc):
        monitoring.unregister_event_duration_listener(self._listen)

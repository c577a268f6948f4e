"""Timing and memory probes of the benchmark: wall clock, median of repeats, polled peak RSS."""

import os
import platform
import resource
import statistics
import subprocess
import threading
import time
from datetime import UTC, datetime
from pathlib import Path

import jax
import psutil

MB = 1024.0**2


def rss_mb():
    return psutil.Process().memory_info().rss / MB


def process_peak_rss_mb():
    """Peak RSS of this process so far (Linux ``ru_maxrss`` is in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024.0 / MB


def free_memory_mb():
    return psutil.virtual_memory().available / MB


class PeakRSS:
    """Context manager: the largest RSS of this process seen while inside it (polled in a thread)."""

    def __init__(self, interval_s=0.005):
        self.interval_s = interval_s
        self.start = self.peak = 0.0
        self._stop = threading.Event()

    def _poll(self):
        while not self._stop.wait(self.interval_s):
            self.peak = max(self.peak, rss_mb())

    def __enter__(self):
        self.start = self.peak = rss_mb()
        self._thread = threading.Thread(target=self._poll, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.peak = max(self.peak, rss_mb())


def timed(fn):
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def measure(fn, repeats, budget_s, fresh=True):
    """First call (compiles) and the median of up to ``repeats`` steady calls (stopping once they
    took ``budget_s``), from cleared JIT caches if ``fresh``; with the peak RSS while measuring."""
    if fresh:
        jax.clear_caches()
    with PeakRSS() as mem:
        first = timed(fn)
        steady = []
        while len(steady) < max(repeats, 1) and (not steady or sum(steady) < budget_s):
            steady.append(timed(fn))
    median = statistics.median(steady)
    compile_s = first - median if fresh else float("nan")  # a warm first call compiles nothing
    return {
        "first_s": first,
        "steady_s": median,
        "best_s": min(steady),
        "compile_s": compile_s,
        "repeats": len(steady),
        "peak_rss_mb": mem.peak,
        "rss_growth_mb": mem.peak - mem.start,
    }


def _git_commit(repo):
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=repo, capture_output=True, text=True, timeout=5
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=repo,
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
        return out.stdout.strip() + (" (uncommitted changes)" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def environment(repo: Path):
    """Where and when the numbers were measured."""
    return {
        "date_utc": datetime.now(UTC).strftime("%Y-%m-%d %H:%M"),
        "cpus": os.cpu_count(),
        "memory_gb": round(psutil.virtual_memory().total / 1024.0**3, 1),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "device": f"{jax.devices()[0].platform} x{jax.device_count()}",
        "XLA_FLAGS": os.environ.get("XLA_FLAGS", ""),
        "git": _git_commit(repo),
    }

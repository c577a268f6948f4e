"""Where a run's time went: seconds per stage, for ``run.json`` and the table at the end of the log.

``record()`` starts a recording; inside it, ``stage(name)`` adds the seconds of its block to
``name``. A compile (tracing, lowering, XLA or the persistent cache) is counted in ``compile`` and
taken out of the stage that triggered it, in the thread that compiled: the stages add up to the
work done, and ``compile`` says what a warm cache would save. Stages that run in the job's threads
(sampling and propagation chunks ahead, statistics and parts behind) overlap in wall time.
"""

import threading
import time
from contextlib import contextmanager

from jax import monitoring

from ..propagation.compilation import COMPILE_EVENTS

STAGES = (
    "compile",
    "sample",
    "propagate",
    "truth_auto",
    "statistics",
    "write",
    "aggregate",
    "truth_check",
    "linear",
    "sobol",
    "report",
)


class Timings:
    """Seconds per stage of one recording (thread-safe)."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self._lock = threading.Lock()
        self._active = threading.local()  # the innermost stage of each thread
        self.start = time.perf_counter()

    def add(self, name: str, seconds: float) -> None:
        with self._lock:
            self.seconds[name] = self.seconds.get(name, 0.0) + seconds

    def _compiled(self, event, duration, **_):
        if event.startswith(COMPILE_EVENTS):
            self.add("compile", duration)
            inside = getattr(self._active, "name", None)
            if inside is not None:
                self.add(inside, -duration)

    def table(self) -> dict[str, float]:
        """The stages in ``STAGES`` order (others after), and the wall seconds of the recording."""
        names = [s for s in STAGES if s in self.seconds] + sorted(set(self.seconds) - set(STAGES))
        out = {name: round(max(self.seconds[name], 0.0), 3) for name in names}
        out["wall"] = round(time.perf_counter() - self.start, 3)
        return out


_current: Timings | None = None


@contextmanager
def record():
    """A recording for the block: every ``stage`` inside it (in any thread) adds to it."""
    global _current
    outer, _current = _current, Timings()
    monitoring.register_event_duration_secs_listener(_current._compiled)
    try:
        yield _current
    finally:
        monitoring.unregister_event_duration_listener(_current._compiled)
        _current = outer


@contextmanager
def stage(name: str):
    """Add the block's seconds (less its compiles) to stage ``name`` of the current recording."""
    timings = _current
    if timings is None:
        yield
        return
    outer = getattr(timings._active, "name", None)
    timings._active.name = name
    start = time.perf_counter()
    try:
        yield
    finally:
        timings._active.name = outer
        elapsed = time.perf_counter() - start
        timings.add(name, elapsed)
        if outer is not None:
            timings.add(outer, -elapsed)  # nested: counted once, in the inner stage


def log_table(seconds: dict[str, float]) -> str:
    """The stage table as log lines: seconds and share of the wall time."""
    wall = seconds.get("wall") or float("nan")
    lines = ["stage          seconds   share"]
    for name, s in seconds.items():
        share = "" if name == "wall" else f"{s / wall:6.1%}"
        lines.append(f"{name:<13} {s:8.2f}  {share}")
    return "\n".join(lines)

"""Matplotlib on demand, and a process of its own for a report's figures.

Matplotlib costs a third of a second to import and about 0.1 s a figure, all of it holding the GIL: in
the run's process that was a second of a warm default run. ``draw`` sends a figure (a module-level
function of ``figures`` that saves one, and its arguments) to the figure process, a Python of its own
that imports Matplotlib and ``figures`` once (not JAX: the package's ``__init__`` does not run there)
and draws while the run goes on (its truth check, its Sobol cases); ``draw`` returns a future that is
done when the file is written. The process starts on the first ``draw`` or at ``start`` (an entry
point calls it first thing, so Matplotlib loads while the run computes), lives as long as this one
and ends when its pipe closes. The same functions make the same PNG bytes in either process.
"""

import importlib
import os
import pickle
import subprocess
import sys
import threading
import traceback
from concurrent.futures import Future
from pathlib import Path

# The figure process imports this module and ``figures`` alone: the packages above them stand as empty
# modules on their directories, so their ``__init__``s (JAX's import, 0.85 s of a core) do not run there,
# and the functions pickled here by their names (``spinup_mc.reporting.figures.histogram``) resolve.
_HERE = Path(__file__).resolve().parent
_PACKAGES = [(__package__.rpartition(".")[0], str(_HERE.parent)), (__package__, str(_HERE))]  # outermost first
_SERVE = f"""
import sys, types
for name, path in {_PACKAGES!r}:
    sys.modules[name] = package = types.ModuleType(name)
    package.__path__ = [path]
from {__name__} import serve
serve()
"""


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (figures to files, no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


class _FigureProcess:
    """The figure process, its pipes, and the futures of the figures sent and not yet drawn, in order."""

    def __init__(self):
        self.process = subprocess.Popen([sys.executable, "-c", _SERVE], stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.pending: list[Future] = []
        self.lock = threading.Lock()
        threading.Thread(target=self._results, daemon=True, name="spinup_mc-figures").start()

    def send(self, fn, args) -> Future:
        future = Future()
        with self.lock:
            self.pending.append(future)
            pickle.dump((fn, args), self.process.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self.process.stdin.flush()
        return future

    def _results(self):
        """Each figure's outcome, in the order sent: None, or the traceback of its error."""
        while True:
            try:
                error = pickle.load(self.process.stdout)
            except EOFError:
                break
            with self.lock:
                future = self.pending.pop(0)
            if error is None:
                future.set_result(None)
            else:
                future.set_exception(RuntimeError(f"a report figure failed in the figure process:\n{error}"))
        with self.lock:
            for future in self.pending:
                future.set_exception(RuntimeError(f"the figure process ended (exit status {self.process.wait()})"))
            self.pending.clear()


_PROCESS: list[_FigureProcess] = []  # this process's figure process, once started
_STARTING = threading.Lock()


def start() -> None:
    """Start the figure process now (it imports Matplotlib while this process computes)."""
    with _STARTING:
        if not _PROCESS or _PROCESS[0].process.poll() is not None:
            _PROCESS[:] = [_FigureProcess()]


def draw(fn, *args) -> Future:
    """``fn(*args)`` in the figure process; the future's ``result()`` returns once the figure is saved, or
    raises a ``RuntimeError`` that carries ``fn``'s traceback. ``fn``: a module-level function; ``args``:
    picklable, and they cross a pipe, so what the figure shows (counts, a sample of the cases) rather than
    the columns it comes from."""
    start()
    return _PROCESS[0].send(fn, args)


def serve() -> None:
    """The figure process: draws what comes in on stdin until it closes (stdout carries the outcomes
    only; what a figure prints goes to stderr)."""
    jobs, results = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr
    pyplot()
    importlib.import_module(f"{__package__}.figures")  # the report's figures, before the first is sent
    while True:
        try:
            fn, args = pickle.load(jobs)
        except EOFError:  # every figure is saved: nothing of this process is left to finalise
            os._exit(0)
        try:
            fn(*args)
            error = None
        except Exception:  # the parent raises it, with this traceback
            error = traceback.format_exc()
        pickle.dump(error, results)
        results.flush()

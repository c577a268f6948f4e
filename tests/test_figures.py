"""The report's figure process (``reporting.plotting``): the same PNG bytes as a figure drawn here, its
errors raised here, and a process that ends taking its figures' futures with it, not the next ones."""

import time

import numpy as np
import pytest

from spinup_mc.reporting import plotting
from spinup_mc.reporting.figures import convergence, histogram


def test_a_figure_from_the_figure_process_is_the_one_drawn_here(tmp_path):
    rng = np.random.default_rng(3)
    counts, edges = np.histogram(rng.normal(size=5000), bins=60)
    plotting.draw(histogram, tmp_path / "there.png", counts, edges, "x (mrad)", "a histogram").result(timeout=120)
    histogram(tmp_path / "here.png", counts, edges, "x (mrad)", "a histogram")
    assert (tmp_path / "there.png").read_bytes() == (tmp_path / "here.png").read_bytes()


def test_a_figure_that_fails_raises_here_and_the_next_is_drawn(tmp_path):
    bad = plotting.draw(histogram, tmp_path / "bad.png", np.ones(3), np.ones(2), "x", "edges too few")
    with pytest.raises(RuntimeError, match="figure process") as error:
        bad.result(timeout=120)
    assert "ValueError" in str(error.value) and "histogram" in str(error.value)  # the child's traceback
    n = np.arange(1, 50)
    plotting.draw(convergence, tmp_path / "next.png", n, 1.0 / np.sqrt(n)).result(timeout=120)
    assert (tmp_path / "next.png").stat().st_size > 0


def test_a_figure_process_that_ends_fails_its_figures_and_a_new_one_starts(tmp_path):
    pending = plotting.draw(time.sleep, 60)  # still drawing when the process ends
    process = plotting._PROCESS[0].process
    process.kill()
    with pytest.raises(RuntimeError, match="figure process ended"):
        pending.result(timeout=120)
    n = np.arange(1, 50)
    plotting.draw(convergence, tmp_path / "after.png", n, 1.0 / np.sqrt(n)).result(timeout=120)  # a new process
    assert plotting._PROCESS[0].process.pid != process.pid and (tmp_path / "after.png").stat().st_size > 0


def test_the_figure_process_draws_without_jax_or_the_package():
    """It loads ``figures`` alone (``plotting._SERVE``): JAX's import would double its start."""
    probe = "import sys\nloaded = [m for m in ('jax', 'pandas', 'spinup_mc.model') if m in sys.modules]\n"
    probe += "assert not loaded, loaded"
    plotting.draw(exec, probe).result(timeout=120)
    with pytest.raises(RuntimeError, match="AssertionError"):  # the probe can fail
        plotting.draw(exec, "import sys\nassert 'matplotlib' not in sys.modules").result(timeout=120)

"""Imports by need: ``import spinup_mc`` loads JAX and little more, a command's modules load only what
its stages use, and the lazy public names resolve. Each check runs in a fresh interpreter."""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.stats

from spinup_mc.analysis import allocation, requirements
from spinup_mc.dispersions import sampling

HEAVY = ("diffrax", "matplotlib", "SALib", "scipy.stats", "pandas", "spinup_mc.analysis.allocation")


def _run(code: str) -> dict:
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.splitlines()[-1])


def test_import_spinup_mc_loads_none_of_the_heavy_modules_and_its_names_resolve():
    out = _run(
        "import json, sys; import spinup_mc as sm\n"
        f"heavy = [m for m in {HEAVY!r} if m in sys.modules]\n"
        "first = (sm.final_state, sm.analysis.verify)\n"
        "missing = [n for n in sm.__all__ if getattr(sm, n, None) is None]\n"
        "missing += ['analysis.' + n for n in sm.analysis.__all__ if getattr(sm.analysis, n, None) is None]\n"
        "listed = set(sm.__all__) <= set(dir(sm)) and set(sm.analysis.__all__) <= set(dir(sm.analysis))\n"
        "print(json.dumps({'heavy': heavy, 'missing': missing, 'listed': listed, 'callable': callable(first[0])}))"
    )
    assert out["heavy"] == []
    assert out["missing"] == [] and out["listed"] and out["callable"]


def test_an_unknown_name_is_an_attribute_error():
    import spinup_mc as sm

    with pytest.raises(AttributeError, match="no_such_name"):
        sm.no_such_name  # noqa: B018
    with pytest.raises(AttributeError, match="no_such_name"):
        sm.analysis.no_such_name  # noqa: B018


def test_the_monte_carlo_command_loads_no_truth_figures_sobol_or_allocation_before_its_job():
    # what pipelines/run_mc.py imports before run_cases: no diffrax (no truth traced yet), no figure,
    # no Sobol, no allocation and no scipy.stats
    out = _run(
        "import json, sys\n"
        "from spinup_mc.montecarlo.aggregation import finish_run\n"
        "from spinup_mc.montecarlo.chunks import run_cases\n"
        "from spinup_mc.montecarlo.shards import claim\n"
        "from spinup_mc.propagation.compilation import use_compilation_cache\n"
        "from spinup_mc.settings import load_settings\n"
        f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    )
    assert set(out) <= {"pandas"}


@pytest.mark.parametrize("low, high", [(-3.0, 3.0), (-1.0, 2.0), (-2.0, 0.5), (0.0, 3.0), (1.0, 3.0), (-3.0, math.inf)])
def test_the_truncated_normal_variance_is_scipy_stats(low, high):
    expected = float(scipy.stats.truncnorm(low, high).var())
    assert sampling._truncnorm_variance(low, high) == pytest.approx(expected, rel=1e-14)
    assert sampling._truncnorm_variance(-high, -low) == pytest.approx(expected, rel=1e-14)  # the mirror image


def test_the_binomial_and_tolerance_quantiles_are_scipy_stats():
    for n, p, c in [(1, 0.5, 0.5), (59, 0.95, 0.95), (10000, 0.9973, 0.95), (100000, 0.99865, 0.99), (3, 0.99, 0.9)]:
        j = int(scipy.stats.binom.ppf(c, n, p))
        k = j + 1 if j < n else None  # the smallest j with cdf(j) >= c, 1-based
        assert requirements.order_statistic_index(n, p, c) == k
        expected = scipy.stats.nct.ppf(c, n - 1, scipy.stats.norm.ppf(p) * np.sqrt(n)) / np.sqrt(n) if n > 1 else None
        if expected is not None:
            assert allocation._tolerance_factor(n, p, c) == pytest.approx(expected, rel=1e-12)
    for s, n, c in [(7.0, 10, 0.95), (9993.0, 10000, 0.95), (3.5, 7, 0.9)]:
        expected = (scipy.stats.beta.ppf(1 - c, s, n - s + 1), scipy.stats.beta.ppf(c, s + 1, n - s))
        assert requirements.clopper_pearson(s, n, c) == pytest.approx(expected, rel=1e-14)


def test_the_sobol_base_is_kept_on_the_machine_and_recalled_without_scipy_stats(tmp_path):
    """``analyse.sobol_points``: drawn once (``scipy.stats``' scrambled Sobol, as ``sobol_estimators.base``),
    kept in the cache's ``records/``, and recalled bit for bit by a later process that never imports
    ``scipy.stats``; a damaged record is drawn again, and with the cache off nothing is kept."""
    from spinup_mc.analysis.sobol_estimators import base

    def points(cache: str) -> dict:
        return _run(
            "import json, sys\n"
            "from spinup_mc.propagation.compilation import disable_compilation_cache, enable_compilation_cache\n"
            f"enable_compilation_cache({cache!r}) if {cache!r} else disable_compilation_cache()\n"
            "from spinup_mc.montecarlo.analyse import sobol_points\n"
            "u = sobol_points(6, 256, 17)\n"
            "print(json.dumps({'u': u.tobytes().hex(), 'stats': 'scipy.stats' in sys.modules}))"
        )

    expected = base(6, 256, 17).tobytes().hex()
    first = points(str(tmp_path))
    (record,) = tmp_path.glob("records/sobol-base-*.npy")
    again = points(str(tmp_path))
    assert first == {"u": expected, "stats": True} and again == {"u": expected, "stats": False}
    record.write_bytes(record.read_bytes()[:100])  # damaged: drawn again, and kept whole
    assert points(str(tmp_path)) == {"u": expected, "stats": True} and points(str(tmp_path))["stats"] is False
    assert points("") == {"u": expected, "stats": True} and list(tmp_path.glob("records/*")) == [record]


@pytest.mark.parametrize("first", ["", "import pandas\n"])
def test_arrow_allocates_from_malloc_unless_the_user_names_a_pool(first):
    """``spinup_mc``'s ``__init__`` gives pyarrow the system pool, whether pyarrow loaded before it (by
    pandas) or after; a pool named in ``ARROW_DEFAULT_MEMORY_POOL`` is kept, and child processes inherit it."""
    code = (
        f"import json, os, subprocess, sys\n{first}import spinup_mc, pyarrow\n"
        "child = 'import pyarrow; print(pyarrow.default_memory_pool().backend_name)'\n"
        "inherited = subprocess.run([sys.executable, '-c', child], capture_output=True, text=True).stdout.strip()\n"
        "print(json.dumps([pyarrow.default_memory_pool().backend_name, inherited]))"
    )
    assert _run(code) == ["system", "system"]
    named = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**os.environ, "ARROW_DEFAULT_MEMORY_POOL": "jemalloc"},
    )
    assert json.loads(named.stdout.splitlines()[-1]) == ["jemalloc", "jemalloc"]

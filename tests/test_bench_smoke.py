"""Smoke test of pipelines/bench.py at tiny size, written into tmp_path (never results/bench).

Speed is measured, never asserted: only that every table exists with sane, positive values.
"""

import os
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pandas as pd
from conftest import PIPELINE_CACHE

from spinup_mc.galileo import GALILEO
from spinup_mc.model.truth import rigid_body_rhs

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "pipelines"))
from _bench.accuracy import rhs_312  # noqa: E402
from _bench.cases import burn_time  # noqa: E402

TABLES = {
    "throughput": ["api", "checkpoints", "n", "status", "cases_per_s", "compile_s", "peak_rss_mb"],
    "accuracy": ["method", "cases_per_s", "speedup_vs_diffrax", "max_h_direction_err_rad", "max_phi_x_err_rad"],
    "revolutions": ["revolutions", "n", "cases_per_s", "cost_ratio"],
    "revolution_accuracy": ["revolutions", "case", "rel_err", "ref_convergence"],
    "memory": ["section", "peak_rss_mb"],
    "montecarlo": ["n_samples", "wall_s", "cases_per_s_reported", "kernel_cases_per_s", "peak_rss_mb"],
    "regimes": ["regime", "cases_per_s", "vs_galileo", "core_cases"],
    "profile": ["variant", "cases_per_s", "share_of_whole"],
    "sequences": ["variant", "phases", "cases_per_s", "compile_s", "vs_single", "ratio", "target", "meets"],
    "auto": ["set", "n_cases", "truth_cases", "truth_fraction", "analytic_s", "auto_s", "auto_cost"],
}


def test_scipy_rhs_is_the_truth_rhs():
    rng = np.random.default_rng(1)
    y, inertia, torque = rng.normal(0, 0.3, 6), np.array([2985.0, 2729.0, 4183.0]), rng.normal(0, 2, 3)
    want = jax.jit(rigid_body_rhs)(0.0, y, (inertia, torque))
    np.testing.assert_allclose(rhs_312(0.0, y, *inertia, *torque), np.asarray(want), rtol=1e-14, atol=1e-16)


def test_burn_time_gives_the_revolutions():
    wz_dot = GALILEO["Mz"] / GALILEO["Iz"]
    t = burn_time(GALILEO["wz0"], wz_dot, 500)
    assert abs(GALILEO["wz0"] * t + 0.5 * wz_dot * t**2 - 2 * np.pi * 500) < 1e-9


def test_bench_tiny(tmp_path):
    out = tmp_path / "bench"
    # every section but the compile-cache one (three fresh processes, each compiling: the full run's)
    sections = "sections=[throughput,accuracy,revolutions,montecarlo,regimes,profile,sequences,auto]"
    cmd = [
        sys.executable,
        "pipelines/bench.py",
        "size=tiny",
        "mc.chunk_size=128",
        f"out_dir={out}",
        sections,
        f"hydra.run.dir={tmp_path / 'hydra'}",
    ]
    # the pipelines' compilation cache (bench.py measures compiles, so it never turns one on itself)
    env = {
        **os.environ,
        "JAX_COMPILATION_CACHE_DIR": str(PIPELINE_CACHE),
        "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
        "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES": "0",
    }
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=900, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "cases_per_s" in done.stdout  # the table is printed

    tables = {name: pd.read_csv(out / f"{name}.csv") for name in TABLES}
    for name, columns in TABLES.items():
        assert set(columns) <= set(tables[name].columns), name
        assert len(tables[name]) > 0, name
    for name in ("throughput", "accuracy", "revolutions"):
        assert (tables[name]["cases_per_s"] > 0).all(), name
    thr = tables["throughput"]
    assert set(thr.status) == {"ok"} and set(thr.n) == {1000}
    assert set(zip(thr.api, thr.checkpoints)) >= {("propagate", 1), ("propagate", 8)}
    assert list(tables["revolutions"].revolutions) == [10, 50]
    acc = tables["accuracy"].set_index("method")
    assert acc.loc["diffrax", "n_cases"] == 5 and acc.loc["scipy DOP853", "n_cases"] == 3
    assert acc.loc["diffrax", "max_h_direction_err_rad"] < 1e-7  # an accuracy, not a timing
    assert acc.loc["scipy DOP853", "max_phi_x_err_rad"] < 1e-7
    assert (tables["revolution_accuracy"].rel_err < 1e-8).all()
    assert (tables["montecarlo"].peak_rss_mb > 0).all()
    assert (out / "bench.png").stat().st_size > 0
    assert "## 5. Monte Carlo" in (out / "summary.md").read_text()
    regimes = tables["regimes"].set_index("regime")
    assert len(regimes) == 7 and (regimes.cases_per_s > 0).all()
    assert regimes.core_cases.iloc[0] == 0 and regimes.core_cases.iloc[1] == 1000  # Galileo; from rest
    assert 0 < regimes.core_cases.iloc[-1] < 100  # about 1 % from rest
    profile = tables["profile"]
    assert len(profile) == 4 and (profile.cases_per_s > 0).all() and profile.share_of_whole.iloc[0] == 0
    seq = tables["sequences"]
    rates, ratios = seq[seq.ratio.isna()], seq[seq.ratio.notna()]
    assert list(rates.phases) == [1, 1, 1, 2, 3] and set(rates.n) == {1024} and set(rates.layouts) == {1}
    assert (rates.cases_per_s > 0).all() and rates.vs_single.iloc[0] == 1
    assert list(rates.outputs) == [15, 15, 15, 26, 37]  # <output>_at_<phase> for every phase but the last
    assert len(ratios) == 4 and ratios.ratio.iloc[0] > 0 and set(ratios.target) == {">= 0.4", "<= 0.2"}
    assert "## 11. Maneuver sequences" in (out / "summary.md").read_text()
    auto = tables["auto"].set_index("set")
    assert len(auto) == 2 and set(auto.n_cases) == {100} and (auto[["analytic_s", "auto_s"]] > 0).all().all()
    assert auto.truth_cases.iloc[0] == 0 and 0.03 < auto.truth_fraction.iloc[1] < 0.25  # ~10 % outside the limits
    assert "## 12. Cost of `method=auto`" in (out / "summary.md").read_text()

"""The Monte Carlo job: config composition, determinism, resume, rejection, outputs, the CLI."""

import json
import os
import subprocess
import sys
from pathlib import Path

import duckdb
import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from conftest import PIPELINE_CACHE, plan_and_run, use_shared_cache
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, ValidationError

from spinup_mc.dispersions import sampling
from spinup_mc.montecarlo.aggregation import aggregate_run
from spinup_mc.montecarlo.chunks import run_cases
from spinup_mc.propagation import segments
from spinup_mc.settings import load_settings

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "pipelines"))
from _run_mc.gate import check_gate, failures  # noqa: E402
from _run_mc.schema import register  # noqa: E402

register()


def _compose(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def _plain(*overrides):
    cfg = OmegaConf.to_container(_compose(*overrides), resolve=True)
    cfg.pop("progress")
    return cfg


def test_compose_defaults_and_experiment():
    cfg = _compose()
    assert cfg.spacecraft.name == "galileo" and cfg.maneuver.wz_final == 1.047
    assert cfg.n_samples == 10000 and cfg.method == "auto" and cfg.truth_check.n_cases == 200
    assert "Mx" in cfg.uncertainty.dispersions
    smoke = _compose("experiment=ci_smoke", "seed=7")
    assert smoke.n_samples == 300 and smoke.seed == 7
    assert _compose("uncertainty=none").uncertainty.dispersions == {}


@pytest.mark.parametrize(
    "override, error",
    [
        ("n_samplez=5", ConfigCompositionException),
        ("n_samples=many", ConfigCompositionException),
        ("spacecraft.Ixx=1", ConfigCompositionException),
    ],
)
def test_typos_and_wrong_types_fail_at_compose(override, error):
    with pytest.raises((error, ConfigKeyError, ValidationError)):
        _compose(override)


@pytest.mark.parametrize(
    "override, message",
    [
        ("n_samples=0", "n_samples: must be a positive integer"),
        ("chunk_size=-4", "chunk_size: must be a positive integer"),
        ("uncertainty.dispersions.Mx.scale=-0.2", "uncertainty.dispersions.Mx.scale: must be > 0"),
        ("uncertainty.dispersions.Mx.dist=gauss", "unknown distribution 'gauss'"),
        ("spacecraft.Iz=2800", "spacecraft \\(nominal\\): Iz: spin axis z must be"),
        ("maneuver.wz_final=0.2", "maneuver.wz_final: 0.2 rad/s cannot be reached"),
        ("method=euler", "method: must be one of"),
        ("+uncertainty.dispersions.Mx.sigma=0.1", r"uncertainty.dispersions.Mx: unknown keys \['sigma'\]"),
    ],
)
def test_bad_config_fails_before_any_compilation(override, message):
    before = segments.built(), sampling._draw.cache_size()
    with pytest.raises(ValueError, match=message):
        plan_and_run(_plain(override))
    assert (segments.built(), sampling._draw.cache_size()) == before


def _run(tmp_path, name, *overrides):
    plan, settings = plan_and_run(_plain("experiment=ci_smoke", "truth_check.n_cases=0", *overrides))
    out = tmp_path / name
    info = run_cases(plan, settings, out, "cfg", progress=False)
    return out, info


def _cases(out):
    return pd.read_parquet(out / "cases").sort_values("case_id").reset_index(drop=True)


def test_same_numbers_for_any_chunk_size(tmp_path):
    a, _ = _run(tmp_path, "a", "n_samples=150", "chunk_size=64")
    b, _ = _run(tmp_path, "b", "n_samples=150", "chunk_size=100")
    assert len(list((a / "cases").glob("*.parquet"))) == 3
    pd.testing.assert_frame_equal(_cases(a), _cases(b))
    assert len(_cases(a)) == 150 and _cases(a).case_id.tolist() == list(range(150))


def test_kernel_compiles_once_per_run(tmp_path):
    """The closed form's kernel (``far``, every Galileo case's) and the sampler compile at most once for
    the run's five chunks (the truth check's and the analysis' programs are counted by the bench's
    ``cold`` section: which of them an earlier test in this process built depends on the schedule)."""
    before = segments.far.cache_size(), sampling._draw.cache_size()
    _, info = _run(tmp_path, "once", "n_samples=200", "chunk_size=48")  # 5 chunks, the last padded
    after = segments.far.cache_size(), sampling._draw.cache_size()
    assert info["chunks"] == 5 and after[0] - before[0] <= 1 and after[1] - before[1] <= 1


def test_resume_keeps_parts_and_matches_uninterrupted(tmp_path):
    full, _ = _run(tmp_path, "full", "n_samples=200", "chunk_size=64")
    resumed, _ = _run(tmp_path, "resumed", "n_samples=200", "chunk_size=64")
    parts = sorted((resumed / "cases").glob("*.parquet"))
    kept = parts[0].stat().st_mtime_ns
    parts[2].unlink()  # as if the run died while writing part 2 ...
    (resumed / "cases" / ".part-00002.parquet.0123.tmp").write_bytes(b"half a file")  # ... leaving a temp file
    _, info = _run(tmp_path, "resumed", "n_samples=200", "chunk_size=64")
    assert info["computed"] == 64 and parts[0].stat().st_mtime_ns == kept
    pd.testing.assert_frame_equal(_cases(full), _cases(resumed))
    s_full = aggregate_run(full)["summary"]
    s_res = aggregate_run(resumed)["summary"]
    pd.testing.assert_frame_equal(s_full, s_res)


def test_resume_refuses_a_different_configuration(tmp_path):
    _run(tmp_path, "x", "n_samples=64", "chunk_size=64")
    plan, settings = plan_and_run(_plain("experiment=ci_smoke", "n_samples=64", "chunk_size=64"))
    with pytest.raises(ValueError, match="holds a run with a different configuration"):
        run_cases(plan, settings, tmp_path / "x", "another cfg", progress=False)


def test_rejected_samples_are_counted_or_stop_the_run(tmp_path):
    wide = ("+uncertainty.dispersions.Iz={dist:normal,scale:900}", "uncertainty.correlated=[]", "n_samples=256")
    out, info = _run(tmp_path, "r", *wide, "max_rejected_fraction=0.5")
    frame = _cases(out)
    assert 0 < info["rejected"] < 256 and len(frame) == 256 - info["rejected"]
    assert np.all(frame.Ix + frame.Iy >= frame.Iz)
    counts = aggregate_run(out)["counts"]
    assert sum(counts["rejected"].values()) == info["rejected"]
    assert any("triangle inequality" in k for k in counts["rejected"])
    with pytest.raises(RuntimeError, match="max_rejected_fraction: .* break the model's rules"):
        _run(tmp_path, "r2", *wide, "max_rejected_fraction=0.001")


def _cli(*args, cwd=ROOT, status=0):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == status, proc.stdout + proc.stderr
    return proc.stdout


def test_one_setting_turns_the_compilation_cache_off(tmp_path):
    from spinup_mc.propagation.compilation import use_compilation_cache

    cache = tmp_path / "jax_cache"
    settings_cache = load_settings(_plain("compilation_cache.enabled=false", f"compilation_cache.dir={cache}")).cache
    try:
        assert use_compilation_cache(settings_cache.enabled, settings_cache.dir) is None
        jax.jit(lambda x: jnp.sin(x) * 2.75)(jnp.arange(3.0)).block_until_ready()
        assert not cache.exists()
    finally:
        use_shared_cache()


def test_cli_smoke_run(tmp_path):
    out = tmp_path / "run"
    stdout = _cli("pipelines/run_mc.py", "experiment=ci_smoke", "gate=fail", f"hydra.run.dir={out}")
    verdicts = pd.read_parquet(out / "requirements.parquet").set_index("name").verdict
    assert "fail" not in set(verdicts) and "gate=" not in stdout  # gate=fail lets an undecided verdict by
    assert f"outputs in {out}" in stdout and "cases/s after compilation, compile" in stdout
    assert any(PIPELINE_CACHE.iterdir())  # the persistent compilation cache is on by default (the tests share it)
    timings = json.loads((out / "run.json").read_text())["timings"]["run"]
    assert {"compile", "sample", "propagate", "aggregate", "truth_check", "linear", "sobol", "report"} <= set(timings)
    # the stages add up to the work done: the job's threads overlap a little, the program loads a lot (the
    # compile-ahead threads' beside the sampler's, ``montecarlo.ahead``: 1.5-1.6x the wall of a warm smoke run)
    work = sum(v for k, v in timings.items() if k not in ("wall", "compile"))
    assert work <= 1.5 * timings["wall"] and timings["compile"] <= 3 * timings["wall"]
    for name in (
        "summary.parquet",
        "summary.csv",
        "covariance.parquet",
        "sensitivity.parquet",
        "truth_check.parquet",
        "report.md",
        "h_direction.png",
        "h_angle_hist.png",
        "nutation_hist.png",
        "convergence.png",
        "nominal.json",  # what a re-aggregation recalls instead of loading the closed form (settings.memo)
        "linear_covariance.json",
        "sobol.json",
    ):
        assert (out / name).exists(), name
    cases = pd.read_parquet(out / "cases")
    assert len(cases) == 300 and {"case_id", "Ix", "t_f", "hx", "h_angle", "valid"} <= set(cases.columns)
    meta = pq.read_schema(next((out / "cases").glob("*.parquet"))).metadata
    for key in (
        b"spinup_mc.config",
        b"spinup_mc.seed",
        b"spinup_mc.version",
        b"jax.version",
        b"jaxlib.version",
        b"git.commit",
    ):
        assert key in meta
    assert b"galileo" in meta[b"spinup_mc.config"]
    n, mean = duckdb.sql(f"select count(*), avg(h_angle) from '{out}/cases/*.parquet'").fetchall()[0]
    assert n == 300 and np.isclose(mean, cases.h_angle.mean())
    summary = pd.read_parquet(out / "summary.parquet").set_index("variable")
    assert np.isclose(summary.loc["h_angle", "std"], cases.h_angle.std())
    truth = pd.read_parquet(out / "truth_check.parquet")
    assert len(truth) == 16 and truth.h_direction_error.max() < 0.01 * summary.loc["h_angle", "mean"]


def test_gate_fail_exits_3_after_writing_everything(tmp_path):
    """``gate=fail``: a failing requirement exits with status 3, one line per failing requirement,
    after every file is written; ``gate=undecided`` also fails on an undecided verdict."""
    out = tmp_path / "run"
    tight = "requirements.entries.0.max=1e-4"  # h_direction: every case breaks it
    stdout = _cli("pipelines/run_mc.py", "experiment=ci_smoke", "gate=fail", tight, f"hydra.run.dir={out}", status=3)
    table = pd.read_parquet(out / "requirements.parquet")
    verdicts = table.set_index("name").verdict
    assert verdicts["h_direction"] == "fail" and list(verdicts).count("fail") == 1
    lines = [line for line in stdout.splitlines() if line.startswith("spinup_mc: gate=fail:")]
    assert len(lines) == 1 and "h_direction is fail" in lines[0] and "300 of 300 cases" in lines[0]
    assert (out / "report.md").exists() and (out / "run.json").exists() and (out / "summary.parquet").exists()
    undecided = failures(table, "undecided")
    assert len(undecided) == (verdicts != "pass").sum() and failures(table, "none") == []
    with pytest.raises(ValueError, match=r"gate: must be one of \['none', 'fail', 'undecided'\], got 'maybe'"):
        check_gate("maybe")


def test_cli_multirun_with_joblib_and_sweep_aggregate(tmp_path):
    sweep = tmp_path / "sweep"
    _cli(
        "pipelines/run_mc.py",
        "-m",
        "experiment=ci_smoke",
        "seed=1,2",
        "n_samples=100",
        "chunk_size=64",
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        f"hydra.sweep.dir={sweep}",
        "analysis.linear=false",  # the launcher and the sweep are under test, not the analyses
        "analysis.sobol.n_base=0",
        "truth_check.n_cases=0",
    )
    stdout = _cli("pipelines/aggregate.py", f"dir={sweep}")
    assert "2 jobs summarised" in stdout
    table = pd.read_parquet(sweep / "sweep_summary.parquet")
    assert sorted(table.seed) == [1, 2] and set(table.n) == {100}
    a = pd.read_parquet(sweep / "0" / "summary.parquet").set_index("variable")
    assert np.isclose(table.set_index("seed").loc[1, "h_angle_mean"], a.loc["h_angle", "mean"])
    assert table.h_angle_mean.nunique() == 2
    # re-aggregating one run reproduces its files without recomputing cases
    before = (sweep / "0" / "summary.parquet").read_bytes()
    _cli("pipelines/aggregate.py", f"dir={sweep / '0'}")
    pd.testing.assert_frame_equal(pd.read_parquet(sweep / "0" / "summary.parquet"), a.reset_index())
    assert len(before) > 0

"""Scale-out: shards of one run on Ray and submitit_local, the missing-shard report, faults, trade sweeps.

The launchers are real: a local Ray instance (num_cpus=2) started and stopped by this module, and
submitit's local executor. Every sharded run is compared, bit for bit, with the same run done in
one process.
"""

import importlib.util
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir

from spinup_mc.dispersions import sampling
from spinup_mc.montecarlo.aggregation import finish_run
from spinup_mc.montecarlo.shards import IncompleteRunError
from spinup_mc.montecarlo.statfiles import load
from spinup_mc.propagation import segments
from spinup_mc.settings import Shard

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("run_mc_entry", ROOT / "pipelines" / "run_mc.py")
run_mc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(run_mc)  # the entry point's `run`, called in this process

# 300 cases in 5 chunks; the launcher tests skip the truth check and the analysis (checked once, in TRUTH)
SMOKE = (
    "experiment=ci_smoke",
    "chunk_size=64",
    "truth_check.n_cases=0",
    "analysis.linear=false",
    "analysis.sobol.n_base=0",
)
TRUTH = ("experiment=ci_smoke", "chunk_size=64")  # with its 16-case truth check, linear analysis and Sobol
AGGREGATES = ("summary.parquet", "summary.csv", "covariance.parquet", "sensitivity.parquet")


def _compose(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def _run(run_dir, *overrides):
    """One job of the pipeline in this process, as the CLI would run it with these overrides."""
    task = [o for o in overrides if not o.startswith(("shard.index=", "run_dir="))]
    return run_mc.run(_compose(*overrides), Path(run_dir), task)


def _cli(*args, check=True):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("XLA_FLAGS", None)  # as on a user's machine: the pipeline sets the device count per job
    proc = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, env=env, timeout=600)
    assert not check or proc.returncode == 0, proc.stdout + proc.stderr
    return proc


def _cases(run_dir):
    return pd.read_parquet(Path(run_dir) / "cases").sort_values("case_id").reset_index(drop=True)


def assert_same_run(a, b):
    """Every case row identical (where the run keeps them), and every aggregate table (summary,
    covariance, sensitivity, truth check, analysis) identical byte for byte. report.md is not: it
    states how long Sobol took."""
    assert (Path(a) / "cases").exists() == (Path(b) / "cases").exists()
    if (Path(a) / "cases").exists():
        pd.testing.assert_frame_equal(_cases(a), _cases(b), check_exact=True)
    names = sorted(p.name for p in Path(a).iterdir() if p.suffix in (".parquet", ".csv"))
    assert set(AGGREGATES) <= set(names)
    assert names == sorted(p.name for p in Path(b).iterdir() if p.suffix in (".parquet", ".csv"))
    for name in names:
        assert (Path(a) / name).read_bytes() == (Path(b) / name).read_bytes(), name


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The smoke run done in one process, one job."""
    out = tmp_path_factory.mktemp("reference")
    assert _run(out, *SMOKE) is not None
    return out


@pytest.fixture(scope="module")
def reference_none(tmp_path_factory):
    """The smoke run in one process, keeping no rows (retention.rows=none)."""
    out = tmp_path_factory.mktemp("reference_none")
    assert _run(out, *SMOKE, "retention.rows=none") is not None
    return out


@pytest.fixture(scope="module")
def reference_truth(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference_truth")
    assert _run(out, *TRUTH) is not None and (out / "truth_check.parquet").exists()
    return out


@pytest.fixture(scope="module")
def ray_address():
    """A local Ray instance with 2 CPUs for this module; its processes end with ray.shutdown."""
    ray = pytest.importorskip("ray")
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's socket paths must fit 107 bytes
    saved = dict(os.environ)
    os.environ.pop("XLA_FLAGS", None)  # workers inherit this environment: let the pipeline choose per job
    os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT / "pipelines"), str(ROOT)])
    try:
        context = ray.init(num_cpus=2, include_dashboard=False, _temp_dir=temp, log_to_driver=False)
    finally:
        os.environ.clear()
        os.environ.update(saved)
    yield context.address_info["address"]
    ray.shutdown()
    shutil.rmtree(temp, ignore_errors=True)


def test_the_launching_process_starts_no_jax():
    code = (
        "import importlib.util, sys; "
        "spec = importlib.util.spec_from_file_location('entry', 'pipelines/run_mc.py'); "
        "spec.loader.exec_module(importlib.util.module_from_spec(spec)); "
        "print(sorted(m for m in sys.modules if m == 'jax'))"
    )
    assert _cli("-c", code).stdout.strip() == "[]"


def test_shards_split_the_chunks_round_robin():
    n_chunks = 11
    chunks = [list(Shard(i, 3).check().chunks(n_chunks)) for i in range(3)]
    assert chunks == [[0, 3, 6, 9], [1, 4, 7, 10], [2, 5, 8]]
    assert sorted(sum(chunks, [])) == list(range(n_chunks))


@pytest.mark.parametrize(
    "overrides, message",
    [
        (("shard.count=3", "shard.index=3"), r"shard.index: must be in \[0, shard.count\) = \[0, 3\), got 3"),
        (("shard.count=2", "shard.index=-1"), r"shard.index: must be in \[0, shard.count\)"),
        (("shard.count=0", "shard.index=0"), "shard.count: must be >= 1, got 0"),
    ],
)
def test_bad_shard_fails_before_any_work(tmp_path, overrides, message):
    before = segments.built(), sampling._draw.cache_size()
    with pytest.raises(ValueError, match=message):
        _run(tmp_path / "run", *SMOKE, *overrides)
    assert (segments.built(), sampling._draw.cache_size()) == before
    assert not (tmp_path / "run").exists()


def test_run_dir_of_another_configuration_is_refused_before_any_work(tmp_path, reference):
    run = tmp_path / "run"
    shutil.copytree(reference, run)  # a complete run of SMOKE
    before = segments.built(), sampling._draw.cache_size()
    for other in (("seed=1",), ("shard.count=2", "shard.index=1"), ("n_samples=301",)):
        with pytest.raises(ValueError, match="holds a run with a different configuration"):
            _run(run, *SMOKE, *other)
    (run / "run.json").unlink()  # as written before run.json existed: the parts' metadata decides
    with pytest.raises(ValueError, match="holds a run with a different configuration"):
        _run(run, *SMOKE, "seed=1")
    assert not (run / "run.json").exists()
    assert (segments.built(), sampling._draw.cache_size()) == before
    sharded = tmp_path / "sharded"
    _run(sharded, *SMOKE, "shard.count=3", "shard.index=0")
    _run(sharded, *SMOKE, "shard.count=3", "shard.index=2")  # another index of the same run: accepted
    with pytest.raises(ValueError, match="holds a run with a different configuration"):
        _run(sharded, *SMOKE, "seed=3", "shard.count=3", "shard.index=1")


def test_missing_shard_is_reported_then_completed_by_the_command_it_names(tmp_path, reference_truth):
    run = tmp_path / "run"
    for index in (0, 2):
        assert _run(run, *TRUTH, "shard.count=3", f"shard.index={index}") is None  # not complete: no summary
    with pytest.raises(IncompleteRunError) as gaps:
        finish_run(run)
    text = str(gaps.value)
    assert "shard 1 of 3: chunks 1, 4" in text and "shard 0" not in text and "shard 2 " not in text
    assert not any((run / name).exists() for name in AGGREGATES + ("truth_check.parquet", "report.md"))
    by_hand = _cli("pipelines/aggregate.py", f"dir={run}", check=False)  # the same report, exit status 1
    assert by_hand.returncode == 1 and "shard 1 of 3: chunks 1, 4" in by_hand.stderr
    assert not (run / "summary.parquet").exists()
    command = text.splitlines()[-1].split()
    assert command[:2] == ["python", "pipelines/run_mc.py"] and "shard.index=1" in command
    _cli(*command[1:], f"hydra.run.dir={tmp_path / 'job'}")  # the shard job that completes the run also aggregates it
    assert "truth_check.parquet" in os.listdir(run)
    assert_same_run(reference_truth, run)


@pytest.mark.parametrize("launcher, rows", [("ray", "all"), ("submitit_local", "none")])
def test_three_shards_on_a_launcher_equal_the_one_process_run(tmp_path, launcher, rows, request):
    """Shards 0 and 2 in one multirun (it ends naming shard 1, exit status 1), shard 1 in a second;
    on Ray keeping every row, on submitit keeping none."""
    sweep = tmp_path / "sweep"
    if launcher == "ray":
        args = [
            "hydra/launcher=ray_cluster",
            f"hydra.launcher.ray.init.address={request.getfixturevalue('ray_address')}",
        ]
    else:
        args = ["hydra/launcher=submitit_local", "hydra.launcher.cpus_per_task=1", "hydra.launcher.timeout_min=10"]
    reference = request.getfixturevalue("reference" if rows == "all" else "reference_none")
    base = ["pipelines/run_mc.py", "-m", *SMOKE, f"retention.rows={rows}", "shard.count=3", f"hydra.sweep.dir={sweep}"]
    partial = _cli(*base, *args, "shard.index=0,2", check=False)
    assert partial.returncode == 1 and "shard 1 of 3: chunks 1, 4" in partial.stderr, partial.stderr
    assert not (sweep / "summary.parquet").exists()
    out = _cli(*base, *args, "shard.index=1").stdout
    assert "all 3 shards done" in out
    if rows == "all":
        assert sorted(p.name for p in (sweep / "cases").iterdir()) == [f"part-0000{c}.parquet" for c in range(5)]
    assert sorted(p.name[:20] for p in (sweep / "stats").iterdir()) == [f"shard-0000{i}-of-00003" for i in range(3)]
    assert_same_run(reference, sweep)
    logs = "".join(p.read_text() for p in sweep.glob("[0-9]/run_mc.log"))
    shards = re.findall(r"shard (\d) of 3 .* on (\d+) XLA devices", logs)
    assert sorted(shards) == [("0", "1"), ("1", "1"), ("2", "1")]  # each worker: one device per granted core


def test_trade_sweep_on_ray_ends_in_sweep_summary(tmp_path, ray_address):
    sweep = tmp_path / "sweep"
    _cli(
        "pipelines/run_mc.py",
        "-m",
        "experiment=sweep_misalignment",
        "n_samples=200",
        "chunk_size=100",
        "checkpoints=2",
        "truth_check.n_cases=0",
        "analysis.linear=false",
        "analysis.sobol.n_base=0",
        "progress=false",
        "retention.rows=none",  # set once for every point of the sweep
        "uncertainty.dispersions.Mt.scale=0.1,0.6",
        "requirements.entries=[{name:pointing,variable:h_angle,max:6.0e-3,probability:0.9,confidence:0.9}]",
        "hydra/launcher=ray_cluster",
        f"hydra.launcher.ray.init.address={ray_address}",
        f"hydra.sweep.dir={sweep}",
    )
    table = pd.read_parquet(sweep / "sweep_summary.parquet").set_index("uncertainty.dispersions.Mt.scale")
    assert sorted(table.index) == [0.1, 0.6] and set(table.n) == {200}
    assert not list(sweep.glob("*/cases"))  # no point kept its rows
    for job in ("0", "1"):
        summary = pd.read_parquet(sweep / job / "summary.parquet").set_index("variable")
        scale = float(
            pd.read_parquet(sweep / "sweep_summary.parquet")
            .set_index("job")
            .loc[job, "uncertainty.dispersions.Mt.scale"]
        )
        assert table.loc[scale, "h_angle_std"] == summary.loc["h_angle", "std"]
    # six times the misalignment torque spread: a wider spread of the H direction
    assert table.loc[0.6, "h_angle_std"] > 2 * table.loc[0.1, "h_angle_std"]
    # the sweep ends in verdicts: each point's columns are its job's requirements.parquet
    jobs = pd.read_parquet(sweep / "sweep_summary.parquet").set_index("job")
    for job in ("0", "1"):
        req = pd.read_parquet(sweep / job / "requirements.parquet").set_index("name").loc["pointing"]
        row = jobs.loc[job]
        assert row["pointing_verdict"] == req.verdict and row["pointing_p_lower"] == req.p_lower
        assert row["pointing_tolerance_bound"] == req.tolerance_bound
        assert row["pointing_margin"] == pytest.approx(6.0e-3 - req.tolerance_bound, abs=0)
    assert np.isfinite(jobs["pointing_margin"]).all()
    report = (sweep / "sweep_report.md").read_text()
    assert "![pointing](sweep_pointing.png)" in report and (sweep / "sweep_pointing.png").stat().st_size > 0


def test_killed_and_duplicated_shard_jobs_lose_nothing_and_change_nothing(tmp_path):
    """Two jobs given the same shard of a run that keeps no rows; one is killed mid-run. Its last
    saved statistics remain whole, the survivor finishes, the other shard completes the run, and it
    equals the one-process run byte for byte."""
    config = (*SMOKE, "n_samples=2000", "chunk_size=16", "retention.rows=none")
    run = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("XLA_FLAGS", None)
    cmd = [
        sys.executable,
        "pipelines/run_mc.py",
        *config,
        "shard.count=2",
        "shard.index=0",
        f"run_dir={run}",
        f"hydra.run.dir={tmp_path}/job",
    ]
    jobs = [
        subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for _ in range(2)
    ]
    deadline = time.monotonic() + 300
    while not list((run / "stats").glob("shard-00000-of-00002.g*")) and time.monotonic() < deadline:
        time.sleep(0.01)
    jobs[0].send_signal(signal.SIGKILL)
    assert jobs[0].wait() == -signal.SIGKILL and jobs[1].wait(timeout=300) == 0, jobs[1].stderr.read()
    (gen,) = list((run / "stats").glob("shard-00000-of-00002.g*"))  # the newest only, complete
    assert sorted(load(gen).chunks) == list(range(0, 125, 2))
    assert not (run / "cases").exists()
    _run(run, *config, "shard.count=2", "shard.index=1")  # completes and aggregates the run
    one = tmp_path / "one"
    _run(one, *config)
    assert_same_run(one, run)


def test_launcher_configs_compose():
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        slurm = compose(
            config_name="config",
            overrides=["hydra/launcher=slurm", "hydra.launcher.partition=gpu", "hydra.launcher.gpus_per_task=1"],
            return_hydra_config=True,
        )
        ray = compose(
            config_name="config",
            overrides=["hydra/launcher=ray_cluster", "hydra.launcher.ray.init.address=head:6379"],
            return_hydra_config=True,
        )
    launcher = slurm.hydra.launcher
    assert launcher._target_.endswith("SlurmLauncher") and launcher.partition == "gpu"
    assert launcher.cpus_per_task == 8 and launcher.gpus_per_task == 1 and launcher.timeout_min == 60
    assert (
        ray.hydra.launcher.ray.init.address == "head:6379" and ray.hydra.launcher.ray.init.object_store_memory is None
    )
    assert np.isclose(ray.hydra.launcher.ray.remote.num_cpus, 1)

"""Monte Carlo entry point: sample -> propagate -> Parquet -> statistics -> report.

python pipelines/run_mc.py                         # Galileo defaults (10,000 cases)
python pipelines/run_mc.py n_samples=200000 seed=7
python pipelines/run_mc.py stopping.rule=decided n_samples=1000000   # stops at the first look that decides
python pipelines/run_mc.py experiment=ci_smoke hydra.run.dir=outputs/smoke   # rerun resumes
python pipelines/run_mc.py experiment=ci_smoke gate=fail   # exit status 3 if a requirement fails (CI)
python pipelines/run_mc.py -m seed=1,2 hydra/launcher=joblib
python pipelines/run_mc.py -m n_samples=1000000 shard.count=4 'shard.index=range(0,4)' hydra/launcher=ray
"""

import logging
import os
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

HERE = str(Path(__file__).resolve().parent)
sys.path.insert(0, HERE)
# Launcher workers (submitit, SLURM) unpickle the config's schema and the callback from here.
os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (HERE, os.environ.get("PYTHONPATH")) if p)
from _run_mc.callbacks import absolute  # noqa: E402
from _run_mc.gate import apply_gate, check_gate  # noqa: E402
from _run_mc.schema import register  # noqa: E402
from _run_mc.workers import exit_quickly, grant_xla_devices  # noqa: E402

register()
log = logging.getLogger("run_mc")


def run(cfg: DictConfig, run_dir: Path, overrides=(), multirun=False, launcher_cfg=None) -> dict | None:
    """Compute this job's shard of the run in ``run_dir``; aggregate when the run is complete
    (in a multirun of shards the end-of-multirun callback aggregates instead). The seconds of
    every stage go into ``run.json`` and the log."""
    grant_xla_devices(launcher_cfg)
    logging.getLogger("jax._src.xla_bridge").setLevel(logging.WARNING)  # also in launcher workers
    from spinup_mc.montecarlo import timings  # imports JAX: not before the launcher forks
    from spinup_mc.montecarlo.shards import record_timings

    with timings.record() as recording:
        result, name = _run(cfg, run_dir, overrides, multirun)
    table = recording.table()
    record_timings(run_dir, name, table)
    log.info("spinup_mc: where the time went (run.json 'timings')\n" + timings.log_table(table))
    return result


def _run(cfg, run_dir, overrides, multirun):
    """``(result or None, the name of this job's timings)``."""
    # Imported here: Hydra's launcher processes start before JAX does (JAX must not be forked).
    import threading

    from spinup_mc.reporting import plotting

    reports = not (multirun and cfg.shard.count > 1)
    if reports:  # this job writes the report: Matplotlib loads meanwhile
        plotting.start()
    import jax

    from spinup_mc.montecarlo.aggregation import finish_run, keep_nominal
    from spinup_mc.montecarlo.ahead import compile_before_timing
    from spinup_mc.montecarlo.analyse import prepare_sobol
    from spinup_mc.montecarlo.chunks import run_cases
    from spinup_mc.montecarlo.looks import run_decided
    from spinup_mc.montecarlo.shards import IncompleteRunError, claim, shard_label
    from spinup_mc.propagation.compilation import use_compilation_cache
    from spinup_mc.settings import cache_settings, load_settings

    cache = cache_settings(cfg)
    use_compilation_cache(cache.enabled, cache.dir)  # before load_settings, which times the burns
    # every input error is raised here, before any case is drawn; the truth and sampler compile while burns are timed
    settings = load_settings(cfg, before_timing=compile_before_timing)
    if reports:  # (not a daemon, as ahead's head starts are not)
        threading.Thread(target=prepare_sobol, args=(settings,), name="spinup_mc-sobol").start()
    s, shard = settings.run, settings.shard
    claim(run_dir, settings.config_yaml, s.n_chunks, shard.count, list(overrides))
    keep_nominal(run_dir, settings.config_yaml, settings)  # the aggregation's settings need not solve it again
    name = shard_label(shard.index, shard.count)
    chunks = shard.chunks(s.n_chunks)
    args = (settings.plan, s, run_dir, settings.config_yaml, settings.progress)
    if s.stopping.rule == "decided":  # one shard (checked by load_settings), look by look
        info = run_decided(*args, requirements=settings.analysis.requirements)
        log.info(f"spinup_mc: {stop_line(info['stopping'])}")
    else:
        info = run_cases(*args, chunks=chunks, requirements=settings.analysis.requirements, shard=tuple(shard))
    busy = info["seconds"] - info["compile_seconds"]
    rate = info["computed"] / busy if info["computed"] and busy > 0 else float("nan")
    part = f"shard {shard.index} of {shard.count} ({len(chunks)} chunks): " if shard.count > 1 else ""
    auto = f", {info['truth']} by the numerical truth (method=auto)" if s.method == "auto" else ""
    log.info(
        f"spinup_mc: {part}{info['drawn']} cases ({info['rejected']} rejected, {info['computed']} computed "
        f"now, {rate:,.0f} cases/s after compilation, compile {info['compile_seconds']:.1f} s, "
        f"{info['seconds']:.1f} s in all, on {jax.device_count()} XLA devices{auto}) in {run_dir}"
    )
    if multirun and shard.count > 1:
        return None, name
    try:
        result = finish_run(run_dir, info.get("columns"))
    except IncompleteRunError as gaps:  # this shard is done, others are not (yet)
        print(f"spinup_mc: {gaps}")
        return None, name
    print(f"spinup_mc: outputs in {run_dir}")
    analysis = result.get("analysis")
    if analysis is not None and analysis.sobol_info:
        print(
            f"spinup_mc: Sobol indices from {analysis.sobol_info['cases']} cases in "
            f"{analysis.sobol_info['seconds']:.1f} s"
        )
    print(f"spinup_mc: report {run_dir / 'report.md'}")
    return result, name


def stop_line(record: dict) -> str:
    """Where a decided run stopped, and why."""
    stop, looks = record["stop"], record["looks"]
    last = record["evaluated"][-1]
    where = f"look {stop['look']} of {len(looks)} ({stop['n']} of {looks[-1]} cases)"
    if stop["reason"] == "decided":
        return f"stopping.rule=decided: stopped at {where}: every requirement decided"
    open_ = ", ".join(last["undecided"] + last["imprecise"])
    return f"stopping.rule=decided: reached n_samples at {where} with {open_} still open"


def job_run_dir(cfg: DictConfig, hc) -> Path:
    """``run_dir`` if set; the sweep directory for the shards of a multirun; else Hydra's job dir."""
    if cfg.run_dir:
        return absolute(cfg.run_dir, hc.runtime.cwd)
    if hc.mode == RunMode.MULTIRUN and cfg.shard.count > 1:
        return absolute(hc.sweep.dir, hc.runtime.cwd)
    return Path(hc.runtime.output_dir)


@hydra.main(config_path="../conf", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> float | None:
    hc = HydraConfig.get()
    gate = check_gate(cfg.gate)
    mine = [o for o in hc.overrides.task if not o.startswith(("shard.index=", "run_dir="))]
    run_dir = job_run_dir(cfg, hc)
    result = run(cfg, run_dir, mine, hc.mode == RunMode.MULTIRUN, hc.launcher)
    if hc.mode == RunMode.RUN:  # a multirun's gate acts when it ends, on every job (callbacks.py)
        apply_gate([run_dir], gate)
    if result is None:
        return None
    return float(result["summary"].set_index("variable").loc["h_angle", "p99.865"])


if __name__ == "__main__":
    main()
    exit_quickly()

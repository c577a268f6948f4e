"""Aggregate a run directory without recomputing cases, or summarise a multirun sweep.

    python pipelines/aggregate.py dir=outputs/2026-12-12/14-00-00     # one run (or a sharded run)
    python pipelines/aggregate.py dir=multirun/2026-12-12/14-05-00    # -> sweep_summary.parquet

A sharded run with parts missing gets no summary: the message names the missing shards and
chunks and the command that completes them (exit status 1).
"""

import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _run_mc.workers import exit_quickly, grant_xla_devices  # noqa: E402


@hydra.main(config_path="../conf", config_name="aggregate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    grant_xla_devices()
    target = Path(hydra.utils.to_absolute_path(cfg.dir))
    one_run = (target / "stats").is_dir() or (target / "cases").is_dir()
    if one_run:  # the report's figures: Matplotlib loads while the aggregation's modules load and the run is read
        from spinup_mc.reporting import plotting

        plotting.start()
    from spinup_mc.montecarlo import timings
    from spinup_mc.montecarlo.aggregation import aggregate_sweep, finish_run
    from spinup_mc.montecarlo.shards import IncompleteRunError, record_timings
    from spinup_mc.propagation.compilation import use_compilation_cache

    use_compilation_cache(cfg.compilation_cache.enabled, cfg.compilation_cache.dir)
    if one_run:
        with timings.record() as recording:
            try:
                finish_run(target)
            except IncompleteRunError as gaps:
                sys.exit(f"spinup_mc: {gaps}")
        table = recording.table()
        record_timings(target, "aggregate", table)
        print(f"spinup_mc: aggregated {target}\n{timings.log_table(table)}")
    else:
        frame = aggregate_sweep(target)
        print(f"spinup_mc: {len(frame)} jobs summarised in {target / 'sweep_summary.parquet'}")


if __name__ == "__main__":
    main()
    exit_quickly()

"""Hydra callback: when a multirun ends, aggregate its sharded run or summarise its trade sweep.

It runs in the launching process after every job has returned, so JAX starts there only after
the workers are done.
"""

import logging
import sys
from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from .gate import apply_gate, check_gate
from .workers import grant_xla_devices

log = logging.getLogger(__name__)


def absolute(path, cwd) -> Path:
    """A path given on the command line, relative to where the command ran."""
    path = Path(str(path))
    return path if path.is_absolute() else Path(cwd) / path


class AggregateWhenDone(Callback):
    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        grant_xla_devices()  # the truth check and the analysis use every core of this machine
        from spinup_mc.montecarlo.shards import IncompleteRunError  # JAX starts here, after the jobs

        try:
            run_dirs = self._aggregate(config)
        except IncompleteRunError as gaps:  # Hydra would only warn about an exception here
            sys.exit(f"spinup_mc: {gaps}")
        except Exception:
            log.exception("spinup_mc: aggregation at the end of the multirun failed")
            sys.exit(1)
        apply_gate(run_dirs, check_gate(config.get("gate", "none")))  # after every file is written

    @staticmethod
    def _aggregate(config: DictConfig) -> list[Path]:
        """Aggregate; the run directories whose verdicts the gate reads."""
        from spinup_mc.montecarlo.aggregation import aggregate_sweep, finish_run
        from spinup_mc.propagation.compilation import use_compilation_cache

        cache = config.get("compilation_cache") or {}
        use_compilation_cache(cache.get("enabled", True), cache.get("dir"))

        sweep_dir = absolute(config.hydra.sweep.dir, config.hydra.runtime.cwd)
        if config.shard.count > 1:
            run_dir = absolute(config.run_dir, config.hydra.runtime.cwd) if config.run_dir else sweep_dir
            from spinup_mc.montecarlo import timings
            from spinup_mc.montecarlo.shards import record_timings

            with timings.record() as recording:
                finish_run(run_dir)  # IncompleteRunError names the missing shards and the command
            record_timings(run_dir, "aggregate", recording.table())
            log.info(timings.log_table(recording.table()))
            print(f"spinup_mc: all {config.shard.count} shards done; report {run_dir / 'report.md'}")
            return [run_dir]
        frame = aggregate_sweep(sweep_dir)
        print(f"spinup_mc: {len(frame)} jobs summarised in {sweep_dir / 'sweep_summary.parquet'}")
        return sorted(p.parent for p in sweep_dir.glob("*/requirements.parquet"))

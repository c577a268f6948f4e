"""Allocation of tolerances: for each group of dispersed inputs, the largest factor on its 1-sigma scales
with every requirement `pass` at its confidence (every other dispersion as configured), from the same
cases at every factor. Writes allocation.parquet, allocation_inputs.parquet, allocation_evaluations.parquet
and allocation.md (with allocation.png) into its own run directory.

    python pipelines/allocate.py                                    # Galileo defaults, 1e5 cases per evaluation
    python pipelines/allocate.py n_samples=20000 'allocate.groups=[[Mx,My],[all]]'
"""

import logging
import sys
import time
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _allocate import report  # noqa: E402
from _run_mc.schema import register  # noqa: E402
from _run_mc.workers import exit_quickly, grant_xla_devices  # noqa: E402

register()
log = logging.getLogger("allocate")


def allocate(cfg: DictConfig, out_dir: Path, command: str = "python pipelines/allocate.py"):
    grant_xla_devices()
    from spinup_mc.analysis.allocation import allocate as search
    from spinup_mc.propagation.compilation import use_compilation_cache
    from spinup_mc.settings import cache_settings, load_settings

    cache = cache_settings(cfg)
    use_compilation_cache(cache.enabled, cache.dir)  # before load_settings, which times the burns
    settings = load_settings(cfg)  # every input error is raised here, before any case is drawn
    if not settings.allocate.groups:
        raise ValueError("allocate.groups: name at least one group of dispersed inputs (or [all])")
    a, run = settings.allocate, settings.run
    start = time.perf_counter()
    result = search(
        settings.plan,
        settings.analysis.requirements,
        a.groups,
        run,
        rtol=a.rtol,
        scale_low=a.scale_low,
        scale_high=a.scale_high,
        progress=lambda row: log.info(
            f"allocate: {row[0]}: scale_max {row[1]:.4g} ({row[2]}), {row[7]} evaluations, {row[9]:,} cases, "
            f"{row[10]:.1f} s"
        ),
    )
    out_dir.mkdir(parents=True, exist_ok=True)
    result.table.to_parquet(out_dir / "allocation.parquet", index=False)
    result.inputs.to_parquet(out_dir / "allocation_inputs.parquet", index=False)
    result.evaluations.to_parquet(out_dir / "allocation_evaluations.parquet", index=False)
    has_figure = report.figure(result, out_dir / "allocation.png")
    text = report.markdown(
        result,
        command,
        run.n_samples,
        run.seed,
        settings.analysis.requirements,
        "allocation.png" if has_figure else None,
        run.looks if run.stopping.rule == "decided" else None,
    )
    (out_dir / "allocation.md").write_text(text)
    print(result.table.to_string(index=False))
    print(f"allocate: {len(result.table)} groups in {time.perf_counter() - start:.1f} s; {out_dir / 'allocation.md'}")
    return result


@hydra.main(config_path="../conf", config_name="allocate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    hc = HydraConfig.get()
    allocate(cfg, Path(hc.runtime.output_dir), " ".join(["python pipelines/allocate.py", *hc.overrides.task]))


if __name__ == "__main__":
    main()
    exit_quickly()

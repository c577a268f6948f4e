"""Monte Carlo entry point: sample -> propagate -> Parquet -> statistics -> report.

    python pipelines/run_mc.py                         # Galileo defaults (10,000 cases)
    python pipelines/run_mc.py n_samples=200000 seed=7
    python pipelines/run_mc.py experiment=ci_smoke hydra.run.dir=outputs/smoke   # rerun resumes
    python pipelines/run_mc.py -m seed=1,2 hydra/launcher=joblib
"""

import logging
import os
import sys
from pathlib import Path

# One XLA CPU device per core: spinup_mc splits each chunk across them (set before JAX starts).
os.environ.setdefault("XLA_FLAGS", f"--xla_force_host_platform_device_count={os.cpu_count() or 1}")

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

sys.path.insert(0, str(Path(__file__).resolve().parent))
from schema import register  # noqa: E402

register()
logging.getLogger("jax._src.xla_bridge").setLevel(logging.WARNING)  # no TPU/GPU probing noise


def run(cfg: DictConfig, out_dir: Path) -> dict:
    # Imported here: Hydra's launcher processes start before JAX does (JAX must not be forked).
    from spinup_mc.aggregation import aggregate_run, truth_check
    from spinup_mc.montecarlo import make_plan_from_config, run_cases

    plain = OmegaConf.to_container(cfg, resolve=True)
    progress = plain.pop("progress", True)
    plan, settings = make_plan_from_config(plain)  # every input error is raised here, before JAX work
    plain["n_samples"] = settings.n_samples  # the number of rows, for cases from a file
    info = run_cases(plan, settings, out_dir, OmegaConf.to_yaml(OmegaConf.create(plain)), progress)
    truth = None
    if settings.method != "numerical":
        truth = truth_check(out_dir, settings.truth_cases, settings.seed, settings.truth_rtol,
                            settings.checkpoints)
    result = aggregate_run(out_dir, truth)
    rate = info["computed"] / info["seconds"] if info["computed"] else float("nan")
    auto = f", {info['truth']} by the numerical truth (method=auto)" if settings.method == "auto" else ""
    print(f"spinup_mc: {info['drawn']} cases ({info['rejected']} rejected, {info['computed']} computed now, "
          f"{rate:,.0f} cases/s{auto}); outputs in {out_dir}")
    print(f"spinup_mc: report {out_dir / 'report.md'}")
    return result


@hydra.main(config_path="../conf", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> float:
    result = run(cfg, Path(HydraConfig.get().runtime.output_dir))
    stats = result["summary"].set_index("variable")
    return float(stats.loc["h_angle", "p99.865"])


if __name__ == "__main__":
    main()

"""Cost of ``method=auto`` on the Galileo defaults and on a set with ~10 % of the cases outside the
validity limits: ``run_cases`` seconds (warm kernels) of auto against analytic, in one process.

    python pipelines/bench_auto.py                    # writes results/bench_auto/
"""

import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("XLA_FLAGS", f"--xla_force_host_platform_device_count={os.cpu_count() or 1}")

import hydra  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from hydra import compose  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from omegaconf import DictConfig  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "pipelines"))
from _run_mc.schema import register  # noqa: E402

register()


def _settings(overrides):
    from spinup_mc.settings import load_settings

    # composed inside this Hydra app (its search path is conf/), so no second initialisation
    settings = load_settings(compose(config_name="config", overrides=overrides))
    return settings.plan, settings.run


def _timed(overrides):
    """Seconds of one ``run_cases`` into a fresh directory, and its count of truth cases."""
    from spinup_mc.montecarlo.chunks import run_cases

    plan, s = _settings(overrides)
    out = Path(tempfile.mkdtemp(prefix="bench_auto_"))
    try:
        start = time.perf_counter()
        info = run_cases(plan, s, out, "bench", progress=False)
        return time.perf_counter() - start, info["truth"], info["drawn"] - info["rejected"]
    finally:
        shutil.rmtree(out, ignore_errors=True)


@hydra.main(config_path="../conf", config_name="bench_auto", version_base="1.3")
def main(cfg: DictConfig) -> None:
    base = [f"n_samples={cfg.n_samples}", f"chunk_size={cfg.chunk_size}", "truth_check.n_cases=0"]
    wide = [
        f"uncertainty.dispersions.wx0.scale={cfg.wide_scale}",
        f"uncertainty.dispersions.wy0.scale={cfg.wide_scale}",
        "max_truth_fraction=1.0",
    ]
    sets = {"galileo_default": base, f"wide (wx0, wy0 sigma {cfg.wide_scale} rad/s)": base + wide}
    rows, raw = [], []
    for name, overrides in sets.items():
        runs = {m: [] for m in ("analytic", "auto")}
        for m in runs:  # warm-up: compiles the closed form (and, for auto, the truth's batch shapes)
            _timed(overrides + [f"method={m}"])
        for _ in range(cfg.repeats):  # alternated, so a change of machine load hits both
            for m in runs:
                runs[m].append(_timed(overrides + [f"method={m}"]))
                raw.append({"set": name, "method": m, "seconds": runs[m][-1][0]})
        ana, auto = (np.median([r[0] for r in runs[m]]) for m in ("analytic", "auto"))
        truth, accepted = runs["auto"][0][1], runs["auto"][0][2]
        rows.append(
            {
                "set": name,
                "n_cases": accepted,
                "truth_cases": truth,
                "truth_fraction": truth / accepted,
                "analytic_s": ana,
                "auto_s": auto,
                "auto_cost": auto / ana - 1,
            }
        )
        print(f"bench_auto: {rows[-1]}", flush=True)
    table = pd.DataFrame(rows)
    out = Path(cfg.out_dir) if Path(cfg.out_dir).is_absolute() else REPO / cfg.out_dir
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "auto_cost.csv", index=False)
    pd.DataFrame(raw).to_csv(out / "auto_runs.csv", index=False)
    command = " ".join(["python pipelines/bench_auto.py", *HydraConfig.get().overrides.task])
    lines = [
        "# Cost of method=auto",
        "",
        f"`{command}` (median of {cfg.repeats} warm runs each, "
        f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the end)",
        "",
        "| set | cases | outside the limits (truth) | analytic s | auto s | auto cost |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r.set} | {r.n_cases} | {r.truth_cases} ({r.truth_fraction:.1%}) | {r.analytic_s:.2f} | "
        f"{r.auto_s:.2f} | {r.auto_cost:+.1%} |"
        for r in table.itertuples()
    ]
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()

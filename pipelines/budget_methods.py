"""Budget methods side by side for a finished run: one-at-a-time Monte Carlo against the run's Sobol
indices (why the budget uses Sobol where the linearisation fails). Writes RUN_DIR/budget_methods.parquet.

    python pipelines/budget_methods.py RUN_DIR [--cases 16384]
"""

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("XLA_FLAGS", f"--xla_force_host_platform_device_count={os.cpu_count() or 1}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--cases", type=int, default=16384, help="cases per one-at-a-time run")
    args = parser.parse_args()

    import pandas as pd

    from spinup_mc.analysis import kernel_model, one_at_a_time, sources
    from spinup_mc.montecarlo.aggregation import run_settings
    from spinup_mc.propagation.compilation import enable_compilation_cache

    enable_compilation_cache()  # the run's kernels, compiled once per machine
    settings = run_settings(args.run_dir)
    plan, run = settings.plan, settings.run
    model = kernel_model(
        plan, method=run.method, checkpoints=run.checkpoints, chunk_size=run.chunk_size, rtol=run.truth_rtol
    )
    start = time.perf_counter()
    oat = one_at_a_time(plan, model, args.cases, run.seed, sources(plan))
    seconds = time.perf_counter() - start
    runs = len(sources(plan)) + 1
    table = oat.rename(columns={"variance_fraction": "one_at_a_time"})[["variable", "source", "one_at_a_time"]]
    sobol_path = args.run_dir / "sobol.parquet"
    if sobol_path.exists():
        table = table.merge(pd.read_parquet(sobol_path)[["variable", "source", "S1", "ST"]], on=["variable", "source"])
    table.to_parquet(args.run_dir / "budget_methods.parquet", index=False)
    sums = table.groupby("variable", sort=False)[[c for c in ("one_at_a_time", "S1", "ST") if c in table]].sum()
    print(f"one at a time: {runs} runs x {args.cases} cases in {seconds:.1f} s (incl. compilation)")
    print("sum of the variance fractions per output (1 for an additive model):")
    print(sums.round(3).to_string())


if __name__ == "__main__":
    main()

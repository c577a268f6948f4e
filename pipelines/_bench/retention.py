"""Section 9: statistics at any scale. ``pipelines/run_mc.py`` in each retention mode (rows all,
sample, none) at growing sizes, then ``pipelines/aggregate.py`` on the run: wall time, cases/s of
the chunk loop against ``sm.final_state`` measured beside it, peak RSS, bytes on disk; a 2-worker
Ray run; and the extrapolation to 1e9 cases on 100 workers from what was measured."""

import shutil
import sys
import tempfile
from pathlib import Path

import pandas as pd

from .mc import RATE, child, kernel_rate

QUIET = ("truth_check.n_cases=0", "analysis.linear=false", "analysis.sobol.n_base=0", "progress=false")


def _bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def run_and_aggregate(repo: Path, n: int, rows: str, s: dict, extra=()) -> dict:
    """One run of ``n`` cases keeping ``rows``, and ``aggregate.py`` on it; the run directory is removed."""
    run_dir = Path(tempfile.mkdtemp(prefix="bench_retention_"))
    timeout = s["mc"]["timeout_s"]
    try:
        cmd = [sys.executable, str(repo / "pipelines" / "run_mc.py")]
        cmd += ["-m", f"hydra.sweep.dir={run_dir}"] if extra else [f"hydra.run.dir={run_dir}"]
        cmd += [f"n_samples={n}", f"seed={s['mc']['seed']}", f"retention.rows={rows}", *QUIET, *extra]
        wall, peak, text = child(cmd, repo, timeout)
        rate = [float(r.replace(",", "")) for r, _ in RATE.findall(text)]
        agg = [sys.executable, str(repo / "pipelines" / "aggregate.py"), f"dir={run_dir}", "hydra.run.dir=/tmp/agg"]
        agg_wall, agg_peak, _ = child(agg, repo, timeout)
        sizes = {part: _bytes(run_dir / part) if (run_dir / part).exists() else 0 for part in ("cases", "stats")}
        return {
            "n_samples": n,
            "rows": rows,
            "launcher": "ray, 2 workers" if extra else "one process",
            "wall_s": wall,
            "loop_cases_per_s": sum(rate) if rate else float("nan"),  # the shards' rates add up
            "peak_rss_mb": peak,
            "bytes_on_disk": _bytes(run_dir),
            "bytes_rows": sizes["cases"],
            "bytes_statistics": sizes["stats"],
            "aggregate_s": agg_wall,
            "aggregate_peak_rss_mb": agg_peak,
        }
    finally:
        shutil.rmtree(run_dir, ignore_errors=True)


def retention(repo: Path, s: dict) -> pd.DataFrame:
    rows = []
    for n in s["retention_samples"]:
        for mode in ("all", "sample", "none"):
            rows.append(run_and_aggregate(repo, n, mode, s))
            print(f"bench: retention {mode} n={n:,}: {rows[-1]}", flush=True)
    for n in s["retention_none_samples"]:
        rows.append(run_and_aggregate(repo, n, "none", s))
        print(f"bench: retention none n={n:,}: {rows[-1]}", flush=True)
    if s["retention_ray"]:
        n = max(s["retention_samples"])
        ray = ["hydra/launcher=ray", "shard.count=2", "shard.index=0,1", "+hydra.launcher.ray.init.num_cpus=2"]
        rows.append(run_and_aggregate(repo, n, "none", s, ray))
        print(f"bench: retention none n={n:,} on Ray: {rows[-1]}", flush=True)
    table = pd.DataFrame(rows)
    kernel = kernel_rate(min(max(s["retention_samples"]), 1_000_000), s)
    table["kernel_cases_per_s"] = kernel
    table["loop_vs_kernel"] = table.loop_cases_per_s / kernel
    return table


def extrapolation(table: pd.DataFrame, n_target=10**9, workers=100) -> pd.DataFrame:
    """Storage and time of ``n_target`` cases on ``workers`` workers, from the measured runs (linear in
    the cases per worker, from the two largest runs of each mode in one process)."""
    out = []
    one = table[table.launcher == "one process"]
    for mode, g in one.groupby("rows", sort=False):
        g = g.sort_values("n_samples")
        if len(g) < 2:
            continue
        a, b = g.iloc[-2], g.iloc[-1]
        per_case_s = (b.wall_s - a.wall_s) / (b.n_samples - a.n_samples)
        per_case_bytes = (b.bytes_on_disk - a.bytes_on_disk) / (b.n_samples - a.n_samples)
        fixed_s = b.wall_s - per_case_s * b.n_samples
        agg_per_case = max((b.aggregate_s - a.aggregate_s) / (b.n_samples - a.n_samples), 0.0)
        out.append(
            {
                "rows": mode,
                "n_cases": n_target,
                "workers": workers,
                "bytes_on_disk": b.bytes_on_disk + per_case_bytes * (n_target - b.n_samples),
                "run_wall_s": fixed_s + per_case_s * n_target / workers,
                "aggregate_s": b.aggregate_s + agg_per_case * (n_target - b.n_samples),
                "from_runs": f"{int(a.n_samples):,} and {int(b.n_samples):,}",
            }
        )
    return pd.DataFrame(out)

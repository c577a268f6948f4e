"""Section 10: what a user waits for. ``run_mc.py`` on its defaults (truth check, linear covariance,
Sobol) with an empty then a warm persistent cache, then ``aggregate.py`` on the warm run, each a
new process; the kernel rate measured beside in this process."""

import shutil
import sys
import tempfile
from pathlib import Path

import pandas as pd

from .mc import RATE, child, kernel_rate


def end_to_end(repo: Path, s):
    """Rows ``stage, n_samples, wall_s, peak_rss_mb, loop_cases_per_s`` and the kernel's rate."""
    n = s["e2e_samples"]
    work = Path(tempfile.mkdtemp(prefix="bench_e2e_"))
    cache = f"compilation_cache.dir={work / 'cache'}"
    rows = []
    try:
        for stage in ("run_mc.py, empty cache", "run_mc.py, warm cache"):
            run_dir = work / stage.split()[-2]
            cmd = [sys.executable, "pipelines/run_mc.py", f"n_samples={n}", "progress=false", cache]
            wall, peak, text = child(cmd + [f"hydra.run.dir={run_dir}"], repo, s["mc"]["timeout_s"])
            rate = RATE.search(text)
            loop = float(rate.group(1).replace(",", "")) if rate else float("nan")
            rows.append({"stage": stage, "n_samples": n, "wall_s": wall, "peak_rss_mb": peak, "loop_cases_per_s": loop})
        cmd = [sys.executable, "pipelines/aggregate.py", f"dir={work / 'warm'}", cache]
        wall, peak, _ = child(cmd, repo, s["mc"]["timeout_s"])
        rows.append({"stage": "aggregate.py on it", "n_samples": n, "wall_s": wall, "peak_rss_mb": peak})
    finally:
        shutil.rmtree(work, ignore_errors=True)
    table = pd.DataFrame(rows)
    table["kernel_cases_per_s"] = kernel_rate(n, s)
    for row in table.itertuples():
        print(f"bench: end to end, {row.stage}: {row.wall_s:.1f} s, peak RSS {row.peak_rss_mb:,.0f} MB", flush=True)
    return table

"""Section 10: what a user waits for, against the issue's targets. Each measure is a new process on a
persistent compilation cache of its own: ``run_mc.py`` on its defaults (truth check, linear
covariance, Sobol) with the cache empty (which warms it), then warm; ``run_mc.py n_samples=
<e2e_samples>`` after an untimed warm-up of the same size and ``aggregate.py`` on it;
``aggregate.py`` on a ``retention.rows=none`` run of ``e2e_none_samples`` cases, whose peak RSS is
held against a ``rows=none`` run of ``e2e_samples``; ``import
spinup_mc`` against ``import jax``. The seconds per stage come from each run's ``run.json``; the
chunk loops' rates are held against ``sm.final_state``'s, measured in this process just before and just
after each of those runs (``_bracketed``)."""

import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from spinup_mc.montecarlo.shards import MANIFEST
from spinup_mc.montecarlo.timings import STAGES

from .mc import RATE, child, kernel_rate

TARGET_S = {"defaults": 4.0, "run": 6.0, "aggregate": 2.0}  # issue 40's, warm
# the chunk loop's rate over sm.final_state's, at least (issue 40): keeping every row, and none
LOOP_VS_KERNEL = {"all": 0.6, "none": 0.8}
RSS_VS_SMALLER = 1.2  # the peak RSS of the large rows=none run over that of n_samples=N, at most (issue 40)
IMPORT_REPEATS = 5
STAGE_COLUMNS = [f"{name}_s" for name in STAGES] + ["recorded_wall_s"]
COLUMNS = [
    "measure",
    "n_samples",
    "wall_s",
    "target_s",
    "met",
    "peak_rss_mb",
    "loop_cases_per_s",
    "kernel_cases_per_s",
    "loop_vs_kernel",
    "target_loop_vs_kernel",
    "rss_vs_smaller",
    "target_rss_vs_smaller",
    *STAGE_COLUMNS,
]


def _stages(run_dir: Path, entry: str) -> dict:
    """``run.json``'s ``timings[entry]`` as ``<stage>_s`` columns (NaN for a stage it lacks);
    ``recorded_wall_s``: the recording's wall time (the process's less start-up and imports)."""
    timings = json.loads((run_dir / MANIFEST).read_text()).get("timings", {}).get(entry, {})
    return dict(zip(STAGE_COLUMNS, (timings.get(k, np.nan) for k in (*STAGES, "wall"))))


def _judged(row: dict, target_s=None) -> dict:
    """``row`` with its wall-time target and whether it is met (neither where it has no target)."""
    return row if target_s is None else {**row, "target_s": target_s, "met": row["wall_s"] <= target_s}


class _Measures:
    """New processes of one benchmark: every run and aggregation on the same compilation cache."""

    def __init__(self, repo: Path, work: Path, timeout_s):
        self.repo, self.work, self.timeout_s = repo, work, timeout_s
        self.cache = f"compilation_cache.dir={work / 'cache'}"

    def _timed(self, cmd, name, entry, measure, n) -> dict:
        """One new process: wall, peak RSS, the chunk loop's rate (a run's) and ``timings[entry]`` of ``work/name``."""
        wall, peak, text = child(cmd, self.repo, self.timeout_s)
        rate = RATE.search(text)
        loop = float(rate.group(1).replace(",", "")) if rate else np.nan
        row = {"measure": measure, "n_samples": n, "wall_s": wall, "peak_rss_mb": peak, "loop_cases_per_s": loop}
        return {**row, **_stages(self.work / name, entry)}

    def run(self, name, measure, n, overrides=()) -> dict:
        """``run_mc.py`` into ``work/name``."""
        cmd = [sys.executable, "pipelines/run_mc.py", "progress=false", self.cache, *overrides]
        return self._timed([*cmd, f"hydra.run.dir={self.work / name}"], name, "run", measure, n)

    def aggregate(self, name, measure, n) -> dict:
        """``aggregate.py`` on the run in ``work/name``."""
        cmd = [sys.executable, "pipelines/aggregate.py", f"dir={self.work / name}", self.cache]
        return self._timed(cmd, name, "aggregate", measure, n)

    def imports(self) -> list[dict]:
        """``import jax`` and ``import spinup_mc``: median wall and peak RSS of new processes, alternated."""
        runs = {m: [] for m in ("jax", "spinup_mc")}
        for _ in range(IMPORT_REPEATS):
            for m in runs:
                runs[m].append(child([sys.executable, "-c", f"import {m}"], self.repo, self.timeout_s)[:2])
        medians = {m: np.median(r, axis=0) for m, r in runs.items()}
        return [{"measure": f"import {m}", "wall_s": w, "peak_rss_mb": p} for m, (w, p) in medians.items()]


def _loop_vs_kernel(row: dict, kernel: float, rows: str) -> dict:
    """The chunk loop of ``row``'s run (``retention.rows``: ``rows``) against ``sm.final_state``, judged
    against ``LOOP_VS_KERNEL[rows]``."""
    ratio, target = row["loop_cases_per_s"] / kernel, LOOP_VS_KERNEL[rows]
    return {
        "measure": f"chunk loop / sm.final_state, {row['measure']}",
        "n_samples": row["n_samples"],
        "loop_cases_per_s": row["loop_cases_per_s"],
        "kernel_cases_per_s": kernel,
        "loop_vs_kernel": ratio,
        "target_loop_vs_kernel": target,
        "met": bool(ratio >= target),
    }


def _rss_vs_smaller(large: dict, small: dict) -> dict:
    """The peak RSS of the large ``retention.rows=none`` run against that of the smaller one, judged
    against ``RSS_VS_SMALLER`` (memory flat in n)."""
    ratio = large["peak_rss_mb"] / small["peak_rss_mb"]
    return {
        "measure": f"peak RSS, {large['measure']} / {small['measure']}",
        "n_samples": large["n_samples"],
        "rss_vs_smaller": ratio,
        "target_rss_vs_smaller": RSS_VS_SMALLER,
        "met": bool(ratio <= RSS_VS_SMALLER),
    }


def _bracketed(m: _Measures, s, name, measure, n, overrides) -> tuple[dict, float]:
    """``m.run(...)`` and ``sm.final_state``'s rate on ``e2e_samples`` cases measured just before and just
    after it (their mean): this machine's load moves over minutes, and a reference measured once put the
    same loops at 0.62x and at 0.87x."""
    before = kernel_rate(s["e2e_samples"], s)
    row = m.run(name, measure, n, overrides)
    after = kernel_rate(s["e2e_samples"], s)
    print(f"bench: final_state {before:,.0f} cases/s before {measure}, {after:,.0f} after", flush=True)
    return row, (before + after) / 2


def _measured(m: _Measures, s) -> list[dict]:
    """The rows in order: each timed process finds the kernels it needs in the cache already."""
    defaults = OmegaConf.load(m.repo / "conf" / "config.yaml").n_samples
    n, n_none = s["e2e_samples"], s["e2e_none_samples"]
    rows = [m.run("empty", "run_mc.py (defaults), empty cache", defaults)]
    rows.append(_judged(m.run("defaults", "run_mc.py (defaults)", defaults), TARGET_S["defaults"]))
    m.run("warmup", "warm-up", n, [f"n_samples={n}"])
    shutil.rmtree(m.work / "warmup")
    big, kernel_big = _bracketed(m, s, "big", "run_mc.py n_samples=N", n, [f"n_samples={n}"])
    big = _judged(big, TARGET_S["run"])
    rows += [big, _judged(m.aggregate("big", "aggregate.py on the n_samples=N run", n), TARGET_S["aggregate"])]
    small = m.run("small", "run_mc.py retention.rows=none, n_samples=N", n, [f"n_samples={n}", "retention.rows=none"])
    none, kernel_none = _bracketed(
        m, s, "none", "run_mc.py retention.rows=none", n_none, [f"n_samples={n_none}", "retention.rows=none"]
    )
    rows += [none, _judged(m.aggregate("none", "aggregate.py on the rows=none run", n_none), TARGET_S["aggregate"])]
    rows += [small, _rss_vs_smaller(none, small)]
    loops = [_loop_vs_kernel(big, kernel_big, "all"), _loop_vs_kernel(none, kernel_none, "none")]
    return [*rows, *loops, *m.imports()]


def end_to_end(repo: Path, s) -> pd.DataFrame:
    """The ``COLUMNS`` of every measure (NaN where a measure has none)."""
    work = Path(tempfile.mkdtemp(prefix="bench_e2e_"))
    try:
        rows = _measured(_Measures(repo, work, s["mc"]["timeout_s"]), s)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    table = pd.DataFrame(rows, columns=COLUMNS)
    for row in table.itertuples():
        print(f"bench: end to end, {row.measure}: wall {row.wall_s:.2f} s, target met: {row.met}", flush=True)
    return table

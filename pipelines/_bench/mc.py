"""Section 5: the Monte Carlo pipeline end to end, in a child process: wall time and peak RSS."""

import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
from omegaconf import OmegaConf

import spinup_mc as sm

from .cases import galileo_like
from .timing import MB, measure

RATE = re.compile(r"([\d,]+) cases/s after compilation, compile ([\d.]+) s")


def _high_water_mb(pid):
    """The child's own peak RSS so far (``VmHWM``; None once it has exited).

    Not ``wait4`` / ``RUSAGE_CHILDREN``: on Linux a child's ``ru_maxrss`` also counts the parent's
    peak RSS at the fork (exec records the old address space's high-water mark)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    kib = next((line.split()[1] for line in status.splitlines() if line.startswith("VmHWM:")), None)
    return int(kib) * 1024.0 / MB if kib else None


def _wait(proc, timeout_s, interval_s=0.05):
    """Wait for ``proc``, polling its peak RSS; returns its exit code and that peak (MB)."""
    deadline, peak = time.monotonic() + timeout_s, float("nan")
    while proc.poll() is None:
        hwm = _high_water_mb(proc.pid)
        peak = hwm if hwm is not None else peak
        if time.monotonic() > deadline:
            proc.kill()
        time.sleep(interval_s)
    return proc.returncode, peak


def child(cmd, repo, timeout_s):
    """Run ``cmd`` in a new process: its wall time, peak RSS (MB) and output; raises if it fails."""
    log = Path(tempfile.mkstemp(prefix="bench_child_", suffix=".log")[1])
    try:
        with open(log, "w") as out:
            start = time.perf_counter()
            code, peak = _wait(subprocess.Popen(cmd, cwd=repo, stdout=out, stderr=subprocess.STDOUT), timeout_s)
            wall = time.perf_counter() - start
        text = log.read_text()
    finally:
        log.unlink(missing_ok=True)
    if code != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed ({code}):\n{text[-3000:]}")
    return wall, peak, text


def run_mc(repo: Path, n_samples, chunk_size, seed, timeout_s):
    """One ``pipelines/run_mc.py`` run into a temporary directory (removed afterwards)."""
    run_dir = Path(tempfile.mkdtemp(prefix="bench_mc_"))
    cmd = [
        sys.executable,
        str(repo / "pipelines" / "run_mc.py"),
        f"n_samples={n_samples}",
        f"seed={seed}",
        f"chunk_size={chunk_size}",
        "truth_check.n_cases=0",
        "analysis.linear=false",
        "analysis.sobol.n_base=0",
        "progress=false",
        f"hydra.run.dir={run_dir}",
    ]
    try:
        wall, peak, text = child(cmd, repo, timeout_s)
    finally:
        shutil.rmtree(run_dir, ignore_errors=True)
    rate = RATE.search(text)
    return {
        "n_samples": n_samples,
        "chunk_size": chunk_size,
        "wall_s": wall,
        "cases_per_s_end_to_end": n_samples / wall,
        "cases_per_s_reported": float(rate.group(1).replace(",", "")) if rate else float("nan"),
        "compile_s_reported": float(rate.group(2)) if rate else float("nan"),
        "peak_rss_mb": peak,
    }


def kernel_rate(n, s):
    """Steady ``final_state`` cases/s on ``n`` Galileo-like cases (the rate the pipeline is held to)."""
    cases = galileo_like(n, s["mc"]["seed"])
    m = measure(lambda: sm.final_state(cases), 2, s["repeat_budget_s"], fresh=False)
    return n / m["steady_s"]


def montecarlo(repo, s):
    chunk_size = s["mc"]["chunk_size"] or OmegaConf.load(repo / "conf" / "config.yaml").chunk_size
    rows = []
    for n in sorted(s["mc_samples"]):
        row = run_mc(repo, n, chunk_size, s["mc"]["seed"], s["mc"]["timeout_s"])
        print(
            f"bench: run_mc n_samples={n:,}: {row['wall_s']:.1f} s, {row['cases_per_s_reported']:,.0f} cases/s "
            f"(reported), peak RSS {row['peak_rss_mb']:,.0f} MB",
            flush=True,
        )
        rows.append(row)
    table = pd.DataFrame(rows)
    table["kernel_cases_per_s"] = [kernel_rate(n, s) for n in table.n_samples]
    table["reported_vs_kernel"] = table.cases_per_s_reported / table.kernel_cases_per_s
    table["rss_ratio"] = table["peak_rss_mb"] / table["peak_rss_mb"].iloc[0]  # to the smallest run
    return table

"""Section 14: what a fresh machine waits for (issue 32). Every row runs in a fresh process with
``XDG_CACHE_HOME`` at an empty directory (so JAX's persistent cache and the stored programs start
empty), or, for the warm rows, at the directory the row before it filled: the CI smoke runs, the
defaults, the up-coast-down example, random four-phase maneuvers and maneuvers of many phases through
``sm.final_state``, and (``cold_suite``) the test suite with its program count."""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

UP_COAST_DOWN = (
    "spacecraft=galileo_thrusters_updown",
    "uncertainty=galileo_thrusters_updown",
    "maneuver=galileo_up_coast_down",
    "requirements=galileo_up_coast_down",
)
RUNS = (  # (row, overrides, warm: in the cache of the row before)
    ("run_mc.py n_samples=100 (the CI smoke run)", ("n_samples=100",), False),
    ("run_mc.py experiment=ci_smoke", ("experiment=ci_smoke",), False),
    ("run_mc.py defaults (10,000 cases)", (), False),
    ("run_mc.py defaults, warm", (), True),
    ("the up-coast-down example (10,000 cases)", UP_COAST_DOWN, False),
    ("the up-coast-down example, warm", UP_COAST_DOWN, True),
)

# A fresh process without the persistent cache: the first and a second call of sm.final_state on
# maneuvers built by _bench.maneuvers (argv: kind, count, seed); prints a JSON line.
_MANEUVERS = """
import json, sys, time, warnings
sys.path.insert(0, "pipelines")
from _bench.maneuvers import many_phases, random_four_phase
import spinup_mc as sm
from spinup_mc.propagation import segments
kind, count, seed = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
cases, sequence = random_four_phase(count, seed) if kind == "random" else many_phases(count)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    start = time.perf_counter(); out = sm.final_state(cases, sequence=sequence); first = time.perf_counter() - start
    start = time.perf_counter(); sm.final_state(cases, sequence=sequence); second = time.perf_counter() - start
print(json.dumps({"first_s": first, "second_s": second, "programs": segments.built(), "valid": int(out.valid.sum()),
                  "warnings": len(caught)}))
"""


def fresh_env(cache_home):
    """The environment of a fresh process whose caches start at ``cache_home``."""
    env = {**os.environ, "XDG_CACHE_HOME": str(cache_home), "PYTHONPATH": "pipelines"}
    env.pop("SPINUP_MC_CPU_DEVICES", None)
    return env


def _run(repo, cache_home, overrides, out_dir):
    args = [sys.executable, "pipelines/run_mc.py", *overrides, f"hydra.run.dir={out_dir}", "progress=false"]
    start = time.perf_counter()
    subprocess.run(args, cwd=repo, env=fresh_env(cache_home), check=True, capture_output=True, timeout=1800)
    wall = time.perf_counter() - start
    timings = json.loads((out_dir / "run.json").read_text())["timings"]["run"]
    return {"wall_s": wall, "compile_s": timings.get("compile", float("nan")), "stages": json.dumps(timings)}


def _maneuvers(repo, cache_home, kind, count, seed=0):
    args = [sys.executable, "-c", _MANEUVERS, kind, str(count), str(seed)]
    done = subprocess.run(
        args, cwd=repo, env=fresh_env(cache_home), check=True, capture_output=True, text=True, timeout=1800
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def _suite(repo, cache_home):
    start = time.perf_counter()
    args = [sys.executable, "-m", "pytest", "-q", "-n", "2", "--dist", "loadfile", "-p", "no:cacheprovider"]
    done = subprocess.run(args, cwd=repo, env=fresh_env(cache_home), capture_output=True, text=True, timeout=3600)
    wall = time.perf_counter() - start
    programs = len(list((Path(cache_home) / "spinup_mc" / "jax").glob("*-cache")))
    summary = done.stdout.strip().splitlines()[-1] if done.stdout.strip() else ""
    return {"wall_s": wall, "programs": programs, "stages": summary}


def cold(repo: Path, s):
    """One row per figure: wall seconds (and, for runs, the compile seconds of run.json's timings)."""
    rows, tmp = [], Path(tempfile.mkdtemp(prefix="bench_cold_"))
    try:
        cache = None
        for i, (label, overrides, warm) in enumerate(RUNS):
            cache = cache if warm else tmp / f"cache{i}"
            rows.append({"what": label, **_run(repo, cache, overrides, tmp / f"run{i}")})
            print(f"bench: cold {label}: {rows[-1]['wall_s']:.1f} s", flush=True)
        for kind, count in (("random", s["cold_maneuvers"]), *(("phases", n) for n in s["cold_phases"])):
            r = _maneuvers(repo, tmp / f"cache_{kind}{count}", kind, count)
            label = f"{count} random four-phase maneuvers" if kind == "random" else f"one case through {count} phases"
            rows.append({"what": label, "wall_s": r.pop("first_s"), **r})
            print(f"bench: cold {label}: first call {rows[-1]['wall_s']:.1f} s", flush=True)
        if s["cold_suite"]:
            rows.append({"what": "make test (the suite, fresh cache)", **_suite(repo, tmp / "cache_suite")})
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return pd.DataFrame(rows)

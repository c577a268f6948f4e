"""Section 12: the cost of ``method=auto`` against ``method=analytic``. ``run_cases`` seconds (warm
kernels, in this process) on the Galileo defaults, where no case leaves the validity limits, and on
a wide set (wx0, wy0 dispersed at ``auto_wide_scale``) where about 10 % do and take the numerical truth."""

import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from _run_mc.schema import register
from hydra import compose

from spinup_mc.montecarlo.chunks import run_cases
from spinup_mc.settings import load_settings

METHODS = ("analytic", "auto")


def _timed(overrides):
    """Seconds of one ``run_cases`` into a fresh directory, its truth cases and its accepted cases."""
    # composed inside bench.py's Hydra app, whose search path is conf/: no second initialisation
    settings = load_settings(compose(config_name="config", overrides=overrides))
    out = Path(tempfile.mkdtemp(prefix="bench_auto_"))
    try:
        start = time.perf_counter()
        info = run_cases(
            settings.plan,
            settings.run,
            out,
            settings.config_yaml,
            progress=False,
            requirements=settings.analysis.requirements,
        )
        return time.perf_counter() - start, info["truth"], info["drawn"] - info["rejected"]
    finally:
        shutil.rmtree(out, ignore_errors=True)


def _cost(name, overrides, repeats):
    """One set's row: the median seconds of each method over ``repeats`` timed runs."""
    for m in METHODS:  # warm-up: compiles the closed form (and, for auto, the truth's batch shapes)
        _timed([*overrides, f"method={m}"])
    runs = {m: [] for m in METHODS}
    for _ in range(repeats):  # alternated, so that a change of the machine's load hits both
        for m in METHODS:
            runs[m].append(_timed([*overrides, f"method={m}"]))
    analytic, auto = (float(np.median([r[0] for r in runs[m]])) for m in METHODS)
    _, truth, accepted = runs["auto"][0]
    return {
        "set": name,
        "n_cases": accepted,
        "truth_cases": truth,
        "truth_fraction": truth / accepted,
        "repeats": repeats,
        "analytic_s": analytic,
        "auto_s": auto,
        "auto_cost": auto / analytic - 1,
    }


def auto_cost(s) -> pd.DataFrame:
    """Rows ``set, n_cases, truth_cases, truth_fraction, repeats, analytic_s, auto_s, auto_cost``."""
    register()  # the Monte Carlo config's schema, for compose
    base = [f"n_samples={s['auto_samples']}", f"seed={s['mc']['seed']}"]
    base += [f"chunk_size={s['mc']['chunk_size']}"] if s["mc"]["chunk_size"] else []
    scale = s["auto_wide_scale"]
    wide = [f"uncertainty.dispersions.{v}.scale={scale}" for v in ("wx0", "wy0")] + ["max_truth_fraction=1.0"]
    sets = {"galileo_default": base, f"wide (wx0, wy0 sigma {scale} rad/s)": base + wide}
    rows = []
    for name, overrides in sets.items():
        rows.append(_cost(name, overrides, s["repeats"]))
        print(f"bench: auto, {name}: {rows[-1]}", flush=True)
    return pd.DataFrame(rows)

"""Section 6: ``sm.final_state`` in every regime (the six rows of issue 8), all in one run; and the
first call's compile time in fresh processes, cold and with a warm persistent compilation cache."""

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

import spinup_mc as sm
from spinup_mc.model.longuski import case_layouts

from .cases import regimes
from .timing import timed

GALILEO_ROW = "Galileo spin-up 0.33 -> 1.05 rad/s"


def regime_table(s):
    """Steady cases/s of ``final_state`` per regime, and the ratio to the Galileo row's. The steady
    calls go round robin over the regimes, so a change of the machine's load hits every row alike."""
    cases = regimes(s["n_regimes"], s["seed"])
    rows, calls = {}, {name: (lambda c=c: sm.final_state(c)) for name, c in cases.items()}
    for name, c in cases.items():
        codes, layouts = case_layouts(sm.as_columns(c))
        core = sum(int(np.sum(codes == i)) for i, lay in enumerate(layouts) if lay.general)
        rows[name] = {
            "regime": name,
            "n": len(c),
            "core_cases": core,
            "layouts": len(layouts),
            "first_s": timed(calls[name]),
            "steady": [],
        }
    for _ in range(max(s["repeats"], 1)):
        for name in cases:
            rows[name]["steady"].append(timed(calls[name]))
    table = pd.DataFrame(
        [
            {
                **r,
                "cases_per_s": r["n"] / np.median(r.pop("steady") or [np.nan]),
                "cases_per_s_best": r["n"] / min(rows[r["regime"]]["steady"] or [np.nan]),
            }
            for r in [dict(v) for v in rows.values()]
        ]
    )
    for row in table.itertuples():
        print(f"bench: regime {row.regime}: {row.cases_per_s:,.0f} cases/s", flush=True)
    table["vs_galileo"] = table.cases_per_s / table.set_index("regime").loc[GALILEO_ROW, "cases_per_s"]
    return table


_FIRST_CALL = """
import json, sys, time
sys.path.insert(0, "pipelines")
import spinup_mc as sm
from _bench.cases import galileo_like
cache = sys.argv[1]
if cache != "off":
    sm.enable_compilation_cache(cache)
cases = galileo_like(int(sys.argv[2]), 0)
start = time.perf_counter(); sm.final_state(cases); first = time.perf_counter() - start
start = time.perf_counter(); sm.final_state(cases); steady = time.perf_counter() - start
from spinup_mc.analysis.linear import jacobian
from spinup_mc.galileo import GALILEO
names = ["Ix", "Iy", "Iz", "Mx", "My", "Mz", "wx0", "wy0", "wz0"]
start = time.perf_counter(); jacobian(GALILEO, names); jac_first = time.perf_counter() - start
start = time.perf_counter(); jacobian(GALILEO, names); jac_steady = time.perf_counter() - start
print(json.dumps(dict(first_s=first, steady_s=steady, jacobian_first_s=jac_first, jacobian_steady_s=jac_steady)))
"""


def _first_call(repo, cache, n):
    out = subprocess.run(
        [sys.executable, "-c", _FIRST_CALL, cache, str(n)],
        cwd=repo,
        capture_output=True,
        text=True,
        timeout=900,
        env=None,
    )
    if out.returncode != 0:
        raise RuntimeError(f"first-call probe failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def compile_cache(repo: Path, s):
    """The first ``final_state`` and Jacobian calls of a new process: no cache, an empty cache, a warm cache."""
    cache = Path(tempfile.mkdtemp(prefix="bench_jax_cache_"))
    rows = []
    try:
        for label, where in (
            ("no persistent cache", "off"),
            ("cold cache (empty)", str(cache)),
            ("warm cache (second process)", str(cache)),
        ):
            r = _first_call(repo, where, s["n_compile"])
            rows.append({"process": label, "n": s["n_compile"], **r, "compile_s": r["first_s"] - r["steady_s"]})
            print(
                f"bench: first call, {label}: {r['first_s']:.2f} s (compile {rows[-1]['compile_s']:.2f} s)", flush=True
            )
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    return pd.DataFrame(rows)

"""Section 1: analytic throughput and compile time, through ``final_state`` and ``propagate``."""

import gc
import inspect

import jax
import numpy as np

import spinup_mc as sm
from spinup_mc.model.longuski import needs_core
from spinup_mc.propagation.api import device_batch

from .cases import galileo_like
from .timing import free_memory_mb, measure, timed

API_CHECKPOINTS = inspect.signature(sm.final_state).parameters["checkpoints"].default


def _general(cols):
    return needs_core(cols["wz0"], cols["Mz"] / cols["Iz"], cols["t_f"])


def dataframe_call(cases):
    """The public DataFrame API, host-side validation and conversion included."""
    return lambda: sm.final_state(cases, method="analytic"), _general(cases), None


def kernel_call(cases, checkpoints):
    """The jitted array kernel on device arrays prepared beforehand (split across the devices as
    ``final_state`` splits them); and its ahead-of-time compile."""
    cols = sm.as_columns(cases)
    general = _general(cols)
    params = device_batch(cols)
    kw = {"method": "analytic", "checkpoints": checkpoints, "general": general}
    run = lambda: jax.block_until_ready(sm.propagate(params, **kw))  # noqa: E731
    return run, general, lambda: sm.propagate.lower(params, **kw).compile()


def _series(kernel_checkpoints):
    yield "final_state", API_CHECKPOINTS, dataframe_call
    for ck in kernel_checkpoints:
        yield "propagate", ck, lambda cases, ck=ck: kernel_call(cases, ck)


def _too_big(per_case_mb, n, fraction):
    """Projected RSS growth (MB) of a batch of ``n`` and whether it exceeds the free-memory share."""
    if per_case_mb is None:
        return np.nan, False
    projected = per_case_mb * n
    return projected, projected > fraction * free_memory_mb()


def _batch(make, n, s):
    """Measure one batch of ``n`` cases: timings, peak RSS and (kernel only) the bare compile."""
    run, general, compile_only = make(galileo_like(n, s["seed"]))
    m = measure(run, s["repeats"], s["repeat_budget_s"])
    if compile_only is not None and s["compile_aot"]:
        jax.clear_caches()
        m["compile_aot_s"] = timed(compile_only)
    del run, compile_only
    gc.collect()
    return {
        "status": "ok",
        "general": general,
        **m,
        "cases_per_s": n / m["steady_s"],
        "cases_per_s_best": n / m["best_s"],
        "note": "",
    }


def throughput(s):
    """One row per (api, checkpoints, n); a batch projected not to fit in memory is skipped."""
    rows = []
    for api, ck, make in _series(s["checkpoints"]):
        per_case_mb = None  # RSS growth per case of the largest batch measured so far
        for n in sorted(s["n_list"]):
            row = {"api": api, "checkpoints": ck, "n": n}
            row["projected_growth_mb"], skip = _too_big(per_case_mb, n, s["max_memory_fraction"])
            if skip:
                rows.append(
                    {
                        **row,
                        "status": "skipped",
                        "note": (
                            f"projected RSS growth {row['projected_growth_mb']:,.0f} MB > "
                            f"{s['max_memory_fraction']:.0%} of free memory ({free_memory_mb():,.0f} MB)"
                        ),
                    }
                )
                continue
            row.update(_batch(make, n, s))
            per_case_mb = max(row["rss_growth_mb"], 0.0) / n
            rows.append(row)
            print(
                f"bench: {api} checkpoints={ck} n={n:,}: {row['cases_per_s']:,.0f} cases/s, "
                f"compile {row['compile_s']:.2f} s, peak RSS {row['peak_rss_mb']:,.0f} MB",
                flush=True,
            )
    return rows

"""Section 8: where the time of a Galileo case goes, by ablation. The array kernel is timed as it is,
then with one part replaced by a trivial stand-in (results wrong, cost removed); a part's share is
the time it adds. Each variant compiles anew; the calls go round robin so that load hits all alike."""

import contextlib

import jax
import numpy as np
import pandas as pd

import spinup_mc as sm
from spinup_mc.model import longuski, loops
from spinup_mc.propagation import kernels
from spinup_mc.propagation.api import device_batch
from spinup_mc.propagation.batching import BLOCK

from .cases import galileo_like
from .timing import timed


def _zero_convolutions(x, wz_dot, sigma):
    return 0j * x, 0j * x


def _trivial_outputs(inertia, w, phi, w0, phi0):
    return {k: w[0] * phi[0] for k in ("hx", "hy", "hz", "h_angle", "nutation")}


ABLATIONS = {  # name: ([(module, attribute, stand-in)], checkpoints)
    "whole kernel": ([], 8),
    "no interior tilt checkpoints (checkpoints=1)": ([], 1),
    "no start-of-maneuver convolution (18 Faddeeva)": ([(longuski, "slow_convolutions", _zero_convolutions)], 8),
    "no H outputs (DCM, angles)": ([(kernels, "momentum_outputs", _trivial_outputs)], 8),
}


def _per_case(params, checkpoints, layout):
    """XLA's count of flops and transcendental functions per case, of the program as traced (its
    loops unrolled, before fusion, which copies cheap arithmetic into its several consumers): the
    kernel runs its cases in a loop of ``BLOCK``-case steps, and the count takes the body once."""
    with loops.unrolled():
        cost = kernels.propagate.lower(params, checkpoints=checkpoints, **layout._asdict()).cost_analysis()
    return {"flops_per_case": cost["flops"] / BLOCK, "transcendentals_per_case": cost["transcendentals"] / BLOCK}


_NOT_COUNTED = {"flops_per_case": np.nan, "transcendentals_per_case": np.nan}


@contextlib.contextmanager
def _replaced(stand_ins):
    saved = [(module, name, getattr(module, name)) for module, name, _ in stand_ins]
    for module, name, value in stand_ins:
        setattr(module, name, value)
    try:
        yield
    finally:
        for module, name, value in saved:
            setattr(module, name, value)


def profile(s):
    """cases/s of ``sm.propagate`` on ``n_regimes`` Galileo-like cases per ablation, and the share
    of the whole kernel's time that each removed part accounts for; with ``profile_flops``, XLA's
    count of each variant's flops per case."""
    cols = sm.as_columns(galileo_like(s["n_regimes"], s["seed"]))
    layout, params = sm.Layout.of(cols), device_batch(cols)
    calls, costs = {}, {}
    for name, (stand_ins, checkpoints) in ABLATIONS.items():
        jax.clear_caches()  # so that the kernel is traced again, with the stand-in
        with _replaced(stand_ins):
            compiled = kernels.propagate.lower(params, checkpoints=checkpoints, **layout._asdict()).compile()
            jax.clear_caches()
            costs[name] = _per_case(params, checkpoints, layout) if s["profile_flops"] else _NOT_COUNTED
        calls[name] = lambda c=compiled: jax.block_until_ready(c(params))
        calls[name]()
    steady = {name: [] for name in calls}
    for _ in range(max(s["repeats"], 1)):
        for name, call in calls.items():
            steady[name].append(timed(call))
    whole = np.median(steady["whole kernel"])
    rows = [
        {
            "variant": name,
            "n": s["n_regimes"],
            "cases_per_s": s["n_regimes"] / np.median(t),
            "share_of_whole": 1.0 - np.median(t) / whole,
            **costs[name],
        }
        for name, t in steady.items()
    ]
    for r in rows:
        print(f"bench: profile {r['variant']}: {r['cases_per_s']:,.0f} cases/s", flush=True)
    return pd.DataFrame(rows)

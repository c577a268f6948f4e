"""Variance-based (Sobol) sensitivity with SALib: Sobol sampling in the unit cube, mapped through
each dispersion's inverse CDF, propagated through the chunked kernel, and SALib's estimator
(Saltelli 2010 first-order and Jansen total indices, bootstrap confidence intervals).

A correlated group enters as one SALib group of its independent standard normal factors ``z``
(the variables are ``nominal + L z``), so its indices are those of the group as one source.
The cost is ``n_base * (number of sources + 2)`` cases.
"""

import time

import numpy as np
import pandas as pd
from jax.scipy.special import ndtri

from ..dispersions.sampling import Plan, inverse_cdf, to_kernel
from ..model.validation import physics_violations
from ..propagation.buckets import propagate_columns

COLUMNS = ("variable", "source", "S1", "S1_conf", "ST", "ST_conf")
_U_EPS = 1e-12  # keeps the inverse CDFs finite at the cube's faces


def problem(plan: Plan) -> dict:
    """SALib's problem: one factor per dispersed variable, a group of factors per correlated group."""
    names, groups = [], []
    for d in plan.dispersions:
        if d.dist != "fixed":
            names.append(d.name)
            groups.append(d.name)
    for g in plan.groups:
        label = ",".join(g.names)
        names += [f"{label}:z{j}" for j in range(len(g.names))]
        groups += [label] * len(g.names)
    return {"num_vars": len(names), "names": names, "bounds": [[0.0, 1.0]] * len(names), "groups": groups}


def unit_to_values(plan: Plan, u: np.ndarray) -> dict[str, np.ndarray]:
    """The plan's variables (every one, fixed ones at their nominal) for points ``u`` of the cube,
    columns in the order of ``problem(plan)``."""
    u = np.clip(np.asarray(u, dtype=np.float64), _U_EPS, 1 - _U_EPS)
    n = len(u)
    nominal = plan.nominal_dict
    values = {k: np.full(n, v) for k, v in nominal.items()}
    col = 0
    for d in plan.dispersions:
        if d.dist != "fixed":
            values[d.name] = np.asarray(inverse_cdf(d, u[:, col], nominal[d.name]))
            col += 1
    for g in plan.groups:
        m = len(g.names)
        z = np.asarray(ndtri(u[:, col : col + m]))
        delta = z @ np.asarray(g.factor).T
        for j, name in enumerate(g.names):
            values[name] = nominal[name] + delta[:, j]
        col += m
    return values


def kernel_model(plan: Plan, *, method="analytic", checkpoints=8, chunk_size=16384, rtol=1e-10, outputs=None):
    """``values -> outputs`` (default the plan's) through ``propagation.buckets.propagate_columns`` (the
    Monte Carlo's chunked kernel; fewer cases than a chunk are padded to one chunk, and the options
    are passed as the Monte Carlo passes them, so its compiled kernel is reused)."""
    outputs = plan.outputs if outputs is None else outputs
    sequence = plan.sequence

    def model(values):
        cols = to_kernel(plan, values)
        cols = {k: np.asarray(cols[k], dtype=np.float64) for k in plan.inputs}
        for rule, (field, mask) in physics_violations(cols, sequence).items():
            if mask.any():
                raise ValueError(
                    f"analysis.sobol: {int(mask.sum())} samples break the model's rule "
                    f"'{rule}' ({field}); narrow the dispersions"
                )
        n = len(cols["Ix"])
        pad = max(chunk_size - n, 0)
        cols = {k: np.concatenate([v, np.repeat(v[-1:], pad)]) for k, v in cols.items()}
        options = dict(method=method, checkpoints=checkpoints, rtol=rtol, sequence=sequence)
        out = propagate_columns(cols, chunk_size=chunk_size, **options)
        return {k: out[k][:n] for k in outputs}

    return model


def sobol_indices(plan: Plan, model, n_base: int, seed: int, *, num_resamples=100, conf_level=0.95):
    """``(table, info)``: ``sobol.parquet``'s rows (``COLUMNS``, one per output and source) and
    ``{"cases", "seconds"}`` of the propagation. ``model(values)`` maps the variables' columns to a
    dict of output columns. Deterministic for a given ``seed``."""
    from SALib.analyze import sobol as analyze
    from SALib.sample import sobol as sample

    prob = problem(plan)
    if prob["num_vars"] == 0:
        return pd.DataFrame(columns=list(COLUMNS)), {"cases": 0, "seconds": 0.0}
    u = sample.sample(prob, n_base, calc_second_order=False, scramble=True, seed=seed)
    start = time.perf_counter()
    outputs = model(unit_to_values(plan, u))
    info = {"cases": len(u), "seconds": time.perf_counter() - start}
    # SALib seeds its bootstrap only for a truthy seed (0 would give random intervals): derive one
    boot_seed = int(np.random.SeedSequence([seed, 0x50B]).generate_state(1)[0]) or 1
    rows = []
    for name, y in outputs.items():
        y = np.asarray(y, dtype=np.float64)
        if not np.all(np.isfinite(y)):
            raise ValueError(f"analysis.sobol: output {name!r} is not finite in {int((~np.isfinite(y)).sum())} samples")
        if np.ptp(y) == 0:  # no variance to share out
            rows += [
                {"variable": name, "source": src, "S1": np.nan, "S1_conf": np.nan, "ST": np.nan, "ST_conf": np.nan}
                for src in dict.fromkeys(prob["groups"])
            ]
            continue
        si = analyze.analyze(
            prob, y, calc_second_order=False, num_resamples=num_resamples, conf_level=conf_level, seed=boot_seed
        )
        total, first = si.to_df()
        for src in first.index:
            rows.append(
                {
                    "variable": name,
                    "source": src,
                    "S1": first.loc[src, "S1"],
                    "S1_conf": first.loc[src, "S1_conf"],
                    "ST": total.loc[src, "ST"],
                    "ST_conf": total.loc[src, "ST_conf"],
                }
            )
    return pd.DataFrame(rows, columns=list(COLUMNS)), info

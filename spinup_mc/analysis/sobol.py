"""Variance-based (Sobol) sensitivity: Saltelli's Sobol sample in the unit cube, mapped through
each dispersion's inverse CDF, propagated through the chunked kernel, and first-order (Saltelli
2010) and total (Jansen) indices with bootstrap confidence intervals, by ``sobol_estimators``
(SALib's sampler and estimator, vectorised and equal to them bit for bit; SALib itself is only
the tests' reference).

A correlated group enters as one source of its independent standard normal factors ``z`` (the
variables are ``nominal + L z``), so its indices are those of the group as one source.
The cost is ``n_base * (number of sources + 2)`` cases.
"""

import time

import jax.numpy as jnp
import numpy as np
import pandas as pd
from jax.scipy.special import ndtri

from ..dispersions.sampling import Plan, inverse_cdf, to_kernel
from ..model.validation import physics_violations
from ..propagation.chain import propagate_columns
from ..propagation.programs import Program
from . import sobol_estimators

COLUMNS = ("variable", "source", "S1", "S1_conf", "ST", "ST_conf")
_U_EPS = 1e-12  # keeps the inverse CDFs finite at the cube's faces


def problem(plan: Plan) -> dict:
    """The problem in SALib's format (the tests' reference takes it): one factor per dispersed
    variable, a group of factors per correlated group; ``groups`` names each factor's source."""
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
    return {k: np.asarray(v) for k, v in _unit_values(u, plan=plan).items()}


def _unit_values_of(u, plan: Plan):
    """``unit_to_values``' map of the clipped points ``u``."""
    nominal = plan.nominal_dict
    values = {k: jnp.full(len(u), v) for k, v in nominal.items()}
    col = 0
    for d in plan.dispersions:
        if d.dist != "fixed":  # a noise per pulse: its key, from its coordinate (never the 0 of none)
            values[d.name] = 1.0 + u[:, col] if d.per_pulse else inverse_cdf(d, u[:, col], nominal[d.name])
            col += 1
    for g in plan.groups:
        m = len(g.names)
        delta = ndtri(u[:, col : col + m]) @ jnp.asarray(g.factor).T
        for j, name in enumerate(g.names):
            values[name] = nominal[name] + delta[:, j]
        col += m
    return values


def prepare(plan: Plan, n_base: int, seed: int, points=sobol_estimators.base) -> None:
    """The stage's base points (``points``, which may keep them) and its two programs, the cube's map to
    the variables and theirs to the kernel's inputs, built at the sample's shape as ``sobol_indices`` and
    ``kernel_model`` call them (the numbers go nowhere): a run's head start while its chunks compute."""
    u = sobol_estimators.sample(problem(plan)["groups"], n_base, seed, points)
    _to_kernel(unit_to_values(plan, u), plan=plan)


def _kernel_values_of(values, plan: Plan):
    return to_kernel(plan, values)


# each as one program (op by op, each special function is a dispatch of its own), traced once per
# machine (``propagation.programs``)
_unit_values, _to_kernel = Program(_unit_values_of), Program(_kernel_values_of)


def kernel_model(plan: Plan, *, method="analytic", checkpoints=8, chunk_size=16384, rtol=1e-10, outputs=None):
    """``values -> outputs`` (default the plan's) through ``propagation.chain.propagate_columns`` (the
    Monte Carlo's chunked kernel; the cases are padded to whole chunks, and the options are passed as
    the Monte Carlo passes them, so its compiled kernel is reused)."""
    outputs = plan.outputs if outputs is None else outputs
    sequence = plan.sequence

    def model(values):
        cols = _to_kernel(values, plan=plan)
        cols = {k: np.asarray(cols[k], dtype=np.float64) for k in plan.inputs}
        for rule, (field, mask) in physics_violations(cols, sequence).items():
            if mask.any():
                raise ValueError(
                    f"analysis.sobol: {int(mask.sum())} samples break the model's rule "
                    f"'{rule}' ({field}); narrow the dispersions"
                )
        n = len(cols["Ix"])
        pad = -n % chunk_size  # whole chunks: the Monte Carlo's one kernel shape, no other to load
        cols = {k: np.concatenate([v, np.repeat(v[-1:], pad)]) for k, v in cols.items()}
        options = dict(method=method, checkpoints=checkpoints, rtol=rtol, sequence=sequence)
        out = propagate_columns(cols, chunk_size=chunk_size, **options)
        return {k: out[k][:n] for k in outputs}

    return model


def _finite(name, y) -> np.ndarray:
    y = np.asarray(y, dtype=np.float64)
    if not np.all(np.isfinite(y)):
        raise ValueError(f"analysis.sobol: output {name!r} is not finite in {int((~np.isfinite(y)).sum())} samples")
    return y


def _rows(name, srcs, est=None, col=None) -> list[dict]:
    """The table's rows of one output: its indices in column ``col`` of ``est``, NaN without."""
    keys = ("S1", "S1_conf", "ST", "ST_conf")
    return [
        {"variable": name, "source": src} | {k: np.nan if est is None else est[k][i, col] for k in keys}
        for i, src in enumerate(srcs)
    ]


def sobol_indices(
    plan: Plan, model, n_base: int, seed: int, *, num_resamples=100, conf_level=0.95, points=sobol_estimators.base
):
    """``(table, info)``: ``sobol.parquet``'s rows (``COLUMNS``, one per output and source) and
    ``{"cases", "seconds"}`` of the propagation. ``model(values)`` maps the variables' columns to a
    dict of output columns; ``points(n_columns, n_base, seed)`` gives the base (``sobol_estimators.base``,
    or a record of it). Deterministic for a given ``seed``."""
    prob = problem(plan)
    if prob["num_vars"] == 0:
        return pd.DataFrame(columns=list(COLUMNS)), {"cases": 0, "seconds": 0.0}
    u = sobol_estimators.sample(prob["groups"], n_base, seed, points)
    start = time.perf_counter()
    raw = model(unit_to_values(plan, u))
    info = {"cases": len(u), "seconds": time.perf_counter() - start}
    outputs = {name: _finite(name, y) for name, y in raw.items()}
    srcs = sobol_estimators.sources(prob["groups"])
    varied = {name: i for i, name in enumerate(n for n, y in outputs.items() if np.ptp(y) > 0)}
    est = None  # a constant output has no variance to share out: NaN rows
    if varied:
        # the seed SALib's bootstrap had here (it seeded only a truthy one), so the intervals stay the same
        boot_seed = int(np.random.SeedSequence([seed, 0x50B]).generate_state(1)[0]) or 1
        y = np.stack([outputs[name] for name in varied], axis=1)
        est = sobol_estimators.first_total(
            y, len(srcs), num_resamples=num_resamples, conf_level=conf_level, seed=boot_seed
        )
    rows = []
    for name in outputs:
        rows += _rows(name, srcs, est, varied[name]) if name in varied else _rows(name, srcs)
    return pd.DataFrame(rows, columns=list(COLUMNS)), info

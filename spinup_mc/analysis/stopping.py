"""Stopping when decided: the looks, the confidence spent on each, and the precision of estimates.

A ``decided`` run judges its requirements at looks of ``n_0 2^k`` cases (``n_0``: ``n_min`` rounded up
to whole chunks) and at ``n_samples``, and stops at the first look where every requirement is ``pass``
or ``fail``. Judging a growing sample at the full confidence at every look would make an undecided
design "decided" by chance; so each of the ``K`` looks judges at ``alpha / K`` (``alpha = 1 -
confidence``). A wrong verdict of the run is a wrong verdict at the look where it stopped, so its
probability is at most the sum over the looks of each look's error, ``K alpha / K = alpha``
(Bonferroni: whatever the dependence between looks). A run of one look is judged as a fixed run.
"""

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from .moments import PERCENTILES
from .requirements import COLUMNS, STOPPING_COLUMNS, Requirement, cases_needed, judge, requirements_table, verify

STATISTICS = ("mean", "std") + tuple(f"p{p:g}" for p in PERCENTILES)


@dataclass(frozen=True)
class PrecisionTarget:
    """Wait until the relative standard error of ``statistic`` of ``variable`` is below ``target``."""

    variable: str
    statistic: str  # one of STATISTICS (the summary's columns)
    target: float

    @property
    def key(self) -> str:
        return f"{self.variable}.{self.statistic}"


def parse_precision(mapping, variables, field="stopping.precision") -> tuple[PrecisionTarget, ...]:
    """``{variable.statistic: target}`` into targets; a bad entry raises ``ValueError`` naming it."""
    if not mapping:
        return ()
    if not isinstance(mapping, Mapping):
        raise ValueError(f"{field}: must be a mapping like {{h_angle.std: 0.01}}, got {mapping!r}")
    out = []
    for key, target in mapping.items():
        variable, _, statistic = str(key).partition(".")
        if variable not in variables:
            raise ValueError(f"{field}.{key}: unknown variable {variable!r}; expected one of {tuple(variables)}")
        if statistic not in STATISTICS:
            raise ValueError(f"{field}.{key}: unknown statistic {statistic!r}; expected one of {STATISTICS}")
        if isinstance(target, bool) or not isinstance(target, (int, float)) or not target > 0:
            raise ValueError(f"{field}.{key}: the target must be a positive relative standard error, got {target!r}")
        out.append(PrecisionTarget(variable, statistic, float(target)))
    return tuple(out)


def look_sizes(n_min: int, n_samples: int, chunk_size: int) -> tuple[int, ...]:
    """The cases at each look: ``n_0 2^k`` below ``n_samples``, then ``n_samples``; ``n_0`` is
    ``n_min`` rounded up to whole chunks, so every look ends on a chunk boundary."""
    first = -(-n_min // chunk_size) * chunk_size
    sizes = []
    while first < n_samples:
        sizes.append(first)
        first *= 2
    return (*sizes, n_samples)


def spent_confidence(confidence: float, n_looks: int) -> float:
    """The confidence each of ``n_looks`` looks judges at: ``1 - (1 - confidence) / n_looks``."""
    return 1.0 - (1.0 - confidence) / n_looks


def look_verdict(n: int, n_violations: int, requirement: Requirement, n_looks: int) -> str:
    """``pass``, ``fail`` or ``undecided`` at a look of a run of ``n_looks`` looks."""
    return judge(n - n_violations, n, requirement.probability, spent_confidence(requirement.confidence, n_looks))


def judged_at_look(verify_one, requirements, look: int, n: int, n_looks: int) -> list[dict]:
    """Each requirement's row of ``requirements.parquet`` judged at the look's spent confidence
    (``verify_one(requirement)``), its ``confidence`` the stated one, with ``STOPPING_COLUMNS``."""
    rows = []
    for r in map(Requirement.of, requirements):
        c = spent_confidence(r.confidence, n_looks)
        at_look = {"look": look, "n_at_look": n, "confidence_at_look": c}
        rows.append({**verify_one(replace(r, confidence=c)), "confidence": r.confidence, **at_look})
    return rows


def verify_in_looks(values, requirements, sizes):
    """The verdicts of the first look (the first ``sizes[k]`` cases) where every requirement is decided,
    else of the last; ``values(start, end)``: ``{variable: values}`` of those cases, computed once each."""
    parts, start = [], 0
    for k, n in enumerate(sizes):
        parts.append(values(start, n))
        start = n
        column = {v: np.concatenate([p[v] for p in parts]) for v in parts[0]}
        rows = judged_at_look(lambda r, c=column: verify(c[r.variable], r), requirements, k, n, len(sizes))
        table = requirements_table(rows, COLUMNS + STOPPING_COLUMNS)
        if (table["verdict"] != "undecided").all() or k == len(sizes) - 1:
            return table


def predicted_look(n_violations: int, n: int, requirement: Requirement, looks) -> int | None:
    """The first look whose cases reach ``n_needed`` at the spent confidence, if violations keep
    occurring at the rate ``n_violations / n`` (a pilot run's); None if none does."""
    c = spent_confidence(requirement.confidence, len(looks))
    needed = cases_needed(n_violations, n, requirement.probability, c)
    return None if needed is None else next((k for k, m in enumerate(looks) if m >= needed), None)


def relative_standard_error(statistic: str, n: int, mean: float, std: float, quantile) -> float:
    """The standard error of an estimate over its magnitude. ``mean``: std / sqrt(n); ``std``: near-normal,
    1 / sqrt(2 (n - 1)) (the summary's ``se_std``); a percentile at p: half the spread of the quantiles at
    ``p -+ sqrt(p (1 - p) / n)`` (the order statistics one binomial std away), from ``quantile(percent)``."""
    if n < 2:
        return math.inf
    if statistic == "mean":
        return std / math.sqrt(n) / abs(mean) if mean else math.inf
    if statistic == "std":
        return 1.0 / math.sqrt(2 * (n - 1))
    p = float(statistic[1:]) / 100
    s = math.sqrt(p * (1 - p) / n)
    lo, mid, hi = quantile(100 * np.array([max(p - s, 0.0), p, min(p + s, 1.0)]))
    return (hi - lo) / 2 / abs(mid) if mid else math.inf

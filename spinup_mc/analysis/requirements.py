"""Requirement verification by binomial confidence bounds and order statistics.

A requirement says "``variable`` is at most (``max``) or at least (``min``) ``threshold`` in at least
a fraction ``probability`` of cases, with confidence ``confidence``" (Hanson and Beard,
NASA/TP-2010-216447). With ``s`` of ``n`` cases meeting it, the one-sided Clopper-Pearson bounds on
the success probability are the beta quantiles ``B(1 - c; s, n - s + 1)`` and ``B(c; s + 1, n - s)``.
"""

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.special import bdtrik, betaincc, betaincinv  # not scipy.stats: a second to import

COLUMNS = (
    "name",
    "variable",
    "bound",
    "threshold",
    "probability",
    "confidence",
    "n",
    "n_violations",
    "p_hat",
    "p_lower",
    "p_upper",
    "verdict",
    "n_needed",
    "tolerance_bound",
)
STOPPING_COLUMNS = ("look", "n_at_look", "confidence_at_look")  # stopping.rule=decided: where it stopped
_KEYS = ("name", "variable", "max", "min", "probability", "confidence")


@dataclass(frozen=True)
class Requirement:
    name: str
    variable: str
    bound: str  # "max": variable <= threshold; "min": variable >= threshold
    threshold: float
    probability: float
    confidence: float

    @classmethod
    def of(cls, entry, field="requirement", variables=None) -> "Requirement":
        """From a ``Requirement`` or a mapping ``{name, variable, max or min, probability, confidence}``;
        a bad entry raises ``ValueError`` naming ``field`` and the rule."""
        if isinstance(entry, Requirement):
            entry = {
                "name": entry.name,
                "variable": entry.variable,
                entry.bound: entry.threshold,
                "probability": entry.probability,
                "confidence": entry.confidence,
            }
        if not isinstance(entry, Mapping):
            raise ValueError(f"{field}: must be a mapping with keys {_KEYS}, got {entry!r}")
        unknown = sorted(set(entry) - set(_KEYS))
        if unknown:
            raise ValueError(f"{field}: unknown keys {unknown}; allowed {_KEYS}")
        for key in ("name", "variable", "probability", "confidence"):
            if entry.get(key) is None:
                raise ValueError(f"{field}.{key}: is required")
        given = [k for k in ("max", "min") if entry.get(k) is not None]
        if len(given) != 1:
            raise ValueError(f"{field}: needs exactly one of 'max' or 'min', got {given or 'neither'}")
        if variables is not None and entry["variable"] not in variables:
            raise ValueError(
                f"{field}.variable: unknown variable {entry['variable']!r}; expected one of {tuple(variables)}"
            )
        threshold = float(entry[given[0]])
        if not np.isfinite(threshold):
            raise ValueError(f"{field}.{given[0]}: must be finite, got {threshold}")
        for key in ("probability", "confidence"):
            if not 0.0 < float(entry[key]) < 1.0:
                raise ValueError(f"{field}.{key}: must be in (0, 1), got {entry[key]}")
        return cls(
            str(entry["name"]),
            str(entry["variable"]),
            given[0],
            threshold,
            float(entry["probability"]),
            float(entry["confidence"]),
        )


def parse_requirements(entries, field="requirements.entries", variables=None) -> tuple[Requirement, ...]:
    """Validated requirements from config entries; names must be unique."""
    out = tuple(Requirement.of(e, f"{field}[{i}]", variables) for i, e in enumerate(entries or ()))
    names = [r.name for r in out]
    for i, name in enumerate(names):
        if name in names[:i]:
            raise ValueError(f"{field}[{i}].name: {name!r} is used twice")
    return out


def clopper_pearson(successes, n, confidence) -> tuple[float, float]:
    """One-sided Clopper-Pearson bounds ``(lower, upper)`` on a binomial probability, each holding
    with probability ``confidence``. Accepts a non-integer ``successes`` (the beta form)."""
    failures = n - successes
    lower = betaincinv(successes, failures + 1, 1 - confidence) if successes > 0 else 0.0
    upper = betaincinv(successes + 1, failures, confidence) if failures > 0 else 1.0
    return float(lower), float(upper)


def _verdict(lower, upper, probability):
    return "pass" if lower >= probability else "fail" if upper < probability else "undecided"


def judge(successes, n, probability, confidence) -> str:
    """``pass``, ``fail`` or ``undecided`` from the one-sided Clopper-Pearson bounds at ``confidence``."""
    return _verdict(*clopper_pearson(successes, n, confidence), probability)


def cases_needed(n_violations, n, probability, confidence, limit=10**12) -> int | None:
    """The smallest number of cases that decides the requirement (pass or fail) if violations keep
    occurring at the observed rate ``n_violations / n``; ``None`` if no number does (the rate equals
    ``probability``). With no violations this is the smallest m with ``probability**m <= 1 - c``."""
    rate = 1.0 - n_violations / n

    def decided(m):
        return judge(rate * m, m, probability, confidence) != "undecided"

    if rate == probability:
        return None
    hi = 1
    while not decided(hi):
        if hi > limit:
            return None
        hi *= 2
    lo = hi // 2  # not decided (or 0)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if decided(mid) else (mid, hi)
    return hi


def order_statistic_index(n, probability, confidence) -> int | None:
    """The smallest k (1-based) such that the k-th smallest of n cases is at least the
    ``probability`` quantile with probability ``confidence``: P(Binomial(n, p) <= k - 1) >= c.
    ``None`` when even the largest case is not enough (n too small)."""
    cdf = lambda k: betaincc(k + 1, n - k, probability) if k < n else 1.0  # P(Binomial(n, p) <= k)
    j = int(np.clip(np.nan_to_num(np.ceil(bdtrik(confidence, n, probability))), 0, n))  # cdf's inverse, up to rounding
    while j > 0 and cdf(j - 1) >= confidence:
        j -= 1
    while j < n and cdf(j) < confidence:
        j += 1
    return j + 1 if j < n and cdf(j) >= confidence else None


def tolerance_bound(values, probability, confidence, bound="max") -> float:
    """A value that bounds ``values`` from above (``max``) or below (``min``) in ``probability`` of
    cases with ``confidence``: a distribution-free order statistic; NaN when there are too few cases.
    Non-finite values count against the bound."""
    x = np.asarray(values, dtype=np.float64)
    if bound not in ("max", "min"):
        raise ValueError(f"bound: must be 'max' or 'min', got {bound!r}")
    x = np.where(np.isfinite(x), x, np.inf if bound == "max" else -np.inf)
    k = order_statistic_index(len(x), probability, confidence)
    if k is None:
        return float("nan")
    i = k - 1 if bound == "max" else len(x) - k
    return float(np.partition(x, i)[i])  # selection, not a sort of every case


def verdict(requirement, n: int, n_violations: int, bound: float) -> dict:
    """One row of ``requirements.parquet`` (columns ``COLUMNS``) from the counts and the tolerance bound."""
    req = Requirement.of(requirement)
    if n == 0:
        raise ValueError(f"{req.name}: no values to verify")
    successes = n - n_violations
    lower, upper = clopper_pearson(successes, n, req.confidence)
    needed = cases_needed(n_violations, n, req.probability, req.confidence)
    return {
        "name": req.name,
        "variable": req.variable,
        "bound": req.bound,
        "threshold": req.threshold,
        "probability": req.probability,
        "confidence": req.confidence,
        "n": n,
        "n_violations": n_violations,
        "p_hat": successes / n,
        "p_lower": lower,
        "p_upper": upper,
        "verdict": _verdict(lower, upper, req.probability),
        "n_needed": pd.NA if needed is None else needed,
        "tolerance_bound": bound,
    }


def violations(values, requirement: Requirement) -> int:
    """How many of ``values`` break the requirement (NaN breaks it)."""
    x = np.asarray(values, dtype=np.float64)
    met = x <= requirement.threshold if requirement.bound == "max" else x >= requirement.threshold
    return int(len(x) - met.sum())


def verify(values, requirement) -> dict:
    """One row of ``requirements.parquet`` for the values of its variable."""
    req = Requirement.of(requirement)
    x = np.asarray(values, dtype=np.float64)
    bound = tolerance_bound(x, req.probability, req.confidence, req.bound) if len(x) else float("nan")
    return verdict(req, len(x), violations(x, req), bound)


def requirements_table(rows, columns=COLUMNS) -> pd.DataFrame:
    """The rows as ``requirements.parquet``; ``columns``: a decided run's add ``STOPPING_COLUMNS``."""
    frame = pd.DataFrame(list(rows), columns=list(columns))
    ints = {name: "int64" for name in ("n", "n_violations", "look", "n_at_look") if name in frame}
    return frame.astype({**ints, "n_needed": "Int64"})


def verify_all(column, requirements) -> pd.DataFrame:
    """``requirements.parquet``: one row per requirement; ``column(name)`` gives a variable's values."""
    return requirements_table(verify(column(r.variable), r) for r in map(Requirement.of, requirements))

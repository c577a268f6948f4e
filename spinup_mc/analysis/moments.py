"""Streaming statistics: moments and co-moments merged chunk by chunk, then summaries.

Memory is O(columns^2), whatever the number of cases; percentiles need one column at a time.
"""

import functools
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

PERCENTILES = (0.135, 2.5, 50.0, 97.5, 99.865)  # 3-sigma and 2-sigma two-sided bounds, median


def _halved(extreme, x: np.ndarray) -> np.ndarray:
    """``extreme.reduce(x, axis=0)`` (``np.minimum`` or ``np.maximum``: exact, NaN kept) by halving the
    rows: whole-row operations that vectorise, where a reduction down the columns takes 1.8 ns a value."""
    while len(x) > 32:
        h = len(x) // 2
        y = extreme(x[:h], x[h : 2 * h])
        if len(x) % 2:
            y[0] = extreme(y[0], x[-1])
        x = y
    return extreme.reduce(x, axis=0)


@functools.cache
def _symmetric(k: int) -> np.ndarray:
    """``(k, k)``: where each co-moment sits in ``pack``'s upper triangle (its own or its mirror's): a
    stored run's fold unpacks one block at a time, 24,414 of them at 10^8 cases, and building the
    triangle's indices each time took 40 % of the fold."""
    index = np.zeros((k, k), dtype=np.intp)
    index[np.triu_indices(k)] = np.arange(k * (k + 1) // 2)
    return np.maximum(index, index.T)


@dataclass
class Moments:
    """Count, mean, co-moment matrix, min and max of a fixed set of columns (Chan et al. merge)."""

    names: tuple[str, ...]
    n: int = 0
    mean: np.ndarray = field(default=None)
    comoment: np.ndarray = field(default=None)
    low: np.ndarray = field(default=None)
    high: np.ndarray = field(default=None)

    def __post_init__(self):
        k = len(self.names)
        self.mean = np.zeros(k)
        self.comoment = np.zeros((k, k))
        self.low = np.full(k, np.inf)
        self.high = np.full(k, -np.inf)

    @classmethod
    def of(cls, names, x: np.ndarray) -> "Moments":
        """The moments of the rows ``x`` (cases x ``names``)."""
        out = cls(tuple(names))
        x = np.ascontiguousarray(x, dtype=np.float64)  # one memory layout: one summation order, the same bits
        if len(x):
            out.n = len(x)
            out.mean = x.mean(axis=0)
            dev = x - out.mean
            out.comoment = dev.T @ dev
            out.low, out.high = _halved(np.minimum, x), _halved(np.maximum, x)
        return out

    def merge(self, other: "Moments") -> None:
        """Add the cases of ``other`` (Chan et al.); merged in a fixed order, the bits are fixed too."""
        if other.n == 0:
            return
        m, total = other.n, self.n + other.n
        delta = other.mean - self.mean
        self.comoment = self.comoment + other.comoment + np.outer(delta, delta) * (self.n * m / total)
        self.mean = self.mean + delta * (m / total)
        self.n = total
        self.low = np.minimum(self.low, other.low)
        self.high = np.maximum(self.high, other.high)

    def update(self, frame: pd.DataFrame) -> None:
        self.merge(Moments.of(self.names, frame[list(self.names)].to_numpy(dtype=np.float64)))

    def pack(self) -> np.ndarray:
        """One flat array: mean, the co-moments' upper triangle, min, max (``unpack`` inverts it)."""
        return np.concatenate([self.mean, self.comoment[np.triu_indices(len(self.names))], self.low, self.high])

    @classmethod
    def unpack(cls, names, n: int, packed: np.ndarray) -> "Moments":
        k = len(names)
        out = cls(tuple(names))
        out.n, out.mean = n, packed[:k].copy()
        out.comoment = packed[k + _symmetric(k)]
        out.low, out.high = packed[-2 * k : -k].copy(), packed[-k:].copy()
        return out

    def covariance(self) -> np.ndarray:
        return self.comoment / max(self.n - 1, 1)


def exact_percentiles(values) -> tuple[np.ndarray, str, float]:
    return np.percentile(values, PERCENTILES), "exact", float("nan")


def summary(moments: Moments, percentiles) -> pd.DataFrame:
    """One row per variable; ``percentiles(name)`` gives ``(values at PERCENTILES, "exact" or
    "sketch", relative accuracy)`` (``exact_percentiles`` of all the values, or a quantile sketch's).

    ``three_sigma`` is mean + 3 std; ``se_std`` assumes near-normal data: std / sqrt(2 (n - 1)).
    """
    var = np.diag(moments.covariance())
    std = np.sqrt(var)
    n = moments.n
    rows = []
    for i, name in enumerate(moments.names):
        pct, kind, accuracy = percentiles(name)
        rows.append(
            {
                "variable": name,
                "n": n,
                "mean": moments.mean[i],
                "std": std[i],
                "var": var[i],
                "min": moments.low[i],
                "max": moments.high[i],
                **{f"p{p:g}": v for p, v in zip(PERCENTILES, pct)},
                "quantiles": kind,
                "quantile_accuracy": accuracy,
                "three_sigma": moments.mean[i] + 3 * std[i],
                "se_mean": std[i] / np.sqrt(n),
                "se_std": std[i] / np.sqrt(2 * max(n - 1, 1)),
            }
        )
    return pd.DataFrame(rows)


def covariance_table(moments: Moments, names) -> pd.DataFrame:
    """Long table ``variable_1, variable_2, covariance, correlation`` over ``names``."""
    idx = [moments.names.index(n) for n in names]
    cov = moments.covariance()[np.ix_(idx, idx)]
    std = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    rows = [
        {"variable_1": a, "variable_2": b, "covariance": cov[i, j], "correlation": corr[i, j]}
        for i, a in enumerate(names)
        for j, b in enumerate(names)
    ]
    return pd.DataFrame(rows)


def sensitivity_table(moments: Moments, inputs, outputs) -> pd.DataFrame:
    """Per output and dispersed input: Pearson correlation and standardised regression coefficient
    (SRC: the linear regression of the output on all dispersed inputs, in units of their stds),
    with the regression's R^2 per output."""
    cov = moments.covariance()
    ix = [moments.names.index(n) for n in inputs]
    rows = []
    for out in outputs:
        j = moments.names.index(out)
        sxx, sxy, syy = cov[np.ix_(ix, ix)], cov[ix, j], cov[j, j]
        sx = np.sqrt(np.diag(sxx))
        beta = np.linalg.lstsq(sxx, sxy, rcond=None)[0]
        r2 = float(sxy @ beta / syy) if syy > 0 else np.nan
        for k, name in enumerate(inputs):
            ok = syy > 0 and sx[k] > 0
            rows.append(
                {
                    "output": out,
                    "input": name,
                    "correlation": sxy[k] / (sx[k] * np.sqrt(syy)) if ok else np.nan,
                    "src": beta[k] * sx[k] / np.sqrt(syy) if ok else np.nan,
                    "r2": r2,
                }
            )
    return pd.DataFrame(rows)

"""The quantile sketch against NumPy's exact percentiles and order statistics; the fast order-statistic index."""

import numpy as np
import pytest
import scipy.stats

from spinup_mc.analysis import quantiles as q
from spinup_mc.analysis.requirements import Requirement, order_statistic_index, tolerance_bound
from spinup_mc.montecarlo.aggregation import sketch_bound

PCT = [0.135, 2.5, 50.0, 97.5, 99.865]


def _samples():
    rng = np.random.default_rng(11)
    return {
        "normal": rng.normal(3e-3, 1e-3, 20001),
        "around zero": rng.normal(0.0, 1e-3, 20000),
        "lognormal": rng.lognormal(-9.0, 2.0, 5000),
        "negative": -rng.exponential(1.0, 7777),
        "with zeros": np.concatenate([np.zeros(500), rng.uniform(-1, 1, 4500)]),
        "tiny and huge": np.concatenate([rng.normal(0, 1e-300, 100), rng.normal(0, 1e300, 100), [5e-324]]),
    }


@pytest.mark.parametrize("accuracy", [1e-3, 1e-2, 1e-6])
def test_every_value_is_in_its_bin_and_within_the_accuracy_of_its_representative(accuracy):
    n = q.bins_per_octave(accuracy)
    assert 1 / (2 * n + 1) <= accuracy < 1 / n  # the smallest power of two that meets it
    for name, x in _samples().items():
        k = q.keys(x, n)
        low, high = q.edges(k, n)
        assert np.all((low <= x) & (x <= high)), name
        r = q.representative(k, n)
        nonzero = x != 0
        assert np.all(np.abs(r[nonzero] - x[nonzero]) <= accuracy * np.abs(x[nonzero])), name
        order = np.argsort(x, kind="stable")
        assert np.all(np.diff(k[order]) >= 0), name  # keys sort as the values do


def _definition_keys(x, n):
    """The module docstring's key, from ``frexp`` (the sketch computes it from the bit pattern)."""
    m, e = np.frexp(x)
    with np.errstate(invalid="ignore"):
        k = e.astype(np.int64) * n + 1100 * n + 1 + np.floor((np.abs(m) - 0.5) * 2 * n).astype(np.int64)
    k = np.where(m < 0, -k, k)
    k = np.where(np.isinf(x), np.sign(x) * (2 * 1100 + 1) * n, np.where(x == 0, 0, k)).astype(np.int64)
    return np.where(np.isnan(x), np.iinfo(np.int64).max, k)


@pytest.mark.parametrize("n", [1, 2, 64, 1024, 2**20])
def test_the_keys_and_counts_are_the_definitions(n):
    """Keys from the bit pattern equal the frexp definition's on every kind of float64 (normal across
    the whole range, subnormal, signed zeros, infinities, NaN), and a sketch's counts are those keys'."""
    rng = np.random.default_rng(5)
    wide = rng.normal(0, 1, 5000) * 10.0 ** rng.integers(-300, 300, 5000)
    odd = [0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, -5e-324, 2.2250738585072014e-308, 1e-310, -3e-320]
    x = np.concatenate([wide, odd, [np.finfo(float).max, -np.finfo(float).max, np.finfo(float).tiny]])
    assert np.array_equal(q.keys(x, n), _definition_keys(x, n))
    special = x if n <= 64 else np.array(odd[:5] + [1.5, -2.5])  # (fine bins over the whole range: GBs)
    for values in [rng.normal(0, 1e-3, 3000), np.abs(rng.normal(2, 1, 100)), special]:
        sketch = q.QuantileSketch(n)
        sketch.add(values)
        k, c = np.unique(_definition_keys(values, n), return_counts=True)
        got_k, got_c = sketch.counts()
        assert np.array_equal(got_k, k) and np.array_equal(got_c, c)


def test_percentiles_are_within_the_accuracy_of_numpys():
    for name, x in _samples().items():
        sketch = q.QuantileSketch.of(x, 1e-3)
        got, exact = sketch.percentiles(PCT), np.percentile(x, PCT)
        # each neighbouring order statistic is within 1e-3 relative; so is their interpolation (same signs)
        ordered = np.sort(x)
        r = np.asarray(PCT) / 100 * (len(x) - 1)
        scale = np.maximum(np.abs(ordered[np.floor(r).astype(int)]), np.abs(ordered[np.ceil(r).astype(int)]))
        assert np.all(np.abs(got - exact) <= 1e-3 * scale), name


def test_merging_is_exact_in_any_order_and_any_split():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.normal(0, 1, 30000), [np.nan, np.inf, -np.inf, 0.0, -0.0]])
    whole = q.QuantileSketch.of(x, 1e-3)
    pieces = np.array_split(rng.permutation(x), 13)
    merged = q.QuantileSketch(whole.n_per_octave)
    for i in rng.permutation(len(pieces)):
        part = q.QuantileSketch(whole.n_per_octave)
        part.add(pieces[i])
        merged.merge(part)
    for a, b in zip(whole.counts(), merged.counts()):
        np.testing.assert_array_equal(a, b)
    again = q.QuantileSketch.from_counts(whole.n_per_octave, *whole.counts())
    assert merged.n == len(x) and merged.n_nan == 1
    np.testing.assert_array_equal(again.counts()[1], whole.counts()[1])


@pytest.mark.parametrize("bound", ["max", "min"])
def test_sketch_tolerance_bound_is_the_conservative_end_of_the_exact_order_statistics_bin(bound):
    rng = np.random.default_rng(5)
    x = rng.gamma(2.0, 1e-3, 50000) * (1 if bound == "max" else -1)
    x[:3] = np.nan  # NaN counts against the bound
    req = Requirement("r", "h_angle", bound, 0.0, 0.999, 0.95)
    exact = tolerance_bound(x, req.probability, req.confidence, bound)
    got = sketch_bound(q.QuantileSketch.of(x, 1e-3), len(x), req)
    assert (got >= exact) if bound == "max" else (got <= exact)
    assert abs(got - exact) <= 2.1e-3 * abs(exact)  # one bin: twice the accuracy


def test_order_statistic_index_equals_the_first_cdf_crossing():
    for n in (1, 2, 10, 59, 60, 1000, 4321):
        for p, c in ((0.9, 0.9), (0.99, 0.95), (0.9973, 0.9), (0.5, 0.5), (0.999, 0.99)):
            cdf = scipy.stats.binom.cdf(np.arange(n), n, p)
            # where the cdf ties c up to rounding (p = c = 0.5, n odd: exactly 0.5), either side is right
            first = [np.flatnonzero(cdf >= c + s) for s in (-1e-12, 1e-12)]
            allowed = {int(h[0]) + 1 if h.size else None for h in first}
            assert order_statistic_index(n, p, c) in allowed, (n, p, c, allowed)
            assert len(allowed) == 1 or (p, c) == (0.5, 0.5)  # ties only where they must be

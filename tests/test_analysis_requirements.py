"""Requirement verification: Clopper-Pearson bounds, cases needed, order-statistic tolerance bounds."""

import numpy as np
import pandas as pd
import pytest
import scipy.stats

import spinup_mc as sm
from spinup_mc.analysis import requirements as rq

H_ANGLE = {"name": "pointing", "variable": "h_angle", "max": 6e-3, "probability": 0.9973, "confidence": 0.95}


@pytest.mark.parametrize("k, n, c", [(0, 50, 0.95), (3, 50, 0.9), (997, 1000, 0.95), (1000, 1000, 0.99), (17, 40, 0.8)])
def test_clopper_pearson_matches_scipy_exact_interval(k, n, c):
    lower, upper = rq.clopper_pearson(k, n, c)
    # a one-sided bound at c is one end of the two-sided exact interval at 2c - 1
    ci = scipy.stats.binomtest(k, n).proportion_ci(confidence_level=2 * c - 1, method="exact")
    assert np.isclose(lower, ci.low, rtol=1e-9, atol=1e-12) and np.isclose(upper, ci.high, rtol=1e-9, atol=1e-12)
    # and its defining property: the observed count is just at the 1 - c tail of the bound's binomial
    if 0 < k:
        assert np.isclose(scipy.stats.binom.sf(k - 1, n, lower), 1 - c, rtol=1e-7)
    if k < n:
        assert np.isclose(scipy.stats.binom.cdf(k, n, upper), 1 - c, rtol=1e-7)


def test_clopper_pearson_coverage_by_simulation():
    rng = np.random.default_rng(1)
    p, n, c = 0.97, 200, 0.9
    k = rng.binomial(n, p, size=4000)
    bounds = np.array([rq.clopper_pearson(int(x), n, c) for x in k])
    assert np.mean(bounds[:, 0] <= p) >= c - 0.015 and np.mean(bounds[:, 1] >= p) >= c - 0.015


def test_1109_cases_with_no_violation_for_three_sigma_at_95_percent():
    assert rq.cases_needed(0, 10, 0.9973, 0.95) == 1109
    for p, c in [(0.9973, 0.95), (0.99, 0.9), (0.999, 0.99), (0.9, 0.5)]:
        smallest = next(m for m in range(1, 10**6) if p**m <= 1 - c)
        assert rq.cases_needed(0, 123, p, c) == smallest
    # 1109 clean cases pass, 1108 do not
    assert sm.analysis.verify(np.zeros(1109), H_ANGLE)["verdict"] == "pass"
    assert sm.analysis.verify(np.zeros(1108), H_ANGLE)["verdict"] == "undecided"


@pytest.mark.parametrize("k, n", [(7, 10000), (40, 10000), (2, 100)])
def test_cases_needed_decides_at_the_observed_rate_and_not_one_case_earlier(k, n):
    p, c = 0.9973, 0.95
    m = rq.cases_needed(k, n, p, c)
    rate = 1 - k / n

    def verdict(cases):
        s = rate * cases  # beta form of the Clopper-Pearson bounds
        lower = scipy.stats.beta.ppf(1 - c, s, cases - s + 1)
        upper = scipy.stats.beta.ppf(c, s + 1, cases - s)
        return "pass" if lower >= p else "fail" if upper < p else "undecided"

    assert verdict(m) != "undecided" and verdict(m - 1) == "undecided"
    assert verdict(m) == ("pass" if rate > p else "fail")
    assert rq.cases_needed(27, 10000, p, c) is None  # observed rate = required probability: never decided


def test_order_statistic_index_is_the_smallest_with_enough_coverage():
    for n, p, c in [(1109, 0.9973, 0.95), (5000, 0.9973, 0.95), (300, 0.9, 0.9), (59, 0.95, 0.95)]:
        k = rq.order_statistic_index(n, p, c)
        # P(X_(k) >= x_p) = P(fewer than k of n below x_p), from the binomial pmf summed directly
        pmf = scipy.stats.binom.pmf(np.arange(n + 1), n, p)
        assert pmf[:k].sum() >= c and pmf[: k - 1].sum() < c
    assert rq.order_statistic_index(1109, 0.9973, 0.95) == 1109  # the largest of 1109 cases
    assert rq.order_statistic_index(1108, 0.9973, 0.95) is None
    assert np.isnan(sm.analysis.tolerance_bound(np.arange(1108.0), 0.9973, 0.95))
    assert sm.analysis.tolerance_bound(np.arange(1109.0), 0.9973, 0.95) == 1108.0


@pytest.mark.parametrize("bound", ["max", "min"])
def test_tolerance_bound_coverage_by_simulation(bound):
    rng = np.random.default_rng(7)
    n, p, c, trials = 300, 0.9, 0.9, 6000
    x = rng.standard_normal((trials, n))
    q = scipy.stats.norm.ppf(p if bound == "max" else 1 - p)
    b = np.array([sm.analysis.tolerance_bound(row, p, c, bound) for row in x])
    covered = np.mean(b >= q) if bound == "max" else np.mean(b <= q)
    k = rq.order_statistic_index(n, p, c)
    exact = scipy.stats.binom.cdf(k - 1, n, p)  # the coverage of the k-th order statistic
    se = np.sqrt(exact * (1 - exact) / trials)
    assert covered >= c - 3 * se and abs(covered - exact) < 4 * se
    # one order statistic less would not cover: k is the smallest
    assert scipy.stats.binom.cdf(k - 2, n, p) < c


def test_verdicts_pass_fail_undecided_and_columns():
    rng = np.random.default_rng(3)
    base = rng.uniform(0, 5e-3, 20000)
    passing = sm.analysis.verify(base, H_ANGLE)
    assert passing["verdict"] == "pass" and passing["n_violations"] == 0 and passing["p_hat"] == 1.0
    failing = sm.analysis.verify(np.where(np.arange(20000) % 100 == 0, 7e-3, base), H_ANGLE)  # 1 % violate
    assert failing["verdict"] == "fail" and failing["n_violations"] == 200 and failing["p_upper"] < 0.9973
    undecided = sm.analysis.verify(np.where(np.arange(20000) < 50, 7e-3, base), H_ANGLE)  # 0.25 %
    assert undecided["verdict"] == "undecided" and undecided["p_lower"] < 0.9973 <= undecided["p_upper"]
    low = sm.analysis.verify(
        np.full(5000, 1.05), {"name": "spin", "variable": "wz", "min": 1.0, "probability": 0.9973, "confidence": 0.95}
    )
    assert low["verdict"] == "pass" and low["bound"] == "min" and low["tolerance_bound"] == 1.05
    nan = sm.analysis.verify(np.array([np.nan] + [0.0] * 2000), H_ANGLE)
    assert nan["n_violations"] == 1  # a non-finite value does not meet the requirement
    table = sm.analysis.verify_all(lambda name: base, [H_ANGLE])
    assert list(table.columns) == list(rq.COLUMNS) and len(table) == 1
    pd.testing.assert_series_equal(
        table.iloc[0][["n_violations", "verdict"]],
        pd.Series({"n_violations": 0, "verdict": "pass"}, name=0),
        check_dtype=False,
    )


@pytest.mark.parametrize(
    "change, message",
    [
        ({"min": 1.0}, "needs exactly one of 'max' or 'min'"),
        ({"max": None}, "needs exactly one of 'max' or 'min', got neither"),
        ({"probability": 1.0}, r"\.probability: must be in \(0, 1\)"),
        ({"confidence": 0.0}, r"\.confidence: must be in \(0, 1\)"),
        ({"variable": "h_angel"}, r"\.variable: unknown variable 'h_angel'"),
        ({"sigma": 3}, r"unknown keys \['sigma'\]"),
    ],
)
def test_bad_requirement_entries_name_the_field(change, message):
    entry = {**H_ANGLE, **change}
    with pytest.raises(ValueError, match=message) as err:
        rq.parse_requirements([entry], variables=sm.OUTPUTS)
    assert str(err.value).startswith("requirements.entries[0]")
    with pytest.raises(ValueError, match=r"requirements.entries\[1\].name: 'pointing' is used twice"):
        rq.parse_requirements([H_ANGLE, H_ANGLE], variables=sm.OUTPUTS)

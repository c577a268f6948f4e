"""Streaming statistics against pandas/NumPy on the concatenated data, and known regressions."""

import numpy as np
import pandas as pd

from spinup_mc.analysis.moments import Moments, covariance_table, exact_percentiles, sensitivity_table, summary


def test_chunked_moments_equal_whole_sample():
    rng = np.random.default_rng(0)
    frame = pd.DataFrame(
        rng.normal(size=(1000, 3)) @ [[1, 0.5, 0], [0, 1, 0.2], [0, 0, 3]] + 5, columns=["a", "b", "c"]
    )
    m = Moments(("a", "b", "c"))
    for lo, hi in [(0, 7), (7, 300), (300, 301), (301, 999), (999, 1000)]:  # uneven chunks
        m.update(frame.iloc[lo:hi])
    np.testing.assert_allclose(m.mean, frame.mean(), rtol=1e-13)
    np.testing.assert_allclose(m.covariance(), frame.cov(), rtol=1e-12)
    table = summary(m, lambda name: exact_percentiles(frame[name].to_numpy())).set_index("variable")
    np.testing.assert_allclose(table["std"], frame.std(), rtol=1e-12)
    np.testing.assert_allclose(table["p50"], frame.median(), rtol=1e-12)
    np.testing.assert_allclose(table["min"], frame.min())
    cov = covariance_table(m, ["a", "c"]).set_index(["variable_1", "variable_2"])
    assert np.isclose(cov.loc[("a", "c"), "correlation"], frame.corr().loc["a", "c"], rtol=1e-12)


def test_standardised_regression_coefficients():
    rng = np.random.default_rng(1)
    a, b, c = rng.normal(size=(3, 20000))
    frame = pd.DataFrame({"a": a, "b": 2 * b, "c": c, "y": 3 * a - 2 * (2 * b) + 1e-6 * c})
    m = Moments(("a", "b", "c", "y"))
    m.update(frame)
    sens = sensitivity_table(m, ["a", "b", "c"], ["y"]).set_index("input")
    sy = np.sqrt(9 + 4 * 4 * 1)
    np.testing.assert_allclose(sens.loc["a", "src"], 3 * a.std(ddof=1) / frame.y.std(), rtol=1e-9)
    np.testing.assert_allclose(sens.loc["b", "src"], -2 * 2 * b.std(ddof=1) / frame.y.std(), rtol=1e-9)
    assert abs(sens.loc["c", "src"]) < 1e-5 and sens.loc["a", "r2"] > 1 - 1e-9
    assert abs(sens.loc["a", "src"] - 3 / sy) < 0.02


def test_worst_cases_of_many_chunks_are_a_sort_of_every_value():
    """The worst cases kept chunk by chunk (a chunk's candidates picked against the n-th kept value)
    are the first n of a sort of every value by (value, case id), NaN after every number; ties and
    NaN included."""
    from spinup_mc.montecarlo.statistics import Worst

    rng = np.random.default_rng(3)
    values = np.round(rng.normal(size=5000), 1)  # many ties
    values[rng.choice(5000, 40, replace=False)] = np.nan
    values[rng.choice(5000, 3, replace=False)] = np.inf
    ids = rng.permutation(5000).astype(np.int64)
    worst = Worst(25)
    for lo in range(0, 5000, 313):
        part = slice(lo, lo + 313)
        for side in ("max", "min"):
            worst.update("x", side, values[part], ids[part], np.full(len(ids[part]), lo, np.int64))
    frame = pd.DataFrame({"value": values, "case_id": ids})
    for side, key in (("max", -values), ("min", values)):
        order = frame.assign(key=np.where(np.isnan(values), np.inf, key)).sort_values(["key", "case_id"])
        kept_values, kept_ids, _ = worst.entries[("x", side)]
        np.testing.assert_array_equal(kept_ids, order.case_id.to_numpy()[:25])
        np.testing.assert_array_equal(kept_values, order.value.to_numpy()[:25])


def test_extremes_by_halving_are_numpy_reductions_with_nan_kept():
    from spinup_mc.analysis.moments import _halved

    rng = np.random.default_rng(4)
    for n in (1, 2, 33, 65, 1000, 4095, 4096):
        x = rng.normal(size=(n, 5))
        x[rng.integers(0, n), 2] = np.nan
        np.testing.assert_array_equal(_halved(np.minimum, x), x.min(axis=0))
        np.testing.assert_array_equal(_halved(np.maximum, x), x.max(axis=0))


def test_unpack_inverts_pack_bit_for_bit():
    """A block's moments as stored (``pack``: the co-moments' upper triangle) come back with every entry's
    bits, the lower triangle the mirror of the upper, at any number of variables."""
    rng = np.random.default_rng(5)
    for k in (1, 2, 3, 21):
        names = tuple(f"v{i}" for i in range(k))
        m = Moments.of(names, rng.normal(size=(50, k)) * rng.uniform(0.1, 10.0, k))
        back = Moments.unpack(names, m.n, m.pack())
        assert back.n == m.n
        for field in ("mean", "low", "high"):
            assert getattr(back, field).tobytes() == getattr(m, field).tobytes(), (k, field)
        mirrored = np.triu(m.comoment) + np.triu(m.comoment, 1).T
        assert back.comoment.tobytes() == mirrored.tobytes(), k

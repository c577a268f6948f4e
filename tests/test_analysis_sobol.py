"""Sobol indices: exact linear model, Ishigami, determinism, Galileo against the linear budget, and the
vectorised sampler and estimator against SALib's (the independent reference)."""

import numpy as np
import pandas as pd
import pytest

from spinup_mc.analysis import budget, linear, sobol, sobol_estimators
from spinup_mc.dispersions import sampling
from spinup_mc.dispersions.sampling import CorrelatedGroup, Dispersion, Plan


def _plan(nominal, dispersions, groups=()):
    return Plan(tuple(nominal.items()), tuple(dispersions), tuple(groups), "components", None)


def test_linear_model_indices_are_exact_including_a_correlated_group():
    corr = np.array([[1.0, 0.6], [0.6, 1.0]])
    scales = np.array([0.5, 2.0])
    root = np.linalg.cholesky(corr) * scales[:, None]
    plan = _plan(
        {"a": 1.0, "b": -2.0, "c": 0.0, "d": 0.0, "e": 3.0},
        [
            Dispersion("a", "normal", 1.0),
            Dispersion("b", "truncnormal", 0.5, -2.0, 2.0),
            Dispersion("c", "uniform", 1.5),
        ],
        [CorrelatedGroup(("d", "e"), tuple(map(tuple, root)))],
    )
    coef = {"a": 1.0, "b": 2.0, "c": 3.0, "d": 1.0, "e": -1.5}
    model = lambda v: {"y": sum(coef[k] * v[k] for k in coef)}  # noqa: E731
    table, info = sobol.sobol_indices(plan, model, 4096, seed=3)
    assert info["cases"] == 4096 * (4 + 2)
    names, sigma = linear.input_covariance(plan)
    g = np.array([coef[n] for n in names])
    parts = {
        s.name: float(
            np.array([coef[v] for v in s.variables]) @ s.covariance @ np.array([coef[v] for v in s.variables])
        )
        for s in linear.sources(plan)
    }
    exact = pd.Series(parts) / (g @ sigma @ g)
    got = table.set_index("source")
    assert list(got.index) == ["a", "b", "c", "d,e"]
    np.testing.assert_allclose(got.S1[exact.index], exact, atol=0.02)
    np.testing.assert_allclose(got.ST[exact.index], exact, atol=0.02)


def test_ishigami_against_published_indices():
    plan = _plan({"x1": 0.0, "x2": 0.0, "x3": 0.0}, [Dispersion(f"x{i}", "uniform", np.pi) for i in (1, 2, 3)])

    def ishigami(v, a=7.0, b=0.1):
        return {"y": np.sin(v["x1"]) + a * np.sin(v["x2"]) ** 2 + b * v["x3"] ** 4 * np.sin(v["x1"])}

    table, _ = sobol.sobol_indices(plan, ishigami, 2**14, seed=0)
    got = table.set_index("source")
    np.testing.assert_allclose(got.S1, [0.3139, 0.4424, 0.0], atol=0.02)
    np.testing.assert_allclose(got.ST, [0.5576, 0.4424, 0.2437], atol=0.02)
    assert np.all(got.S1_conf > 0) and np.all(got.S1_conf < 0.05)


def test_deterministic_for_a_seed_and_the_seed_matters():
    plan = _plan({"x": 0.0, "y": 1.0}, [Dispersion("x", "normal", 1.0), Dispersion("y", "lognormal", 0.5)])
    model = lambda v: {"z": v["x"] * v["y"] + v["y"] ** 2}  # noqa: E731
    a, _ = sobol.sobol_indices(plan, model, 256, seed=0)  # seed 0 too (SALib leaves a falsy seed unseeded)
    b, _ = sobol.sobol_indices(plan, model, 256, seed=0)
    c, _ = sobol.sobol_indices(plan, model, 256, seed=6)
    pd.testing.assert_frame_equal(a, b)
    assert np.all(a.ST > 0.1) and not np.allclose(a.S1, c.S1)


def test_constant_output_gives_nan_indices_and_nan_outputs_are_an_error():
    plan = _plan({"x": 0.0}, [Dispersion("x", "normal", 1.0)])
    table, _ = sobol.sobol_indices(plan, lambda v: {"c": np.zeros_like(v["x"])}, 64, seed=0)
    assert table[["S1", "ST"]].isna().all().all()
    with pytest.raises(ValueError, match="analysis.sobol: output 'y' is not finite"), np.errstate(invalid="ignore"):
        sobol.sobol_indices(plan, lambda v: {"y": np.log(v["x"])}, 64, seed=0)


def test_unit_cube_maps_through_the_inverse_cdfs():
    plan = _plan(
        {"n": 1.0, "u": 0.0, "l": 2.0, "t": 0.0},
        [
            Dispersion("n", "normal", 0.1),
            Dispersion("u", "uniform", 2.0),
            Dispersion("l", "lognormal", 0.3),
            Dispersion("t", "truncnormal", 1.0, -1.0, 0.5),
        ],
    )
    u = np.array([[0.5, 0.5, 0.5, 0.5], [0.975, 0.0, 0.975, 1.0]])
    v = sobol.unit_to_values(plan, u)
    np.testing.assert_allclose([v["n"][0], v["u"][0], v["l"][0]], [1.0, 0.0, 2.0], atol=1e-14)
    np.testing.assert_allclose(v["n"][1], 1.0 + 0.1 * 1.959963984540054, rtol=1e-12)
    np.testing.assert_allclose(v["u"][1], -2.0, atol=1e-10)
    np.testing.assert_allclose(v["l"][1], 2.0 * np.exp(0.3 * 1.959963984540054), rtol=1e-12)
    np.testing.assert_allclose(v["t"][1], 0.5, atol=1e-9)


def test_galileo_first_order_indices_match_the_linear_fractions_where_it_holds():
    spacecraft = {
        "name": "galileo",
        "Ix": 2985.0,
        "Iy": 2729.0,
        "Iz": 4183.0,
        "Mx": -1.253,
        "My": -1.494,
        "Mz": 13.5,
        "wx0": 0.0,
        "wy0": 0.0,
        "wz0": 0.33,
    }
    plan = sampling.make_plan(
        spacecraft,
        {"kind": "final_spin", "wz_final": 1.047},
        {
            "dispersions": {
                "Mx": {"dist": "normal", "scale": 0.2},
                "My": {"dist": "normal", "scale": 0.2},
                "Mz": {"dist": "normal", "scale": 0.02, "relative": True},
                "wx0": {"dist": "normal", "scale": 1e-3},
                "wy0": {"dist": "normal", "scale": 1e-3},
            },
            "correlated": [
                {
                    "names": ["Ix", "Iy", "Iz"],
                    "scale": [0.01] * 3,
                    "relative": True,
                    "correlation": [[1, 0.5, 0.5], [0.5, 1, 0.5], [0.5, 0.5, 1]],
                }
            ],
        },
    )
    # hy, wz, phi_z: outputs whose linear std is within 1-2 % of Monte Carlo. Not hx: its linear std is
    # 6 % high because Mz spreads the spin phase of the body-fixed torque's residual by ~1.6 rad, so
    # its linear Mz fraction (0.08) is twice the first-order index.
    outputs = ("hy", "wz", "phi_z")
    model = sobol.kernel_model(plan, checkpoints=1, chunk_size=8192, outputs=outputs)
    table, info = sobol.sobol_indices(plan, model, 1024, seed=0)
    assert info["cases"] == 1024 * 8
    lin = linear.plan_linear_covariance(plan, outputs=outputs)
    fractions = budget.linear_budget(lin.jacobian, linear.sources(plan)).set_index(["variable", "source"])
    got = table.set_index(["variable", "source"])
    dominant = fractions[fractions.variance_fraction > 0.05].index
    assert len(dominant) >= 5  # hy: wy0; wz and phi_z: Mz and the inertias
    np.testing.assert_allclose(got.loc[dominant, "S1"], fractions.loc[dominant, "variance_fraction"], atol=0.05)


def test_sobol_budget_shows_no_negative_share_and_marks_unresolved_ones():
    sob = pd.DataFrame(
        {
            "variable": ["y", "y", "y"],
            "source": ["a", "b", "c"],
            "S1": [0.6, -0.02, 0.01],
            "S1_conf": [0.03, 0.03, 0.02],
            "ST": [0.7, 0.01, 0.02],
            "ST_conf": [0.03, 0.03, 0.02],
        }
    )
    rows = budget.sobol_budget(sob, pd.Series({"y": 4.0})).set_index("source")
    assert rows.loc["b", "variance_fraction"] == 0.0 and rows.loc["b", "std_contribution"] == 0.0
    assert rows.loc["a", "std_contribution"] == np.sqrt(0.6 * 4.0)
    assert list(rows["significant"]) == [True, False, False, True]  # c: 0.01 +- 0.02 contains zero
    assert rows.loc["interactions", "variance_fraction"] == pytest.approx(1.0 - 0.6 - 0.01)


def _salib_problem(groups):
    names = [f"x{i}" for i in range(len(groups))]
    return {"num_vars": len(names), "names": names, "bounds": [[0.0, 1.0]] * len(names), "groups": groups}


@pytest.mark.parametrize("groups", [["a", "b", "c", "d"], ["a", "g", "b", "g", "h", "h", "h"]])
def test_sampler_and_estimator_equal_salibs(groups):
    from SALib.analyze import sobol as salib_analyze
    from SALib.sample import sobol as salib_sample

    prob = _salib_problem(groups)
    u = sobol_estimators.sample(groups, 128, seed=5)
    assert u.tobytes() == salib_sample.sample(prob, 128, calc_second_order=False, scramble=True, seed=5).tobytes()
    w = np.arange(1.0, len(groups) + 1)
    y = np.stack([np.sin(u @ w), u[:, 0] * u[:, -1] + 0.1 * u[:, 1] ** 3], axis=1)
    n_src = len(dict.fromkeys(groups))
    got = sobol_estimators.first_total(y, n_src, num_resamples=50, conf_level=0.9, seed=11)
    other = sobol_estimators.first_total(y, n_src, num_resamples=50, conf_level=0.9, seed=12)
    for k in range(y.shape[1]):
        ref = salib_analyze.analyze(prob, y[:, k], calc_second_order=False, num_resamples=50, conf_level=0.9, seed=11)
        for key in ("S1", "S1_conf", "ST", "ST_conf"):
            assert got[key].shape == (n_src, 2)
            np.testing.assert_allclose(got[key][:, k], ref[key], rtol=1e-12, atol=1e-15)
        for key in ("S1_conf", "ST_conf"):  # the comparison can fail: another seed's intervals differ
            assert not np.allclose(other[key][:, k], ref[key], rtol=1e-3)


def test_a_lone_correlated_group_is_one_source():
    # SALib's sampler ignores a single group and cross-samples its factors one by one, which its
    # estimator then misreads (an error, or S1 ~ 0.1 here); the vectorised sampler keeps the group
    names = ("p", "q", "r", "s")
    plan = _plan(dict.fromkeys(names, 1.0), [], [CorrelatedGroup(names, tuple(map(tuple, np.eye(4))))])
    table, info = sobol.sobol_indices(plan, lambda v: {"y": v["p"] + 2 * v["q"] - v["r"] + v["s"]}, 1024, seed=1)
    assert info["cases"] == 1024 * 3 and list(table.source) == ["p,q,r,s"]
    np.testing.assert_allclose(table[["S1", "ST"]].to_numpy(), 1.0, atol=0.05)


@pytest.mark.parametrize("n", [1, 64, 65, 200])
def test_the_bootstrap_sums_in_blocks_give_numpys_bits(n):
    """``_resampled_sum`` and ``_resampled_var`` gather ``ROWS`` draws at a time: the same bits as NumPy's
    mean and variance of every draw gathered at once, whole blocks or a part of one last."""
    rng = np.random.default_rng(n)
    t = rng.normal(size=(n, 7, 2)) * np.exp(rng.normal(size=(1, 7, 2)) * 5)
    r = rng.integers(n, size=(n, 9))
    buf, acc = np.empty((sobol_estimators.ROWS + 1, 9, 7, 2)), np.empty((9, 7, 2))
    assert sobol_estimators._resampled_sum(t, r, buf, acc).tobytes() == np.add.reduce(t[r], axis=0).tobytes()
    assert (sobol_estimators._resampled_sum(t, r, buf, acc) / n).tobytes() == np.mean(t[r], axis=0).tobytes()
    assert sobol_estimators._resampled_var(t, r, buf, acc).tobytes() == np.var(t[r], axis=0).tobytes()

"""Dispersions: moments of each distribution, correlation, determinism, bad specifications."""

import numpy as np
import pytest
from scipy import stats

from spinup_mc.dispersions import sampling
from spinup_mc.galileo import GALILEO

SPACECRAFT = {k: v for k, v in GALILEO.items() if k != "t_f"}
SPIN_UP = {"kind": "final_spin", "wz_final": 1.047}


def _plan(dispersions=None, correlated=None, spacecraft=None, maneuver=None):
    return sampling.make_plan(
        spacecraft or SPACECRAFT,
        maneuver or SPIN_UP,
        {"dispersions": dispersions or {}, "correlated": correlated or []},
    )


def test_distribution_moments():
    plan = _plan(
        {
            "Mx": {"dist": "normal", "scale": 0.2},
            "My": {"dist": "truncnormal", "scale": 0.3, "low": -1.0, "high": 2.0},
            "wx0": {"dist": "uniform", "scale": 0.01},
            "Mz": {"dist": "lognormal", "scale": 0.1},
            "wz0": {"dist": "normal", "scale": 0.01, "relative": True},
        }
    )
    s = sampling.sample(plan, seed=1, case_ids=np.arange(40000))
    n = np.sqrt(40000)
    assert abs(s["Mx"].mean() - GALILEO["Mx"]) < 4 * 0.2 / n
    assert abs(s["Mx"].std() - 0.2) < 4 * 0.2 / n
    tn = stats.truncnorm(-1.0, 2.0, loc=GALILEO["My"], scale=0.3)
    assert s["My"].min() >= GALILEO["My"] - 0.3 and s["My"].max() <= GALILEO["My"] + 0.6
    assert abs(s["My"].mean() - tn.mean()) < 4 * tn.std() / n
    assert stats.kstest(s["My"][:5000], tn.cdf).pvalue > 1e-3
    assert np.all(np.abs(s["wx0"]) <= 0.01) and abs(s["wx0"].std() - 0.01 / np.sqrt(3)) < 2e-4
    assert abs(np.median(s["Mz"]) / GALILEO["Mz"] - 1) < 3e-3
    assert abs(np.log(s["Mz"]).std() - 0.1) < 3e-3
    assert abs(s["wz0"].std() - 0.0033) < 1e-4
    assert np.all(s["Ix"] == GALILEO["Ix"])  # not dispersed


def test_correlated_group():
    corr = [[1.0, 0.8, -0.3], [0.8, 1.0, 0.0], [-0.3, 0.0, 1.0]]
    plan = _plan(
        correlated=[{"names": ["Ix", "Iy", "Iz"], "scale": [0.01, 0.02, 0.01], "relative": True, "correlation": corr}]
    )
    s = sampling.sample(plan, seed=2, case_ids=np.arange(40000))
    x = np.stack([s["Ix"], s["Iy"], s["Iz"]])
    np.testing.assert_allclose(np.corrcoef(x), corr, atol=0.02)
    np.testing.assert_allclose(x.std(axis=1), [29.85, 54.58, 41.83], rtol=0.02)


def test_misalignment_parametrisation():
    plan = _plan(
        {"theta": {"dist": "uniform", "scale": np.pi}}, spacecraft={**SPACECRAFT, "torque_model": "misalignment"}
    )
    s = sampling.sample(plan, seed=3, case_ids=np.arange(2000))
    np.testing.assert_allclose(np.hypot(s["Mx"], s["My"]), np.hypot(GALILEO["Mx"], GALILEO["My"]), rtol=1e-12)
    assert np.ptp(np.arctan2(s["My"], s["Mx"])) > 6.0


def test_spin_rate_cutoff_reaches_target():
    plan = _plan(
        {"Mz": {"dist": "normal", "scale": 0.05, "relative": True}}, maneuver={**SPIN_UP, "cutoff": "spin_rate"}
    )
    s = sampling.sample(plan, seed=4, case_ids=np.arange(100))
    np.testing.assert_allclose(s["wz0"] + s["Mz"] / s["Iz"] * s["t_f"], 1.047, rtol=1e-12)


def test_case_draw_depends_only_on_seed_and_id():
    plan = _plan({"Mx": {"dist": "normal", "scale": 0.2}, "Iz": {"dist": "uniform", "scale": 10.0}})
    full = sampling.sample(plan, seed=5, case_ids=np.arange(1000))
    part = sampling.sample(plan, seed=5, case_ids=np.arange(500, 700))
    one = sampling.sample(plan, seed=5, case_ids=[777])
    assert np.array_equal(full["Mx"][500:700], part["Mx"]) and full["Iz"][777] == one["Iz"][0]
    other = sampling.sample(plan, seed=6, case_ids=np.arange(1000))
    assert not np.any(other["Mx"] == full["Mx"])
    # dispersing another variable does not change this one's draws
    more = _plan({"Mx": {"dist": "normal", "scale": 0.2}, "My": {"dist": "normal", "scale": 0.2}})
    assert np.array_equal(sampling.sample(more, seed=5, case_ids=np.arange(1000))["Mx"], full["Mx"])


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"dispersions": {"Mx": {"dist": "normal", "scale": 0.0}}}, r"uncertainty.dispersions.Mx.scale: must be > 0"),
        ({"dispersions": {"Mx": {"dist": "normal", "scale": -1.0}}}, r"Mx.scale: must be > 0"),
        (
            {"dispersions": {"Mx": {"dist": "truncnormal", "scale": 1.0, "low": 2.0, "high": -2.0}}},
            r"Mx.low: truncation bounds must satisfy low < high",
        ),
        ({"dispersions": {"Mx": {"dist": "gaussian", "scale": 1.0}}}, r"Mx.dist: unknown distribution 'gaussian'"),
        ({"dispersions": {"Mx": {"dist": "lognormal", "scale": 0.1}}}, r"lognormal needs a nominal > 0"),
        ({"dispersions": {"Mt": {"dist": "normal", "scale": 0.1}}}, r"Mt: cannot be dispersed here"),
        (
            {
                "dispersions": {"Ix": {"dist": "normal", "scale": 1.0}},
                "correlated": [{"names": ["Ix", "Iy"], "scale": [1, 1], "correlation": [[1, 0], [0, 1]]}],
            },
            r"Ix: is dispersed twice",
        ),
        (
            {"correlated": [{"names": ["Ix", "Iy"], "scale": [1, 1], "correlation": [[1, 2], [2, 1]]}]},
            r"correlation: must be symmetric with unit diagonal",
        ),
        (
            {
                "correlated": [
                    {
                        "names": ["Ix", "Iy", "Iz"],
                        "scale": [1, 1, 1],
                        "correlation": [[1, 0.9, -0.9], [0.9, 1, 0.9], [-0.9, 0.9, 1]],
                    }
                ]
            },
            r"must be positive semi-definite",
        ),
    ],
)
def test_bad_uncertainty(spec, message):
    with pytest.raises(ValueError, match=message):
        sampling.make_plan(SPACECRAFT, SPIN_UP, spec)


def test_bad_nominal_and_maneuver():
    with pytest.raises(ValueError, match=r"spacecraft \(nominal\): Iz: triangle inequality"):
        sampling.make_plan({**SPACECRAFT, "Iz": 9000.0}, SPIN_UP, {})
    with pytest.raises(ValueError, match=r"maneuver.wz_final: 0.1 rad/s cannot be reached .* \(sign of Mz\)"):
        sampling.make_plan(SPACECRAFT, {"kind": "final_spin", "wz_final": 0.1}, {})
    with pytest.raises(ValueError, match=r"spacecraft \(nominal\): t_f: must be > 0"):
        sampling.make_plan(SPACECRAFT, {"kind": "duration", "duration": -5.0}, {})

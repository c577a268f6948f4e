"""Allocation of tolerances: against the exact answer of a linear model (an order statistic and the
Clopper-Pearson bound), and reproduced by the Monte Carlo job on common random numbers."""

import numpy as np
import pandas as pd
import pytest
import scipy.stats
from conftest import plan_and_run
from omegaconf import OmegaConf
from test_pipeline import _plain

from spinup_mc.analysis import allocation
from spinup_mc.analysis.requirements import Requirement
from spinup_mc.montecarlo.aggregation import aggregate_run
from spinup_mc.montecarlo.chunks import run_cases
from spinup_mc.settings import RunSettings, load_settings

SMALL = ("experiment=ci_smoke", "truth_check.n_cases=0", "analysis.linear=false", "analysis.sobol.n_base=0")


def _successes_needed(n, probability, confidence):
    """The fewest successes of n whose one-sided Clopper-Pearson lower bound reaches ``probability``."""
    s = np.arange(1, n + 1)
    lower = scipy.stats.beta.ppf(1 - confidence, s, n - s + 1)
    return int(s[np.argmax(lower >= probability)])


def test_linear_model_gives_the_order_statistic_answer():
    plan, _ = plan_and_run(
        _plain(
            "uncertainty=none",
            "+uncertainty.dispersions.Mx={dist:normal,scale:0.2}",
            "+uncertainty.dispersions.My={dist:normal,scale:0.1}",
        )
    )
    nominal = plan.nominal_dict
    # y = dMx / 0.2 + 2 dMy / 0.1 ~ N(0, 5) at factor 1; with common random numbers y(f) = f y(1)
    model = lambda v: {"h_angle": (v["Mx"] - nominal["Mx"]) / 0.2 + 2 * (v["My"] - nominal["My"]) / 0.1}  # noqa: E731
    req = Requirement("y", "h_angle", "max", 3.0, 0.99, 0.9)
    run = RunSettings(n_samples=4000, seed=3, chunk_size=1024)
    result = allocation.allocate(plan, [req], [["Mx", "My"]], run, model=model, rtol=1e-3)
    row = result.table.iloc[0]

    y1 = model(allocation.sample(plan, run.seed, np.arange(run.n_samples)))["h_angle"]
    k = _successes_needed(run.n_samples, req.probability, req.confidence)
    exact = req.threshold / np.sort(y1)[k - 1]  # pass iff the k-th smallest y(f) = f y1_(k) <= threshold
    assert row.status == "ok" and exact / (1 + 1e-3) <= row.scale_max <= exact
    # the normal quantile of the same rank, from y's exact std sqrt(5): within the sampling error
    assert row.scale_max == pytest.approx(
        req.threshold / (np.sqrt(5) * scipy.stats.norm.ppf(k / run.n_samples)), rel=0.05
    )
    assert row.limiting_requirement == "y" and row.p_lower_at_max >= req.probability
    assert np.isnan(row.linear_prediction)  # a model of one's own has no linearisation of the closed form
    inputs = result.inputs.set_index("input")
    assert inputs.loc["Mx", "scale_max"] == pytest.approx(0.2 * row.scale_max)
    assert inputs.loc["My", "scale_max"] == pytest.approx(0.1 * row.scale_max)


def test_groups_that_fail_at_the_bottom_or_pass_at_the_top_are_reported():
    plan, _ = plan_and_run(_plain("uncertainty=none", "+uncertainty.dispersions.Mx={dist:normal,scale:0.2}"))
    run = RunSettings(n_samples=500, seed=0, chunk_size=512)
    never = lambda v: {"h_angle": np.full(len(v["Mx"]), 10.0)}  # noqa: E731
    always = lambda v: {"h_angle": np.zeros(len(v["Mx"]))}  # noqa: E731
    req = Requirement("y", "h_angle", "max", 1.0, 0.9, 0.9)
    low = allocation.allocate(plan, [req], [["Mx"]], run, model=never).table.iloc[0]
    high = allocation.allocate(plan, [req], [["all"]], run, model=always).table.iloc[0]
    assert low.status == "fails at scale_low" and np.isnan(low.scale_max)
    assert high.status == "passes at scale_high" and high.scale_max == 100.0


def test_bad_groups_are_named():
    plan, _ = plan_and_run(_plain(*SMALL))
    with pytest.raises(ValueError, match=r"allocate.groups\[0\]: \['Mq'\] are not dispersed"):
        allocation.group_inputs(plan, ["Mq"], "allocate.groups[0]")
    with pytest.raises(ValueError, match="stands alone"):
        allocation.group_inputs(plan, ["all", "Mx"])


def _verdicts(tmp_path, name, factor):
    overrides = (
        *SMALL,
        "n_samples=600",
        "chunk_size=128",
        REQUIREMENT,
        f"uncertainty.dispersions.Mx.scale={float(0.2 * factor)!r}",
        f"uncertainty.dispersions.My.scale={float(0.2 * factor)!r}",
    )
    cfg = _plain(*overrides)
    plan, s = plan_and_run(cfg)
    run_cases(plan, s, tmp_path / name, OmegaConf.to_yaml(OmegaConf.create(cfg)), progress=False)
    aggregate_run(tmp_path / name)
    return pd.read_parquet(tmp_path / name / "requirements.parquet")


REQUIREMENT = "requirements.entries=[{name:pointing,variable:h_angle,max:6.0e-3,probability:0.95,confidence:0.9}]"


def test_the_monte_carlo_job_reproduces_the_allocation(tmp_path):
    """run_mc's own cases: the group's scales times scale_max pass, times scale_max (1 + 2 rtol) do not."""
    plan, run = plan_and_run(_plain(*SMALL, "n_samples=600", "chunk_size=128", REQUIREMENT))
    reqs = load_settings(_plain(*SMALL, REQUIREMENT)).analysis.requirements
    result = allocation.allocate(plan, reqs, [["Mx", "My"]], run, rtol=0.01)
    row = result.table.iloc[0]
    assert row.status == "ok" and row.evaluations >= 4 and np.isfinite(row.linear_prediction)
    assert set(_verdicts(tmp_path, "at", row.scale_max).verdict) == {"pass"}
    assert "pass" not in set(_verdicts(tmp_path, "above", row.scale_max * 1.02).verdict)

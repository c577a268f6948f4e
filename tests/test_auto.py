"""method="auto": closed form inside the validity limits, the numerical truth outside them."""

import numpy as np
import pandas as pd
import pytest
from conftest import plan_and_run, random_cases

import spinup_mc as sm
from spinup_mc.propagation import segments

OUT = list(sm.OUTPUTS + sm.VALIDITY)


def _mixed_batch():
    """12 cases: 2 with asymmetry 0.2, 2 tilted past 0.1 rad, 1 spinning down through zero."""
    c = pd.DataFrame(random_cases(12, 3))
    for i in (2, 5):
        it = (c.Ix[i] + c.Iy[i]) / 2
        c.loc[i, ["Ix", "Iy"]] = it * 1.2, it * 0.8
    for i in (7, 9):
        c.loc[i, ["wx0", "wy0"]] *= 15  # residual nutation: tilts of 0.15 rad
    c.loc[10, ["Mx", "My", "wx0", "wy0", "phi_x0", "phi_y0"]] = 1e-3, -1e-3, 0.0, 0.0, 0.0, 0.0
    c.loc[10, "Mz"] = -c.Mz[10]
    c.loc[10, "t_f"] = abs(1.5 * c.wz0[10] * c.Iz[10] / c.Mz[10])  # wz ends at -wz0 / 2
    return c


def test_auto_rows_are_the_truth_outside_the_limits_and_the_closed_form_inside():
    cases = _mixed_batch()
    ana = sm.final_state(cases, "analytic")
    num = sm.final_state(cases, "numerical")
    outside = np.zeros(12, dtype=bool)
    outside[[2, 5, 7, 9]] = True
    # preconditions: the batch is what the test says
    assert np.all(ana.asymmetry[[2, 5]] > 0.19) and np.all(ana.phi_xy_max[[7, 9]] > 0.1)
    assert ana.spin_through_zero[10] and ana.valid[10]
    assert np.array_equal(~ana.valid.to_numpy(), outside)
    auto = sm.final_state(cases, "auto", max_truth_fraction=0.5)
    assert auto.method_used.tolist() == np.where(outside, "numerical", "analytic").tolist()
    np.testing.assert_allclose(
        auto[OUT][outside].to_numpy(float), num[OUT][outside].to_numpy(float), rtol=1e-13, atol=1e-15
    )
    pd.testing.assert_frame_equal(auto[OUT][~outside], ana[OUT][~outside])
    # the closed form and the truth differ visibly on the rows replaced (so the check above can fail)
    states = list(sm.OUTPUTS)
    assert np.all(np.abs(ana[states] - num[states]).to_numpy(float)[outside].max(axis=1) > 1e-7)
    assert set(ana.method_used) == {"analytic"} and set(num.method_used) == {"numerical"}


def test_spin_through_zero_goes_to_the_truth_when_the_limits_exclude_it():
    cases = _mixed_batch().iloc[[0, 10, 11]].reset_index(drop=True)
    limits = sm.ValidityLimits(allow_spin_through_zero=False)
    auto = sm.final_state(cases, "auto", limits=limits, max_truth_fraction=0.5)
    assert auto.method_used.tolist() == ["analytic", "numerical", "analytic"]
    assert not auto.valid[1] and auto.spin_through_zero[1]
    assert sm.final_state(cases, "auto").method_used.tolist() == ["analytic"] * 3  # default: accepted


def test_too_many_truth_cases_stop_before_any_truth_case_is_computed():
    cases = _mixed_batch()
    limits = sm.ValidityLimits(small_angle=0.1 + 1e-9)  # a static argument no other test compiles
    sm.final_state(cases, "analytic", limits=limits)
    before = segments.built()
    with pytest.raises(RuntimeError, match=r"max_truth_fraction: 4 of 12 cases \(33.3%\) are outside"):
        sm.final_state(cases, "auto", limits=limits, max_truth_fraction=0.3)
    assert segments.built() == before
    with pytest.raises(ValueError, match="max_truth_fraction: must be in"):
        sm.final_state(cases, "auto", max_truth_fraction=2.0)
    with pytest.raises(ValueError, match="method: must be one of"):
        sm.trajectory(cases.iloc[0], [0.0, 1.0], method="auto")
    with pytest.raises(ValueError, match="limits.small_angle: must be a number > 0"):
        sm.ValidityLimits(small_angle=-1.0)


def test_pipeline_auto_replaces_the_rows_outside_and_stops_past_max_truth_fraction(tmp_path):
    from test_pipeline import _plain

    from spinup_mc.montecarlo.chunks import run_cases

    wide = (
        "experiment=ci_smoke",
        "truth_check.n_cases=0",
        "method=auto",
        "n_samples=64",
        "chunk_size=32",
        "checkpoints=8",
        "uncertainty.dispersions.wx0.scale=0.012",
        "uncertainty.dispersions.wy0.scale=0.012",
    )
    plan, s = plan_and_run(_plain(*wide, "max_truth_fraction=0.6"))
    info = run_cases(plan, s, tmp_path / "run", "cfg", progress=False)
    rows = pd.read_parquet(tmp_path / "run" / "cases")
    truth = rows.method_used == "numerical"
    assert 0 < truth.sum() == info["truth"] < 40 and set(rows.method_used) == {"analytic", "numerical"}
    inputs = rows[list(sm.INPUTS)]
    ana = sm.final_state(inputs, "analytic")
    assert np.array_equal(truth, ~ana.valid)
    np.testing.assert_allclose(
        rows[OUT][~truth].to_numpy(float), ana[OUT][~truth].to_numpy(float), rtol=1e-12, atol=1e-15
    )
    num = sm.final_state(inputs[truth], "numerical")
    np.testing.assert_allclose(rows[OUT][truth].to_numpy(float), num[OUT].to_numpy(float), rtol=1e-12, atol=1e-15)
    plan, s = plan_and_run(_plain(*wide, "max_truth_fraction=0.01"))
    with pytest.raises(RuntimeError, match="max_truth_fraction: .* outside the closed form's validity limits"):
        run_cases(plan, s, tmp_path / "stopped", "cfg", progress=False)
    assert not list((tmp_path / "stopped" / "cases").glob("*.parquet"))

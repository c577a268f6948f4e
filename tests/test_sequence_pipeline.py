"""Maneuver sequences through the job: the example plan end to end (phase-named requirements against
the order statistic of the parts, the truth check at every phase end, the budget by thruster and
phase), the Jacobian through the chain against central differences, the allocation across phases,
and bad phase entries named before any case runs."""

import numpy as np
import pandas as pd
import pytest
import scipy.stats
from conftest import UPDOWN, plan_and_run
from omegaconf import OmegaConf
from test_pipeline import _plain

import spinup_mc as sm
from spinup_mc.analysis import allocation, linear
from spinup_mc.analysis.requirements import Requirement
from spinup_mc.dispersions.sampling import make_plan, to_kernel
from spinup_mc.montecarlo.aggregation import aggregate_run, truth_check
from spinup_mc.montecarlo.chunks import run_cases
from spinup_mc.settings import RunSettings

# n = 300 cases decide a 90 % / 90 % requirement (the examples' 99.73 % needs 1109)
LOOSE = [
    "requirements.entries.1.probability=0.9",
    "requirements.entries.1.confidence=0.9",
    "requirements.entries.3.probability=0.9",
    "requirements.entries.3.confidence=0.9",
]


@pytest.fixture(scope="module")
def example_run(tmp_path_factory):
    cfg = _plain(*UPDOWN, "experiment=ci_smoke", "analysis.linear=false", *LOOSE)
    plan, s = plan_and_run(cfg)
    out = tmp_path_factory.mktemp("sequence") / "run"
    run_cases(plan, s, out, OmegaConf.to_yaml(OmegaConf.create(cfg)), progress=False)
    cases = pd.read_parquet(out / "cases")
    aggregate_run(out, truth_check(cases.iloc[:16], 1e-10, 2, plan.sequence))
    return plan, out, cases


def test_the_parts_hold_every_phase_end_and_the_inputs_across_phases(example_run):
    plan, _, cases = example_run
    for col in ("nutation_at_spin_up", "h_angle_at_coast", "duration_despin", "torque_z_despin", "t_f", "tilt_c"):
        assert col in cases and cases[col].notna().all(), col
    total = cases["duration_spin_up"] + cases["duration_coast"] + cases["duration_despin"]
    np.testing.assert_allclose(cases["t_f"], total, rtol=1e-15)
    # a coast moves no torque: H at its end is H at the spin-up's end, to the closed form's small-angle error
    assert np.max(np.abs(cases["h_angle_at_coast"] - cases["h_angle_at_spin_up"])) < 1e-5
    # the spin-up's torque is a and b's, the despin's c and d's: the same cg and the four thrusters' errors
    row = cases.iloc[3].to_dict()
    values = to_kernel(plan, {k: np.atleast_1d(v) for k, v in row.items()})
    for k in ("torque_x_spin_up", "torque_y_despin", "duration_despin"):
        assert float(values[k][0]) == pytest.approx(row[k], rel=1e-14), k


def _kth_smallest_bound(values, probability, confidence):
    """The distribution-free tolerance bound from the binomial pmf summed directly (not the package's)."""
    n = len(values)
    coverage = np.cumsum(scipy.stats.binom.pmf(np.arange(n + 1), n, probability))  # P(Binomial <= j)
    k = int(np.argmax(coverage >= confidence)) + 1
    return np.sort(values)[k - 1]


def test_a_phase_named_requirement_is_judged_on_its_column(example_run):
    _, out, cases = example_run
    reqs = pd.read_parquet(out / "requirements.parquet").set_index("name")
    for name, variable in (("event_nutation", "nutation_at_spin_up"), ("final_nutation", "nutation")):
        r = reqs.loc[name]
        values = cases[variable].to_numpy()
        assert r.variable == variable and r.n == len(values)
        assert r.n_violations == int(np.sum(values > r.threshold))
        assert r.tolerance_bound == _kth_smallest_bound(values, r.probability, r.confidence)
        lower = scipy.stats.beta.ppf(1 - r.confidence, r.n - r.n_violations, r.n_violations + 1)
        assert r.p_lower == pytest.approx(lower, rel=1e-9)
        assert (r.verdict == "pass") == (lower >= r.probability)


def test_the_truth_check_and_the_budget_cover_the_sequence(example_run):
    _, out, _ = example_run
    truth = pd.read_parquet(out / "truth_check.parquet")
    for phase in ("spin_up", "coast"):
        assert truth[f"h_direction_error_at_{phase}"].max() < 5e-5  # the single burn's bound (test_galileo)
        assert np.abs(truth[f"wz_at_{phase}_error"]).max() < 5e-6  # second order in the spin (model.spin)
    assert truth["h_direction_error"].max() < 1e-4
    report = (out / "report.md").read_text()
    assert "phase by phase through spin_up, coast, the last phase" in report
    sources = set(pd.read_parquet(out / "budget.parquet").source)
    assert {"tilt_c", "azimuth_a", "cg_z", "duration_coast", "thrust_c,thrust_d"} <= sources


def test_the_jacobian_through_a_sequence_matches_central_differences():
    cfg = _plain("maneuver=galileo_up_coast_down", "spacecraft=galileo")
    cfg["maneuver"]["phases"] = [  # the spin-up on the spacecraft's torque, then a coast
        {"name": "spin_up", "kind": "final_spin", "wz_final": 1.047},
        {"name": "coast", "kind": "coast", "duration": 600.0},
    ]
    plan = make_plan(cfg["spacecraft"], cfg["maneuver"], {})
    names = ["Mx", "Mz", "Iz", "wx0", "duration_coast", "thrust_scale_spin_up"]
    outputs = ("h_angle", "hx", "nutation", "wz", "h_angle_at_spin_up", "wy_at_spin_up")
    nominal = dict(plan.nominal_dict, wx0=2e-3)
    _, jac = linear.jacobian(nominal, names, outputs=outputs, phases=plan.phases)

    def at(x):
        v = to_kernel(plan, {k: np.atleast_1d(val) for k, val in {**nominal, **dict(zip(names, x))}.items()})
        cols = {k: np.asarray(v[k], dtype=float) for k in plan.inputs}
        return sm.final_state(cols, checkpoints=1, sequence=plan.sequence)[list(outputs)].to_numpy()[0]

    x0 = np.array([nominal[n] for n in names])
    for i, name in enumerate(names):
        h = 1e-6 * max(abs(x0[i]), 1e-2)
        up, down = x0.copy(), x0.copy()
        up[i], down[i] = x0[i] + h, x0[i] - h
        fd = (at(up) - at(down)) / (2 * h)
        got = jac[name].loc[list(outputs)].to_numpy()
        np.testing.assert_allclose(got, fd, rtol=2e-4, atol=max(1e-6 * np.abs(got).max(), 1e-7), err_msg=name)


def test_the_allocation_finds_how_well_the_despin_thrusters_must_be_aligned():
    plan, _ = plan_and_run(_plain(*UPDOWN, "analysis.linear=false"))
    run = RunSettings(n_samples=512, seed=1, chunk_size=512, method="analytic")
    model = allocation.screened_model(plan, run, ["h_angle"])  # the job's own (no linear start: a compile less)
    base = allocation.sample(plan, run.seed, np.arange(run.n_samples))
    # the despin's alignment moves the final H a little: a threshold 2 % above today's 90 %/90 % bound
    threshold = 1.02 * _kth_smallest_bound(model(base)["h_angle"], 0.9, 0.9)
    req = Requirement("final_h", "h_angle", "max", threshold, 0.9, 0.9)
    result = allocation.allocate(plan, [req], [["tilt_c", "tilt_d"]], run, model=model, rtol=0.05)
    row = result.table.iloc[0]
    assert row.status == "ok" and row.limiting_requirement == "final_h" and 1.0 < row.scale_max < 100.0
    # at the factor found the requirement passes, 6 % above it it does not: judged on the same cases
    for factor, passes in ((row.scale_max, True), (row.scale_max * 1.06, False)):
        h = model(allocation.scaled_values(plan, base, ("tilt_c", "tilt_d"), factor))["h_angle"]
        lower = scipy.stats.beta.ppf(0.1, np.sum(h <= threshold), np.sum(h > threshold) + 1)
        assert (lower >= 0.9) == passes, factor


@pytest.mark.parametrize(
    "override, message",
    [
        ("maneuver.phases.1.kind=glide", r"maneuver.phases\[1\].kind: must be one of"),
        ("maneuver.phases.1.duration=-5", r"maneuver.phases\[1\].duration: must be >= 0"),
        ("maneuver.phases.0.thrusters=[a,q]", r"maneuver.phases\[0\].thrusters: 'q' is not a thruster"),
        ("maneuver.phases.2.wz_final=2.0", r"maneuver.phases\[2\].wz_final: 2.0 rad/s cannot be reached"),
        ("maneuver.phases.1.name=spin_up", r"maneuver.phases\[1\].name: 'spin_up' is used twice"),
        ("maneuver.phases.0.torque=[0,0,13.5]", r"maneuver.phases\[0\].torque: torque_model=thrusters derives"),
        ("+uncertainty.dispersions.t_f={dist:normal,scale:0.5}", "uncertainty: t_f: is not an input of this"),
        ("+uncertainty.dispersions.Mx={dist:normal,scale:0.1}", "uncertainty: Mx: is not an input of this"),
        ("requirements.entries.0.variable=h_angle_at_despin", "requirements.entries"),
        ("maneuver.wz_final=1.0", "maneuver.wz_final: a maneuver with phases gives it in each phase"),
    ],
)
def test_bad_phase_entries_are_named(override, message):
    with pytest.raises(ValueError, match=message):
        plan_and_run(_plain(*UPDOWN, override))


def test_a_name_that_could_mean_two_things_is_refused():
    cfg = _plain(*UPDOWN, "spacecraft.thrusters.3.name=scale_despin", "maneuver.phases.2.thrusters=[c,scale_despin]")
    cfg["uncertainty"]["dispersions"] = {}
    with pytest.raises(ValueError, match="'thrust_scale_despin' would mean two things"):
        plan_and_run(cfg)


def test_a_sweep_override_of_a_phase_reaches_the_plan():
    plan, _ = plan_and_run(_plain(*UPDOWN, "maneuver.phases.1.duration=600"))
    assert plan.nominal_dict["duration_coast"] == 600.0
    blowdown, _ = plan_and_run(_plain("maneuver=blowdown_spin_up", "uncertainty=galileo_blowdown"))
    nominal = blowdown.nominal_dict
    durations = [nominal[f"duration_burn_{i}"] for i in range(1, 5)]
    assert durations[:3] == [61.54121268082485] * 3  # as configured; the last timed to 1.047 (tests/test_timers.py)
    spin = nominal["wz0"] + sum(nominal["Mz"] * s * d for s, d in zip((1.0, 0.93, 0.87, 0.81), durations)) / 4183.0
    assert 3e-5 < spin - 1.047 < 6e-5  # by eq. (4): the second-order shortfall that the timer makes up

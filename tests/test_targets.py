"""A maneuver that turns H to a target (``maneuver.target``, ``dispersions.targets``): pulse trains from the
config (``kind: pulses``), the commanded direction, the nominal train aimed at it, ``h_error`` and
``precession``, and the example ``experiment=galileo_precession``. The references are independent: the
commanded direction written out for a start along z, and scipy's DOP853 through the nominal train with its
gates by event location (``dop853.train_end``)."""

import copy
import sys
from pathlib import Path

import dop853
import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import plan_and_run
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

import spinup_mc as sm
from spinup_mc.dispersions.sampling import make_plan, nominal_columns
from spinup_mc.dispersions.targets import aimed
from spinup_mc.model.sequence import Train
from spinup_mc.montecarlo.aggregation import aggregate_run, truth_check
from spinup_mc.montecarlo.chunks import run_cases

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
sys.path.insert(0, str(ROOT / "pipelines"))
from _run_mc.schema import register  # noqa: E402

register()
SPACECRAFT = yaml.safe_load((CONF / "spacecraft" / "galileo_precession.yaml").read_text())


def _maneuver(target, **train):
    phase = {"name": "turn", "kind": "pulses", "count": 12, "thrusters": ["p"]} | train
    return {"name": "turn", "reference": [1.0, 0.0, 0.0], "target": target, "phases": [phase]}


def _allowance(precession):
    return 0.02 * precession + 2e-5


def test_the_plan_aims_the_nominal_train_at_a_commanded_target():
    """The commanded direction is the start's H turned by the precession toward the azimuth from the
    reference's plane; the solved train lands the closed form's nominal on it within 1e-10 rad, and
    DOP853 through the same train (width, gate) within 2 % of the turn + 2e-5 rad."""
    precession, azimuth = np.deg2rad(3.0), np.deg2rad(40.0)
    plan = aimed(make_plan(SPACECRAFT, _maneuver({"precession": 3.0, "azimuth": 40.0}), {}))
    want = [np.sin(precession) * np.cos(azimuth), np.sin(precession) * np.sin(azimuth), np.cos(precession)]
    np.testing.assert_allclose(plan.pointing.target, want, atol=1e-15)
    np.testing.assert_allclose(plan.pointing.start, [0.0, 0.0, 1.0], atol=1e-15)
    cols = nominal_columns(plan)
    out = sm.final_state(cols, sequence=plan.sequence)
    assert out["h_error"][0] < 1e-10
    assert abs(out["precession"][0] - precession) < 1e-10
    y, _ = dop853.train_end(cols, 0, Train(12), name="turn")
    h = dop853.momentum((cols["Ix"][0], cols["Iy"][0], cols["Iz"][0]), y)
    assert dop853.angle(h, want) < 0.1 * _allowance(precession)


def test_a_target_the_newton_steps_do_not_reach_is_refused_by_name(monkeypatch):
    """The residual after the Newton steps is checked, not assumed: with none taken, the first guess
    misses, and the plan is refused naming the target."""
    from spinup_mc.dispersions import targets

    monkeypatch.setattr(targets, "STEPS", 0)
    with pytest.raises(ValueError, match=r"maneuver.target: the nominal's H misses it by .* after 0 Newton steps"):
        aimed(make_plan(SPACECRAFT, _maneuver({"precession": 3.0, "azimuth": 40.0}), {}))


def test_a_train_of_its_own_torque_on_a_components_spacecraft_is_aimed_too():
    """A train's own ``torque: [Mx, My, Mz]`` (the torques models): its inputs ``M*_<p>`` and ``thrust_scale``,
    the torque applied scaled, and the nominal on the target."""
    spacecraft = yaml.safe_load((CONF / "spacecraft" / "galileo.yaml").read_text())
    maneuver = _maneuver({"precession": 2.0, "azimuth": -30.0})
    maneuver["phases"][0] = {
        "name": "turn",
        "kind": "pulses",
        "count": 10,
        "torque": [8.0, 6.0, 0.1],
        "thrust_scale": 1.5,
    }
    plan = aimed(make_plan(spacecraft, maneuver, {"dispersions": {"Mx_turn": {"dist": "normal", "scale": 0.1}}}))
    cols = nominal_columns(plan)
    np.testing.assert_allclose([cols[f"torque_{a}_turn"][0] for a in "xyz"], [12.0, 9.0, 0.15], rtol=1e-15)
    assert sm.final_state(cols, sequence=plan.sequence)["h_error"][0] < 1e-10


def test_a_nominal_target_measures_each_case_from_the_nominals_end():
    """``target: nominal``: the nominal's ``h_error`` is 0 and a case's is the angle of its H from the
    nominal's end H; ``precession`` the angle from the nominal's start H."""
    plan = aimed(make_plan(SPACECRAFT, _maneuver("nominal", width=0.2, fire_at=30.0), {}))
    cols = nominal_columns(plan, 3)
    cols["width_turn"] = cols["width_turn"] * np.array([1.0, 1.02, 0.97])
    cols["fire_at_turn"] = cols["fire_at_turn"] + np.array([0.0, 0.01, -0.02])
    out = sm.final_state(cols, sequence=plan.sequence)
    h = out[["hx", "hy", "hz"]].to_numpy()
    assert out["h_error"][0] < 1e-15
    for i in (1, 2):
        assert abs(out["h_error"][i] - dop853.angle(h[i], h[0])) < 1e-12
        assert abs(out["precession"][i] - dop853.angle(h[i], [0.0, 0.0, 1.0])) < 1e-12
        assert out["h_error"][i] > 1e-4


def test_the_sky_path_runs_from_the_start_through_every_pulse_to_the_end():
    """``sm.h_path``: the start H, then H after every gate and pulse (``2 count`` points), the last the
    end's; through a gate (a coast) H holds."""
    plan = aimed(make_plan(SPACECRAFT, _maneuver("nominal", count=5, width=0.3, fire_at=0.0), {}))
    cols = nominal_columns(plan)
    path = sm.h_path(cols, sequence=plan.sequence)
    out = sm.final_state(cols, sequence=plan.sequence)
    assert path.shape == (1, 11, 3)
    np.testing.assert_allclose(path[0, 0], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(path[0, -1], out[["hx", "hy", "hz"]].to_numpy()[0], atol=1e-12)
    turns = [dop853.angle(a, b) for a, b in zip(path[0, 1:-1:2], path[0, 2::2])]  # each pulse's
    assert min(turns) > 0.5 * max(turns) > 0
    # each gate's end: H as before it, to the closed form's coast (1e-5 of a pulse's turn measured)
    np.testing.assert_allclose(path[0, 1::2], path[0, 0:-1:2], rtol=0, atol=1e-4 * min(turns))


def test_a_trains_phase_ends_are_its_trajectory_by_either_method():
    """``sm.phase_ends`` (``rerun.py``'s trajectory of a train): a row at the end of every gate and pulse,
    the last the final state; the closed form's and the truth's (each on its own gates) within the
    allowance of each other at every row."""
    plan = aimed(make_plan(SPACECRAFT, _maneuver("nominal", count=4, width=0.5, fire_at=10.0), {}))
    case = {k: v[0] for k, v in nominal_columns(plan).items()}
    analytic, truth = (sm.phase_ends(case, sequence=plan.sequence, method=m) for m in ("analytic", "numerical"))
    assert list(analytic.phase) == [f"turn_{s}_{j}" for j in range(4) for s in ("gate", "pulse")]
    assert np.all(np.diff(analytic.t) > 0) and abs(analytic.t.iloc[-1] - truth.t.iloc[-1]) < 1e-4  # 3e-5 rad of spin
    end = sm.final_state(nominal_columns(plan), sequence=plan.sequence)
    np.testing.assert_allclose(
        analytic[list(sm.OUTPUTS)].to_numpy()[-1], end[list(sm.OUTPUTS)].to_numpy()[0], atol=1e-12
    )
    h = [f[["hx", "hy", "hz"]].to_numpy() for f in (analytic, truth)]
    turn = [dop853.angle(v, [0.0, 0.0, 1.0]) for v in h[1]]
    for a, b, angle in zip(*h, turn):
        assert dop853.angle(a, b) < 0.1 * _allowance(angle)


_GOOD = _maneuver("nominal", width=0.4, fire_at=0.0)


def _with(change):
    maneuver = copy.deepcopy(_GOOD)
    for key, value in change.items():
        if key.startswith("phase."):
            maneuver["phases"][0][key.removeprefix("phase.")] = value
        else:
            maneuver[key] = value
    return maneuver


@pytest.mark.parametrize(
    "change, message",
    [
        ({"phase.count": 0}, r"maneuver.phases\[0\].count: must be an integer >= 1"),
        ({"phase.every": 1.5}, r"maneuver.phases\[0\].every: must be an integer >= 1"),
        ({"phase.width": 10.0}, r"maneuver.phases\[0\].width: 10.0 s must fire on at most half a revolution"),
        ({"phase.width": None}, r"maneuver.phases\[0\].width: missing"),
        ({"phase.duration": 3.0}, r"maneuver.phases\[0\].duration: not a key of kind 'pulses'"),
        ({"target": {"precession": 3.0}}, r"maneuver.phases\[0\].width: maneuver.target solves it"),
        ({"target": {"precession": 95.0}, "phase.width": None, "phase.fire_at": None}, r"target.precession: must be"),
        ({"target": "somewhere"}, r"maneuver.target: must be 'nominal' or"),
        ({"reference": [0.0, 0.0, 0.0]}, r"maneuver.reference: must not be zero"),
        (
            {"target": {"precession": 60.0}, "phase.width": None, "phase.fire_at": None, "phase.count": 3},
            r"maneuver.target: the train of 3 pulses needs pulses of .* s to reach it",
        ),
    ],
)
def test_a_bad_train_or_target_is_refused_by_name_before_any_work(change, message):
    with pytest.raises(ValueError, match=message):
        make_plan(SPACECRAFT, _with(change), {})


def test_a_commanded_target_needs_one_train_and_a_reference_needs_a_train_off_the_spin_axis():
    two = _maneuver({"precession": 2.0})
    two["phases"].append(dict(two["phases"][0], name="again"))
    with pytest.raises(ValueError, match="maneuver.target: a commanded target solves one pulse train"):
        make_plan(SPACECRAFT, two, {})
    burn = {
        "name": "burn",
        "reference": [1.0, 0.0, 0.0],
        "phases": [{"name": "b", "kind": "duration", "duration": 1.0}],
    }
    with pytest.raises(ValueError, match="maneuver.reference: the direction a pulse train's sun sensor"):
        make_plan(SPACECRAFT, burn, {})
    plan = make_plan(SPACECRAFT, _maneuver({"precession": 2.0}) | {"reference": [0.0, 0.0, 1.0]}, {})
    with pytest.raises(ValueError, match="maneuver.reference: must not be parallel to the start's H"):
        aimed(plan)


def test_the_precession_example_ends_in_a_verdict_that_its_truth_check_and_budget_support(tmp_path):
    """``experiment=galileo_precession``, small (64 cases, 20 pulses): a verdict on ``h_error``, the truth
    check within the allowance at the end, the budget naming the thrust, the width, the trigger, each
    noise per pulse and the inertias, and the sky figure in the report."""
    overrides = ["experiment=galileo_precession", "n_samples=64", "chunk_size=256", "analysis.sobol.n_base=8"]
    overrides += ["maneuver.phases.0.count=20"]  # the same 20 deg in a quarter of the pulses (of 1.6 s)
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        plain = OmegaConf.to_container(compose(config_name="config", overrides=overrides), resolve=True)
    plain.pop("progress")
    plan, settings = plan_and_run(plain)
    assert plan.pointing is not None and "h_error" in plan.outputs
    run_cases(plan, settings, tmp_path, OmegaConf.to_yaml(OmegaConf.create(plain)), progress=False)
    cases = pd.read_parquet(tmp_path / "cases")
    aggregate_run(tmp_path, truth_check(cases.iloc[:3], 1e-10, settings.checkpoints, plan.sequence))
    verdicts = pd.read_parquet(tmp_path / "requirements.parquet").set_index("name")
    assert verdicts.loc["h_pointing", "verdict"] in ("pass", "fail", "undecided")
    assert verdicts.loc["h_pointing", "variable"] == "h_error"
    truth = pd.read_parquet(tmp_path / "truth_check.parquet")
    precession = truth["precession_numerical"].to_numpy()
    assert np.all(truth["h_direction_error"].to_numpy() < 0.1 * _allowance(precession))
    assert np.all(np.abs(truth["h_error_error"].to_numpy()) < 0.1 * _allowance(precession))
    budget = pd.read_parquet(tmp_path / "budget.parquet")
    noise = {"width_noise_turn", "thrust_noise_turn", "jitter_turn"}  # each a source, whatever the count
    assert {"thrust_p", "width_turn", "fire_at_turn", "Ix,Iy,Iz"} | noise <= set(
        budget[budget.variable == "h_error"].source
    )
    assert noise <= set(cases.columns) and cases["jitter_turn"].nunique() == len(cases)  # a key per case
    assert not noise & set(pd.read_parquet(tmp_path / "summary.parquet").variable)  # a key has no moments
    assert (tmp_path / "sky.png").stat().st_size > 0
    assert "## H on the sky" in (tmp_path / "report.md").read_text()

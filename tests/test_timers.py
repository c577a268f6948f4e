"""Timers on the model's own spin (``dispersions.timers``): every ``final_spin`` burn with ``cutoff: timer``
of the examples ends its nominal at ``wz_final``, by the closed form and by an independent DOP853."""

import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import UPDOWN, plan_and_run, use_shared_cache
from dop853 import phase_ends
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from spinup_mc.dispersions.sampling import make_plan, nominal_columns
from spinup_mc.dispersions.timers import end_spins
from spinup_mc.model.sequence import BURN
from spinup_mc.propagation.compilation import disable_compilation_cache, enable_compilation_cache

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "pipelines"))
from _run_mc.schema import register  # noqa: E402

register()

ACCURACY = 2e-6  # rad/s: the spin's accuracy at a phase end (docs/library.md)
EXAMPLES = {
    "spin-up": (),
    "spin-down": ("maneuver=galileo_spin_down", "spacecraft.wz0=1.047", "spacecraft.Mz=-13.5"),
    "blowdown": ("maneuver=blowdown_spin_up", "uncertainty=galileo_blowdown"),
    "blowdown on thrusters": ("maneuver=blowdown_spin_up", "uncertainty=none", "spacecraft=galileo_thrusters"),
    "up-coast-down": UPDOWN,
    "imbalanced spin-up": ("spacecraft=galileo_imbalanced",),
}


def _plain(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["chunk_size=256", *overrides])
    return OmegaConf.to_container(cfg, resolve=True)


def _dop853_end_spins(plan):
    """The spin at the end of each timed burn of the nominal, by DOP853 (principal axes)."""
    c = {k: float(v[0]) for k, v in nominal_columns(plan).items()}
    y0 = [c["wx0"], c["wy0"], c["wz0"], c["phi_x0"], c["phi_y0"], c["phi_z0"]]
    inertia = (c["Ix"], c["Iy"], c["Iz"])
    if plan.mass:
        xy, xz, yz = c["Ixy"], c["Ixz"], c["Iyz"]
        inertia = np.array([[c["Ix"], xy, xz], [xy, c["Iy"], yz], [xz, yz, c["Iz"]]])
    phases = [([c[k] for k in p.torque] if p.kind == BURN else [0.0] * 3, c[p.duration]) for p in plan.sequence.phases]
    ends = dict(zip((p.duration for p in plan.sequence.phases), phase_ends(inertia, phases, y0)))
    return np.array([ends[duration][2] for duration, *_ in plan.timers])


@pytest.mark.parametrize("name", EXAMPLES)
def test_timed_burns_end_the_nominal_at_their_target_spin(name):
    plan, run = plan_and_run(_plain(*EXAMPLES[name]))
    targets = np.array([target for _, _, target, _ in plan.timers])
    assert len(targets)
    closed = end_spins(plan, run.chunk_size, run.checkpoints)
    assert np.abs(closed - targets).max() < 1e-10
    assert np.abs(_dop853_end_spins(plan) - targets).max() < ACCURACY


def test_eq_4_alone_falls_short_of_the_target():
    """The first guess, eq. (4), as the plan had it: its nominal misses 1.047 rad/s by 4.1e-5 rad/s."""
    cfg = _plain(*EXAMPLES["blowdown"])
    first_guess = make_plan(cfg["spacecraft"], cfg["maneuver"], cfg["uncertainty"])
    timed, _ = plan_and_run(cfg)
    miss = 1.047 - _dop853_end_spins(first_guess)[0]
    assert 10 * ACCURACY < miss < 40 * ACCURACY  # 4.1e-5 rad/s
    assert timed.nominal_dict["duration_burn_4"] - first_guess.nominal_dict["duration_burn_4"] > 0.01
    assert replace(timed, nominal=first_guess.nominal) == first_guess  # only the durations (and t_f) moved


def test_a_timer_that_does_not_reach_its_target_is_refused_by_name(monkeypatch, tmp_path):
    """The Newton steps' residual is checked, not assumed: with none taken, eq. (4)'s guess misses the
    blowdown's last target by 4.1e-5 rad/s, and the plan is refused naming the burn."""
    from spinup_mc.dispersions import timers

    monkeypatch.setattr(timers, "STEPS", 0)
    enable_compilation_cache(tmp_path)  # no record of the plan on this "machine": it is solved
    try:
        with pytest.raises(ValueError, match="duration_burn_4: the timer's burn does not reach its target spin"):
            plan_and_run(_plain(*EXAMPLES["blowdown"]))
    finally:
        use_shared_cache()
    assert not list(tmp_path.glob("records/*"))  # and a refused plan leaves none


def test_the_solved_nominal_is_kept_on_the_machine_and_recalled(tmp_path):
    """``settings.memo.on_machine``: a plan solved once on this machine starts from its record there (taken
    as it stands: a changed value shows), the solve bit for bit; a record of another key is solved again and
    rewritten, another plan has a record of its own, and with the cache off none is kept or read."""
    cfg = _plain(*EXAMPLES["blowdown"])
    enable_compilation_cache(tmp_path)
    try:
        solved, _ = plan_and_run(cfg)
        (path,) = tmp_path.glob("records/nominal-*.json")
        held = json.loads(path.read_text())
        assert held["nominal"] == solved.nominal_dict and held["pointing"] is None
        for key, duration in ((held["key"], 500.0), ("another config or code", solved.nominal_dict["duration_burn_4"])):
            path.write_text(json.dumps({**held, "key": key, "nominal": {**held["nominal"], "duration_burn_4": 500.0}}))
            assert plan_and_run(cfg)[0].nominal_dict["duration_burn_4"] == duration
        assert json.loads(path.read_text()) == held
        path.write_text(json.dumps({**held, "nominal": {**held["nominal"], "duration_burn_4": 500.0}}))
        other, _ = plan_and_run({**cfg, "spacecraft": {**cfg["spacecraft"], "wz0": 0.34}})  # solved, kept beside
        assert other.nominal_dict["duration_burn_4"] != 500.0 and len(list(tmp_path.glob("records/*"))) == 2
        plan_and_run(_plain("maneuver=fixed_burn"))  # nothing to solve: no record
        assert len(list(tmp_path.glob("records/*"))) == 2
        disable_compilation_cache()
        assert plan_and_run(cfg)[0].nominal == solved.nominal  # the cache off: solved, not read
        enable_compilation_cache(tmp_path / "unwritable")
        (tmp_path / "unwritable" / "records").write_text("")  # a file where the records would go
        assert plan_and_run(cfg)[0].nominal == solved.nominal  # a record it cannot keep: solved all the same
    finally:
        use_shared_cache()


def test_a_machine_record_is_kept_when_it_can_be_and_skipped_when_not(tmp_path):
    """``memo.keep_on_machine``: a record written and recalled; none without the cache; an unwritable cache is
    no error (the next run solves again); any other error still raises."""
    from spinup_mc.settings import memo

    path = tmp_path / "records" / "nominal-k.json"
    memo.keep_on_machine(path, lambda where: memo.keep(where, "text", {"nominal": {"t_f": 0.1}}))
    assert memo.recall(path, "text") == {"key": memo.record_key("text"), "nominal": {"t_f": 0.1}}
    called = []
    memo.keep_on_machine(None, called.append)
    assert called == []
    (tmp_path / "file").write_text("")  # a file where the records' directory would be: OSError
    memo.keep_on_machine(tmp_path / "file" / "records" / "x.json", lambda where: memo.keep(where, "text", {}))

    def broken(where):
        raise ValueError("not an OSError")

    with pytest.raises(ValueError, match="not an OSError"):
        memo.keep_on_machine(path, broken)

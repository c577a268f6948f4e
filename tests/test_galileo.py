"""Galileo (Table 1) over the whole maneuver against the numerical truth."""

import numpy as np
import pytest

import spinup_mc as sm


@pytest.fixture(scope="module")
def histories():
    from spinup_mc.galileo import GALILEO

    t = np.linspace(0.0, GALILEO["t_f"], 1501)
    return {m: sm.trajectory(GALILEO, t, method=m) for m in ("analytic", "numerical", "bodewadt")}


def _err(a, b, col):
    return np.max(np.abs(a[col].to_numpy() - b[col].to_numpy()))


def test_rates_eq5_within_0p3_percent(histories):
    num, ana = histories["numerical"], histories["analytic"]
    scale = np.max(np.hypot(num.wx, num.wy))
    assert _err(ana, num, "wx") / scale < 3e-3
    assert _err(ana, num, "wy") / scale < 3e-3


def test_angles_within_0p3_percent(histories):
    num, ana = histories["numerical"], histories["analytic"]
    scale = np.max(np.hypot(num.phi_x, num.phi_y))
    assert _err(ana, num, "phi_x") / scale < 3e-3
    assert _err(ana, num, "phi_y") / scale < 3e-3
    assert abs(ana.phi_z.iloc[-1] - num.phi_z.iloc[-1]) / abs(num.phi_z.iloc[-1]) < 1e-4


def test_final_h_direction(histories):
    num, ana = histories["numerical"], histories["analytic"]
    h = ["hx", "hy", "hz"]
    cos = np.sum(ana[h].to_numpy()[-1] * num[h].to_numpy()[-1])
    assert np.arccos(min(cos, 1.0)) < 2e-3 * num.h_angle.iloc[-1]


def test_bodewadt_is_worse(histories):
    num, bod, ana = histories["numerical"], histories["bodewadt"], histories["analytic"]
    scale = np.max(np.hypot(num.wx, num.wy))
    assert _err(bod, num, "wx") / scale > 1e-2
    assert _err(bod, num, "wx") > 5 * _err(ana, num, "wx")


def test_final_state_matches_trajectory_end(histories, galileo):
    row = sm.final_state({k: [v] for k, v in galileo.items()}).iloc[0]
    end = histories["analytic"].iloc[-1]
    for col in sm.OUTPUTS:
        assert row[col] == pytest.approx(end[col], rel=1e-9, abs=1e-13)


def test_tilt_checkpoints_match_the_trajectory(galileo):
    """phi_xy_max samples the tilt at t_f k/8 with a cheap series (a diagnostic): within 2 %."""
    t = galileo["t_f"] * np.arange(1, 9) / 8
    hist = sm.trajectory(galileo, t)
    exact = np.max(np.maximum(np.abs(hist.phi_x), np.abs(hist.phi_y)))
    got = sm.final_state({k: [v] for k, v in galileo.items()}, checkpoints=8).phi_xy_max[0]
    assert abs(got - exact) < 0.02 * exact
    assert got > sm.final_state({k: [v] for k, v in galileo.items()}, checkpoints=1).phi_xy_max[0]

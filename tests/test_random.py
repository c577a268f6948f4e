"""Randomised near-symmetric cases against the truth, inside a stated error budget.

Budget (tilt = phi_xy_max of the truth, asym = |Ix - Iy| / (Ix + Iy)); the closed form neglects
O(tilt^2) in the kinematics and the (Iy - Ix) wx wy / Iz term of eq. (3):
  transverse rate error  <= 0.5 asym |w_transverse|
  small-angle error      <= 5 tilt^2 + 0.05 asym tilt
  H direction error      <= tilt^2
  phi_z error            <= 1e-3 |phi_z - phi_z0| + 0.5 tilt   (3-1-2 coupling of phi_z to the tilt)
"""

import numpy as np
import pytest
from conftest import random_cases

import spinup_mc as sm


@pytest.mark.parametrize("kind", [{}, {"spin_down": True}, {"prolate": True}, {"spin_down": True, "prolate": True}])
def test_random_cases_within_budget(kind):
    cases = random_cases(24, seed=11, **kind)
    ana = sm.final_state(cases)
    num = sm.final_state(cases, method="numerical")
    tilt, asym = num.phi_xy_max.to_numpy(), ana.asymmetry.to_numpy()
    w_err = np.hypot(ana.wx - num.wx, ana.wy - num.wy)
    assert np.all(w_err <= 0.5 * asym * np.hypot(num.wx, num.wy))
    phi_err = np.hypot(ana.phi_x - num.phi_x, ana.phi_y - num.phi_y)
    assert np.all(phi_err <= 5 * tilt**2 + 0.05 * asym * tilt)
    h = ["hx", "hy", "hz"]
    h_err = np.arccos(np.clip(np.sum(ana[h].to_numpy() * num[h].to_numpy(), axis=1), -1, 1))
    assert np.all(h_err <= tilt**2)
    assert np.all(np.abs(ana.phi_z - num.phi_z) <= 1e-3 * np.abs(num.phi_z - cases["phi_z0"]) + 0.5 * tilt)


def test_spin_reversal_is_continued():
    """A spin-down through zero spin: the closed form is continued, and flagged."""
    case = {
        "Ix": 2985.0,
        "Iy": 2729.0,
        "Iz": 4183.0,
        "Mx": 0.02,
        "My": -0.03,
        "Mz": -13.5,
        "wx0": 0.0,
        "wy0": 0.0,
        "wz0": 0.33,
        "t_f": 200.0,
    }
    t = np.linspace(0, case["t_f"], 400)
    ana, num = sm.trajectory(case, t), sm.trajectory(case, t, method="numerical")
    assert ana.spin_through_zero.iloc[-1] and not ana.spin_through_zero.iloc[0]
    scale = np.max(np.hypot(num.phi_x, num.phi_y))
    assert np.max(np.hypot(ana.phi_x - num.phi_x, ana.phi_y - num.phi_y)) < 0.01 * scale
    w_scale = np.max(np.hypot(num.wx, num.wy))
    assert np.max(np.hypot(ana.wx - num.wx, ana.wy - num.wy)) < 0.01 * w_scale

"""The H direction of a single burn at second order against eqs. (5), (68)-(70) as they stand, both
against DOP853 at rtol 1e-12 (``tests/dop853.py``), on the Galileo spin-up and on random burns.

The second-order terms of ``model.spin`` are asymptotic in ``1 / R``, ``R = |sigma| x^2 / (2 |wz_dot|)``
the nutation's phase between the burn's slower end and zero spin. From ``R`` of about 4 on they make
the H direction better than the first order (on 2,000 harsher random burns than these: at most 0.04
of the allowance worse, where the first order is right by chance); below it their leading terms are
off by up to 80 % (``dGamma``), and the H direction may lose up to a fifth of the allowance to the
first order (docs/library.md, "Where the nutation is slow").
"""

import dop853
import numpy as np
import pytest

import spinup_mc as sm
from spinup_mc.galileo import GALILEO

H = ["hx", "hy", "hz"]


def _burns(n, seed):
    """Random single burns that stay on one side of zero spin: oblate and prolate, transverse torques
    of 1.5 N m 1-sigma, a free nutation of 3e-3 rad/s 1-sigma at the start."""
    rng = np.random.default_rng(seed)
    ix = 3000 * (1 + 0.05 * rng.standard_normal(n))
    iy = ix * (1 + 0.08 * (rng.random(n) - 0.5))
    ratio = np.where(rng.random(n) < 0.5, rng.uniform(0.7, 0.92, n), rng.uniform(1.08, 1.5, n))
    wz0 = rng.uniform(0.1, 1.2, n) * np.sign(rng.standard_normal(n))
    c = {"Ix": ix, "Iy": iy, "Iz": np.sqrt(ix * iy) * ratio, "wz0": wz0, "t_f": rng.uniform(30, 150, n)}
    c |= {
        "Mx": rng.normal(0, 1.5, n),
        "My": rng.normal(0, 1.5, n),
        "Mz": rng.uniform(5, 20, n) * np.sign(rng.standard_normal(n)),
    }
    c |= {"wx0": rng.normal(0, 3e-3, n), "wy0": rng.normal(0, 3e-3, n)}
    return c


def _phase(c):
    """``R`` at the slower end of each burn."""
    lam = (c["Iz"] - c["Iy"]) / c["Ix"] * (c["Iz"] - c["Ix"]) / c["Iy"]
    wz_dot = c["Mz"] / c["Iz"]
    slow = np.minimum(np.abs(c["wz0"]), np.abs(c["wz0"] + wz_dot * c["t_f"]))
    return np.sqrt(lam) * slow**2 / (2 * np.abs(wz_dot))


def _errors(c):
    """``(second order, first order, allowance)`` of each case's final H direction (rad): the
    allowance is 2 % of the truth's H angle + 2e-5 rad."""
    second, first = sm.final_state(c), sm.final_state(c, second_order=False)
    rows = []
    for i in range(len(c["Ix"])):
        inertia = (c["Ix"][i], c["Iy"][i], c["Iz"][i])
        y0 = np.array([c["wx0"][i], c["wy0"][i], c["wz0"][i], 0, 0, 0])
        y = dop853.phase_ends(inertia, [((c["Mx"][i], c["My"][i], c["Mz"][i]), c["t_f"][i])], y0)[-1]
        h = dop853.momentum(inertia, y)
        allowance = 0.02 * dop853.angle(h, dop853.momentum(inertia, y0)) + 2e-5
        rows.append([dop853.angle(o.loc[i, H].to_numpy(float), h) for o in (second, first)] + [allowance])
    return np.array(rows).T, second["phi_xy_max"].to_numpy()


@pytest.mark.parametrize("wx0", [0.0, 3e-3])
def test_galileo_h_direction_is_better_than_first_order(wx0):
    """Measured: 3.3e-7 rad against 1.06e-6 (from rest), 2.5e-7 against 1.6e-6 (a free nutation)."""
    c = {k: np.array([v]) for k, v in {**GALILEO, "wx0": wx0}.items()}
    (second, first, _), _ = _errors(c)
    assert second[0] < 0.5 * first[0]


def test_random_burns_h_direction_against_first_order():
    """Burns kept apart from those the bound was measured on. Where the model is valid and
    ``R >= 4`` the second order is no worse than the first beyond 0.01 of the allowance, and better
    at the median by 3x; below ``R = 4`` it is no worse beyond a quarter of the allowance."""
    c = _burns(80, 5)
    keep = np.sign(c["wz0"]) == np.sign(c["wz0"] + c["Mz"] / c["Iz"] * c["t_f"])
    c = {k: v[keep] for k, v in c.items()}
    (second, first, allowance), tilt = _errors(c)
    valid, fast = tilt < sm.ValidityLimits().small_angle, _phase(c) >= 4
    assert valid.sum() > 30 and (valid & fast).sum() > 20 and (valid & ~fast).sum() > 3
    worse = (second - first) / allowance
    assert worse[valid & fast].max() < 0.01
    assert worse[valid].max() < 0.25
    assert np.median(second[valid & fast] / first[valid & fast]) < 0.33

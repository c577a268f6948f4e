"""The core (within 12 rad of phase of zero spin) beyond first order against DOP853 at rtol 1e-12
(``tests/dop853.py``): spin-ups from rest and spin reversals, oblate and prolate, with and without a
free nutation at the start, under small transverse torques.

At first order the core's ``phi_z`` is its spin angle ``Gamma``: 3.7e-5 rad off after the small-tilt
spin reversal of issue 34. With the second-order spin, the 3-1-2 twist and the tilt's third-order
kinematics integrated on its Chebyshev points (``model.spin.core``), measured: ``phi_z`` within 1.0e-6
rad and the tilt within 4.6e-8 rad where the tilt stays below 0.015 rad (first order: 5.6e-5, 6.1e-7),
and the H direction no worse than the first order's on any of the 20 cases (at most 0.99 of it,
where the tilt reaches 0.06 rad and what is left is the tilt's fourth order and the far segment's).
"""

import itertools

import dop853
import numpy as np
import pandas as pd
import pytest

import spinup_mc as sm

BODIES = {"oblate": (2985.0, 2729.0, 4183.0), "prolate": (3500.0, 3300.0, 2785.0)}
BURNS = ((0.0, 13.5, 60.0), (0.0, 13.5, 150.0), (0.1, -13.5, 80.0), (0.2, -13.5, 120.0), (0.3, -13.5, 200.0))
NUTATIONS = (0.0, 2e-3)  # wx0 (wy0 = -wx0 / 2), rad/s


def _cases():
    rows = []
    for (ix, iy, iz), (wz0, mz, t_f), w0 in itertools.product(BODIES.values(), BURNS, NUTATIONS):
        rows.append(dict(Ix=ix, Iy=iy, Iz=iz, Mx=-0.0125, My=-0.0149, Mz=mz, wx0=w0, wy0=-0.5 * w0, wz0=wz0, t_f=t_f))
    return pd.DataFrame(rows)


@pytest.fixture(scope="module")
def errors():
    """Per case: (phi_z, tilt, H direction) errors at second and first order, and the tilt reached."""
    cases = _cases()
    second, first = sm.final_state(cases), sm.final_state(cases, second_order=False)
    rows = []
    for i, c in cases.iterrows():
        inertia, y0 = (c.Ix, c.Iy, c.Iz), np.array([c.wx0, c.wy0, c.wz0, 0, 0, 0])
        y = dop853.phase_ends(inertia, [((c.Mx, c.My, c.Mz), c.t_f)], y0)[-1]
        h = dop853.momentum(inertia, y)
        for o in (second, first):
            tilt = abs(o.phi_x[i] + 1j * o.phi_y[i] - (y[3] + 1j * y[4]))
            rows.append([abs(o.phi_z[i] - y[5]), tilt, dop853.angle(o.loc[i, ["hx", "hy", "hz"]].to_numpy(float), h)])
    e = np.array(rows).reshape(len(cases), 2, 3)
    return e[:, 0], e[:, 1], second["phi_xy_max"].to_numpy()


def test_the_core_is_right_beyond_first_order_where_the_tilt_is_small(errors):
    second, first, tilt = errors
    small = tilt < 0.015
    assert small.sum() == 10
    assert second[small, 0].max() < 2e-6 and first[small, 0].max() > 3e-5
    assert second[small, 1].max() < 1e-7


def test_the_core_h_direction_is_no_worse_than_first_order(errors):
    second, first, _ = errors
    assert np.all(second[:, 2] <= first[:, 2])

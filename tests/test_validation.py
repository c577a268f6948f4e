"""Every bad-input rule raises ValueError naming the field and the rule."""

import numpy as np
import pandas as pd
import pytest

import spinup_mc as sm


def _cases(galileo, **change):
    c = {k: np.array([v, v]) for k, v in galileo.items()}
    for k, v in change.items():
        c[k] = np.array(v, dtype=float) if v is not None else None
    return {k: v for k, v in c.items() if v is not None}


@pytest.mark.parametrize(
    "change, message",
    [
        ({"Mz": None}, r"missing required columns \['Mz'\]"),
        ({"Ix": [2985.0]}, "equal lengths"),
        ({"Mx": [np.nan, 1.0]}, "Mx: must be finite"),
        ({"wz0": [np.inf, 1.0]}, "wz0: must be finite"),
        ({"Iy": [0.0, 1.0]}, "Iy: inertia must be > 0"),
        ({"Ix": [-1.0, 1.0]}, "Ix: inertia must be > 0"),
        ({"Iz": [6000.0, 6000.0]}, "Iz: triangle inequality Ix \\+ Iy >= Iz"),
        ({"Ix": [8000.0, 8000.0]}, "Ix: triangle inequality Iy \\+ Iz >= Ix"),
        ({"Iy": [7500.0, 7500.0]}, "Iy: triangle inequality Iz \\+ Ix >= Iy"),
        ({"t_f": [0.0, 1.0]}, "t_f: must be > 0"),
        ({"Iz": [2800.0, 2800.0]}, "Iz: spin axis z must be the axis of largest or smallest inertia"),
        ({"wz0": [0.0, 0.0], "Mz": [0.0, 0.0]}, "wz0: wz0 and Mz cannot both be 0"),
        ({"phi_x0": [np.nan, 0.0]}, "phi_x0: must be finite"),
        ({"Ix": [2000.0, 2000.0], "Iy": [2200.0, 2200.0], "Iz": [4200.0, 4200.0]}, "Iz: a flat plate"),
    ],
)
def test_bad_input_names_field_and_rule(galileo, change, message):
    with pytest.raises(ValueError, match=message):
        sm.final_state(_cases(galileo, **change))


def test_unknown_method(galileo):
    with pytest.raises(ValueError, match="method: must be one of"):
        sm.final_state(_cases(galileo), method="rk4")


def test_not_a_table():
    with pytest.raises(ValueError, match="cases: must be a pandas DataFrame or a mapping"):
        sm.final_state([1, 2, 3])


def test_dataframe_input_and_index_kept(galileo):
    df = pd.DataFrame(_cases(galileo), index=["a", "b"])
    out = sm.final_state(df)
    assert list(out.index) == ["a", "b"]
    assert set(sm.OUTPUTS + sm.VALIDITY) <= set(out.columns)


def test_trajectory_rejects_bad_times(galileo):
    with pytest.raises(ValueError, match="t: times must be finite, >= 0 and strictly increasing"):
        sm.trajectory(galileo, [0.0, 2.0, 1.0])
    with pytest.raises(ValueError, match="t: must be a non-empty 1-D array"):
        sm.trajectory(galileo, [])


def test_trajectory_starts_at_initial_state(galileo):
    case = {**galileo, "wx0": 0.01, "phi_y0": 0.02}
    row = sm.trajectory(case, [0.0, 1.0]).iloc[0]
    assert row.wx == pytest.approx(0.01, abs=1e-15)
    assert row.phi_y == pytest.approx(0.02, abs=1e-15)
    assert row.h_angle == pytest.approx(0.0, abs=1e-14)


def test_a_flat_plate_is_refused_before_it_gives_nan(galileo):
    """``Iz = Ix + Iy``: sigma = 1, and a coast divides by 1 - sigma (4 of 8 such cases through a burn and a
    coast gave NaN); one 1e-6 off it is the model's and stays finite."""
    from spinup_mc.model.sequence import Sequence

    sequence = Sequence.of(("up", "burn"), ("coast", "coast"))
    rng = np.random.default_rng(3)
    ix, iy = rng.uniform(2000, 3000, 8), rng.uniform(2000, 3000, 8)
    c = {"Ix": ix, "Iy": iy, "wx0": rng.normal(0, 1e-3, 8), "wy0": rng.normal(0, 1e-3, 8), "wz0": np.full(8, 0.33)}
    c |= {"torque_x_up": np.full(8, 0.5), "torque_y_up": np.zeros(8), "torque_z_up": np.full(8, 13.5)}
    c |= {"duration_up": np.full(8, 50.0), "duration_coast": np.full(8, 600.0)}
    with pytest.raises(ValueError, match="Iz: a flat plate .* is outside the model \\(case 0"):
        sm.final_state(c | {"Iz": ix + iy}, sequence=sequence)
    near = sm.final_state(c | {"Iz": (ix + iy) * (1 - 1e-6)}, sequence=sequence)
    assert np.all(np.isfinite(near["h_angle"]))

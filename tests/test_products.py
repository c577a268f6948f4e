"""Products of inertia (``model.inertia``): the closed form in each case's principal axes, rotated
back to the body frame, and the truth with the full matrix, against an independent DOP853
integration of ``J w' = M - w x (J w)`` with the 3-1-2 kinematics of the body frame (``dop853``)."""

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import plan_and_run
from dop853 import angle, dcm_312, direction, momentum, phase_ends
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

import spinup_mc as sm
from spinup_mc.model import inertia
from spinup_mc.model.columns import STATE

SPIN_UP = sm.Sequence.of(("spin_up", "burn"), ("coast", "coast"), ("despin", "burn"))

# name: (body: Ix, Iy, Iz, Ixy, Ixz, Iyz), torque (N m), start rates (rad/s), duration (s)
CASES = {
    "oblate spin-up": ((2985.0, 2729.0, 4183.0, 10.0, 4.2, -5.7), (-1.253, -1.494, 13.5), (0.0, 0.0, 0.33), 222.2),
    "oblate despin": ((2985.0, 2729.0, 4183.0, -25.0, 12.0, 9.0), (0.8, -0.6, -13.5), (1e-3, -2e-3, 1.047), 150.0),
    "prolate spin-up": ((5000.0, 5200.0, 4100.0, 20.0, 8.0, 6.0), (0.5, -0.3, 10.0), (2e-3, 0.0, 0.5), 100.0),
    "prolate despin": ((5000.0, 5200.0, 4100.0, -15.0, -9.0, 11.0), (-0.4, 0.2, -9.0), (0.0, 1e-3, 0.9), 120.0),
}


def _columns(body, torque, w0, t_f, products=True):
    names = ("Ix", "Iy", "Iz") + (sm.PRODUCTS if products else ())
    cols = dict(zip(names, body)) | dict(zip(("Mx", "My", "Mz"), torque)) | dict(zip(("wx0", "wy0", "wz0"), w0))
    return {k: np.array([v]) for k, v in (cols | {"t_f": t_f}).items()}


def _matrix(body):
    ix, iy, iz, xy, xz, yz = body
    return np.array([[ix, xy, xz], [xy, iy, yz], [xz, yz, iz]])


def _reference(j, phases, w0, phi0=(0.0, 0.0, 0.0)):
    """The outputs at each phase end: rates, 3-1-2 angles of the body frame, H_N, its angle from
    H_N(0), and the nutation (H from body z), all from the body-frame integration."""
    y0 = np.array([*w0, *phi0])
    h0 = momentum(j, y0)
    out = []
    for y in phase_ends(j, phases, y0):
        h_body = j @ y[:3] if np.ndim(j) == 2 else np.asarray(j) * y[:3]
        h = momentum(j, y)
        out.append(
            dict(zip(STATE, y))
            | dict(zip(("hx", "hy", "hz"), direction(h)))
            | {"h_angle": angle(h, h0), "nutation": math.atan2(math.hypot(*h_body[:2]), abs(h_body[2]))}
        )
    return out


def _invariant_errors(got, ref, c=np.eye(3)):
    """Errors that do not depend on the frame: the rate vector (rad/s), the attitude (the rotation
    angle between the DCMs, rad) and the H direction (rad); ``c`` maps ``got`` to ``ref``'s axes."""
    w = c @ np.array([got[k] for k in ("wx", "wy", "wz")])
    a = dcm_312(*(got[k] for k in ("phi_x", "phi_y", "phi_z")))
    b = dcm_312(*(ref[k] for k in ("phi_x", "phi_y", "phi_z")))
    r = a @ b.T  # its angle from the skew part and the trace: acos of the trace alone steps by 1.5e-8 near 0
    skew = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    rotation = math.atan2(np.linalg.norm(skew) / 2, (np.trace(r) - 1) / 2)
    h = [got[k] for k in ("hx", "hy", "hz")]
    return {
        "rates": np.linalg.norm(w - [ref[k] for k in ("wx", "wy", "wz")]),
        "attitude": rotation,
        "h_direction": angle(h, [ref[k] for k in ("hx", "hy", "hz")]),
    }


def _principal_counterpart(body, torque, w0, t_f):
    """The same body without products: its principal moments, the torque and the start rates in
    principal axes (``c``), as today's kernel takes it."""
    j = _matrix(body)
    values, vectors = np.linalg.eigh(j)
    c = vectors.T[np.argsort(np.argmax(np.abs(vectors), axis=0))]  # rows nearest body x, y, z
    c *= np.sign(np.diag(c))[:, None]
    return np.diag(c @ j @ c.T), c @ torque, c @ w0, c


@pytest.mark.parametrize("name", CASES)
def test_closed_form_in_the_body_frame_matches_dop853_as_in_principal_axes(name):
    """The closed form with products, in the body frame, is as close to the body frame's DOP853 as
    today's kernel is to its own principal-axes DOP853 (the frame-free errors), and each output is
    within the single burn's accuracy (docs/library.md: wz 7.6e-7 rad/s, phi_z 7.9e-5 rad, ...)."""
    body, torque, w0, t_f = CASES[name]
    got = sm.final_state(_columns(body, torque, w0, t_f)).iloc[0]
    ref = _reference(_matrix(body), [(torque, t_f)], w0)[-1]
    moments, m_p, w_p, c = _principal_counterpart(body, np.array(torque), np.array(w0), t_f)
    today = sm.final_state(_columns(moments, m_p, w_p, t_f, products=False)).iloc[0]
    ref_p = _reference(moments, [(m_p, t_f)], w_p)[-1]
    errors, errors_today = _invariant_errors(got, ref), _invariant_errors(today, ref_p)
    for k, e in errors.items():
        assert e <= 1.05 * errors_today[k] + 1e-9, (k, e, errors_today[k])
    tolerance = {"wx": 1e-6, "wy": 1e-6, "wz": 2e-6, "phi_x": 1e-5, "phi_y": 1e-5, "phi_z": 2e-4}
    tolerance |= {"hx": 6e-6, "hy": 6e-6, "hz": 3e-8, "h_angle": 6e-6, "nutation": 3e-6}
    for k, tol in tolerance.items():
        assert abs(got[k] - ref[k]) <= tol, (k, got[k], ref[k])
    assert got["principal_tilt"] == pytest.approx(math.acos(abs(c[2, 2])), abs=1e-12)


@pytest.mark.parametrize(
    "torque, w0, t_f", [((-0.5, 0.3, -13.5), (1e-3, 0.0, 0.33), 150.0), ((0.2, 0.1, 13.5), (0.0, 0.0, 0.0), 60.0)]
)
def test_through_zero_spin_and_from_rest_as_in_principal_axes(torque, w0, t_f):
    """The core's layouts (a spin-down through zero, a start at rest) with products: the frame-free errors
    against DOP853 are those of today's kernel on the same body in principal axes."""
    body = CASES["oblate spin-up"][0]
    got = sm.final_state(_columns(body, torque, w0, t_f)).iloc[0]
    moments, m_p, w_p, _ = _principal_counterpart(body, np.array(torque), np.array(w0), t_f)
    today = sm.final_state(_columns(moments, m_p, w_p, t_f, products=False)).iloc[0]
    errors = _invariant_errors(got, _reference(_matrix(body), [(torque, t_f)], w0)[-1])
    errors_today = _invariant_errors(today, _reference(moments, [(m_p, t_f)], w_p)[-1])
    for k, e in errors.items():
        assert e == pytest.approx(errors_today[k], rel=1e-3, abs=1e-9), k


@pytest.mark.parametrize("name", ["oblate spin-up", "prolate despin"])
def test_truth_with_the_full_matrix_matches_dop853(name):
    body, torque, w0, t_f = CASES[name]
    got = sm.final_state(_columns(body, torque, w0, t_f), method="numerical").iloc[0]
    ref = _reference(_matrix(body), [(torque, t_f)], w0)[-1]
    for k in STATE + ("hx", "hy", "hz", "h_angle", "nutation"):
        assert abs(got[k] - ref[k]) <= 1e-8 * max(1.0, abs(ref[k])), (k, got[k], ref[k])


def test_sequence_with_products_matches_dop853():
    """Spin-up, a 600 s coast and a despin, the same matrix in every phase, at every phase end."""
    body, torque, w0, t_f = CASES["oblate spin-up"]
    despin = (0.3, -0.2, -13.5)
    cols = {k: v for k, v in _columns(body, torque, w0, t_f).items() if k not in ("Mx", "My", "Mz", "t_f")}
    cols |= {f"torque_{a}_spin_up": np.array([m]) for a, m in zip("xyz", torque)}
    cols |= {f"torque_{a}_despin": np.array([m]) for a, m in zip("xyz", despin)}
    cols |= {
        "duration_spin_up": np.array([t_f]),
        "duration_coast": np.array([600.0]),
        "duration_despin": np.array([80.0]),
    }
    refs = _reference(_matrix(body), [(torque, t_f), ((0.0, 0.0, 0.0), 600.0), (despin, 80.0)], w0)
    closed = sm.final_state(cols, sequence=SPIN_UP).iloc[0]
    truth = sm.final_state(cols, sequence=SPIN_UP, method="numerical").iloc[0]
    for suffix, ref in zip(("_at_spin_up", "_at_coast", ""), refs):
        h = [closed[f"h{a}{suffix}"] for a in "xyz"]
        assert angle(h, [ref[f"h{a}"] for a in "xyz"]) < 2e-5  # the allowance of the sequences' tests
        assert abs(closed[f"wz{suffix}"] - ref["wz"]) < 2e-6
        assert abs(closed[f"nutation{suffix}"] - ref["nutation"]) < 2e-5
        for k in STATE + ("h_angle", "nutation"):
            assert abs(truth[f"{k}{suffix}"] - ref[k]) <= 1e-8 * max(1.0, abs(ref[k])), (k, suffix)


def test_tilt_form_is_the_matrix_it_stands_for():
    """``principal_tilt_x, principal_tilt_y`` give the results of the products of ``Q diag(I) Q^T``."""
    body, torque, w0, t_f = CASES["oblate despin"]
    tilts = {"principal_tilt_x": np.array([4e-3]), "principal_tilt_y": np.array([-3e-3])}
    cols = {k: v for k, v in _columns(body[:3], torque, w0, t_f, products=False).items()} | tilts
    q = inertia._rotation_y(-3e-3 * np.ones(1)) @ inertia._rotation_x(4e-3 * np.ones(1))
    j = q[0] @ np.diag(body[:3]) @ q[0].T
    products = _columns((j[0, 0], j[1, 1], j[2, 2], j[0, 1], j[0, 2], j[1, 2]), torque, w0, t_f)
    a, b = sm.final_state(cols), sm.final_state(products)
    np.testing.assert_allclose(a.select_dtypes("number"), b.select_dtypes("number"), rtol=1e-11, atol=1e-13)
    assert a["principal_tilt"][0] == pytest.approx(math.hypot(4e-3, 3e-3), rel=1e-5)


def test_outputs_are_continuous_where_the_transverse_moments_meet():
    """Across ``Ix = Iy`` the transverse principal axes turn by 90 deg; the body outputs do not jump."""
    _, torque, w0, t_f = CASES["oblate spin-up"]
    rows = []
    for d in (-1e-6, 1e-6):
        rows.append(sm.final_state(_columns((2900.0 + d, 2900.0, 4183.0, 0.0, 4.2, -5.7), torque, w0, t_f)).iloc[0])
    for k in sm.OUTPUTS:
        assert abs(rows[0][k] - rows[1][k]) < 1e-9 * max(1.0, abs(rows[1][k])), k


@pytest.mark.parametrize(
    "extra, match",
    [
        ({"Ixz": 4000.0}, "Ixy, Ixz, Iyz: the inertia matrix must be positive definite"),
        ({"principal_tilt_x": 0.85}, "principal_tilt_x, principal_tilt_y: the principal z axis"),
        ({"Ixz": 1.0, "principal_tilt_y": 0.1}, "not both"),
        ({"Ixz": float("nan")}, "Ixz: must be finite"),
    ],
)
def test_bad_mass_properties_are_refused_naming_the_fields(extra, match):
    cols = _columns((2985.0, 2729.0, 4183.0), (-1.253, -1.494, 13.5), (0.0, 0.0, 0.33), 222.2, products=False)
    with pytest.raises(ValueError, match=match):
        sm.final_state(cols | {k: np.array([v]) for k, v in extra.items()})


def test_a_spin_axis_over_45_deg_from_body_z_is_refused():
    """Turned by 0.9 rad about a transverse axis between x and -y: every principal axis is more than
    45 deg from body z, the nearest the principal z at 51.6 deg."""
    k = np.array([1.0, -1.0, 0.0]) / math.sqrt(2)
    skew = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    q = np.eye(3) + math.sin(0.9) * skew + (1 - math.cos(0.9)) * skew @ skew
    j = q @ np.diag([2985.0, 2729.0, 4183.0]) @ q.T
    cols = _columns((j[0, 0], j[1, 1], j[2, 2], j[0, 1], j[0, 2], j[1, 2]), (0.0, 0.0, 13.5), (0, 0, 0.33), 10.0)
    with pytest.raises(ValueError, match="within 45 deg"):
        sm.final_state(cols)


def test_trajectory_with_products_matches_dop853_and_final_state():
    body, torque, w0, t_f = CASES["prolate spin-up"]
    cols = _columns(body, torque, w0, t_f)
    t = np.linspace(0.0, t_f, 5)  # the shape of the rerun's below: one program for both
    refs = [_reference(_matrix(body), [(torque, s)], w0)[-1] for s in t[1:]]
    for method, tol in (("analytic", 1e-5), ("numerical", 1e-9)):
        hist = sm.trajectory({k: v[0] for k, v in cols.items()}, t, method=method)
        for (_, row), ref in zip(hist.iloc[1:].iterrows(), refs):
            for k in STATE + ("h_angle", "nutation"):
                assert abs(row[k] - ref[k]) < (30 * tol if k == "phi_z" else tol), (method, k)
        end = sm.final_state(cols, method=method).iloc[0]
        for k in sm.OUTPUTS + ("principal_tilt",):
            assert hist.iloc[-1][k] == pytest.approx(end[k], rel=1e-9, abs=1e-12), (method, k)


ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "pipelines"))
import rerun  # noqa: E402
import run_mc  # noqa: E402
from _run_mc.schema import register  # noqa: E402

register()


def _compose(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="config", overrides=["experiment=ci_smoke", *overrides])


def _plain(*overrides):
    return OmegaConf.to_container(_compose(*overrides), resolve=True)


def test_a_spacecraft_with_zero_products_is_todays_plan():
    """Zero products (and none dispersed) take today's inputs, sampler and kernel: the same plan."""
    zero = ("spacecraft.Ixy=0.0", "spacecraft.Ixz=0", "spacecraft.Iyz=0.0")
    assert plan_and_run(_plain(*zero))[0] == plan_and_run(_plain())[0]
    assert plan_and_run(_plain())[0].mass == ()


def test_the_imbalanced_example_disperses_the_products_and_budgets_them(tmp_path):
    example = ("spacecraft=galileo_imbalanced", "uncertainty=galileo_mass_properties")
    plan, run = plan_and_run(_plain(*example))
    assert plan.mass == sm.PRODUCTS and plan.inputs[-3:] == sm.PRODUCTS
    assert "principal_tilt" in plan.outputs
    overrides = (*example, "n_samples=200", "truth_check.n_cases=8")
    assert run_mc.run(_compose(*overrides), tmp_path, list(overrides)) is not None
    cases = pd.read_parquet(tmp_path / "cases")
    assert cases[list(sm.PRODUCTS)].std().between([5.0, 2.5, 2.5], [20.0, 10.0, 10.0]).all()
    # every case against the truth with the full matrix: the truth check
    check = pd.read_parquet(tmp_path / "truth_check.parquet")
    assert (check["h_angle_error"].abs() < 1e-5).all() and (check["wz_error"].abs() < 2e-6).all()
    budget = pd.read_parquet(tmp_path / "budget.parquet")
    assert {"Ixy", "Ixz", "Iyz"} <= set(budget[budget.variable == "h_angle"].source)
    # rerun.py re-creates a case bit for bit (it raises otherwise), and its trajectories end at its row
    (case_dir,) = rerun.rerun(tmp_path, [3], points=5)
    hist, row = pd.read_parquet(case_dir / "trajectory.parquet"), cases.set_index("case_id").loc[3]
    assert hist["h_angle_analytic"].iloc[-1] == pytest.approx(row["h_angle"], rel=1e-9)
    assert abs(hist["h_angle_numerical"].iloc[-1] - row["h_angle"]) < 1e-5


def test_a_case_file_with_products_takes_them(tmp_path):
    path = tmp_path / "cases.csv"
    pd.DataFrame({"Ixz": [0.0, 4.2, -8.0], "wz0": [0.33, 0.331, 0.329]}).to_csv(path, index=False)
    plan, run = plan_and_run(_plain("uncertainty=from_file", f"uncertainty.path={path}"))
    assert plan.mass == sm.PRODUCTS and run.n_samples == 3
    bad = tmp_path / "bad.csv"
    pd.DataFrame({"Ixz": [0.0, 4000.0]}).to_csv(bad, index=False)
    with pytest.raises(ValueError, match="row 1.*positive definite"):
        plan_and_run(_plain("uncertainty=from_file", f"uncertainty.path={bad}"))


@pytest.mark.parametrize(
    "overrides, message",
    [
        (("spacecraft.Ixz=4000.0",), r"spacecraft \(nominal\): Ixy, Ixz, Iyz: the inertia matrix must be positive"),
        (("spacecraft.Ixz=1.0", "spacecraft.principal_tilt_x=0.01"), "spacecraft.Ixz: .*not both"),
        (("+uncertainty.dispersions.principal_tilt_y={dist: normal, scale: 0.01}", "spacecraft.Ixz=1.0"), "not both"),
        (("spacecraft.principal_tilt_x=0.9",), "principal_tilt_x, principal_tilt_y: the principal z axis"),
    ],
)
def test_bad_mass_properties_fail_at_plan_time(overrides, message):
    with pytest.raises(ValueError, match=message):
        plan_and_run(_plain(*overrides))


def test_a_dispersed_tilt_alone_gives_the_tilt_form():
    plan, _ = plan_and_run(_plain("+uncertainty.dispersions.principal_tilt_x={dist: normal, scale: 1.0e-3}"))
    assert plan.mass == sm.TILTS and plan.nominal_dict["principal_tilt_x"] == 0.0


def test_the_fused_kernel_refuses_products():
    cols = _columns(*CASES["oblate spin-up"])
    with pytest.raises(ValueError, match="Ixy: propagate takes principal axes"):
        sm.propagate({k: v for k, v in sm.as_columns(cols).items()})

"""Thrusters, not torques: the torque map against hand-derived cross products, the example layout against
Table 1, the Jacobian through the map against central differences, and bad entries named."""

import numpy as np
import pandas as pd
import pytest
from conftest import plan_and_run
from test_pipeline import _plain

import spinup_mc as sm
from spinup_mc.analysis import linear
from spinup_mc.dispersions.sampling import kernel_inputs, make_plan, sample
from spinup_mc.galileo import GALILEO
from spinup_mc.model import thrusters as thr

R, F = 1.5, 4.5


def _torque(entries, cg=(0.0, 0.0, 0.0), **values):
    ts = tuple(thr.Thruster(n, tuple(p), tuple(np.asarray(d) / np.linalg.norm(d))) for n, p, d, _ in entries)
    v = {**dict(zip(thr.CG, cg)), **values}
    for name, _, _, thrust in entries:
        v.setdefault(f"thrust_{name}", thrust)
        v.setdefault(f"tilt_{name}", 0.0)
        v.setdefault(f"azimuth_{name}", 0.0)
    return np.array([float(m) for m in thr.torque(v, ts)])


def test_a_tangential_pair_is_a_couple_whatever_the_centre_of_mass():
    pair = [("a", (R, 0, 0), (0, 1, 0), F), ("b", (-R, 0, 0), (0, -1, 0), F)]
    np.testing.assert_allclose(_torque(pair), [0, 0, 2 * F * R], atol=1e-15)
    np.testing.assert_allclose(_torque(pair, cg=(0.1, -0.2, 0.3)), [0, 0, 2 * F * R], atol=1e-14)  # no net force


def test_a_canted_thruster_and_a_tilted_one_are_the_same_cross_product():
    a = 0.1
    canted = [("c", (R, 0, 0), (0, np.cos(a), np.sin(a)), F)]
    np.testing.assert_allclose(_torque(canted), [0, -F * R * np.sin(a), F * R * np.cos(a)], rtol=1e-14)
    # d0 = y: u = unit(z x y) = -x, v = d0 x u = +z, so azimuth pi/2 tilts towards +z
    tilted = [("t", (R, 0, 0), (0, 1, 0), F)]
    np.testing.assert_allclose(_torque(tilted, tilt_t=a, azimuth_t=np.pi / 2), _torque(canted), atol=1e-14)
    # azimuth 0 tilts towards u = -x: the direction (-sin a, cos a, 0), torque F R cos(a) about z
    np.testing.assert_allclose(_torque(tilted, tilt_t=a, azimuth_t=0.0), [0, 0, F * R * np.cos(a)], atol=1e-14)


def test_the_tilt_basis_of_a_thruster_along_z():
    u, v = thr.Thruster("z", (0, 0, 0), (0.0, 0.0, 1.0)).basis  # u = unit(x x z) = -y, v = z x u = +x
    np.testing.assert_allclose(u, [0, -1, 0], atol=1e-15)
    np.testing.assert_allclose(v, [1, 0, 0], atol=1e-15)


def test_a_centre_of_mass_offset_with_a_net_force():
    one = [("a", (R, 0, 0), (0, 1, 0), F)]  # r - cg = (R, 0, -h): torque F (h, 0, R)
    np.testing.assert_allclose(_torque(one, cg=(0, 0, 0.2)), [F * 0.2, 0, F * R], atol=1e-14)
    np.testing.assert_allclose(_torque(one, cg=(0.3, 0, 0)), [0, 0, F * (R - 0.3)], atol=1e-14)


EXAMPLE = ("spacecraft=galileo_thrusters", "uncertainty=galileo_thrusters")


def test_the_example_layout_has_table_1_torques_and_the_defaults_nominal_final_state():
    plan, _ = plan_and_run(_plain(*EXAMPLE))
    default, _ = plan_and_run(_plain())
    nominal, want = plan.nominal_dict, default.nominal_dict
    for k in ("Mx", "My", "Mz"):
        assert abs(nominal[k] - GALILEO[k]) < 1e-12, k
    cols = {k: np.array([nominal[k]]) for k in sm.INPUTS}
    out = sm.final_state(cols).iloc[0]
    ref = sm.final_state({k: np.array([want[k]]) for k in sm.INPUTS}).iloc[0]
    for k in sm.OUTPUTS:
        assert abs(out[k] - ref[k]) <= 1e-12 * max(1.0, abs(ref[k])), k


def test_the_jacobian_through_the_torque_map_matches_central_differences():
    plan, _ = plan_and_run(_plain(*EXAMPLE))
    names = ["thrust_a", "tilt_a", "azimuth_b", "cg_z", "Iz"]
    nominal = dict(plan.nominal_dict, tilt_b=0.02)  # a tilted thruster b: its azimuth matters
    _, jac = linear.jacobian(nominal, names, torque_model="thrusters", thrusters=plan.thrusters)

    def outputs(x):
        v = {**nominal, **dict(zip(names, x))}
        cols = kernel_inputs({k: np.atleast_1d(v[k]) for k in v}, "thrusters", None, plan.thrusters)
        return sm.final_state({k: np.asarray(cols[k], dtype=float) for k in sm.INPUTS}, checkpoints=1)

    x0 = np.array([nominal[n] for n in names])
    f0 = np.abs(outputs(x0)[list(sm.OUTPUTS)].to_numpy()[0])
    for i, name in enumerate(names):
        h = 1e-6 * max(abs(x0[i]), 1e-2)
        up, down = x0.copy(), x0.copy()
        up[i] += h
        down[i] -= h
        fd = (outputs(up)[list(sm.OUTPUTS)].to_numpy() - outputs(down)[list(sm.OUTPUTS)].to_numpy())[0] / (2 * h)
        got = jac[name].loc[list(sm.OUTPUTS)].to_numpy()
        # atol: the differences' rounding, a few eps |f| / h (1e-8 for hz ~ 1, 1e-5 for phi_z ~ 150 rad)
        atol = np.maximum(max(1e-6 * np.abs(got).max(), 1e-7), 30 * np.finfo(float).eps * f0 / h)
        assert np.all(np.abs(got - fd) <= atol + 2e-4 * np.abs(fd)), (name, got, fd)


@pytest.mark.parametrize(
    "override, message",
    [
        ("spacecraft.thrusters.0.direction=[0,0,0]", r"spacecraft.thrusters\[0\].direction: must not be zero"),
        ("+uncertainty.dispersions.tilt_q={dist:normal,scale:0.01}", "uncertainty: tilt_q: cannot be dispersed"),
        ("+uncertainty.dispersions.Mx={dist:normal,scale:0.1}", "uncertainty: Mx: cannot be dispersed"),
        ("spacecraft.thrusters.1.name=a", r"spacecraft.thrusters\[1\].name: 'a' is used twice"),
        ("spacecraft.Mx=1.0", "spacecraft.Mx: torque_model=thrusters derives Mx, My, Mz"),
    ],
)
def test_bad_thruster_entries_are_named(override, message):
    with pytest.raises(ValueError, match=message):
        plan_and_run(_plain(*EXAMPLE, override))


def test_a_missing_thrust_is_named():
    sc = _plain(*EXAMPLE)["spacecraft"]
    del sc["thrusters"][1]["thrust"]
    with pytest.raises(ValueError, match=r"spacecraft.thrusters\[1\].thrust: missing \(N\)"):
        make_plan(sc, _plain()["maneuver"], {})


def test_the_parts_keep_the_physical_inputs_and_the_budget_names_them(tmp_path):
    from omegaconf import OmegaConf

    from spinup_mc.montecarlo.aggregation import aggregate_run
    from spinup_mc.montecarlo.chunks import run_cases

    cfg = _plain(*EXAMPLE, "experiment=ci_smoke", "truth_check.n_cases=0")
    plan, s = plan_and_run(cfg)
    run_cases(plan, s, tmp_path / "run", OmegaConf.to_yaml(OmegaConf.create(cfg)), progress=False)
    aggregate_run(tmp_path / "run")
    cases = pd.read_parquet(tmp_path / "run" / "cases")
    for k in ("thrust_a", "tilt_b", "azimuth_a", "cg_z", "Mx", "Mz"):
        assert k in cases and cases[k].nunique() > 1, k
    # the derived torques are the map of the sampled physical inputs
    row = cases.iloc[0]
    np.testing.assert_allclose(
        [row.Mx, row.My, row.Mz], [float(m) for m in thr.torque(row.to_dict(), plan.thrusters)], rtol=1e-13
    )
    sources = set(pd.read_parquet(tmp_path / "run" / "budget.parquet").source)
    assert {"tilt_a", "azimuth_b", "cg_x", "thrust_a,thrust_b", "Ix,Iy,Iz"} <= sources
    assert not sources & {"Mx", "My", "Mz"}


def test_cases_from_a_file_may_give_the_physical_columns(tmp_path):
    """A file of thrust and tilt values is the same run as the cases they give as torques."""
    sampled, _ = plan_and_run(_plain(*EXAMPLE))
    draw = sample(sampled, 3, np.arange(40))
    physical = ["thrust_a", "thrust_b", "tilt_a", "azimuth_a", "tilt_b", "azimuth_b", "cg_x", "cg_y", "cg_z"]
    pd.DataFrame({k: draw[k] for k in physical + ["Ix", "Iy", "Iz"]}).to_parquet(tmp_path / "cases.parquet")
    cfg = _plain(*EXAMPLE, "uncertainty=from_file", f"uncertainty.path={tmp_path / 'cases.parquet'}")
    _, s = plan_and_run(cfg)
    ids, cols = s.cases.inputs(next(s.cases.tables(64))[1], 0)
    for k in sm.INPUTS:
        np.testing.assert_allclose(cols[k], draw[k], rtol=1e-15, atol=1e-300, err_msg=k)
    pd.DataFrame({**{k: draw[k] for k in physical}, "Mz": draw["Mz"]}).to_parquet(tmp_path / "bad.parquet")
    with pytest.raises(ValueError, match="column Mz: derived from"):
        plan_and_run({**cfg, "uncertainty": {**cfg["uncertainty"], "path": str(tmp_path / "bad.parquet")}})

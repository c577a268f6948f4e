"""Smoke test of pipelines/validate.py at low resolution, written into tmp_path (never results/paper)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

import spinup_mc as sm
from spinup_mc.galileo import GALILEO

REPO = Path(__file__).resolve().parents[1]
ROWS = ("wx_eq5", "wy_eq5", "wx_bodewadt", "phi_x", "phi_y", "phi_z", "h_direction")
N_TIMES = 200


def scipy_wx(case, t):
    """wx from Euler's equations (1)-(3) by DOP853: a truth independent of the pipeline's diffrax."""
    inertia = np.array([case["Ix"], case["Iy"], case["Iz"]])
    torque = np.array([case["Mx"], case["My"], case["Mz"]])
    rhs = lambda _, w: (torque - np.cross(w, inertia * w)) / inertia  # noqa: E731
    w0 = [case["wx0"], case["wy0"], case["wz0"]]
    return solve_ivp(rhs, (0, t[-1]), w0, t_eval=t, method="DOP853", rtol=1e-12, atol=1e-15).y[0]


def test_validate_pipeline_low_resolution(tmp_path):
    out = tmp_path / "paper"
    committed = REPO / "results" / "paper" / "accuracy.csv"
    before = committed.stat().st_mtime_ns if committed.exists() else None
    cmd = [
        sys.executable,
        "pipelines/validate.py",
        "resolution=low",
        f"n_times={N_TIMES}",
        f"out_dir={out}",
        f"hydra.run.dir={tmp_path / 'hydra'}",
    ]
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    if before is not None:
        assert committed.stat().st_mtime_ns == before  # the committed results were not touched

    for name in ("accuracy.csv", "accuracy.md", "README_SECTION.md", "fig7_validity_regions.png"):
        assert (out / name).stat().st_size > 0, name
    pngs = sorted(p.name for p in out.glob("*.png"))
    for prefix in (
        "fig1_wx",
        "fig1_wy",
        "fig2_wx",
        "fig2_wy",
        "fig3_phi_x",
        "fig3_phi_y",
        "fig4_phi_x",
        "fig4_phi_y",
        "fig5_phi_z",
        "fig6_h_direction",
        "fig7_validity",
    ):
        assert any(p.startswith(prefix) for p in pngs), prefix
    readme = (out / "README_SECTION.md").read_text()
    for png in pngs:
        assert f"results/paper/{png}" in readme
    assert "python pipelines/validate.py" in readme and "make validate" in readme

    table = pd.read_csv(out / "accuracy.csv").set_index("quantity")
    assert {"max_rel_error", "paper_statement"} <= set(table.columns)
    assert set(ROWS) <= set(table.index)
    err = table["max_rel_error"]
    assert np.all(np.isfinite(err[list(ROWS)])) and np.all(err[list(ROWS)] > 0)
    # Sanity against the paper's statements (0.1 %, 0.5 %, 0.01 %) and the known Bodewadt failure.
    assert err["wx_eq5"] < 0.003 and err["wy_eq5"] < 0.003
    assert err["phi_x"] < 0.005 and err["phi_y"] < 0.005
    assert err["phi_z"] < 1e-4
    assert err["h_direction"] < 0.01
    assert 0.05 < err["wx_bodewadt"] < 1.0
    assert err["spin_axis_exp_u"] > 0.3  # exp(U) is wrong for variable spin (Case 3)
    assert table.loc["wx_eq5", "closed_form_vs_own_model"] < 1e-9
    assert table["note"].str.len().min() > 20

    # Recompute two entries from an independent truth at the pipeline's sample times.
    t = np.linspace(0.0, GALILEO["t_f"], N_TIMES)
    wx_true = scipy_wx(GALILEO, t)
    for method, row in (("analytic", "wx_eq5"), ("bodewadt", "wx_bodewadt")):
        wx = sm.trajectory(GALILEO, t, method=method, second_order=False)["wx"].to_numpy()  # the paper's form
        expected = np.abs(wx_true - wx).max() / np.abs(wx_true).max()
        assert abs(err[row] - expected) < 1e-3 * expected, (row, err[row], expected)

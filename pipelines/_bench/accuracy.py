"""Section 2: the analytic kernel against the diffrax truth and scipy's DOP853, at known accuracy.

All three are measured on the same Galileo-like cases against diffrax at a tight tolerance.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

import spinup_mc as sm
from spinup_mc.model.attitude import momentum_outputs

from .cases import galileo_like
from .throughput import API_CHECKPOINTS
from .timing import measure, timed


def rhs_312(_t, y, ix, iy, iz, mx, my, mz):
    """Euler's equations and the exact 3-1-2 kinematics (as ``spinup_mc.model.truth``), in scalar math."""
    wx, wy, wz, px, py, _ = y
    cy, sy = math.cos(py), math.sin(py)
    dpz = (cy * wz - sy * wx) / math.cos(px)
    return [
        (mx - (iz - iy) * wy * wz) / ix,
        (my - (ix - iz) * wz * wx) / iy,
        (mz - (iy - ix) * wx * wy) / iz,
        cy * wx + sy * wz,
        wy - math.sin(px) * dpz,
        dpz,
    ]


def scipy_states(cases, rtol, checkpoints):
    """Final states ``(n, 6)`` by DOP853, one case at a time (atol as the diffrax truth's)."""
    states = []
    for c in cases.itertuples():
        t_eval = c.t_f * np.arange(1, checkpoints + 1) / checkpoints
        y0 = [c.wx0, c.wy0, c.wz0, 0.0, 0.0, 0.0]  # galileo_like cases start at zero angles
        sol = solve_ivp(
            rhs_312,
            (0.0, c.t_f),
            y0,
            method="DOP853",
            t_eval=t_eval,
            rtol=rtol,
            atol=1e-3 * rtol,
            args=(c.Ix, c.Iy, c.Iz, c.Mx, c.My, c.Mz),
        )
        states.append(sol.y[:, -1])
    return np.array(states)


def state_outputs(cases, states):
    """``phi_x`` and unit H_N from final states, by the library's own attitude conventions."""
    inertia = jnp.asarray(cases[["Ix", "Iy", "Iz"]].to_numpy())
    w0 = jnp.asarray(cases[["wx0", "wy0", "wz0"]].to_numpy())
    s = jnp.asarray(states)
    out = jax.vmap(momentum_outputs)(inertia, s[:, :3], s[:, 3:], w0, jnp.zeros_like(w0))
    return pd.DataFrame({"phi_x": states[:, 3], **{k: np.asarray(out[k]) for k in ("hx", "hy", "hz")}})


def errors(got, ref):
    """Largest angle between the unit H vectors (rad) and largest |phi_x| error (rad)."""
    u, v = got[["hx", "hy", "hz"]].to_numpy(), ref[["hx", "hy", "hz"]].to_numpy()
    angle = np.arctan2(np.linalg.norm(np.cross(u, v), axis=1), np.sum(u * v, axis=1))
    return {
        "max_h_direction_err_rad": float(angle.max()),
        "max_phi_x_err_rad": float(np.max(np.abs(got["phi_x"].to_numpy() - ref["phi_x"].to_numpy()))),
    }


def _measured(method, cases, s, rtol):
    kept = {}
    run = lambda: kept.__setitem__("out", sm.final_state(cases, method=method, rtol=rtol))  # noqa: E731
    m = measure(run, s["repeats"], s["repeat_budget_s"])
    return m, kept["out"]


def _row(method, rtol, n, m, err):
    return {
        "method": method,
        "rtol": rtol,
        "n_cases": n,
        "compile_s": m.get("compile_s", np.nan),
        "steady_s": m["steady_s"],
        "cases_per_s": n / m["steady_s"],
        "cases_per_s_best": n / m.get("best_s", m["steady_s"]),
        **err,
    }


def accuracy(s):
    cases = galileo_like(s["n_diffrax"], s["seed"] + 1)
    m, truth = _measured("numerical", cases, {**s, "repeats": 1}, s["truth_rtol"])
    rows = [_row("diffrax (truth)", s["truth_rtol"], len(cases), m, errors(truth, truth))]
    for method, rtol in (("numerical", s["rtol"]), ("analytic", np.nan)):
        m, out = _measured(method, cases, s, s["rtol"])
        rows.append(_row("diffrax" if method == "numerical" else method, rtol, len(cases), m, errors(out, truth)))
    few = cases.iloc[: s["n_scipy"]].reset_index(drop=True)
    kept = {}
    seconds = timed(lambda: kept.__setitem__("y", scipy_states(few, s["rtol"], API_CHECKPOINTS)))
    err = errors(state_outputs(few, kept["y"]), truth.iloc[: len(few)].reset_index(drop=True))
    rows.append(_row("scipy DOP853", s["rtol"], len(few), {"steady_s": seconds}, err))
    table = pd.DataFrame(rows)
    diffrax_rate = table.loc[table.method == "diffrax", "cases_per_s"].iloc[0]
    table["speedup_vs_diffrax"] = table["cases_per_s"] / diffrax_rate
    print(table.to_string(index=False), flush=True)
    return table

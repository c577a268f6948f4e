"""Time histories of the Galileo case and the accuracy table (items 1-2 of the validation).

Besides each solution against the numerical truth, each closed form is compared with a DOP853
integration of its *own* model (Euler's eqs. 1-2 with eq. 4, small-angle kinematics 67; for
Bodewadt the symmetric body I_T = sqrt(Ix Iy)), so that an error can be told apart into the
evaluation of the formula and the approximation behind it.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
from scipy.integrate import cumulative_trapezoid, solve_ivp

import spinup_mc as sm
from spinup_mc.model import bodewadt as bw
from spinup_mc.model.attitude import dcm_312
from spinup_mc.model.dcm_truth import integrate_dcm

MODEL_RTOL = 1e-13


def approximate_model(case, t, ix, iy, exact_kinematics):
    """DOP853 states ``(wx, wy, wz, phi_x, phi_y, phi_z)`` of eqs. (1)-(2) with eq. (4) for ``wz``
    and either the small-angle 3-1-2 kinematics (67) or the exact ones."""
    iz, mx, my, wz_dot = case["Iz"], case["Mx"], case["My"], case["Mz"] / case["Iz"]

    def rhs(tt, y):
        wx, wy, px, py, pz = y
        wz = case["wz0"] + wz_dot * tt
        if exact_kinematics:
            dz = (np.cos(py) * wz - np.sin(py) * wx) / np.cos(px)
            d_angles = [np.cos(py) * wx + np.sin(py) * wz, wy - np.sin(px) * dz, dz]
        else:  # linearised in phi_x, phi_y: the model of eqs. (68)-(70)
            d_angles = [wx + wz * py, wy - wz * px, wz]
        return [(mx - (iz - iy) * wy * wz) / ix, (my - (ix - iz) * wz * wx) / iy, *d_angles]

    y0 = [case["wx0"], case["wy0"], 0.0, 0.0, 0.0]
    sol = solve_ivp(rhs, (0.0, t[-1]), y0, t_eval=t, method="DOP853", rtol=MODEL_RTOL, atol=1e-16)
    if not sol.success:
        raise RuntimeError(f"model integration failed: {sol.message}")
    wx, wy, px, py, pz = sol.y
    return pd.DataFrame(dict(t=t, wx=wx, wy=wy, wz=case["wz0"] + wz_dot * t, phi_x=px, phi_y=py, phi_z=pz))


def _unit_h(frame, case):
    """Unit H_N from a frame's rates and angles (for the model frames, which lack hx, hy, hz)."""
    inertia = jnp.array([case["Ix"], case["Iy"], case["Iz"]])
    w = jnp.asarray(frame[["wx", "wy", "wz"]].to_numpy())
    c = jax.vmap(dcm_312)(*(jnp.asarray(frame[k].to_numpy()) for k in ("phi_x", "phi_y", "phi_z")))
    h = jnp.einsum("nji,nj->ni", c, inertia * w)
    return np.asarray(h / jnp.linalg.norm(h, axis=1, keepdims=True))


def _angle(u, v):
    return np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), np.sum(u * v, axis=-1))


def histories(case, n_times, rtol):
    """All time histories on ``n_times`` samples of ``[0, t_f]`` (dict of frames and arrays)."""
    t = np.linspace(0.0, case["t_f"], n_times)
    # the paper's closed form: eqs. (4)-(5), (68)-(70) as printed (the second-order spin: sequence.py)
    paper = dict(rtol=rtol, second_order=False)
    h = {m: sm.trajectory(case, t, method=m, **paper) for m in ("numerical", "analytic", "bodewadt")}
    h["model"] = approximate_model(case, t, case["Ix"], case["Iy"], exact_kinematics=False)
    h["model_exact_kinematics"] = approximate_model(case, t, case["Ix"], case["Iy"], exact_kinematics=True)
    i_t = np.sqrt(case["Ix"] * case["Iy"])  # eq. (15)
    h["model_bodewadt"] = approximate_model(case, t, i_t, i_t, exact_kinematics=False)
    h["H"] = {name: h[name][["hx", "hy", "hz"]].to_numpy() for name in ("numerical", "analytic", "bodewadt")}
    h["H"]["model"] = _unit_h(h["model"], case)

    # Attitude: DCM truth, Bodewadt's exp(U) with U from the exact rates, Longuski's angles.
    inertia = jnp.array([case["Ix"], case["Iy"], case["Iz"]])
    torque = jnp.array([case["Mx"], case["My"], case["Mz"]])
    w0 = jnp.array([case["wx0"], case["wy0"], case["wz0"]])
    _, abg, a_truth = integrate_dcm(inertia, torque, w0, jnp.asarray(t), rtol=rtol)
    ana = h["analytic"]
    a_ana = jnp.swapaxes(
        jax.vmap(dcm_312)(*(jnp.asarray(ana[k].to_numpy()) for k in ("phi_x", "phi_y", "phi_z"))), 1, 2
    )
    a_exp_u = jax.vmap(bw.exp_u)(abg)
    h["att_exp_u"] = np.asarray(jax.vmap(bw.rotation_angle)(a_exp_u, a_truth))  # full DCM error
    h["att_analytic"] = np.asarray(jax.vmap(bw.rotation_angle)(a_ana, a_truth))
    # Spin-axis pointing (body z in inertial components, A e3): independent of the spin phase.
    z_truth = np.asarray(a_truth[:, :, 2])
    h["axis_exp_u"] = _angle(np.asarray(a_exp_u[:, :, 2]), z_truth)
    h["axis_analytic"] = _angle(np.asarray(a_ana[:, :, 2]), z_truth)
    h["tilt"] = _angle(z_truth, np.array([0.0, 0.0, 1.0]))  # body z from inertial z
    h["t"] = t
    return h


# paper_statement, paper_value (relative; NaN where the paper gives none)
PAPER = {
    "wx_eq5": ("about 0.1 % ('of the order of one tenth of one percent', Fig. 2)", 1e-3),
    "wy_eq5": ("not stated (wy follows from wx by the interchange rule below eq. 14)", np.nan),
    "wx_bodewadt": ("a few percent (Fig. 1)", 3e-2),
    "wy_bodewadt": ("not stated", np.nan),
    "phi_x": ("about 0.5 % ('of the order of one half of one percent', Fig. 4)", 5e-3),
    "phi_y": ("not stated (phi_x: about 0.5 %)", np.nan),
    "phi_z": ("about 0.01 % ('of the order of one hundredth of one percent')", 1e-4),
    "h_direction": ("not stated (the goal: H at the end of the maneuver from eqs. 5, 68-70)", np.nan),
    "h_direction_bodewadt": ("not stated", np.nan),
    "spin_axis_eq68_70": ("not stated", np.nan),
    "spin_axis_exp_u": ("incorrect for variable spin (Case 3, eqs. 52-53)", np.nan),
}


def _verdict(value, paper):
    if not np.isfinite(paper):
        return "The paper gives no number."
    ratio = value / paper
    if 1 / 3 <= ratio <= 3:
        return f"Agrees in order of magnitude with the paper ({ratio:.1f} times its figure)."
    word = "smaller" if ratio < 1 else "larger"
    return f"Differs: {1 / ratio if ratio < 1 else ratio:.0f} times {word} than the paper's figure."


def accuracy_table(h, case):
    """Rows of ``quantity, max_rel_error, paper_statement, paper_value, closed_form_vs_own_model, note``."""
    num, ana, bod = h["numerical"], h["analytic"], h["bodewadt"]
    mod, mod_exact, mod_b = h["model"], h["model_exact_kinematics"], h["model_bodewadt"]
    t = h["t"]
    scale = {c: np.abs(num[c]).max() for c in ("wx", "wy", "phi_x", "phi_y")}
    scale["phi_z"] = abs(num["phi_z"].iloc[-1])  # phi_z: relative to its final value

    def rel(a, b, c):
        return float(np.abs(np.asarray(a[c]) - np.asarray(b[c])).max() / scale[c])

    h_num = h["H"]["numerical"]
    h_scale = num["h_angle"].max()  # H direction: relative to its largest excursion from H(0)
    rel_h = lambda u: float(_angle(u, h_num).max() / h_scale)  # noqa: E731

    # Numbers behind the notes: the spin-rate error of eq. (4) and Bodewadt's symmetric constants.
    ix, iy, iz = case["Ix"], case["Iy"], case["Iz"]
    lam1, lam2 = (iz - iy) / ix, (iz - ix) / iy  # eq. (6)
    sigma, k = np.sqrt(lam1 * lam2), np.sqrt(lam1 / lam2)
    i_t = np.sqrt(ix * iy)
    lam_b = (iz - i_t) / i_t  # eq. (46) with I_T of eq. (15)
    spin_angle = case["wz0"] * t[-1] + 0.5 * case["Mz"] / iz * t[-1] ** 2
    drift = (lam_b - sigma) * spin_angle
    dwz = num["wz"].to_numpy() - mod["wz"].to_numpy()
    phase_eq4 = sigma * np.abs(cumulative_trapezoid(dwz, t, initial=0.0)).max()
    err_b = np.abs(num["wx"] - bod["wx"]).to_numpy() / scale["wx"]
    t_3pct = t[np.argmax(np.maximum.accumulate(err_b) > 0.03)] if err_b.max() > 0.03 else np.nan

    rows = {
        "wx_eq5": (rel(num, ana, "wx"), rel(mod, ana, "wx")),
        "wy_eq5": (rel(num, ana, "wy"), rel(mod, ana, "wy")),
        "wx_bodewadt": (rel(num, bod, "wx"), rel(mod_b, bod, "wx")),
        "wy_bodewadt": (rel(num, bod, "wy"), rel(mod_b, bod, "wy")),
        "phi_x": (rel(num, ana, "phi_x"), rel(mod, ana, "phi_x")),
        "phi_y": (rel(num, ana, "phi_y"), rel(mod, ana, "phi_y")),
        "phi_z": (rel(num, ana, "phi_z"), rel(mod, ana, "phi_z")),
        "h_direction": (rel_h(h["H"]["analytic"]), float(_angle(h["H"]["model"], h["H"]["analytic"]).max() / h_scale)),
        "h_direction_bodewadt": (rel_h(h["H"]["bodewadt"]), np.nan),
        "spin_axis_eq68_70": (float(h["axis_analytic"].max() / h["tilt"].max()), np.nan),
        "spin_axis_exp_u": (float(h["axis_exp_u"].max() / h["tilt"].max()), np.nan),
    }
    split = {c: (rel(mod_exact, mod, c), rel(num, mod_exact, c)) for c in ("phi_x", "phi_y", "phi_z")}

    def note(q, value, impl):
        eq4 = (
            f"The closed form reproduces its own model to {impl:.0e}, so the error is the model's: eq. (4) "
            f"drops the (Iy - Ix) wx wy / Iz term of eq. (3), a spin-rate error up to {np.abs(dwz).max():.1e} rad/s "
            f"and a nutation phase error up to {phase_eq4:.1e} rad."
        )
        if q in ("wx_eq5", "wy_eq5"):
            return f"{_verdict(value, PAPER[q][1])} {eq4}"
        if q in ("wx_bodewadt", "wy_bodewadt"):
            return (
                f"{_verdict(value, PAPER[q][1])} Bodewadt's formula is exact for its symmetric body ({impl:.0e}); "
                f"the error is I_T = sqrt(Ix Iy): the nutation frequency per unit spin becomes "
                f"(Iz - I_T)/I_T = {lam_b:.5f} instead of sqrt(lambda1 lambda2) = {sigma:.5f} "
                f"({lam_b / sigma - 1:+.2%}), "
                f"a phase drift of {drift:.2f} rad over the {spin_angle:.0f} rad of spin (2 sin(drift/2) = "
                f"{2 * np.sin(abs(drift) / 2):.0%} of the nutation amplitude); "
                f"the amplitude ratio k = sqrt(lambda1/lambda2) = "
                f"{k:.4f} becomes 1, and the quasi-steady forced rates wy = Mx/((Iz - Iy) wz), wx = -My/((Iz - Ix) wz) "
                f"change by {(iz - iy) / (iz - i_t) - 1:+.1%} and {(iz - ix) / (iz - i_t) - 1:+.1%} when Iy, Ix "
                f"become I_T. "
                + (
                    f"The wx error passes 3 % already at t = {t_3pct:.1f} s."
                    if q == "wx_bodewadt" and np.isfinite(t_3pct)
                    else ""
                )
            )
        if q == "phi_z":
            s67, s4 = split[q]
            return (
                f"{_verdict(value, PAPER[q][1])} Eq. (70) is the exact integral of eq. (4) ({impl:.0e} against "
                f"its model), so nothing in it is evaluated approximately; the error splits into the small-angle "
                f"terms of phi_z' (67) ({s67:.1e}) and eq. (4) ({s4:.1e}), which partly cancel. The paper's "
                f"figure is an order-of-magnitude remark on a plot not shown."
            )
        if q in split:
            s67, s4 = split[q]
            return (
                f"{_verdict(value, PAPER[q][1])} The closed form reproduces its small-angle model to {impl:.0e}; "
                f"the model error splits into the small-angle kinematics (67) ({s67:.1e}) and eq. (4) ({s4:.1e}), "
                f"which partly cancel."
                + (
                    " The paper's evaluation of the W integrals (ref. [2]) and its ACSL truth are not available, "
                    "so its larger figure cannot be traced further."
                    if value < PAPER[q][1] / 3
                    else ""
                )
            )
        if q == "h_direction":
            return (
                f"{_verdict(value, PAPER[q][1])} Angle between the analytic and true H_N over the largest angle "
                f"of H_N from H_N(0) ({h_scale:.2e} rad); the closed form reproduces its model's H to {impl:.0e}."
            )
        if q == "h_direction_bodewadt":
            return f"{_verdict(value, PAPER[q][1])} Bodewadt's rates and the small-angle angles of its symmetric body."
        tilt = f"the largest tilt of the body z axis ({h['tilt'].max():.2e} rad)"
        if q == "spin_axis_eq68_70":
            return (
                f"{_verdict(value, PAPER[q][1])} Angle between the spin axis A e3 of eqs. (68)-(70) and the "
                f"truth over {tilt}. The full DCM error, {h['att_analytic'].max():.1e} rad, is mostly the phi_z "
                f"error about the spin axis."
            )
        verdict = "Agrees with the paper" if value > 0.01 else "Differs from the paper"
        return (
            f"{verdict}: even with the exact rates in U, the spin axis of exp(U) (eqs. 18, 65) is off by up to "
            f"{h['axis_exp_u'].max():.1e} rad, {value:.0%} of {tilt}, because w(t) changes direction "
            f"(eq. 27 fails); full DCM error {h['att_exp_u'].max():.1e} rad."
        )

    records = []
    for q, (value, impl) in rows.items():
        statement, paper = PAPER[q]
        records.append(
            dict(
                quantity=q,
                max_rel_error=value,
                paper_statement=statement,
                paper_value=paper,
                closed_form_vs_own_model=impl,
                note=note(q, value, impl),
            )
        )
    return pd.DataFrame.from_records(records)


def markdown(table):
    """The table as Markdown (percentages), without a dependency on ``tabulate``."""

    def pct(x):
        return "" if not np.isfinite(x) else f"{100 * x:.3g} %"

    lines = [
        "| quantity | max_rel_error | paper_statement | closed form vs own model | note |",
        "|---|---|---|---|---|",
    ]
    for r in table.itertuples():
        lines.append(
            f"| `{r.quantity}` | {pct(r.max_rel_error)} | {r.paper_statement} | "
            f"{'' if not np.isfinite(r.closed_form_vs_own_model) else f'{r.closed_form_vs_own_model:.1e}'} | {r.note} |"
        )
    return "\n".join(lines) + "\n"

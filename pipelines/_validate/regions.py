"""Regions of validity (item 4): attitude error at t_f over the plane (tilt of M from w0, |M|).

The start is a pure spin ``w0 = wz0 z``; the torque ``M = |M| (sin(theta) e_t + cos(theta) z)`` is
tilted by ``theta`` towards Galileo's transverse torque direction ``e_t``, so ``theta = 0`` is the
condition ``w0 x M = 0`` of eqs. (38) and (61)-(64). Three panels, each error against a DCM truth:

* Bodewadt's exp(U) for his Case 4 (sphere, rates 58-60): exact on theta = 0 and 180 deg only.
* Bodewadt's exp(U) for the Galileo body, U from the *exact* rates: the failure of eq. (18) itself.
* Longuski's eqs. (5), (68)-(70) for the same body (``sm.final_state``, analytic vs numerical).
"""

import jax
import jax.numpy as jnp
import numpy as np

import spinup_mc as sm
from spinup_mc.model import bodewadt as bw
from spinup_mc.model.attitude import dcm_312
from spinup_mc.model.dcm_truth import integrate_dcm

FLOOR = 1e-16  # rad: plotted floor for exact (zero-error) points


def plane(case, thetas_deg, torques):
    """Grid columns (theta-major) of one plane: torque vectors and the cases for ``final_state``."""
    th, mag = np.meshgrid(np.radians(thetas_deg), torques, indexing="ij")
    e_t = np.array([case["Mx"], case["My"]]) / np.hypot(case["Mx"], case["My"])
    m = np.stack([mag * np.sin(th) * e_t[0], mag * np.sin(th) * e_t[1], mag * np.cos(th)], axis=-1).reshape(-1, 3)
    n = m.shape[0]
    cases = {k: np.full(n, case[k]) for k in ("Ix", "Iy", "Iz", "wz0", "t_f")}
    cases.update(Mx=m[:, 0], My=m[:, 1], Mz=m[:, 2], wx0=np.zeros(n), wy0=np.zeros(n))
    return m, cases


@jax.jit
def _exp_u_errors(inertia, torques, w0, t_f, rtol):
    """exp(U) from the exact rates, and for a sphere from (58)-(60), against the DCM truth at t_f."""
    ts = jnp.array([0.5, 1.0]) * t_f

    def one(m):
        _, abg, a = integrate_dcm(inertia, m, w0, ts, rtol=rtol)
        exact_rates = bw.rotation_angle(bw.exp_u(abg[-1]), a[-1])
        sphere = jnp.full(3, inertia[2])
        _, _, a_s = integrate_dcm(sphere, m, w0, ts, rtol=rtol)
        _, abg_s = bw.case4_kinetic_symmetry(t_f, sphere[0], m, w0)
        return exact_rates, bw.rotation_angle(bw.exp_u(abg_s), a_s[-1])

    return jax.vmap(one)(torques)


def _dcm_errors(analytic, numerical):
    angles = lambda f: [jnp.asarray(f[c].values) for c in ("phi_x", "phi_y", "phi_z")]  # noqa: E731
    a = jax.vmap(dcm_312)(*angles(analytic))
    b = jax.vmap(dcm_312)(*angles(numerical))
    return np.asarray(jax.vmap(bw.rotation_angle)(a, b))


def compute(case, grid, tilt_deg, sphere_tilt_deg, torque_range, rtol):
    """Error maps (rad, shape (grid, grid), theta along axis 0) for the three panels."""
    torques = np.logspace(np.log10(torque_range[0]), np.log10(torque_range[1]), grid)
    thetas = np.linspace(*tilt_deg, grid)
    sphere_thetas = np.linspace(*sphere_tilt_deg, grid)
    inertia = jnp.array([case["Ix"], case["Iy"], case["Iz"]])
    w0 = jnp.array([0.0, 0.0, case["wz0"]])

    m, cases = plane(case, thetas, torques)
    exp_u_body, _ = _exp_u_errors(inertia, jnp.asarray(m), w0, case["t_f"], rtol)
    m_s, _ = plane(case, sphere_thetas, torques)
    _, exp_u_sphere = _exp_u_errors(inertia, jnp.asarray(m_s), w0, case["t_f"], rtol)
    numerical = sm.final_state(cases, method="numerical", rtol=rtol)
    analytic = sm.final_state(cases, method="analytic")
    shape = (grid, grid)
    return {
        "torques": torques,
        "thetas": thetas,
        "sphere_thetas": sphere_thetas,
        "exp_u_sphere": np.asarray(exp_u_sphere).reshape(shape),
        "exp_u_body": np.asarray(exp_u_body).reshape(shape),
        "longuski": _dcm_errors(analytic, numerical).reshape(shape),
        "tilt_max": numerical["phi_xy_max"].to_numpy().reshape(shape),
        "t_f": float(case["t_f"]),
        "wz0": float(case["wz0"]),
        "galileo": (
            np.degrees(np.arctan2(np.hypot(case["Mx"], case["My"]), case["Mz"])),
            float(np.linalg.norm([case["Mx"], case["My"], case["Mz"]])),
        ),
    }


def figure(maps, path, dpi, small_angle, error_level):
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), constrained_layout=True)
    norm = LogNorm(vmin=1e-12, vmax=1.0)
    panels = [
        ("sphere_thetas", "exp_u_sphere", "Bodewadt exp(U), Case 4 sphere (rates 58-60)"),
        ("thetas", "exp_u_body", "Bodewadt exp(U), Galileo inertia, exact rates"),
        ("thetas", "longuski", "Longuski eqs. (5), (68)-(70), Galileo inertia"),
    ]
    for ax, (x_key, z_key, title) in zip(axes, panels):
        err = np.maximum(maps[z_key], FLOOR).T  # rows: torque, columns: theta
        mesh = ax.pcolormesh(maps[x_key], maps["torques"], err, norm=norm, cmap="viridis", shading="nearest")
        for th in (0.0, 180.0):
            if maps[x_key][0] <= th <= maps[x_key][-1]:
                ax.axvline(th, color="red", lw=2, label="w0 x M = 0, eqs. (38), (64)")
        if min(err.shape) > 1 and err.min() < error_level < err.max():
            cs = ax.contour(maps[x_key], maps["torques"], err, levels=[error_level], colors="orange", linewidths=1.5)
            ax.clabel(cs, fmt=f"{error_level:g} rad", fontsize=8)
        ax.set_yscale("log")
        ax.set_xlabel("angle between w0 and M, theta (deg)")
        ax.set_ylabel("torque |M| (N m)")
        ax.set_title(title, fontsize=10)
    for ax in axes[1:]:
        ax.plot(*maps["galileo"], marker="*", color="white", ms=14, mec="k", ls="none", label="Galileo, Table 1")
    if maps["tilt_max"].shape[0] > 1 and maps["tilt_max"].shape[1] > 1:
        tilt = maps["tilt_max"].T
        if tilt.min() < small_angle < tilt.max():
            cs = axes[2].contour(maps["thetas"], maps["torques"], tilt, levels=[small_angle], colors="w")
            axes[2].clabel(cs, fmt=f"max tilt {small_angle} rad", fontsize=8)
    handles, labels = axes[1].get_legend_handles_labels()
    uniq = dict(zip(labels, handles))
    axes[1].legend(uniq.values(), uniq.keys(), loc="lower left", fontsize=8)
    fig.colorbar(mesh, ax=axes, label="attitude (DCM rotation) error at t_f vs truth (rad)")
    fig.suptitle(
        f"Regions of validity: error of the attitude solutions at the end of a {maps['t_f']:.0f} s "
        f"maneuver (w0 = {maps['wz0']:g} rad/s along z)",
        fontsize=11,
    )
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def to_frame(maps):
    """Long table of the three error maps: ``panel, theta_deg, torque_Nm, error_rad``."""
    import pandas as pd

    frames = []
    for panel, x_key in (("exp_u_sphere", "sphere_thetas"), ("exp_u_body", "thetas"), ("longuski", "thetas")):
        th, mag = np.meshgrid(maps[x_key], maps["torques"], indexing="ij")
        frames.append(
            pd.DataFrame(dict(panel=panel, theta_deg=th.ravel(), torque_Nm=mag.ravel(), error_rad=maps[panel].ravel()))
        )
    return pd.concat(frames, ignore_index=True)


def valid_fraction(maps, panel, level):
    """Share of the plane's grid points where the attitude error is below ``level``."""
    return float(np.mean(maps[panel] < level))

"""Figures 1-4 of Longuski (1984) for the Galileo case, their wy / phi_y twins, the phi_z error,
the H direction and Bodewadt's exp(U) spin axis (PNG, Agg backend)."""

import numpy as np

from spinup_mc.reporting.plotting import pyplot

CASE = "Galileo spin-up, Table 1"


def _save(fig, path, dpi):
    plt = pyplot()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def _lines(path, dpi, t, series, ylabel, title, logy=False):
    """One line plot; ``logy`` also cuts the axis at 1e-9 (the truth's tolerance level)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.2), constrained_layout=True)
    for label, y, style in series:
        ax.plot(t, y, style, label=label, lw=1.2)
    if logy:
        ax.set_yscale("log")
        ax.set_ylim(bottom=1e-9)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    if len(series) > 1:
        ax.legend(fontsize=8)
    _save(fig, path, dpi)


def paper_figures(h, out, dpi):
    """Write the figures to ``out`` (a Path); returns their file names in order."""
    plt = pyplot()
    t, num, ana, bod = h["t"], h["numerical"], h["analytic"], h["bodewadt"]
    names = []

    def add(name, *args, **kw):
        _lines(out / name, dpi, t, *args, **kw)
        names.append(name)

    for c in ("wx", "wy"):
        add(
            f"fig1_{c}_bodewadt.png",
            [
                (f"{c} numerical (Euler eqs. 1-3)", num[c], "k-"),
                (f"{c} Bodewadt, symmetric body I_T = sqrt(Ix Iy) (eq. 15)", bod[c], "r--"),
            ],
            f"{c} (rad/s)",
            f"Fig. 1: Bodewadt's symmetric solution vs numerical {c} ({CASE})",
        )
    for c in ("wx", "wy"):
        add(
            f"fig2_{c}_eq5_error.png",
            [(f"{c} numerical - eq. (5)", num[c] - ana[c], "b-")],
            f"{c} error (rad/s)",
            f"Fig. 2: numerical minus eq. (5) {c} ({CASE})",
        )
    for c in ("phi_x", "phi_y"):
        add(
            f"fig3_{c}.png",
            [
                (f"{c} numerical (exact 3-1-2 kinematics)", num[c], "k-"),
                (f"{c} analytic, eqs. (68)-(69)", ana[c], "r--"),
            ],
            f"{c} (rad)",
            f"Fig. 3: analytic and numerical 3-1-2 angle {c} ({CASE})",
        )
    for c in ("phi_x", "phi_y"):
        add(
            f"fig4_{c}_error.png",
            [(f"{c} numerical - analytic", num[c] - ana[c], "b-")],
            f"{c} error (rad)",
            f"Fig. 4: numerical minus analytic (eqs. 68-69) {c} ({CASE})",
        )
    add(
        "fig5_phi_z_error.png",
        [("phi_z numerical - eq. (70)", num["phi_z"] - ana["phi_z"], "b-")],
        "phi_z error (rad)",
        f"phi_z error: numerical minus eq. (70) ({CASE})",
    )

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.6), constrained_layout=True)
    for label, key, style in (
        ("numerical", "numerical", "k-"),
        ("eqs. (5), (68)-(70)", "analytic", "r--"),
        ("Bodewadt, I_T = sqrt(Ix Iy)", "bodewadt", "g:"),
    ):
        hv = h["H"][key]
        ax1.plot(1e3 * hv[:, 0], 1e3 * hv[:, 1], style, label=label, lw=1.2)
        if key != "numerical":
            err = np.arctan2(
                np.linalg.norm(np.cross(hv, h["H"]["numerical"]), axis=1), np.sum(hv * h["H"]["numerical"], axis=1)
            )
            ax2.plot(t, np.maximum(err, 1e-16), style, label=f"{label} vs numerical", lw=1.2)
    ax2.plot(t, num["h_angle"], "k-", label="angle of H from H(0), numerical", lw=1.0)
    ax1.plot(0, 0, "ko", ms=4)
    ax1.set_xlabel("H_N / |H|, inertial x component (mrad)")
    ax1.set_ylabel("H_N / |H|, inertial y component (mrad)")
    ax1.set_title(f"Direction of H in inertial space over the maneuver ({CASE})", fontsize=10)
    ax1.set_aspect("equal", "datalim")
    ax2.set_yscale("log")
    ax2.set_ylim(bottom=1e-9)
    ax2.set_xlabel("time t (s)")
    ax2.set_ylabel("angle (rad)")
    ax2.set_title("H direction error against the numerical truth", fontsize=10)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    _save(fig, out / "fig6_h_direction.png", dpi)
    names.append("fig6_h_direction.png")

    add(
        "fig8_exp_u_spin_axis.png",
        [
            ("tilt of the body z axis from inertial z, truth", h["tilt"], "k-"),
            ("spin-axis error of Bodewadt's exp(U), exact rates (eqs. 18, 65)", h["axis_exp_u"], "r-"),
            ("spin-axis error of eqs. (68)-(70)", h["axis_analytic"], "b-"),
        ],
        "angle (rad)",
        f"Bodewadt's attitude solution fails for variable spin ({CASE})",
        logy=True,
    )
    return names

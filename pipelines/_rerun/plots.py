"""Trajectory table and figure of one rerun case (closed form and numerical truth)."""

from pathlib import Path

import numpy as np
import pandas as pd

import spinup_mc as sm
from spinup_mc.reporting.plotting import pyplot

METHODS = ("analytic", "numerical")
_PANELS = (  # (columns, label, scale to the plotted unit)
    (("wx", "wy"), "transverse rates (mrad/s)", 1e3),
    (("wz",), "spin rate wz (rad/s)", 1.0),
    (("phi_x", "phi_y"), "3-1-2 angles phi_x, phi_y (mrad)", 1e3),
    (("hx", "hy"), "H direction: inertial hx, hy (mrad)", 1e3),
)


def trajectories(case: dict, points: int, rtol: float, sequence=sm.SINGLE_BURN) -> pd.DataFrame:
    """Columns ``t`` and ``<output>_<method>`` for the closed form and the truth, 0 to t_f (through
    every phase of a ``sequence``); for a pulse train, at the end of each of its gates and pulses
    (``sm.phase_ends``, each method on its own gates; ``t`` the closed form's)."""
    if sequence.trains:
        ends = {m: sm.phase_ends(case, sequence=sequence, method=m, rtol=rtol) for m in METHODS}
        frame = pd.DataFrame({"t": ends["analytic"]["t"]})
        for method, rows in ends.items():
            for name in sm.OUTPUTS:
                frame[f"{name}_{method}"] = rows[name].to_numpy()
        return frame
    t = np.linspace(0.0, case["t_f"], points)
    frame = pd.DataFrame({"t": t})
    for method in METHODS:
        hist = sm.trajectory(case, t, method=method, rtol=rtol, sequence=sequence)
        for name in sm.OUTPUTS + ("phi_xy_max",):
            frame[f"{name}_{method}"] = hist[name].to_numpy()
    return frame


def figure(frame: pd.DataFrame, path: Path, title: str) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(len(_PANELS), 1, figsize=(7, 9), sharex=True)
    for ax, (names, label, scale) in zip(axes, _PANELS):
        for i, name in enumerate(names):
            for method, style in zip(METHODS, ("-", "--")):
                ax.plot(
                    frame.t, frame[f"{name}_{method}"] * scale, style, color=f"C{i}", lw=1, label=f"{name} {method}"
                )
        ax.set_ylabel(label, fontsize=8)
        ax.legend(fontsize=7, ncol=2)
    axes[-1].set_xlabel("t (s)")
    axes[0].set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)

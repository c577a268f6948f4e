"""The sky figure of a maneuver that turns H: the path of H for the nominal and a sample of cases, the
target, and each requirement's circle on ``h_error`` about it.

The sky is drawn in the azimuthal equidistant projection about the target: a direction ``u`` at the
angle ``theta`` from the target lies at ``theta (cos a, sin a)``, ``a`` its azimuth about the target
from the plane of the target and the maneuver's reference (``model.pointing.tangent_basis``), so a
circle of ``h_error`` is a circle and the start lies at the commanded precession from the centre.
"""

from typing import NamedTuple

import numpy as np

from ..model.attitude import angle_between
from ..model.pointing import Pointing, tangent_basis
from .plotting import figure


class Sky(NamedTuple):
    paths: np.ndarray  # (cases, points, 3): the unit H of the nominal (first) and a sample of cases
    ends: np.ndarray | None  # (n, 3): the end H of every kept case, None without rows
    pointing: Pointing
    reference: tuple[float, float, float]
    circles: tuple[tuple[str, float], ...]  # (requirement name, h_error max in rad)


def _projected(u, pointing, reference):
    """``(x, y)`` (deg) of the unit vectors ``u`` ``(..., 3)`` (see the module)."""
    target = np.asarray(pointing.target)
    e1, e2 = tangent_basis(target, reference)
    theta = angle_between(np.moveaxis(u, -1, 0), target)
    a = np.arctan2(u @ e2, u @ e1)
    return np.rad2deg(theta * np.cos(a)), np.rad2deg(theta * np.sin(a))


def sky_figure(path, sky: Sky):
    """``sky.png``: the whole turn, and the end about the target with the requirements' circles."""
    plt, fig, axes = figure((10, 4.8), 2)
    ring = np.linspace(0, 2 * np.pi, 200)
    for ax, zoom in zip(axes, (False, True)):
        for i, p in enumerate(sky.paths):
            x, y = _projected(p, sky.pointing, sky.reference)
            if i == 0:
                ax.plot(x, y, "-", color="k", lw=1.2, zorder=3, label="nominal")
            else:
                ax.plot(x, y, "-", color="C0", lw=0.5, alpha=0.5, label="kept cases" if i == 1 else None)
        if sky.ends is not None and zoom:
            x, y = _projected(sky.ends, sky.pointing, sky.reference)
            ax.plot(x, y, ".", ms=2, color="C1", alpha=0.4, label="end H, kept cases")
        for k, (name, radius) in enumerate(sky.circles):
            r = np.rad2deg(radius)
            ax.plot(
                r * np.cos(ring), r * np.sin(ring), "--", color=f"C{3 + k}", label=f"{name}: h_error <= {r:.3g} deg"
            )
        ax.plot(0, 0, "x", color="C3", ms=9, mew=2, label="target")
        x0, y0 = _projected(np.asarray(sky.pointing.start), sky.pointing, sky.reference)
        ax.plot(x0, y0, "o", color="k", ms=5, label="start H (nominal)")
        if zoom:
            r = np.rad2deg(max([radius for _, radius in sky.circles], default=0.0))
            if sky.ends is not None:
                x, y = _projected(sky.ends, sky.pointing, sky.reference)
                r = max(r, float(np.max(np.hypot(x, y))))
            title = "About the target"
        else:
            r, title = float(np.hypot(x0, y0)), "The turn of H"
        ax.set(xlim=(-1.15 * r, 1.15 * r), ylim=(-1.15 * r, 1.15 * r), title=title)
        ax.set(xlabel="deg, in the plane of the target and the reference", ylabel="deg, normal to it")
        ax.set_aspect("equal")
        ax.legend(fontsize=7, loc="upper right")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def sky_section(sky: Sky | None) -> list[str]:
    if sky is None:
        return []
    return [
        "## H on the sky",
        "",
        f"The path of H for the nominal and {len(sky.paths) - 1} kept cases, after every pulse (H holds through a "
        "coast), in the azimuthal equidistant projection about the target (`h_error` is the distance from the "
        "centre); the requirements' circles; the end H of every kept case (right).",
        "",
        "![sky](sky.png)",
        "",
    ]

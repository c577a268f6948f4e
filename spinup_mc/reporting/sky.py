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
from . import figures
from .plotting import draw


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
    """``sky.png`` (``figures.sky``) sent to the figure process, projected here: its future."""
    ends = None if sky.ends is None else _projected(sky.ends, sky.pointing, sky.reference)
    paths = [_projected(p, sky.pointing, sky.reference) for p in sky.paths]
    start = _projected(np.asarray(sky.pointing.start), sky.pointing, sky.reference)
    return draw(figures.sky, path, paths, ends, start, sky.circles)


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

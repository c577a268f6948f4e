"""Where a maneuver points H: its target and the outputs measured from it.

A maneuver that turns the spin axis states a ``Pointing``: the unit direction of H it commands
(``target``) and the nominal's H at its start (``start``), both in the maneuver's inertial frame N
(the body frame at the start). At the end of every phase, ``h_error`` is the angle of H from the
target and ``precession`` the angle of H from ``start`` (``h_angle`` measures from each case's own
start H, which its dispersed start rates move). A commanded target is ``commanded``'s direction: a
turn of ``start`` by the precession angle toward an azimuth about it, measured as ``frames.sun_phase``
measures a spin phase, from the plane of ``start`` and the inertial ``reference``.
"""

from typing import NamedTuple

import numpy as np

from .attitude import angle_between
from .columns import POINTING


class Pointing(NamedTuple):
    target: tuple[float, float, float]  # the commanded unit H, in N
    start: tuple[float, float, float]  # the nominal's unit H at the start, in N


def tangent_basis(axis, reference):
    """``(e1, e2)``: the unit vectors normal to ``axis`` (unit), ``e1`` in the plane of ``axis`` and
    ``reference``, ``e2 = axis x e1`` (so an azimuth grows right-handed about ``axis``)."""
    axis, reference = np.asarray(axis, float), np.asarray(reference, float)
    e1 = reference - (reference @ axis) * axis
    norm = np.linalg.norm(e1)
    if not norm > 1e-9 * np.linalg.norm(reference):
        raise ValueError("maneuver.reference: must not be parallel to the start's H (the azimuth's origin)")
    e1 = e1 / norm
    return e1, np.cross(axis, e1)


def commanded(start, reference, precession, azimuth) -> tuple[float, float, float]:
    """The unit direction ``precession`` (rad) from ``start`` at ``azimuth`` (rad) about it (see the module)."""
    e1, e2 = tangent_basis(start, reference)
    turn = np.cos(azimuth) * e1 + np.sin(azimuth) * e2
    out = np.cos(precession) * np.asarray(start, float) + np.sin(precession) * turn
    return tuple(float(v) for v in out / np.linalg.norm(out))


def pointing_outputs(h, pointing: Pointing) -> dict:
    """``h_error`` and ``precession`` (rad) of the unit H ``h = (hx, hy, hz)`` (arrays, in N)."""
    return dict(zip(POINTING, (angle_between(h, pointing.target), angle_between(h, pointing.start))))

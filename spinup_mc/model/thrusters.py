"""Body-fixed thrusters and their torque about the centre of mass.

A thruster ``i`` at ``position_i`` (body frame, m) fires ``thrust_i`` (N) along the unit direction
``d_i``; with the centre of mass at ``cg`` the torque is ``M = sum_i thrust_i (position_i - cg) x d_i``.
A misaligned thruster's direction is its nominal ``d0`` tilted by ``tilt`` (rad) towards ``azimuth``
(rad): with ``u = unit(e_z x d0)`` (``unit(e_x x d0)`` where ``d0`` is along z) and ``v = d0 x u``,
``d = cos(tilt) d0 + sin(tilt) (cos(azimuth) u + sin(azimuth) v)``.
"""

from dataclasses import dataclass

import numpy as np

from .arrays import array_module
from .attitude import cross

CG = ("cg_x", "cg_y", "cg_z")


def variables(name: str) -> tuple[str, str, str]:
    """The dispersible inputs of thruster ``name``: its thrust, tilt and azimuth."""
    return f"thrust_{name}", f"tilt_{name}", f"azimuth_{name}"


@dataclass(frozen=True)
class Thruster:
    name: str
    position: tuple[float, float, float]  # m, body frame
    direction: tuple[float, float, float]  # unit vector d0

    @property
    def basis(self) -> tuple[np.ndarray, np.ndarray]:
        """``(u, v)``: the tilt directions of ``d0`` (``azimuth`` 0 and pi/2)."""
        d0 = np.asarray(self.direction)
        u = np.cross([0.0, 0.0, 1.0], d0)
        if np.linalg.norm(u) < 1e-12:  # d0 along z
            u = np.cross([1.0, 0.0, 0.0], d0)
        u = u / np.linalg.norm(u)
        return u, np.cross(d0, u)


def direction(t: Thruster, tilt, azimuth):
    """The unit direction of ``t`` tilted by ``tilt`` towards ``azimuth`` (three arrays)."""
    u, v = t.basis
    d0 = t.direction
    xp = array_module(tilt, azimuth)
    c, s, ca, sa = xp.cos(tilt), xp.sin(tilt), xp.cos(azimuth), xp.sin(azimuth)
    return tuple(c * d0[k] + s * (ca * u[k] + sa * v[k]) for k in range(3))


def torque(values, thrusters):
    """``(Mx, My, Mz)`` of ``thrusters`` from the inputs ``thrust_<name>``, ``tilt_<name>``,
    ``azimuth_<name>`` and ``cg_x, cg_y, cg_z`` in ``values`` (arrays or scalars, jit/vmap/grad)."""
    cg = [values[k] for k in CG]
    total = [0.0, 0.0, 0.0]
    for t in thrusters:
        thrust, tilt, azimuth = (values[k] for k in variables(t.name))
        d = direction(t, tilt, azimuth)
        r = [t.position[k] - cg[k] for k in range(3)]
        arm = cross(r, d)
        total = [total[k] + thrust * arm[k] for k in range(3)]
    return tuple(total)

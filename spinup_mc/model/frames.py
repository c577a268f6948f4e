"""Phase frames: every phase of a maneuver starts in its own frame, the attitude at its start.

The closed form is linear in the tilt ``psi = phi_x + i phi_y`` (eqs. 68-70): it holds for what one
phase turns the body by, not for the whole maneuver's turn. So each case carries ``C_PN``, the frame
of its current phase from the maneuver's inertial frame N, and a state row whose angles are taken
from P. At a phase start the row's attitude ``C_BN = dcm_312(phi) C_PN`` is written again as
``dcm_312(0, 0, phi_z) C_P'N`` (``restart``): the tilt is zero, the spin angle ``phi_z`` runs on, and

    C_P'N = R3(phi_z)^T dcm_312(phi_x, phi_y, 0) R3(phi_z) C_PN.

``attitude`` gives the 3-1-2 angles of ``dcm_312(phi) C_PN`` from N (``phi_z`` the one nearest the
row's running spin angle). The principal axes of a body with products of inertia are the same
mechanism: their start frame ``C_PN = c C_BN(0)`` (``inertia.start_frame``) is the first phase's
frame, and ``c^T`` takes the rows back to the body frame (``inertia.to_body``).

A frame is an array ``(..., 3, 3)`` (NumPy on the host, JAX inside a kernel), or None for the
identity: a case that starts untilted, in principal axes, keeps its numbers bit for bit through the
first phase. The rotations are exact changes of variable: the numerical truth restarts in them too,
so its 3-1-2 kinematics stay regular whatever the maneuver turns, as long as one phase turns less
than 90 deg.
"""

import numpy as np

from .arrays import array_module
from .attitude import dcm_312


def product(a, b):
    """``a @ b`` of 3x3 stacks ``(..., 3, 3)``: inside a kernel (JAX) as sums of products, since a matmul
    per case is one tiny product call each, which costs more than the physics; NumPy's matmul on the host
    (3x faster there than the sums)."""
    if array_module(a, b) is np:
        return a @ b
    return (a[..., :, :, None] * b[..., None, :, :]).sum(axis=-2)


def spin_frame(phi_z):
    """``R3(phi_z)`` ``(..., 3, 3)``: the attitude of an untilted row in its frame."""
    xp = array_module(phi_z)
    c, s, z, o = xp.cos(phi_z), xp.sin(phi_z), 0.0 * phi_z, 1.0 + 0.0 * phi_z
    return xp.moveaxis(xp.stack([xp.stack([c, s, z]), xp.stack([-s, c, z]), xp.stack([z, z, o])]), (0, 1), (-2, -1))


def matrices(phi_x, phi_y, phi_z):
    """``dcm_312`` as ``(..., 3, 3)``."""
    return array_module(phi_x, phi_y, phi_z).moveaxis(dcm_312(phi_x, phi_y, phi_z), (0, 1), (-2, -1))


def restart(phi_x, phi_y, phi_z, frame=None):
    """``C_P'N`` of a phase that starts at the row's angles ``phi`` in the frame ``frame`` (see the
    module). ``dcm_312(phi_x, phi_y, 0) - 1`` is formed first, so an untilted row keeps its frame exactly."""
    xp = array_module(phi_x, phi_y, phi_z, *(() if frame is None else (frame,)))
    eye = xp.eye(3)
    r3 = spin_frame(phi_z)
    tilt = matrices(phi_x, phi_y, 0.0 * phi_z) - eye
    turn = product(product(xp.swapaxes(r3, -1, -2), tilt), r3)
    return eye + turn if frame is None else frame + product(turn, frame)


def angles_312(m, phi_z_near):
    """The 3-1-2 angles of the DCMs ``m`` (``(..., 3, 3)``, ``dcm_312``), ``phi_z`` the one nearest
    ``phi_z_near`` (NumPy or JAX)."""
    xp = array_module(m)
    phi_x = xp.arctan2(m[..., 1, 2], xp.hypot(m[..., 1, 0], m[..., 1, 1]))
    phi_y = xp.arctan2(-m[..., 0, 2], m[..., 2, 2])
    turn = xp.arctan2(-m[..., 1, 0], m[..., 1, 1]) - phi_z_near
    return phi_x, phi_y, phi_z_near + xp.arctan2(xp.sin(turn), xp.cos(turn))


def attitude(phi_x, phi_y, phi_z, frame=None):
    """The 3-1-2 angles from N of the row's angles ``phi`` taken in ``frame`` (``phi`` itself for None);
    ``phi_z`` runs on from the row's, turned by the frame's own spin angle."""
    if frame is None:
        return phi_x, phi_y, phi_z
    xp = array_module(phi_x, phi_y, phi_z, frame)
    own = xp.arctan2(-frame[..., 1, 0], frame[..., 1, 1])
    return angles_312(product(matrices(phi_x, phi_y, phi_z), frame), phi_z + own)


def sun_phase(c_bn, reference):
    """The spin phase a sun sensor measures (rad, NumPy or JAX) at the attitudes ``c_bn`` ``(..., 3, 3)``:
    the angle about body z from the plane of body z and the inertial ``reference`` direction (unit, 3)
    to body x, growing with a spin about +z. A train's pulses centre on it (``sequence.Train``)."""
    r = (c_bn * array_module(c_bn).asarray(reference)).sum(axis=-1)  # C_BN r, as sums of products
    return array_module(c_bn).arctan2(-r[..., 1], r[..., 0])

"""3-1-2 attitude and angular momentum (conventions of ../shared/paper/NOTES.md).

``C_BN = R2(phi_y) R1(phi_x) R3(phi_z)`` maps inertial to body components; the inertial frame is
the body frame at t = 0 when the initial angles are zero; ``H_N = C_BN^T diag(I) w``.
"""

from .arrays import array_module
from .trig import sincos


def dcm_rows(phi_x, phi_y, phi_z):
    """The rows of ``dcm_312`` as nested tuples (a kernel's form of a matrix): its users take it apart
    again, and from a stacked matrix XLA's fusion then recomputes the whole end state for every element
    (1.7x the kernel's time)."""
    (sx, cx), (sy, cy), (sz, cz) = sincos(phi_x), sincos(phi_y), sincos(phi_z)
    return (
        (cy * cz - sy * sx * sz, cy * sz + sy * sx * cz, -sy * cx),
        (-cx * sz, cx * cz, sx),
        (sy * cz + cy * sx * sz, sy * sz - cy * sx * cz, cy * cx),
    )


def dcm_312(phi_x, phi_y, phi_z):
    """``C_BN = R2(phi_y) R1(phi_x) R3(phi_z)`` (frame rotations: phi_z about 3, then phi_x about 1,
    then phi_y about 2), multiplied out so that it vectorises without scatters (NumPy for NumPy angles)."""
    xp = array_module(phi_x, phi_y, phi_z)
    return xp.stack([xp.stack(row) for row in dcm_rows(phi_x, phi_y, phi_z)])


def kinematics_312(phi, w):
    """Exact 3-1-2 angle rates ``(phi_x', phi_y', phi_z')`` from body rates ``w`` (three components each)."""
    (sx, cx), (sy, cy) = sincos(phi[0]), sincos(phi[1])
    dphi_z = (cy * w[2] - sy * w[0]) / cx
    dphi_x = cy * w[0] + sy * w[2]
    dphi_y = w[1] - sx * dphi_z
    return dphi_x, dphi_y, dphi_z


def _to_inertial(c, v):
    """``C^T v`` as sums of products: under vmap a 3x3 matmul is one tiny product per case."""
    return [c[0][j] * v[0] + c[1][j] * v[1] + c[2][j] * v[2] for j in range(3)]


def cross(u, v):
    """``u x v`` of three components each, as a tuple."""
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def angle_between(u, v):
    """Angle between two vectors, accurate at small angles (atan2 of |u x v| and u . v)."""
    return array_module(*u, *v).arctan2(_norm(cross(u, v)), u[0] * v[0] + u[1] * v[1] + u[2] * v[2])


def _norm(v):
    return array_module(*v).sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def momentum_outputs(inertia, w, phi, w0, phi0):
    """Unit H_N, its angle from H_N(0), and the nutation angle (spin axis to H) at the end state
    (``inertia``: the principal moments; ``momentum_of`` for any body-frame H).

    When H_N(0) = 0 (start at rest) the reference direction is the inertial z axis.
    """
    return momentum_of(inertia * w, phi, inertia * w0, phi0)


def momentum_of(h_body, phi, h0_body, phi0):
    """``momentum_outputs`` of the body-frame H at the angles ``phi``, H(0) at ``phi0``."""
    xp = array_module(*h_body, *phi)
    h_n = _to_inertial(dcm_rows(*phi), h_body)
    h0 = _to_inertial(dcm_rows(*phi0), h0_body)
    at_rest = h0[0] * h0[0] + h0[1] * h0[1] + h0[2] * h0[2] == 0
    h0 = [xp.where(at_rest, 0.0, h0[0]), xp.where(at_rest, 0.0, h0[1]), xp.where(at_rest, 1.0, h0[2])]
    norm = _norm(h_n)
    return {
        "hx": h_n[0] / norm,
        "hy": h_n[1] / norm,
        "hz": h_n[2] / norm,
        "h_angle": angle_between(h_n, h0),
        # nutation: half-cone angle between H and the spin axis (+z or -z, whichever spins)
        "nutation": xp.arctan2(xp.hypot(h_body[0], h_body[1]), xp.abs(h_body[2])),
    }

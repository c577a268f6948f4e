"""Mass properties as a spacecraft has them: the inertia matrix in the body frame, where the
thrusters, the sensors and the outputs are, and its principal axes, where Euler's equations (1)-(3)
and the closed form hold.

Two forms of the same thing (host-side NumPy; each case its own):

* products: ``J = [[Ix, Ixy, Ixz], [Ixy, Iy, Iyz], [Ixz, Iyz, Iz]]`` in the body frame (kg m^2; a
  product of inertia ``P_xy = int x y dm`` enters as ``Ixy = -P_xy``);
* tilts (Basilisk's): ``Ix, Iy, Iz`` are the principal moments, and the principal frame is the body
  frame turned by ``principal_tilt_x`` about body x, then ``principal_tilt_y`` about body y (rad):
  ``J = Q diag(Ix, Iy, Iz) Q^T`` with ``Q = R_y(principal_tilt_y) R_x(principal_tilt_x)`` (active).

``Frames.c`` holds the principal axes as rows in body components (``v_p = c v_b``): ``Q``'s columns
in the tilt form; in the products form the principal z axis is the one nearest body z (its z component
positive), and the transverse pair is the one turned least about it from body x and y (by at most
45 deg), so a case's frame moves continuously with its inputs except where the transverse moments
swap labels (there, and where ``Ix = Iy`` leaves the pair arbitrary, the body-frame outputs do not
depend on the choice beyond the model's accuracy).
"""

from typing import NamedTuple

import numpy as np

from .arrays import array_module
from .attitude import momentum_of
from .columns import PRODUCTS, TILTS
from .frames import angles_312, matrices

MAX_TILT = np.pi / 4  # rad: within it the spin axis is surely the principal axis nearest body z


def mass_form(names) -> tuple[str, ...]:
    """The mass-property columns among ``names``: ``PRODUCTS``, ``TILTS`` or ``()`` (principal axes)."""
    products, tilts = [n for n in PRODUCTS if n in names], [n for n in TILTS if n in names]
    if products and tilts:
        raise ValueError(
            f"{products[0]}, {tilts[0]}: give the products of inertia {PRODUCTS} or the principal tilts "
            f"{TILTS}, not both"
        )
    return PRODUCTS if products else TILTS if tilts else ()


class Frames(NamedTuple):
    """Each case's principal moments ``(n, 3)`` and principal axes ``c`` ``(n, 3, 3)`` (rows, body components)."""

    moments: np.ndarray
    c: np.ndarray

    @property
    def tilt(self) -> np.ndarray:
        """``principal_tilt``: the angle between the principal and the body z axes (rad)."""
        return np.arctan2(np.hypot(self.c[:, 2, 0], self.c[:, 2, 1]), self.c[:, 2, 2])


def _rotation_x(a):
    c, s, z, o = np.cos(a), np.sin(a), np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def _rotation_y(a):
    c, s, z, o = np.cos(a), np.sin(a), np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def _tilted(cols) -> np.ndarray:
    """``Q`` of the tilt form: its columns the principal axes in body components."""
    return _rotation_y(cols["principal_tilt_y"]) @ _rotation_x(cols["principal_tilt_x"])


_PAIRS = ((0, 1), (0, 2), (1, 2))  # the off-diagonal entries, in the order of PRODUCTS


def inertia_matrix(cols) -> np.ndarray:
    """``J`` ``(n, 3, 3)`` in the body frame, of either form (the diagonal one without mass columns)."""
    diagonal = np.stack([cols["Ix"], cols["Iy"], cols["Iz"]], -1)
    form = mass_form(cols)
    if form == TILTS:
        q = _tilted(cols)
        return (q * diagonal[:, None, :]) @ np.swapaxes(q, 1, 2)
    j = diagonal[:, :, None] * np.eye(3)
    if form == PRODUCTS:
        for (a, b), name in zip(_PAIRS, PRODUCTS):
            j[:, a, b] = j[:, b, a] = cols[name]
    return j


def matrix_columns(cols) -> dict[str, np.ndarray]:
    """``cols`` in the products form whichever form it has: ``Ix, Iy, Iz`` and ``Ixy, Ixz, Iyz`` the
    entries of ``J`` in the body frame (the truth's inertia)."""
    j = inertia_matrix(cols)
    out = {k: v for k, v in cols.items() if k not in TILTS}
    out.update(zip(("Ix", "Iy", "Iz"), (j[:, k, k] for k in range(3))))
    out.update(zip(PRODUCTS, (j[:, a, b] for a, b in _PAIRS)))
    return out


def _eigenvectors(j, sweeps=12):
    """The eigenvectors (columns) of symmetric ``j`` ``(n, 3, 3)`` by cyclic Jacobi rotations: a
    products-of-inertia matrix is near diagonal, so two or three sweeps converge, 3x LAPACK's batched
    ``eigh`` here. A case's rotation is skipped once its entry is below rounding, so it gets the same
    numbers whatever else is in its batch (and the sweeps stop when no case rotates)."""
    a, v = j.copy(), np.broadcast_to(np.eye(3), j.shape).copy()
    for _ in range(sweeps):
        rotated = False
        for p, q in _PAIRS:
            apq, app, aqq = a[:, p, q], a[:, p, p], a[:, q, q]
            turn = np.abs(apq) > 1e-18 * (np.abs(app) + np.abs(aqq))
            if not turn.any():
                continue
            rotated = True
            tau = (aqq - app) / (2 * np.where(turn, apq, 1.0))
            t = np.where(turn, np.where(tau >= 0, 1.0, -1.0) / (np.abs(tau) + np.sqrt(1 + tau * tau)), 0.0)
            c = 1 / np.sqrt(1 + t * t)
            s = t * c
            r = 3 - p - q  # the third axis
            arp, arq = a[:, r, p].copy(), a[:, r, q].copy()
            a[:, r, p] = a[:, p, r] = c * arp - s * arq
            a[:, r, q] = a[:, q, r] = s * arp + c * arq
            a[:, p, p], a[:, q, q] = app - t * apq, aqq + t * apq
            a[:, p, q] = a[:, q, p] = np.where(turn, 0.0, apq)
            vp, vq = v[:, :, p].copy(), v[:, :, q].copy()
            v[:, :, p], v[:, :, q] = c[:, None] * vp - s[:, None] * vq, s[:, None] * vp + c[:, None] * vq
        if not rotated:
            break
    return v


def _nearest_z(j):
    """The unit eigenvector of each ``j`` nearest body z (z component >= 0)."""
    vectors = _eigenvectors(j)
    k = np.argmax(np.abs(vectors[:, 2, :]), axis=1)
    e3 = np.take_along_axis(vectors, k[:, None, None], axis=2)[:, :, 0]
    return e3 * np.where(e3[:, 2:] < 0, -1.0, 1.0)


def _least_turned(j, e3):
    """The transverse principal axes: body x and y carried to ``e3`` by the least rotation, then
    turned about ``e3`` to diagonalise the transverse block (by the angle in (-45, 45] deg)."""
    a, b, c = e3[:, 0], e3[:, 1], e3[:, 2]
    u = np.stack([1 - a * a / (1 + c), -a * b / (1 + c), -a], -1)
    v = np.stack([-a * b / (1 + c), 1 - b * b / (1 + c), -b], -1)
    quad = lambda x, y: np.einsum("ni,nij,nj->n", x, j, y)  # noqa: E731
    theta = 0.5 * np.arctan2(2 * quad(u, v), quad(u, u) - quad(v, v))
    theta = theta - np.pi / 2 * np.round(theta / (np.pi / 2) - 1e-12)  # into (-pi/4, pi/4]
    cos, sin = np.cos(theta)[:, None], np.sin(theta)[:, None]
    return cos * u + sin * v, cos * v - sin * u


def principal_frames(cols) -> Frames:
    """Each case's principal moments and axes, of either form."""
    if mass_form(cols) == TILTS:
        c = np.swapaxes(_tilted(cols), 1, 2)
        return Frames(np.stack([cols["Ix"], cols["Iy"], cols["Iz"]], -1), c)
    j = inertia_matrix(cols)
    e3 = _nearest_z(j)
    e1, e2 = _least_turned(j, e3)
    c = np.stack([e1, e2, e3], axis=1)
    return Frames(np.sum(c * (c @ j), axis=2), c)  # e_k^T J e_k (J symmetric)


def _positive_definite(j):
    """Sylvester's criterion: the leading principal minors of ``j`` are positive."""
    minor2 = j[:, 0, 0] * j[:, 1, 1] - j[:, 0, 1] ** 2
    return (j[:, 0, 0] > 0) & (minor2 > 0) & (np.linalg.det(j) > 0)


def checked_frames(cols) -> tuple[dict[str, tuple[str, np.ndarray]], Frames | None]:
    """``(rules, frames)``: the mass properties' rules ``{rule: (field, mask)}`` (``J`` positive
    definite, its spin axis, the principal z axis, within ``MAX_TILT`` of body z) and each case's
    frames (those of the cases that break a rule: of the identity); ``({}, None)`` without mass columns."""
    form = mass_form(cols)
    if not form:
        return {}, None
    names = ("Ix", "Iy", "Iz") + form
    with np.errstate(invalid="ignore"):
        finite = np.all([np.isfinite(cols[k]) for k in names], axis=0)
        definite = finite & _positive_definite(inertia_matrix({k: np.where(finite, cols[k], 1.0) for k in names}))
        frames = principal_frames({k: np.where(definite, cols[k], 1.0 if k in names[:3] else 0.0) for k in names})
    fields = ", ".join(form)
    return {
        f"{fields}: the inertia matrix must be positive definite": (form[0], finite & ~definite),
        f"{fields}: the principal z axis (the spin axis) must be the one nearest body z, within 45 deg of it": (
            form[0],
            definite & ~(frames.tilt <= MAX_TILT),
        ),
    }, frames


def to_principal(cols, torques, frames: Frames) -> dict[str, np.ndarray]:
    """The model's columns of body-frame ``cols``: the principal moments, each torque of ``torques``
    (column triples) and the start rates in principal axes, and zero start angles, in the inertial
    frame of the principal axes at the start (``start_frame``)."""
    out = {k: v for k, v in cols.items() if k not in PRODUCTS + TILTS}
    out.update(zip(("Ix", "Iy", "Iz"), frames.moments.T))
    for names in torques + (("wx0", "wy0", "wz0"),):
        out.update(zip(names, _apply(frames.c, [cols[k] for k in names])))
    for k in ("phi_x0", "phi_y0", "phi_z0"):
        out[k] = np.zeros(len(frames.c))
    return out


def _apply(m, v):
    """``m v`` for stacks of matrices ``(n, 3, 3)`` and vectors given as three arrays."""
    return list(np.einsum("nij,jn->in", m, np.stack(v)))


def start_frame(cols, frames: Frames) -> np.ndarray:
    """``C_PN = c C_BN(0)``: the principal axes at the start from the inertial frame, the first phase's
    frame (``frames``)."""
    return frames.c @ matrices(cols["phi_x0"], cols["phi_y0"], cols["phi_z0"])


def to_body(row, cols, frames: Frames) -> dict[str, np.ndarray]:
    """A row of the model (principal axes from the inertial frame of the body at the start: the
    chain starts in ``start_frame``) in the body frame, with its momentum outputs from the full ``J``."""
    w = _apply(np.swapaxes(frames.c, 1, 2), [row["wx"], row["wy"], row["wz"]])
    c_pn = matrices(row["phi_x"], row["phi_y"], row["phi_z"])
    phi = angles_312(np.swapaxes(frames.c, 1, 2) @ c_pn, row["phi_z"])
    return dict(zip(("wx", "wy", "wz", "phi_x", "phi_y", "phi_z"), (*w, *phi))) | body_momentum(w, phi, cols)


def body_momentum(w, phi, cols) -> dict[str, np.ndarray]:
    """The momentum outputs of body rates and angles with the full ``J`` (NumPy)."""
    j = inertia_matrix(cols)
    h0 = _apply(j, [cols["wx0"], cols["wy0"], cols["wz0"]])
    return momentum_of(_apply(j, list(w)), list(phi), h0, [cols["phi_x0"], cols["phi_y0"], cols["phi_z0"]])


def start_direction(cols) -> np.ndarray:
    """The unit H at the start of each case ``(n, 3)``, in the maneuver's inertial frame (NumPy)."""
    w0, phi0 = [cols[k] for k in ("wx0", "wy0", "wz0")], [cols[k] for k in ("phi_x0", "phi_y0", "phi_z0")]
    h = body_momentum(w0, phi0, cols)
    return np.stack([h[k] for k in ("hx", "hy", "hz")], axis=-1)


def principal_tilts(phi, c, c_mn):
    """``max(|phi_x|, |phi_y|)`` of the principal axes ``c`` (the model's small angles, from the
    model's inertial frame ``c_mn``) at the body's 3-1-2 angles ``phi`` (three arrays; NumPy or JAX,
    ``c`` and ``c_mn`` one case's or a stack)."""
    xp = array_module(*phi, c)
    c_bn = matrices(*phi)
    phi_x, phi_y, _ = angles_312(c @ c_bn @ xp.swapaxes(c_mn, -1, -2), 0.0 * phi[0])
    return xp.maximum(xp.abs(phi_x), xp.abs(phi_y))

"""Bodewadt's attitude solution ``A = A0 exp(U)`` (eqs. 16-20, 65-66) and its Cases 1-4 (eqs. 29-64).

``A`` maps body to inertial components (``A = C_BN^T``) and obeys ``A' = A W`` (16) with the
affinor ``W = [w x]`` (17; the transcription's last row must read ``[-wy, wx, 0]``). Bodewadt's
guess ``A = A0 exp(U)``, ``U = [(alpha, beta, gamma) x]`` (19) with ``(alpha, beta, gamma) =
int_0^t w dt`` (20), solves (16) only when ``W`` and ``U`` commute, i.e. ``w(t) x int w = 0``
(25), i.e. the direction of ``w`` is fixed (27)-(28). Each case below returns the body rates
``w(t)`` and their integrals (20) at a scalar time ``t`` (``t0 = 0``); its ``*_condition``
returns the residual of the paper's validity condition, zero exactly where ``exp(U)`` is exact.

All functions are pure JAX (float64 with ``spinup_mc`` imported), branch-free, jit/vmap-able.
"""

import jax
import jax.numpy as jnp
import numpy as np

from .longuski import body_constants, rates_and_angles

_SMALL_NU2 = 1e-6  # below this nu^2 use the series of eq. (65): error ~ nu^6 / 5040 ~ 1e-22
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(16)


def skew(v):
    """``[v x]``: ``skew(v) @ u == cross(v, u)``. ``W = skew(w)`` (17), ``U = skew(alpha, beta, gamma)`` (19)."""
    x, y, z = v[0], v[1], v[2]
    zero = jnp.zeros_like(x)
    return jnp.stack(
        [
            jnp.stack([zero, -z, y]),
            jnp.stack([z, zero, -x]),
            jnp.stack([-y, x, zero]),
        ]
    )


def exp_u(abg):
    """``exp(U)`` by Bodewadt's formula (65)-(66): ``I + U sin(nu)/nu + U^2 (1 - cos nu)/nu^2``.

    "Double where": the unsafe branch never sees ``nu = 0``, so value and gradient stay finite
    as ``nu -> 0``; ``(1 - cos nu)/nu^2`` is written ``2 (sin(nu/2)/nu)^2`` (no cancellation).
    """
    u = skew(abg)
    nu2 = jnp.dot(abg, abg)
    small = nu2 < _SMALL_NU2
    nu = jnp.sqrt(jnp.where(small, 1.0, nu2))
    c1 = jnp.where(small, 1.0 - nu2 / 6.0 + nu2**2 / 120.0, jnp.sin(nu) / nu)
    c2 = jnp.where(small, 0.5 - nu2 / 24.0 + nu2**2 / 720.0, 2.0 * (jnp.sin(0.5 * nu) / nu) ** 2)
    return jnp.eye(3, dtype=u.dtype) + c1 * u + c2 * (u @ u)


def attitude(abg, a0=None):
    """``A = A0 exp(U)`` (18); ``A0`` defaults to the identity (inertial frame = body frame at t0)."""
    e = exp_u(abg)
    return e if a0 is None else a0 @ e


def commutation_residual(w, abg, normalized=False):
    """``|w(t) x int_0^t w|`` (25), zero where ``W`` and ``U`` commute. ``normalized=True`` divides
    by ``|w| |int w|`` (the sine of the angle between them; 0 when either vanishes)."""
    r = jnp.linalg.norm(jnp.cross(w, abg))
    if not normalized:
        return r
    scale = jnp.linalg.norm(w) * jnp.linalg.norm(abg)
    zero = scale == 0
    return jnp.where(zero, 0.0, r / jnp.where(zero, 1.0, scale))


def rotation_angle(a, b):
    """Angle (rad) of the rotation ``a^T b`` between two direction cosine matrices.

    ``|a - b|_F = 2 sqrt(2) sin(angle / 2)``: accurate at small angles, unlike ``arccos`` of the trace.
    """
    d = jnp.linalg.norm(a - b) / (2.0 * jnp.sqrt(2.0))
    return 2.0 * jnp.arcsin(jnp.clip(d, 0.0, 1.0))


# --- Case 1: no spin (29)-(38) ---------------------------------------------------------------


def case1_no_spin(t, I_T, Mx, My, wx0, wy0):
    """Rates (29)-(31) and integrals (35)-(37) for ``Ix = Iy = I_T``, ``wz0 = Mz = 0`` (32)-(34)."""
    w = jnp.stack([Mx / I_T * t + wx0, My / I_T * t + wy0, jnp.zeros_like(t)])
    abg = jnp.stack([0.5 * Mx / I_T * t**2 + wx0 * t, 0.5 * My / I_T * t**2 + wy0 * t, jnp.zeros_like(t)])
    return w, abg


def case1_condition(Mx, My, wx0, wy0):
    """Residual of (38), ``Mx wy0 - My wx0``: exp(U) is exact iff it is 0."""
    return Mx * wy0 - My * wx0


# --- Case 2: constant spin (39)-(48) ---------------------------------------------------------


def case2_constant_spin(t, I_T, Iz, Mx, My, wx0, wy0, wz0):
    """Rates (42)-(46) and their integrals for ``Ix = Iy = I_T``, ``Mz = 0``; needs ``Omega != 0``."""
    lam = (Iz - I_T) / I_T  # (46)
    om = wz0 * lam
    g, h = -My / (I_T * om), Mx / (I_T * om)  # (45): the constant (forced) rates
    e, f = wx0 - g, -wy0 + h  # (44)
    c, s = jnp.cos(om * t), jnp.sin(om * t)
    w = jnp.stack([e * c + f * s + g, -f * c + e * s + h, wz0 + 0.0 * t])
    # int_0^t of (42), (43): sin/Omega and (1 - cos)/Omega = 2 sin^2(Omega t / 2)/Omega
    s_int, c_int = s / om, 2.0 * jnp.sin(0.5 * om * t) ** 2 / om
    abg = jnp.stack([e * s_int + f * c_int + g * t, -f * s_int + e * c_int + h * t, wz0 * t])
    return w, abg


def case2_condition(I_T, Iz, Mx, My, wx0, wy0, wz0):
    """Residuals of (47)-(48): ``w0`` minus the constant rates; exp(U) is exact iff both are 0."""
    d = (Iz - I_T) * wz0
    return jnp.stack([wx0 + My / d, wy0 - Mx / d])


# --- Case 3: linearly varying spin (49)-(56) -------------------------------------------------


def case3_rates(t, I_T, Iz, Mx, My, Mz, wx0, wy0, wz0, general=True):
    """Rates for ``Ix = Iy = I_T``: ``wz`` by (51), ``wx, wy`` by eq. (5) with ``Ix = Iy`` (exact for
    the symmetric body; evaluated by ``longuski.rates_and_angles``)."""
    body = body_constants(I_T, I_T, Iz, Mx, My, Mz)  # k = 1: z = wx + i wy
    z, _, wz, _ = rates_and_angles(body, wz0, wx0 + 1j * wy0, 0.0j, t, general)
    return jnp.stack([z.real, z.imag, wz])


def case3_linear_spin(t, I_T, Iz, Mx, My, Mz, wx0, wy0, wz0, n_panels=16, general=True):
    """Rates of ``case3_rates`` and their integrals (20).

    ``alpha, beta``: composite 16-point Gauss-Legendre over ``n_panels`` equal panels of ``[0, t]``
    (the closed forms of [1], [3] are not available; keep ``n_panels`` >~ nutation cycles / 2).
    ``gamma = wz0 t + Mz t^2 / (2 Iz)`` exactly.
    """
    edges = t * jnp.arange(n_panels) / n_panels
    half = 0.5 * t / n_panels
    nodes = (edges[:, None] + half * (1.0 + jnp.asarray(_GL_NODES))[None, :]).ravel()
    weights = jnp.tile(half * jnp.asarray(_GL_WEIGHTS), n_panels)
    rates = jax.vmap(lambda s: case3_rates(s, I_T, Iz, Mx, My, Mz, wx0, wy0, wz0, general))(nodes)
    abg_xy = weights @ rates[:, :2]
    gamma = wz0 * t + 0.5 * Mz / Iz * t**2
    w = case3_rates(t, I_T, Iz, Mx, My, Mz, wx0, wy0, wz0, general)
    return w, jnp.stack([abg_xy[0], abg_xy[1], gamma])


def case3_condition(Mx, My, wx0, wy0):
    """Residuals of (52)-(53): exp(U) is exact iff the transverse torque and rates all vanish."""
    return jnp.stack([Mx, My, wx0, wy0])


# --- Case 4: kinetic symmetry (57)-(64) ------------------------------------------------------


def case4_kinetic_symmetry(t, I, M, w0):  # noqa: E741  (the paper's I)
    """Rates (58)-(60) and their integrals for ``Ix = Iy = Iz = I``; ``M``, ``w0`` shape (3,)."""
    return M / I * t + w0, 0.5 * M / I * t**2 + w0 * t


def case4_condition(M, w0):
    """Residual of (61)-(63), ``w0 x M`` (equivalent to (64) without its 0/0): exact iff 0."""
    return jnp.cross(w0, M)

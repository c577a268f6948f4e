"""Longuski's near-symmetric closed form: rates (eqs. 4-13) and small-angle 3-1-2 angles (67-73).

Symbols (one case, SI units):

* ``lambda1 = (Iz - Iy) / Ix``, ``lambda2 = (Iz - Ix) / Iy`` (eq. 6); ``lambda1 lambda2 > 0`` (no
  intermediate-axis spin).
* ``sigma = sign(lambda1) sqrt(lambda1 lambda2)``: body nutation frequency over spin rate
  (``1 / mu`` of eq. 71, signed so that prolate bodies work too); ``k = sqrt(lambda1 / lambda2)``.
* ``wz(t) = wz0 + (Mz / Iz) t`` (eq. 4) and the spin angle ``Gamma(t) = int wz dt``; ``phi_z = phi_z0 +
  Gamma`` (eq. 70). In the paper's notation ``sqrt(lambda1 lambda2) Gamma = tau_1`` (eq. 10).
* Rates: ``z = wx + i k wy`` obeys ``dz/dt = F + i sigma wz z`` with ``F = Mx / Ix + i k My / Iy``,
  which is eq. (5) and its wy counterpart:
  ``z(t) = exp(i sigma Gamma) [z0 + F int_0^t exp(-i sigma Gamma) dt']``.
* Angles: with small phi_x, phi_y the 3-1-2 kinematics give ``psi = phi_x + i phi_y`` obeying
  ``dpsi/dt = (wx + i wy) - i wz psi``, so
  ``psi(t) = exp(-i Gamma) [psi0 + int_0^t exp(i Gamma) (A z + B conj(z)) dt']``,
  ``A = (1 + 1/k) / 2``, ``B = (1 - 1/k) / 2``; the real and imaginary parts are eqs. (68)-(69) with
  their convolution integrals W (72)-(73), signs derived from the kinematics.

Evaluation: writing ``int exp(-i sigma Gamma) = [-exp(-i sigma Gamma) G_sigma]`` splits z into a free
nutation ``exp(i sigma Gamma) K`` and a slow forced part ``-F G_sigma``, and the angle integral into
Fresnel terms and ``int exp(i Gamma) G_(+-sigma)`` (see ``fresnel``). The maneuver is cut into at
most three segments, chained by their end states: spin magnitude falling, a "core" around zero
spin (|wz| < sqrt(2 R0 |Mz/Iz|), where the phase is slow and a Gauss-Legendre rule is exact to
rounding), spin magnitude rising. Outside the core the cost does not depend on the revolutions.
"""

from typing import NamedTuple

import numpy as np
import jax.numpy as jnp

from .fresnel import slow_convolutions, slow_fresnel

CORE_PHASE = 12.0  # R0: phase (rad) between the core edge and zero spin
SERIES_TERMS = 14
SERIES_MIN_PHASE = 60.0  # |sigma| x^2 / (2 |wz_dot|) above which the series is exact to ~1e-14
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(64)


class Body(NamedTuple):
    """Per-case constants of the closed form (scalars, or arrays under vmap)."""

    sigma: jnp.ndarray
    k: jnp.ndarray
    wz_dot: jnp.ndarray
    force: jnp.ndarray  # F
    a: jnp.ndarray  # A
    b: jnp.ndarray  # B


def body_constants(Ix, Iy, Iz, Mx, My, Mz):
    """Eqs. (6)-(8) in the complex form used here."""
    lam1 = (Iz - Iy) / Ix
    lam2 = (Iz - Ix) / Iy
    sigma = jnp.sign(lam1) * jnp.sqrt(lam1 * lam2)
    k = jnp.sqrt(lam1 / lam2)
    force = Mx / Ix + 1j * k * My / Iy
    return Body(sigma, k, Mz / Iz, force, 0.5 * (1 + 1 / k), 0.5 * (1 - 1 / k))


def _end_fresnel(x_e, wz_dot, omega, branch, slow_side, approximate):
    """``G_omega`` at the segment's end; ``approximate``: two terms of its large-spin series,
    ``(1 + i wz_dot / (omega x^2)) / (i omega x)``, a few 1e-2 at the core edge (diagnostics only)."""
    if approximate:
        return (1.0 + 1j * wz_dot / (omega * x_e**2)) / (1j * omega * x_e)
    return slow_fresnel(x_e, wz_dot, omega, branch, slow_side)


def _fresnel_integral(omega, x_s, x_e, gamma, wz_dot, branch, duration, slow_side, approximate=False):
    """``int exp(i omega Gamma) dt`` over a segment (Gamma measured from its start)."""
    tiny = jnp.abs(omega) < 1e-12  # omega = 1 - sigma = 0 only for a flat plate, Iz = Ix + Iy
    om = jnp.where(tiny, 1.0, omega)
    g_s = slow_fresnel(x_s, wz_dot, -om, branch, slow_side)
    g_e = _end_fresnel(x_e, wz_dot, -om, branch, slow_side, approximate)
    return jnp.where(tiny, duration, g_s - jnp.exp(1j * om * gamma) * g_e)


def series_convolutions(x, body, terms=SERIES_TERMS):
    """``(S_sigma, S_-sigma)`` from their large-spin series ``S = sum_n beta_n x^-(2n+2)``, with
    ``G = sum_n alpha_n x^-(2n+1)``, ``alpha_0 = 1/(i w)``, ``alpha_n = i a (2n - 1) alpha_(n-1) / w``
    and ``i beta_n = alpha_n + 2 n a beta_(n-1)`` (a = wz_dot), from ``a dS/dx + i x S = G``.
    The terms fall like (2n + 1) / (2 |w| R), R = x^2 / (2 |a|): 14 terms give ~1e-14 for
    ``|sigma| R >= 60``, and 2 terms (the tilt checkpoints) ~1e-2 for R >= 12."""
    def series(w):
        inv = 1.0 / x**2
        alpha, beta, power, total = 1.0 / (1j * w), 0.0, inv, 0.0
        for n in range(terms):
            if n:
                alpha = 1j * body.wz_dot * (2 * n - 1) * alpha / w
            beta = -1j * (alpha + 2 * n * body.wz_dot * beta)
            total = total + beta * power
            power = power * inv
        return total

    return series(body.sigma), series(-body.sigma)


def _far_convolutions(x_s, x_e, gamma, body, approximate=False, series=(False, False)):
    """``int exp(i Gamma) G_(+-sigma) dt`` at both ends of the segment, by steepest descent or,
    where the spin is fast (``series``), by the large-spin series."""
    def at(x, use_series):
        if use_series:
            return series_convolutions(x, body)
        return slow_convolutions(x, body.wz_dot, body.sigma)

    e_plus, e_minus = series_convolutions(x_e, body, 2) if approximate else at(x_e, series[1])
    s_plus, s_minus = at(x_s, series[0])
    turn = jnp.exp(1j * gamma)
    return turn * e_plus - s_plus, turn * e_minus - s_minus


def _core_convolution(omega, x_s, wz_dot, duration):
    """The same integral by 64-point Gauss-Legendre where the phase is slow (<= 2 R0 rad)."""
    t = 0.5 * duration * (1.0 + jnp.asarray(_GL_NODES))
    w = 0.5 * duration * jnp.asarray(_GL_WEIGHTS)
    gamma = x_s * t + 0.5 * wz_dot * t**2
    g = slow_fresnel(x_s + wz_dot * t, wz_dot, omega, 1.0)
    return jnp.sum(w * jnp.exp(1j * gamma) * g)


def _segment(state, duration, body, core: bool, approximate: bool = False, may_be_empty: bool = True,
             series=(False, False)):
    """Propagate ``(z, psi, wz)`` over ``duration`` s in closed form (identity when 0)."""
    z_s, psi_s, x_s = state
    active = duration > 0
    if may_be_empty and not core:
        # Masked (empty) far segments may start at zero spin: keep their values finite.
        edge = jnp.sqrt(2.0 * CORE_PHASE * jnp.abs(body.wz_dot)) + 1.0
        x_s = jnp.where(active, x_s, jnp.where(x_s < 0, -edge, edge))
    wz_dot, sigma = body.wz_dot, body.sigma
    x_e = x_s + wz_dot * duration
    gamma = x_s * duration + 0.5 * wz_dot * duration**2
    branch = 1.0 if core else jnp.where((x_s + x_e) * wz_dot < 0, -1.0, 1.0)

    slow_side = not core  # far segments stay on one side of zero spin, on the slow branch
    g_s = slow_fresnel(x_s, wz_dot, sigma, branch, slow_side)
    g_e = _end_fresnel(x_e, wz_dot, sigma, branch, slow_side, approximate)
    kick = z_s + body.force * g_s  # K: free-nutation amplitude
    z_e = jnp.exp(1j * sigma * gamma) * kick - body.force * g_e

    p_plus = _fresnel_integral(1 + sigma, x_s, x_e, gamma, wz_dot, branch, duration, slow_side, approximate)
    p_minus = _fresnel_integral(1 - sigma, x_s, x_e, gamma, wz_dot, branch, duration, slow_side, approximate)
    if core:
        r_plus = _core_convolution(sigma, x_s, wz_dot, duration)
        r_minus = _core_convolution(-sigma, x_s, wz_dot, duration)
    else:
        r_plus, r_minus = _far_convolutions(x_s, x_e, gamma, body, approximate, series)
    psi_rot = (
        psi_s
        + body.a * kick * p_plus
        + body.b * jnp.conj(kick) * p_minus
        - body.a * body.force * r_plus
        - body.b * jnp.conj(body.force) * r_minus
    )
    psi_e = jnp.exp(-1j * gamma) * psi_rot
    return (
        jnp.where(active, z_e, z_s),
        jnp.where(active, psi_e, psi_s),
        jnp.where(active, x_e, state[2]),
    )


def segment_times(wz0, wz_dot, t):
    """End times ``(t_a, t_b)`` of the falling-spin segment and of the core, clipped to [0, t]."""
    flat = wz_dot == 0
    safe = jnp.where(flat, 1.0, wz_dot)
    t_zero = -wz0 / safe
    half = jnp.sqrt(2.0 * CORE_PHASE / jnp.abs(safe))
    t_a = jnp.where(flat, 0.0, jnp.clip(t_zero - half, 0.0, t))
    t_b = jnp.where(flat, 0.0, jnp.clip(t_zero + half, 0.0, t))
    return t_a, t_b


def needs_core(wz0, wz_dot, t_f):
    """Host-side (NumPy): does any case come within the core of zero spin during its maneuver?"""
    wz0, wz_dot, t_f = (np.asarray(v, dtype=float) for v in (wz0, wz_dot, t_f))
    wz_f = wz0 + wz_dot * t_f
    closest = np.where(wz0 * wz_f <= 0, 0.0, np.minimum(np.abs(wz0), np.abs(wz_f)))
    return bool(np.any(closest < np.sqrt(2.0 * CORE_PHASE * np.abs(wz_dot))))


class Layout(NamedTuple):
    """Static choices of the closed form for a batch (host-side, from NumPy inputs)."""

    general: bool = True  # some case comes near zero spin: three chained segments
    series: tuple[bool, bool] = (False, False)  # (start, end): every case may use the series there

    @classmethod
    def of(cls, c):
        """The fastest exact layout for the columns ``c`` (``Ix, Iy, Iz, Mz, wz0, t_f``)."""
        wz_dot = c["Mz"] / c["Iz"]
        if needs_core(c["wz0"], wz_dot, c["t_f"]):
            return cls()
        lam = (c["Iz"] - c["Iy"]) / c["Ix"] * (c["Iz"] - c["Ix"]) / c["Iy"]
        with np.errstate(divide="ignore"):
            phase = lambda x: np.sqrt(lam) * x**2 / (2.0 * np.abs(wz_dot))  # noqa: E731
            ends = (phase(c["wz0"]), phase(c["wz0"] + wz_dot * c["t_f"]))
        return cls(False, tuple(bool(np.all(e >= SERIES_MIN_PHASE)) for e in ends))

    def merge(self, other: "Layout") -> "Layout":
        """A layout exact for both batches (the pipeline only ever widens it: few recompilations)."""
        if self.general or other.general:
            return Layout()
        return Layout(False, tuple(a and b for a, b in zip(self.series, other.series)))


def rates_and_angles(body, wz0, z0, psi0, t, general: bool = True, approximate: bool = False,
                     series=(False, False)):
    """``(z, psi, wz)`` at time ``t`` for one case. ``general=False`` assumes the maneuver stays
    out of the core (see ``needs_core``): one far segment; with it, ``approximate=True`` replaces the
    special functions at ``t`` by two-term series (a few 1e-2 relative: for diagnostics only), and
    ``series=(at_start, at_end)`` uses the exact large-spin series there (see ``series_ends``)."""
    state = (z0 + 0j, psi0 + 0j, wz0 + 0.0 * t) if general else (z0 + 0j, psi0 + 0j, wz0)
    if not general:
        # t > 0 here, and the start values stay free of t, so vmap over t computes them once
        return _segment(state, t, body, core=False, approximate=approximate, may_be_empty=False,
                        series=series)
    t_a, t_b = segment_times(wz0, body.wz_dot, t)
    state = _segment(state, t_a, body, core=False)
    state = _segment(state, t_b - t_a, body, core=True)
    return _segment(state, t - t_b, body, core=False)

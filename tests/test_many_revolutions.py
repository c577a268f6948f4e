"""The angle integrals at 1 to 5,000 spin revolutions against a brute-force converged evaluation.

The reference is a nested composite Gauss-Legendre evaluation (NumPy only) of
``z = exp(i sigma Gamma) [z0 + F int exp(-i sigma Gamma)]`` and
``psi = exp(-i Gamma) int exp(i Gamma) (A z + B conj z)`` (untilted at the start), with panels that follow the
oscillations, checked converged by doubling them.
"""

import numpy as np
import pytest

import spinup_mc as sm

NODES, WEIGHTS = np.polynomial.legendre.leggauss(16)


def _case(revolutions):
    c = {
        "Ix": 2985.0,
        "Iy": 2729.0,
        "Iz": 4183.0,
        "Mx": -1.253,
        "My": -1.494,
        "Mz": 13.5,
        "wx0": 0.002,
        "wy0": -0.001,
        "wz0": 0.33,  # untilted: a start tilt is the first phase's frame (``model.frames``)
    }
    a = c["Mz"] / c["Iz"]
    phase = 2 * np.pi * revolutions
    c["t_f"] = (-c["wz0"] + np.sqrt(c["wz0"] ** 2 + 2 * a * phase)) / a
    return c


def _constants(c):
    lam1, lam2 = (c["Iz"] - c["Iy"]) / c["Ix"], (c["Iz"] - c["Ix"]) / c["Iy"]
    sigma, k = np.sqrt(lam1 * lam2), np.sqrt(lam1 / lam2)
    force = c["Mx"] / c["Ix"] + 1j * k * c["My"] / c["Iy"]
    return sigma, k, force, c["Mz"] / c["Iz"]


def _brute_force(c, panels):
    sigma, k, force, a = _constants(c)
    gamma = lambda t: c["wz0"] * t + 0.5 * a * t**2  # noqa: E731
    edges = np.linspace(0.0, c["t_f"], panels + 1)
    lo, hi = edges[:-1, None], edges[1:, None]
    t = lo + (hi - lo) * (1 + NODES) / 2  # (panels, 16) outer nodes
    inner = lambda x0, x1: np.sum(  # noqa: E731
        (x1 - x0)[..., None]
        / 2
        * WEIGHTS
        * np.exp(-1j * sigma * gamma(x0[..., None] + (x1 - x0)[..., None] * (1 + NODES) / 2)),
        axis=-1,
    )
    start = np.concatenate([[0.0], np.cumsum(inner(lo[:, 0], hi[:, 0]))[:-1]])
    e = start[:, None] + inner(np.broadcast_to(lo, t.shape), t)
    z = np.exp(1j * sigma * gamma(t)) * (c["wx0"] + 1j * k * c["wy0"] + force * e)
    w = z.real + 1j * z.imag / k
    integrand = np.exp(1j * gamma(t)) * w
    psi = np.sum((hi - lo) / 2 * WEIGHTS * integrand)
    return np.exp(-1j * gamma(c["t_f"])) * psi, z[-1, -1]


@pytest.mark.parametrize("revolutions", [1, 50, 500, 5000])
def test_angles_match_converged_integrals(revolutions):
    c = _case(revolutions)
    sigma = _constants(c)[0]
    panels = int(np.ceil(2 * (1 + sigma) * revolutions)) + 8
    psi_ref, _ = _brute_force(c, panels)
    psi_fine, _ = _brute_force(c, 2 * panels)
    assert abs(psi_fine - psi_ref) < 1e-11 * abs(psi_ref)  # the reference is converged
    out = sm.final_state({k: [v] for k, v in c.items()}, second_order=False).iloc[0]
    psi = out.phi_x + 1j * out.phi_y
    assert abs(psi - psi_ref) < 1e-9 * abs(psi_ref)
    if revolutions >= 50:  # and the comparison does discriminate: a fixed rule is far off
        psi_fixed, _ = _brute_force(c, panels=4)
        assert abs(psi_fixed - psi_ref) > 1e-4 * abs(psi_ref)

"""Section 13: the evaluation budget. Every special function and series of the closed form, at each
count of terms, nodes or points, against an evaluation that is exact to rounding, over the whole
domain the kernel gives it; the kernel's counts are the fewest within ``BUDGET`` (relative).

References: SciPy's ``wofz`` for the Faddeeva function; the convolutions by a 64-node Gauss-Laguerre
rule with ``wofz`` (written here in complex NumPy, apart from the kernel's real arithmetic; its own
convergence, 64 against 80 nodes, is reported); the core by 128 Chebyshev points."""

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import scipy.special as ss

from spinup_mc.model import faddeeva, fresnel, longuski

BUDGET = 1e-10
REFERENCE_NODES, CHECK_NODES, CORE_REFERENCE = 64, 80, 128
_SIGMAS = np.r_[-np.geomspace(0.98, 0.02, 13), np.geomspace(0.02, 0.98, 13)]


def _row(component, count, domain, error, chosen, reference):
    return {
        "component": component,
        "count": count,
        "domain": domain,
        "max_rel_error": float(error),
        "within_budget": bool(error <= BUDGET),
        "chosen": chosen,
        "reference": reference,
    }


def _faddeeva_rows():
    radius, angle = np.geomspace(1e-3, 1e5, 600), np.linspace(0.0, np.pi, 241)
    z = (radius[:, None] * np.exp(1j * angle[None, :])).ravel()
    exact = ss.wofz(z)
    rows = []
    for terms in sorted({16, 20, 22, 24, 25, 26, 28, 30, 32, faddeeva.TERMS}):
        got = np.asarray(jax.jit(lambda v, n=terms: faddeeva.faddeeva_upper(v, n))(jnp.asarray(z)))
        error = np.max(np.abs(got - exact) / np.abs(exact))
        domain = "Im z >= 0, |z| in [1e-3, 1e5]"
        rows.append(_row("Faddeeva w (Weideman)", terms, domain, error, terms == faddeeva.TERMS, "scipy wofz"))
    return rows


def _grid():
    """Start spins ``x0`` at phase distances ``R`` from 12 (the core edge) to 1e4, every sign of
    ``x0`` and ``wz_dot`` (both branches) and of ``sigma``."""
    grids = np.geomspace(12.0, 1e4, 48), _SIGMAS, np.array([-3e-3, 3e-3]), np.array([-1.0, 1.0])
    r, sigma, a, sign = (v.ravel() for v in np.meshgrid(*grids, indexing="ij"))
    return sign * np.sqrt(2.0 * np.abs(a) * r), a, sigma


def convolutions_reference(x0, a, sigma, nodes):
    """``(S_sigma, S_-sigma)`` by ``nodes`` Gauss-Laguerre nodes along the steepest-descent path, in
    complex NumPy with SciPy's ``wofz`` (the derivation of ``fresnel.slow_convolutions``)."""
    r, weight = np.polynomial.laguerre.laggauss(nodes)
    root = np.sqrt(x0[:, None] ** 2 + 2j * a[:, None] * r[None, :])  # the spin on the path, |x0|'s sign
    m = np.sqrt(np.abs(sigma) / (2.0 * np.abs(a)))[:, None] * root
    turn = np.exp(0.75j * np.pi)
    g1 = np.exp(-0.25j * np.pi) * ss.wofz(turn * m)
    g2 = np.conj(np.exp(-0.25j * np.pi) * ss.wofz(turn * np.conj(m)))
    up = (sigma * a > 0)[:, None]
    factor = -1j * np.sign(x0)[:, None] * weight[None, :] / root  # -i weight / spin, spin = sign(x0) root
    scale = np.sign(x0 * a) * np.sqrt(np.pi / (2.0 * np.abs(sigma * a)))
    plus = scale * np.sum(factor * np.where(up, g1, g2), axis=1)
    minus = scale * np.sum(factor * np.where(up, g2, g1), axis=1)
    return plus, minus


def fresnel_reference(x, a, omega):
    """``G_omega`` on its slow branch in complex NumPy with SciPy's ``wofz`` (``fresnel.slow_fresnel``)."""
    branch, kappa = np.sign(x * a), omega * a
    m = branch * np.sign(a) * x * np.sqrt(np.abs(omega) / (2.0 * np.abs(a)))
    g = np.exp(-0.25j * np.pi) * ss.wofz(np.exp(0.75j * np.pi) * m)
    return branch * np.sqrt(np.pi / (2.0 * np.abs(kappa))) * np.where(kappa > 0, g, np.conj(g))


def _relative(got, exact):
    return max(float(np.max(np.abs(g - e) / np.abs(e))) for g, e in zip(got, exact))


def _laguerre_rows():
    x0, a, sigma = _grid()
    exact = convolutions_reference(x0, a, sigma, REFERENCE_NODES)
    convergence = _relative(convolutions_reference(x0, a, sigma, CHECK_NODES), exact)
    domain = "R >= 12, |sigma| in [0.02, 0.98]"
    reference = f"{REFERENCE_NODES}-node rule with wofz (converged to {convergence:.1e})"
    rows = []
    for nodes in sorted({6, 7, 8, 9, 10, 12, fresnel.LAGUERRE_NODES}):
        error = _relative(convolutions_reference(x0, a, sigma, nodes), exact)
        rows.append(_row("convolution nodes (exact w)", nodes, domain, error, False, reference))
    kernel = jax.jit(jax.vmap(fresnel.slow_convolutions))(*(jnp.asarray(v) for v in (x0, a, sigma)))
    error = _relative([np.asarray(v) for v in kernel], exact)
    built = f"{fresnel.LAGUERRE_NODES} nodes, {faddeeva.TERMS}-term w"
    rows.append(_row("convolutions as built", built, domain, error, True, reference))
    return rows


def _series_convolutions(x, wz_dot, sigma):
    return longuski.series_convolutions(x, longuski.Body(sigma, 1.0, wz_dot, 0j, 0.0, 0.0, 0.0))


def _series_rows():
    """The large-spin series (``SERIES_TERMS``) against the exact forms, from the phase
    ``SERIES_MIN_PHASE`` (the slowest frequency times R) up: the layouts use them there."""
    x0, a, sigma = _grid()
    slowest = np.minimum(np.abs(sigma), np.minimum(np.abs(1.0 - np.abs(sigma)), 1.0 + np.abs(sigma)))
    rows = []
    for phase in sorted({20.0, 25.0, 30.0, 40.0, 60.0, longuski.SERIES_MIN_PHASE}):
        keep = slowest * x0**2 / (2.0 * np.abs(a)) >= phase
        args = [jnp.asarray(v[keep]) for v in (x0, a, sigma)]
        exact = list(convolutions_reference(*(v[keep] for v in (x0, a, sigma)), REFERENCE_NODES))
        series = jax.jit(jax.vmap(_series_convolutions))(*args)
        omegas = [np.asarray(w) for w in (sigma[keep], -(1.0 + sigma[keep]), -(1.0 - sigma[keep]))]
        exact += [fresnel_reference(x0[keep], a[keep], w) for w in omegas]
        g = jax.jit(jax.vmap(lambda x, wz_dot, w: longuski.series_fresnel(x, wz_dot, w, longuski.SERIES_TERMS)))
        series = list(series) + [g(args[0], args[1], jnp.asarray(w)) for w in omegas]
        error = _relative([np.asarray(v) for v in series], exact)
        domain = f"slowest frequency x R >= {phase:g}"
        chosen = phase == longuski.SERIES_MIN_PHASE
        rows.append(
            _row("large-spin series", longuski.SERIES_TERMS, domain, error, chosen, "the convolution rule, wofz")
        )
    return rows


def _core_states(points, sigma, fraction):
    """The core's end state from a nutating, tilted start, over ``fraction`` of its full span (a
    body of nutation ratio ``sigma``, transverse torques a few percent of the axial one)."""
    wz_dot = 1e-2
    edge = np.sqrt(2.0 * longuski.CORE_PHASE * wz_dot)
    body = longuski.body_constants(1.0, 1.0, 1.0 + sigma, 3e-4, -2e-4, wz_dot * (1.0 + sigma))
    state = (1e-3 + 2e-3j, 4e-3 - 1e-3j, -edge + 0.0, 0.0)
    return longuski._core_segment(state, 2.0 * edge / wz_dot * fraction, body, points=points)


def _core_rows():
    sigma, fraction = np.meshgrid(_SIGMAS, np.array([0.5, 1.0]), indexing="ij")
    sigma, fraction = jnp.asarray(sigma.ravel()), jnp.asarray(fraction.ravel())

    def ends(points):
        z, psi, _, _ = jax.jit(jax.vmap(lambda s, f: _core_states(points, s, f)))(sigma, fraction)
        return np.asarray(z), np.asarray(psi)

    exact = ends(CORE_REFERENCE)
    domain = "half and whole core, |sigma| in [0.02, 0.98]"
    rows = []
    for points in sorted({32, 48, 52, 64, 70, longuski.CORE_NODES - 2, longuski.CORE_NODES}):
        error = _relative(ends(points), exact)
        chosen = points == longuski.CORE_NODES
        rows.append(_row("core Chebyshev points", points, domain, error, chosen, f"{CORE_REFERENCE} points"))
    return rows


def evaluation(s):
    """One row per component and count: its largest relative error over its domain."""
    rows = _faddeeva_rows() + _laguerre_rows() + _series_rows() + _core_rows()
    table = pd.DataFrame(rows)
    for r in table[table.chosen].itertuples():
        print(f"bench: evaluation {r.component} {r.count}: {r.max_rel_error:.1e}", flush=True)
    return table

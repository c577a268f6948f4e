"""Section 3: cost and accuracy of the closed form against the number of spin revolutions.

The accuracy reference evaluates the small-angle solution by brute force (NumPy): composite
Gauss-Legendre panels that follow the oscillations of
``z(t) = exp(i sigma G) [z0 + F int_0^t exp(-i sigma G)]`` (``z = wx + i k wy``) and
``psi(T) = exp(-i G(T)) int_0^T exp(i G) (wx + i wy)`` (from an untilted start), with ``G(t) = wz0 t + wz_dot t^2 / 2``;
its own convergence is checked by doubling the panels. It is first order in the spin (eqs. 4-5,
68-69), so the closed form is taken the same way (``second_order=False``).
"""

import jax
import numpy as np
import pandas as pd

import spinup_mc as sm

from .cases import galileo_like, nominal_revolution_cases, with_revolutions
from .throughput import kernel_call
from .timing import timed

ORDER = 20  # Gauss-Legendre nodes per panel
_X, _W = np.polynomial.legendre.leggauss(ORDER)
_X, _W = 0.5 * (1.0 + _X), 0.5 * _W  # on [0, 1]


def _rule(lo, hi):
    """Nodes and weights of every panel ``[lo, hi]`` (arrays of any shape; nodes on a new last axis)."""
    h = (hi - lo)[..., None]
    return lo[..., None] + h * _X, h * _W


def brute_force_psi(c, panels):
    """``phi_x + i phi_y`` at ``t_f`` for one case (a dict of ``sm.INPUTS``) from an untilted start (the
    closed form takes a start tilt into the phase's frame, ``model.frames``)."""
    lam1, lam2 = (c["Iz"] - c["Iy"]) / c["Ix"], (c["Iz"] - c["Ix"]) / c["Iy"]
    sigma, k = np.sign(lam1) * np.sqrt(lam1 * lam2), np.sqrt(lam1 / lam2)
    force = c["Mx"] / c["Ix"] + 1j * k * c["My"] / c["Iy"]
    wz_dot = c["Mz"] / c["Iz"]
    spin_angle = lambda t: c["wz0"] * t + 0.5 * wz_dot * t**2  # noqa: E731
    edges = np.linspace(0.0, c["t_f"], panels + 1)
    lo, hi = edges[:-1], edges[1:]
    t, w = _rule(lo, hi)  # (panels, ORDER)
    chirp = lambda s, ws: np.sum(ws * np.exp(-1j * sigma * spin_angle(s)), axis=-1)  # noqa: E731
    whole = np.concatenate([[0.0], np.cumsum(chirp(t, w))[:-1]])  # from 0 to each panel start
    inner = chirp(*_rule(np.broadcast_to(lo[:, None], t.shape), t))  # from the panel start to t
    z = np.exp(1j * sigma * spin_angle(t)) * (c["wx0"] + 1j * k * c["wy0"] + force * (whole[:, None] + inner))
    rate = z.real + 1j * z.imag / k  # wx + i wy
    return np.exp(-1j * spin_angle(c["t_f"])) * np.sum(w * np.exp(1j * spin_angle(t)) * rate)


def _reference(c, revolutions):
    """Converged reference and its own relative change when the panels are doubled."""
    lam = (c["Iz"] - c["Iy"]) / c["Ix"] * (c["Iz"] - c["Ix"]) / c["Iy"]
    panels = int(np.ceil(2.0 * (1.0 + np.sqrt(lam)) * revolutions)) + 8  # ~2 panels per cycle
    ref, fine = brute_force_psi(c, panels), brute_force_psi(c, 2 * panels)
    return fine, abs(fine - ref) / abs(fine)


def revolution_accuracy(revolutions_list):
    rows = []
    for revolutions in revolutions_list:
        for name, c in nominal_revolution_cases(revolutions).items():
            ref, self_check = _reference(c, revolutions)
            out = sm.final_state({k: [v] for k, v in c.items()}, second_order=False).iloc[0]
            psi = out.phi_x + 1j * out.phi_y
            rows.append(
                {
                    "revolutions": revolutions,
                    "case": name,
                    "t_f_s": c["t_f"],
                    "abs_psi_ref": abs(ref),
                    "rel_err": abs(psi - ref) / abs(ref),
                    "ref_convergence": self_check,
                }
            )
    return pd.DataFrame(rows)


def revolution_cost(s):
    """Steady cost of the array kernel at each revolution count, on the same cases. The counts share
    one shape and flags (one compilation) and are timed round-robin, so that a drifting machine
    load favours none of them."""
    base = galileo_like(s["n_revolutions"], s["seed"] + 2)
    calls = {r: kernel_call(with_revolutions(base, r), s["revolution_checkpoints"])[:2] for r in s["revolutions"]}
    jax.clear_caches()
    first = {r: timed(run) for r, (run, _) in calls.items()}  # the first of them compiles
    steady = {r: [] for r in calls}
    for _ in range(s["repeats"]):
        for r, (run, _) in calls.items():
            steady[r].append(timed(run))
    table = pd.DataFrame(
        [
            {
                "revolutions": r,
                "n": len(base),
                "checkpoints": s["revolution_checkpoints"],
                "general": general,
                "t_f_nominal_s": nominal_revolution_cases(r)["table1"]["t_f"],
                "first_s": first[r],
                "steady_s": float(np.median(steady[r])),
                "best_s": min(steady[r]),
                "repeats": len(steady[r]),
            }
            for r, (_, general) in calls.items()
        ]
    )
    table["cases_per_s"] = table["n"] / table["steady_s"]
    table["cases_per_s_best"] = table["n"] / table["best_s"]
    table["cost_ratio"] = table["steady_s"] / table["steady_s"].iloc[0]  # to the first (fewest) count
    table["compile_s"] = np.where(table.index == 0, table["first_s"] - table["steady_s"], np.nan)
    print(
        table[["revolutions", "t_f_nominal_s", "steady_s", "cases_per_s", "cost_ratio"]].to_string(index=False),
        flush=True,
    )
    return table

"""Benchmark cases: the Galileo spin-up of Table 1, dispersed, and maneuvers of a given spin count."""

import numpy as np
import pandas as pd

from spinup_mc.galileo import GALILEO

TORQUE_SIGMA = 0.2  # N m, on Mx and My
RATE_SIGMA = 1e-3  # rad/s, on wx0 and wy0
SPREAD = 0.01  # +-1 % (uniform) on the inertias and wz0


def galileo_like(n, seed):
    """``n`` Galileo-like cases around Table 1, burn time of the nominal (~222 s)."""
    rng = np.random.default_rng(seed)
    g = GALILEO
    spread = lambda name: g[name] * (1.0 + rng.uniform(-SPREAD, SPREAD, n))  # noqa: E731
    cols = {name: spread(name) for name in ("Ix", "Iy", "Iz")}
    cols["Mx"] = g["Mx"] + rng.normal(0.0, TORQUE_SIGMA, n)
    cols["My"] = g["My"] + rng.normal(0.0, TORQUE_SIGMA, n)
    cols["Mz"] = np.full(n, g["Mz"])
    cols["wx0"] = rng.normal(0.0, RATE_SIGMA, n)
    cols["wy0"] = rng.normal(0.0, RATE_SIGMA, n)
    cols["wz0"] = spread("wz0")
    cols["t_f"] = np.full(n, g["t_f"])
    return pd.DataFrame(cols)


def burn_time(wz0, wz_dot, revolutions):
    """``t`` with ``wz0 t + wz_dot t^2 / 2 = 2 pi revolutions`` (spin-up, wz0 > 0, wz_dot > 0)."""
    phase = 2.0 * np.pi * np.asarray(revolutions, dtype=float)
    return 2.0 * phase / (wz0 + np.sqrt(wz0**2 + 2.0 * wz_dot * phase))  # no cancellation


def with_revolutions(cases, revolutions):
    """The same cases with each burn lasting exactly ``revolutions`` spin revolutions."""
    out = cases.copy()
    out["t_f"] = burn_time(out["wz0"].to_numpy(), (out["Mz"] / out["Iz"]).to_numpy(), revolutions)
    return out


def nominal_revolution_cases(revolutions):
    """Two single cases for the accuracy check: Table 1 as is, and with initial nutation and tilt."""
    table1 = dict(GALILEO)
    nutating = {**table1, "wx0": 3e-3, "wy0": -1e-3}  # (a start tilt would be the phase's frame: model.frames)
    cases = {"table1": table1, "nutating": nutating}
    for case in cases.values():
        case["t_f"] = float(burn_time(case["wz0"], case["Mz"] / case["Iz"], revolutions))
    return cases


def _with(cases, **changes):
    out = cases.copy()
    for name, value in changes.items():
        out[name] = value
    return out


def regimes(n, seed):
    """The seven regimes of the regime table: ``{name: cases}``, each dispersed like ``galileo_like``
    (the mixed batch last: the report quotes it)."""
    base = galileo_like(n, seed)
    rng = np.random.default_rng(seed + 1)
    at_rest = rng.random(n) < 0.01
    return {
        "Galileo spin-up 0.33 -> 1.05 rad/s": base,
        "spin-up from rest (wz0 = 0)": _with(base, wz0=0.0),
        "spin-up from a low spin (wz0 = 0.1 rad/s)": _with(base, wz0=0.1 * base["wz0"] / GALILEO["wz0"]),
        "spin-down through zero spin (Mz = -13.5 N m)": _with(base, Mz=-GALILEO["Mz"]),
        "prolate body (Iz = 2000), fast spin": _with(
            base, Iz=2000.0 * base["Iz"] / GALILEO["Iz"], wz0=3.0 * base["wz0"]
        ),
        # conf/spacecraft/galileo_imbalanced.yaml's products, dispersed as conf/uncertainty/galileo_mass_properties.yaml
        "Galileo with products of inertia (0.3 deg tilt)": _with(
            base,
            Ixy=10.0 + 10.0 * rng.standard_normal(n),
            Ixz=4.2 + 5.0 * rng.standard_normal(n),
            Iyz=-5.7 + 5.0 * rng.standard_normal(n),
        ),
        "Galileo batch with 1 % of its cases starting from rest": _with(base, wz0=np.where(at_rest, 0.0, base["wz0"])),
    }


DESPIN_TORQUE = (-1.494, 1.253, -13.5)  # N m, conf/maneuver/galileo_up_coast_down.yaml's despin
COAST_S = 1800.0


def galileo_up_coast_down(n, seed):
    """``galileo_like``'s cases as a three-phase plan: spin-up on their own torque and burn time,
    a ``COAST_S`` coast at 1.047 rad/s, and a despin of the same length on ``DESPIN_TORQUE`` (its
    transverse parts dispersed like the spin-up's) back to about 0.33 rad/s. Columns of phases
    ``spin_up``, ``coast`` and ``despin`` (``model.sequence``); no ``t_f`` (each sequence derives its own)."""
    up = galileo_like(n, seed)
    rng = np.random.default_rng(seed + 1)
    cols = {name: up[name].to_numpy() for name in ("Ix", "Iy", "Iz", "wx0", "wy0", "wz0")}
    for axis, name in zip("xyz", ("Mx", "My", "Mz")):
        cols[f"torque_{axis}_spin_up"] = up[name].to_numpy()
    cols["duration_spin_up"] = up["t_f"].to_numpy()
    cols["duration_coast"] = np.full(n, COAST_S)
    cols["torque_x_despin"] = DESPIN_TORQUE[0] + rng.normal(0.0, TORQUE_SIGMA, n)
    cols["torque_y_despin"] = DESPIN_TORQUE[1] + rng.normal(0.0, TORQUE_SIGMA, n)
    cols["torque_z_despin"] = np.full(n, DESPIN_TORQUE[2])
    cols["duration_despin"] = np.full(n, GALILEO["t_f"])  # |Mz| as the spin-up's: back to ~0.33 rad/s
    return pd.DataFrame(cols)

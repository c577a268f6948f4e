"""The closed form through maneuver sequences against the numerical truth (diffrax, phase by phase) at
every phase end, with and without the spin's second-order terms (``spinup_mc.model.spin``): the
Galileo spin-up, a coast at 10 rpm and a despin with the torque of the despin couple of
``conf/spacecraft/galileo_thrusters_updown.yaml``, with a 1,800 s and a 10,000 s coast, and a despin
that runs through zero spin."""

import numpy as np
import pandas as pd

import spinup_mc as sm
from spinup_mc.galileo import GALILEO, GALILEO_WZ_FINAL

SEQUENCE = sm.Sequence.of(("spin_up", "burn"), ("coast", "coast"), ("despin", "burn"))
UP = (GALILEO["Mx"], GALILEO["My"], GALILEO["Mz"])
DOWN = (-1.494, 1.253, -13.5)  # N m: thrusters c and d
T_DOWN = (GALILEO_WZ_FINAL - GALILEO["wz0"]) * GALILEO["Iz"] / 13.5
PLANS = {  # name: (coast s, despin s)
    "up, 1800 s coast, down": (1800.0, T_DOWN),
    "up, 10000 s coast, down": (10000.0, T_DOWN),
    "up, 600 s coast, down through zero": (600.0, 1.6 * T_DOWN),
}


def _cases(plans) -> dict[str, np.ndarray]:
    rows = []
    for coast, despin in (PLANS[p] for p in plans):
        row = {k: GALILEO[k] for k in ("Ix", "Iy", "Iz", "wx0", "wy0", "wz0")}
        for phase, torque, duration in (("spin_up", UP, GALILEO["t_f"]), ("despin", DOWN, despin)):
            row.update({f"torque_{a}_{phase}": m for a, m in zip("xyz", torque)}, **{f"duration_{phase}": duration})
        rows.append({**row, "duration_coast": coast})
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def _direction_error(a, b, suffix):
    h = [f"{k}{suffix}" for k in ("hx", "hy", "hz")]
    dot = np.sum(a[h].to_numpy() * b[h].to_numpy(), axis=1)
    return np.arccos(np.clip(dot, -1.0, 1.0))


def accuracy_table(rtol: float, plans=tuple(PLANS)) -> pd.DataFrame:
    """One row per plan of ``plans`` (names of ``PLANS``), phase end and closed form: errors against the
    truth (rad, rad/s)."""
    cases = _cases(plans)
    truth = sm.final_state(cases, method="numerical", rtol=rtol, sequence=SEQUENCE)
    rows = []
    for second_order in (True, False):
        closed = sm.final_state(cases, sequence=SEQUENCE, second_order=second_order)
        for phase in SEQUENCE.phases:
            suffix = "" if phase == SEQUENCE.phases[-1] else f"_at_{phase.name}"
            errors = {
                "h_direction_error": _direction_error(closed, truth, suffix),
                "h_angle": truth[f"h_angle{suffix}"].to_numpy(),
                **{f"{k}_error": (closed[f"{k}{suffix}"] - truth[f"{k}{suffix}"]).to_numpy() for k in ("wz", "phi_z")},
                "nutation_error": (closed[f"nutation{suffix}"] - truth[f"nutation{suffix}"]).to_numpy(),
            }
            for i, plan in enumerate(plans):
                rows.append(
                    {"plan": plan, "phase": phase.name, "second_order": second_order}
                    | {k: float(v[i]) for k, v in errors.items()}
                )
    return pd.DataFrame(rows)


def markdown(table: pd.DataFrame) -> str:
    lines = [
        "| plan | phase end | second order | H direction error (rad) | h_angle (rad) | wz error (rad/s) | "
        "phi_z error (rad) | nutation error (rad) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in table.itertuples():
        lines.append(
            f"| {r.plan} | {r.phase} | {'yes' if r.second_order else 'no'} | {r.h_direction_error:.2e} | "
            f"{r.h_angle:.3e} | {r.wz_error:.2e} | {r.phi_z_error:.2e} | {r.nutation_error:.2e} |"
        )
    return "\n".join(lines)

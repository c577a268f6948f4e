"""Where the model says ``valid`` in a sequence: a grid of spin-up, coast, despin and trim burn, oblate and
prolate, against DOP853 at rtol 1e-12 (``tests/dop853.py``), at every phase end.

The allowance is 2 % of the truth's H angle from the start + 2e-5 rad. The prolate body's spin-up starts
where its nutation is slow (``R = |sigma| x^2 / (2 |wz_dot|)`` = 2.0 rad), so its second-order spin is
2.5e-5 rad/s off, and a coast turns that into spin angle, which turns the despin's torque: the despin's
H direction then grows with the coast, past the allowance from 1400 s, while its tilt stays small.
"""

import itertools

import dop853
import numpy as np
import pandas as pd
import pytest

import spinup_mc as sm
from spinup_mc.model.sequence import Sequence, merged_layouts, phase_layouts

PHASES = ("up", "coast", "down", "trim")
SEQUENCE = Sequence.of(("up", "burn"), ("coast", "coast"), ("down", "burn"), ("trim", "burn"))
BODIES = {"oblate": (2985.0, 2729.0, 4183.0), "prolate": (3500.0, 3300.0, 0.82 * np.sqrt(3500.0 * 3300.0))}
TORQUES = {"up": (-1.25, -1.5, 13.5), "down": (1.1, -0.9, -13.5), "trim": (0.6, 0.4, 13.5)}
NUTATIONS = (5e-4, 1e-2)  # wx0, rad/s: a nutation of 4e-3 to 1.7e-2 rad after the spin-up
COASTS = (0.0, 1400.0, 3000.0)


def _case(inertia, wx0, coast):
    ix, iy, iz = inertia
    c = {"Ix": ix, "Iy": iy, "Iz": iz, "wx0": wx0, "wy0": 0.0, "wz0": 0.33, "duration_coast": coast}
    for name, torque in TORQUES.items():
        c.update(zip((f"torque_{a}_{name}" for a in "xyz"), torque))
    # the despin to 0.25 rad/s, where the tilt grows and its torque acts longest
    c |= {"duration_up": 150.0, "duration_trim": 30.0, "duration_down": (0.33 + 13.5 * 150.0 / iz - 0.25) * iz / 13.5}
    return c


GRID = pd.DataFrame([_case(b, w, t) for b, w, t in itertools.product(BODIES.values(), NUTATIONS, COASTS)])


def _phase_errors(out):
    """Each maneuver's H-direction error over the allowance at each phase end, (maneuvers, phases)."""
    rows = []
    for i, c in GRID.iterrows():
        inertia, y0 = (c.Ix, c.Iy, c.Iz), np.array([c.wx0, c.wy0, c.wz0, 0, 0, 0])
        phases = [([c.get(f"torque_{a}_{p}", 0.0) for a in "xyz"], c[f"duration_{p}"]) for p in PHASES]
        h0, row = dop853.momentum(inertia, y0), []
        for p, y in zip(PHASES, dop853.phase_ends(inertia, phases, y0)):
            h, at = dop853.momentum(inertia, y), "" if p == PHASES[-1] else f"_at_{p}"
            got = [out[f"h{a}{at}"][i] for a in "xyz"]
            row.append(dop853.angle(got, h) / (0.02 * dop853.angle(h, h0) + 2e-5))
        rows.append(row)
    return np.array(rows)


@pytest.fixture(scope="module")
def mapped():
    out = sm.final_state(GRID, sequence=SEQUENCE)
    tilt_only = sm.final_state(GRID, sequence=SEQUENCE, limits=sm.ValidityLimits(spin_phase=np.inf))
    return out, tilt_only, _phase_errors(out)


def test_every_valid_maneuver_is_within_the_allowance_at_every_phase_end(mapped):
    out, _, errors = mapped
    valid = out["valid"].to_numpy()
    assert valid.sum() >= 6  # the oblate body's six, and the prolate's without a coast
    assert errors[valid].max() <= 1.0
    assert not valid[errors.max(axis=1) > 1.0].any()


def test_the_spin_phase_flags_what_the_tilt_does_not(mapped):
    """The prolate body's long coasts: past the allowance, inside the small-angle limit."""
    out, tilt_only, errors = mapped
    missed = tilt_only["valid"].to_numpy() & (errors.max(axis=1) > 1.0)
    assert missed.any() and not out["valid"][missed].any()
    prolate_despin = errors[GRID["Iz"] < GRID["Ix"], 2].reshape(len(NUTATIONS), len(COASTS))
    assert np.all(np.diff(prolate_despin[0]) > 0)  # it grows with the coast


def test_the_fused_kernel_flags_what_final_state_flags(mapped):
    """``sm.propagate`` (the fused kernel, one program for the whole maneuver) holds the same rules as the
    chain, the spin-phase rule included (it had none): the same ``valid``, and the maneuvers only that
    rule flags are among them."""
    out, tilt_only, _ = mapped
    cols = sm.as_columns(GRID, SEQUENCE)
    fused = sm.propagate(cols, sequence=SEQUENCE, layouts=merged_layouts(phase_layouts(cols, SEQUENCE)[1]))
    assert np.asarray(fused["valid"]).tolist() == out["valid"].tolist()
    assert (tilt_only["valid"].to_numpy() & ~np.asarray(fused["valid"])).any()


def test_a_trajectory_is_flagged_from_the_burn_the_spin_angle_turns(mapped):
    """``sm.trajectory`` (and ``rerun.py``) holds the same limit: the flagged maneuver's rows are
    `valid` up to the despin's start, and from there on not, ending as ``final_state`` says."""
    out, tilt_only, _ = mapped
    (i,) = np.flatnonzero(tilt_only["valid"].to_numpy() & ~out["valid"].to_numpy())
    c = GRID.iloc[i]
    down = c.duration_up + c.duration_coast
    t = np.array([down - 1.0, down + 1.0, c.duration_up + c.duration_coast + c.duration_down + c.duration_trim])
    rows = sm.trajectory(c, t, sequence=SEQUENCE)
    assert rows["valid"].tolist() == [True, False, False]


def test_the_spin_angle_counts_only_before_a_later_burn():
    """No burn after the slow one (or none at all): nothing for the spin angle to turn."""
    from spinup_mc.model.validation import spin_phase_error

    c = {k: GRID[k].to_numpy()[8:9] for k in GRID}  # the prolate body's 3000 s coast
    # the spin-up ends 1.1e-4 rad/s below eq. (4) (0.33 + 0.7271): 2.8e-5 rad/s estimated, R = 2.0
    spins = [c["wz0"], np.array([1.057]), np.array([1.057]), np.array([0.25]), np.array([0.395])]
    assert spin_phase_error(c, SEQUENCE, spins)[0] > 0.02
    up_coast = Sequence.of(("up", "burn"), ("coast", "coast"))
    assert spin_phase_error(c, up_coast, spins[:3])[0] == 0.0
    assert spin_phase_error(c, Sequence.of(("coast", "coast")), spins[:2])[0] == 0.0

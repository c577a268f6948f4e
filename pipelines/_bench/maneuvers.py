"""Maneuvers of many shapes for the compile benchmarks: random four-phase maneuvers (burn, coast,
despin, burn; oblate and prolate bodies, some spins through the core), and one case through many
phases (short burns with coasts between, a pulsed maneuver)."""

import numpy as np
import pandas as pd

from spinup_mc.model.noise import Noise
from spinup_mc.model.sequence import BURN, COAST, PULSES, Sequence, Train

FOUR_PHASES = Sequence.of(("up", BURN), ("coast", COAST), ("down", BURN), ("trim", BURN))


def _burn(cols, name, mz, duration, rng, n):
    cols[f"torque_x_{name}"] = rng.normal(0.0, 0.5, n)
    cols[f"torque_y_{name}"] = rng.normal(0.0, 0.5, n)
    cols[f"torque_z_{name}"] = mz
    cols[f"duration_{name}"] = duration


def random_four_phase(n, seed):
    """``(cases, FOUR_PHASES)``: ``n`` maneuvers, each of its own body (oblate or prolate) and plan:
    a spin-up, a coast of up to 3000 s, a despin that may reach or cross zero spin, and a trim burn."""
    rng = np.random.default_rng(seed)
    it = rng.uniform(2000.0, 3500.0, n)
    ratio = np.where(rng.random(n) < 0.5, rng.uniform(1.2, 1.6, n), rng.uniform(0.6, 0.9, n))
    d = rng.uniform(-0.05, 0.05, n)
    cols = {"Ix": it * (1 + d), "Iy": it * (1 - d), "Iz": it * ratio}
    cols |= {"wx0": rng.normal(0.0, 2e-3, n), "wy0": rng.normal(0.0, 2e-3, n), "wz0": rng.uniform(0.2, 0.6, n)}
    mz = rng.uniform(5.0, 20.0, n)
    up = rng.uniform(50.0, 200.0, n)
    _burn(cols, "up", mz, up, rng, n)
    cols["duration_coast"] = rng.uniform(0.0, 3000.0, n)
    spin = cols["wz0"] + mz * up / cols["Iz"]
    down = spin * cols["Iz"] / mz * rng.uniform(0.3, 1.4, n)  # some end near, some past zero spin
    _burn(cols, "down", -mz, down, rng, n)
    _burn(cols, "trim", mz * np.sign(rng.normal(size=n)), rng.uniform(5.0, 60.0, n), rng, n)
    return pd.DataFrame(cols), FOUR_PHASES


def many_phases(n_phases):
    """``(cases, sequence)``: one Galileo-like case through ``n_phases`` phases, short spin-up burns
    alternating with coasts (burn first and last)."""
    kinds = [(f"p{i}", BURN if i % 2 == 0 else COAST) for i in range(n_phases)]
    sequence = Sequence.of(*kinds)
    cols = {"Ix": [2985.0], "Iy": [2729.0], "Iz": [4183.0], "wx0": [1e-3], "wy0": [0.0], "wz0": [0.33]}
    rng = np.random.default_rng(n_phases)
    for name, kind in kinds:
        if kind == BURN:
            _burn(cols, name, [13.5], [222.2 / max(n_phases // 2, 1)], rng, 1)
        else:
            cols[f"duration_{name}"] = [60.0]
    return pd.DataFrame({k: np.asarray(v, dtype=float) for k, v in cols.items()}), sequence


PULSE_NOISE = (Noise("width_noise", "normal"), Noise("thrust_noise", "normal"), Noise("jitter", "uniform"))
PULSE_NOISE_SCALES = (2e-3, 0.01, 5e-3)  # s, a fraction, s: the example's (conf/uncertainty/galileo_precession)


def pulse_train(count, n, seed, noise=False):
    """``(cases, sequence)``: a precession by ``count`` pulses (``sequence.Train``) on ``n`` Galileo-like
    bodies at 0.33 rad/s, 1.5 s pulses of 4 N m transverse (each turns H by about 4.5 mrad); the thrust,
    the width, the inertias and the gate dispersed; with ``noise``, each pulse's width, thrust and trigger
    too (``PULSE_NOISE``, a key per case)."""
    rng = np.random.default_rng(seed)
    it = 2985.0 * (1 + 0.01 * rng.normal(size=n))
    d = rng.uniform(-0.03, 0.03, n)
    cols = {"Ix": it * (1 + d), "Iy": it * (1 - d), "Iz": 1.35 * it * (1 + 0.01 * rng.normal(size=n))}
    cols |= {"wx0": rng.normal(0.0, 1e-4, n), "wy0": rng.normal(0.0, 1e-4, n), "wz0": 0.33 + rng.normal(0.0, 1e-3, n)}
    cols |= {"torque_x_tilt": 4.0 * (1 + 0.02 * rng.normal(size=n)), "torque_y_tilt": np.zeros(n)}
    cols |= {"torque_z_tilt": np.full(n, 0.05), "width_tilt": 1.5 * (1 + 0.01 * rng.normal(size=n))}
    cols["fire_at_tilt"] = rng.uniform(-np.pi, np.pi, n)
    train = Train(count, noise=PULSE_NOISE if noise else ())
    sequence = Sequence.of(("tilt", PULSES, train))
    if noise:
        phase = sequence.phases[0]
        cols |= {key: 1.0 - rng.uniform(size=n) for key in phase.noises}
        cols |= {column: np.full(n, scale) for column, scale in zip(phase.noise_scales, PULSE_NOISE_SCALES)}
    return pd.DataFrame(cols), sequence

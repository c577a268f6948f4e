"""A pulse train as one phase (``sequence.Train``): each case waits for its own gate, the spin phase a sun
sensor measures (``frames.sun_phase``), and fires for its width. Against scipy's DOP853 at rtol 1e-12,
whose gates are the crossings of the same spin phase found by its event location (``solve_ivp``'s
``events``): nothing of the reference comes from ``spinup_mc``.
"""

import dop853
import numpy as np
import pytest

import spinup_mc as sm
from spinup_mc.model.sequence import Sequence, Train
from spinup_mc.propagation import buckets, segments
from spinup_mc.propagation.chain import expanded, propagate_columns


def _cases(n, seed, torque, iz_over_it=1.35, mz=0.05, width=1.5):
    rng = np.random.default_rng(seed)
    it = 2985.0 * (1 + 0.01 * rng.normal(size=n))
    d = rng.uniform(-0.03, 0.03, n)
    c = {"Ix": it * (1 + d), "Iy": it * (1 - d), "Iz": iz_over_it * it * (1 + 0.01 * rng.normal(size=n))}
    c |= {"wx0": 1e-4 * rng.normal(size=n), "wy0": 1e-4 * rng.normal(size=n), "wz0": 0.33 + 1e-3 * rng.normal(size=n)}
    c |= {"torque_x_tilt": torque * (1 + 0.02 * rng.normal(size=n)), "torque_y_tilt": np.zeros(n)}
    c |= {"torque_z_tilt": np.full(n, mz), "width_tilt": width * (1 + 0.01 * rng.normal(size=n))}
    c["fire_at_tilt"] = rng.uniform(-np.pi, np.pi, n)
    return c


TRAINS = {
    "20 pulses of 2 N m": (Train(20), dict(torque=2.0)),
    "60 pulses of 6 N m, prolate": (Train(60), dict(torque=6.0, iz_over_it=0.8)),
    "15 of 4 N m every 2 revolutions, spinning up": (Train(15, every=2), dict(torque=4.0, mz=3.0)),
    "200 pulses of 4.5 N m, a radian": (Train(200), dict(torque=4.5)),
    "150 pulses of 3.5 N m, prolate, a radian": (Train(150), dict(torque=3.5, iz_over_it=0.8)),
}


@pytest.mark.parametrize("name", TRAINS)
def test_a_train_waits_for_each_cases_own_gates_and_turns_h(name):
    """Every case ``valid``, its gates within 2e-4 rad of spin phase of DOP853's event times (measured
    6e-7 rad oblate, 7e-5 prolate: the closed form's own spin-angle error, which the gates follow), its H
    direction within a tenth of the allowance (2 % of the precession + 2e-5 rad) and its nutation within
    2 % + 2e-5 rad."""
    train, shape = TRAINS[name]
    sequence, n = Sequence.of(("tilt", "pulses", train)), 2
    c = _cases(n, seed=len(name), **shape)
    out = sm.final_state(c, sequence=sequence)
    assert out["valid"].all()
    _, explicit = expanded(sm.as_columns(c, sequence), sequence)
    for i in range(n):
        y, waits = dop853.train_end(c, i, train)
        got = np.array([explicit[f"duration_tilt_gate_{j}"][i] for j in range(train.count)])
        assert np.max(np.abs(got - waits)) * c["wz0"][i] < 2e-4  # rad of spin phase
        inertia = (c["Ix"][i], c["Iy"][i], c["Iz"][i])
        h = dop853.momentum(inertia, y)
        h0 = dop853.momentum(inertia, np.array([c["wx0"][i], c["wy0"][i], c["wz0"][i], 0, 0, 0]))
        precession = dop853.angle(h, h0)
        assert precession > (0.8 if train.count >= 150 else 0.03)
        assert dop853.angle(out.loc[i, ["hx", "hy", "hz"]].to_numpy(float), h) < 0.1 * (0.02 * precession + 2e-5)
        nutation = dop853.angle(dop853.dcm_312(*y[3:])[2], h)
        assert abs(out.loc[i, "nutation"] - nutation) < 0.02 * nutation + 2e-5


def test_the_truth_and_the_trajectory_take_the_same_gates():
    """``method="numerical"`` gates the truth's own state the same way, and ``sm.trajectory`` writes the
    train out with each case's gates (``chain.expanded``): both end where ``final_state`` does."""
    train = Train(3)
    sequence = Sequence.of(("tilt", "pulses", train), ("coast", "coast"))
    c = _cases(1, seed=4, torque=5.0) | {"duration_coast": np.array([100.0])}
    analytic, truth = sm.final_state(c, sequence=sequence), sm.final_state(c, "numerical", sequence=sequence)
    y, _ = dop853.train_end(c, 0, train)
    inertia = (c["Ix"][0], c["Iy"][0], c["Iz"][0])
    h = dop853.momentum(inertia, y)
    got = truth[["hx_at_tilt", "hy_at_tilt", "hz_at_tilt"]].to_numpy(float)[0]
    assert dop853.angle(got, h) < 1e-8
    explicit, cols = expanded(sm.as_columns(c, sequence), sequence)
    t_end = sm.as_columns(cols, explicit)["t_f"][0]
    rows = sm.trajectory({k: v[0] for k, v in c.items()}, np.array([0.5 * t_end, t_end]), sequence=sequence)
    for k in ("hx", "hy", "hz", "phi_x", "phi_y", "phi_z", "nutation"):
        assert abs(rows[k].iloc[-1] - analytic[k][0]) < 1e-9 * max(1.0, abs(analytic[k][0])), k
    assert rows["valid"].all()


def test_a_long_train_compiles_what_a_short_one_does():
    """The chain runs a train's pulses through the segment programs, whatever ``count``."""
    c = _cases(3, seed=9, torque=1.0)
    sm.final_state(c, sequence=Sequence.of(("tilt", "pulses", Train(10))))
    before = segments.built()
    sm.final_state(c, sequence=Sequence.of(("tilt", "pulses", Train(200))))
    assert segments.built() == before


def test_the_padding_loops_no_pulse_and_leaves_the_cases_bit_for_bit():
    """A piece padded to its shape pads with trains of no pulse (``segments.train.idle``): the cases
    of a padded piece come out bit for bit as in a whole one."""
    sequence = Sequence.of(("tilt", "pulses", Train(3)))
    cols = sm.as_columns(_cases(300, seed=4, torque=2.0), sequence)
    ahead = propagate_columns(cols, sequence=sequence, chunk_size=256)  # pieces of 256 and 44 (padded to 256)
    behind = propagate_columns({k: v[::-1] for k, v in cols.items()}, sequence=sequence, chunk_size=256)
    for name, values in ahead.items():
        np.testing.assert_array_equal(values, behind[name][::-1], err_msg=name)


@pytest.mark.parametrize("m, size, shards", [(10_000, 16_384, 2), (300, 512, 2), (257, 512, 4), (5, 256, 1)])
def test_a_padded_piece_gives_every_device_its_share_of_the_cases(m, size, shards):
    """The padding of a piece is spread over the devices' equal shares (``buckets._spread``): each holds
    its share of the cases, from its start, so an idle padding (a train's) idles no device."""
    at = buckets._spread(m, size, shards)
    assert len(np.unique(at)) == m and at.min() >= 0 and at.max() < size
    per_shard = [np.sort(at[(at >= k * size // shards) & (at < (k + 1) * size // shards)]) for k in range(shards)]
    assert max(len(s) for s in per_shard) - min(len(s) for s in per_shard) <= 1
    for k, s in enumerate(per_shard):
        np.testing.assert_array_equal(s, k * size // shards + np.arange(len(s)))


@pytest.mark.parametrize(
    "change, message",
    [
        ({"width_tilt": [10.0, 1.0]}, "width_tilt: a pulse of tilt must fire on at most half a revolution"),
        ({"torque_z_tilt": [-60.0, 0.0]}, "torque_z_tilt: the spin must keep its sign through tilt"),
        ({"fire_at_tilt": [np.nan, 0.0]}, "fire_at_tilt: must be finite"),
    ],
)
def test_a_train_without_its_gates_is_refused_by_name(change, message):
    c = _cases(2, seed=1, torque=1.0) | {k: np.array(v) for k, v in change.items()}
    with pytest.raises(ValueError, match=message):
        sm.final_state(c, sequence=Sequence.of(("tilt", "pulses", Train(20))))


@pytest.mark.parametrize(
    "train, message",
    [
        (Train(0), "count must be an integer >= 1"),
        (Train(3, every=0), "every must be"),
        (Train(3, 1, (0, 0, 0)), "reference"),
    ],
)
def test_a_train_of_no_shape_is_refused_by_name(train, message):
    with pytest.raises(ValueError, match=f"phase 'tilt': .*{message}"):
        Sequence.of(("tilt", "pulses", train))

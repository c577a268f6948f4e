"""Maneuver sequences (burns and coasts chained) against independent references.

The references: Hairer's DOP853 at rtol 1e-12, restarted at every phase boundary (``dop853.py``);
the single burn (``SINGLE_BURN`` and the closed form ``sm.rates_and_angles``); the invariants of a
torque-free coast. Every layout of the closed form and every sequence is an XLA compile of 10 to 60 s
on the 2-core machine, so the cases share a few module-wide batches, built so that their layouts
coincide: the Galileo chain, the dispersed spin-up, coast, despin cases clear of zero spin and the
tilted cases of ``method="auto"`` take one layout, the cases that spin through zero one more, and
every blowdown case (with the back-to-back and zero-duration burns) one. The values measured (in the
docstrings) are from a0254ec.
"""

import dop853
import jax
import numpy as np
import pandas as pd
import pytest

import spinup_mc as sm
from spinup_mc.galileo import GALILEO, GALILEO_WZ_FINAL
from spinup_mc.model.columns import STATE
from spinup_mc.model.longuski import body_constants
from spinup_mc.model.sequence import SINGLE_BURN, Sequence, at

S3 = Sequence.of(("spin_up", "burn"), ("coast", "coast"), ("despin", "burn"))
BLOWDOWN = Sequence.of(*((f"burn_{i}", "burn") for i in range(1, 5)))
SCALES = (1.0, 0.93, 0.87, 0.81)  # the blowdown's thrust, burn by burn, as a fraction of the first's
TWO_BURNS = Sequence.of(("first", "burn"), ("second", "burn"))
ONE_BURN = Sequence.of(("spin_up", "burn"))
H = ["hx", "hy", "hz"]
OUT = list(sm.OUTPUTS)

UP = (GALILEO["Mx"], GALILEO["My"], GALILEO["Mz"])
DOWN = (1.1, -0.9, -13.5)
T_DOWN = (GALILEO_WZ_FINAL - GALILEO["wz0"]) * GALILEO["Iz"] / 13.5
START = ("wx0", "wy0", "wz0", "phi_x0", "phi_y0", "phi_z0")


def _burn(name, torque, duration):
    return {**{f"torque_{a}_{name}": m for a, m in zip("xyz", torque)}, f"duration_{name}": duration}


def _galileo_start(**start):
    body = {k: GALILEO[k] for k in ("Ix", "Iy", "Iz", "wx0", "wy0", "wz0")}
    return {**body, "phi_x0": 0.0, "phi_y0": 0.0, "phi_z0": 0.0, **start}


def _chain(coast=1800.0, despin=T_DOWN, **start):
    """Galileo's spin-up (Table 1), a coast, and a despin back to 0.33 rad/s."""
    burns = {**_burn("spin_up", UP, GALILEO["t_f"]), "duration_coast": coast, **_burn("despin", DOWN, despin)}
    return {**_galileo_start(**start), **burns}


def _dispersed(n, seed, crossing):
    """Near-symmetric bodies (as ``conftest.random_cases``), both spin signs: a spin-up, a coast of 0
    to 10,000 s (and at most 12,000 rad: the truth's batch runs as long as its longest case) and a
    despin; through zero to the other spin sign where ``crossing``, with transverse torques and rates
    300 times smaller (the tilt then stays small while the body hardly spins). The spins are placed
    by their phase ``min(sigma, 1 - sigma) x^2 / (2 |wz'|)`` (the closed form takes its series from
    60 on): the spin-up from 10-40 to 70-150, the despin from 80-250 to 10-40, so that every case
    takes the Galileo chain's layout, or through zero one general layout."""
    rng = np.random.default_rng(seed)
    it, ratio, d = rng.uniform(2000, 3500, n), rng.uniform(1.3, 1.6, n), rng.uniform(-0.05, 0.05, n)
    ix, iy, iz = it * (1 + d), it * (1 - d), it * ratio
    sigma = np.sqrt((iz - iy) / ix * (iz - ix) / iy)
    slowest = np.minimum(sigma, 1 - sigma)
    spin = lambda wz_dot, phase: np.sqrt(2 * wz_dot * phase / slowest)  # noqa: E731
    sign, small = rng.choice([-1.0, 1.0], n), 0.003 if crossing else 1.0
    up = rng.uniform(8, 20, n) / iz  # |wz'| of the spin-up
    x0, x1 = spin(up, rng.uniform(10, 40, n)), spin(up, rng.uniform(70, 150, n))
    down = slowest * x1**2 / (2 * rng.uniform(80, 250, n))
    x3 = spin(down, rng.uniform(10, 40, n)) * (-1 if crossing else 1)
    c = {"Ix": ix, "Iy": iy, "Iz": iz, "wz0": sign * x0}
    c |= {"wx0": rng.normal(0, 0.005, n) * small, "wy0": rng.normal(0, 0.005, n) * small}
    c |= {"phi_x0": rng.normal(0, 0.005, n), "phi_y0": rng.normal(0, 0.005, n), "phi_z0": rng.uniform(-3, 3, n)}
    transverse = lambda: rng.normal(0, 1.0, n) * small  # noqa: E731
    c |= _burn("spin_up", (transverse(), transverse(), sign * up * iz), (x1 - x0) / up)
    c["duration_coast"] = np.minimum(rng.uniform(0, 10000, n), 12000 / x1)
    c |= _burn("despin", (transverse(), transverse(), -sign * down * iz), (x1 - x3) / down)
    return pd.DataFrame(c, index=[f"{'cross' if crossing else 'far'}_{i}" for i in range(n)])


def _blowdown(n, seed):
    """Galileo dispersed by 2 % (its inertias by a common factor, and 0.2 % each, so that every case
    takes one layout), four burns of equal duration at ``SCALES`` of its torque, from 0.33 rad/s to
    1.047 rad/s at first order."""
    rng = np.random.default_rng(seed)
    common = 1 + rng.normal(0, 0.02, n)
    c = {k: GALILEO[k] * common * (1 + rng.normal(0, 0.002, n)) for k in ("Ix", "Iy", "Iz")}
    torque = [GALILEO[k] * (1 + rng.normal(0, s, n)) for k, s in (("Mx", 0.2), ("My", 0.2), ("Mz", 0.01))]
    c["wz0"] = GALILEO["wz0"] * (1 + rng.normal(0, 0.02, n))
    c |= {"wx0": rng.normal(0, 0.002, n), "wy0": rng.normal(0, 0.002, n)}
    c |= {"phi_x0": rng.normal(0, 0.005, n), "phi_y0": rng.normal(0, 0.005, n), "phi_z0": rng.uniform(-3, 3, n)}
    duration = (GALILEO_WZ_FINAL - c["wz0"]) * c["Iz"] / (sum(SCALES) * torque[2])
    for i, s in enumerate(SCALES, 1):
        c |= _burn(f"burn_{i}", [s * m for m in torque], duration)
    return pd.DataFrame(c, index=[f"blow_{i}" for i in range(n)])


def _equal_burns(durations):
    """Galileo's torque in four burns of ``durations`` (s)."""
    c = _galileo_start()
    for i, d in enumerate(durations, 1):
        c |= _burn(f"burn_{i}", UP, d)
    return c


def _tilted(n, seed):
    """The Galileo chain nutating by about 0.1 rad at the start (wx0 = 0.04 rad/s: each phase's tilt from
    its own frame passes the small-angle limit, 0.06 rad; a start tilt would not, it goes into the first
    phase's frame), coasts up to 500 s. 65 of them: ``method="auto"`` pads its truth batch to a power of
    two, here 128 like the module's other truth batch, whose compiled program it then shares."""
    rng = np.random.default_rng(seed)
    rows = [_chain(coast=rng.uniform(0, 500), wx0=0.04, phi_x0=0.2, phi_z0=rng.uniform(-3, 3)) for _ in range(n)]
    return pd.DataFrame(rows, index=[f"tilt_{i}" for i in range(n)])


NAMED = pd.DataFrame(
    [_chain(), _chain(coast=0.0), _chain(coast=10000.0), _chain(despin=0.0)],
    index=["chain", "no_coast", "long_coast", "no_despin"],
)
FAR, CROSS, TILTED = _dispersed(40, 13, crossing=False), _dispersed(16, 12, crossing=True), _tilted(65, 14)
# Galileo's torque from 0.33 to 0.5, 0.7, 0.95 and 1.047 rad/s (the blowdown's layout); "merged": the same
# with the last two burns as one and a last burn of zero duration (the same layout again).
_SPLIT = np.diff([GALILEO["wz0"], 0.5, 0.7, 0.95, GALILEO_WZ_FINAL]) * GALILEO["Iz"] / GALILEO["Mz"]
EQUAL = pd.DataFrame(
    [_equal_burns(_SPLIT), _equal_burns([*_SPLIT[:2], _SPLIT[2] + _SPLIT[3], 0.0])], index=["equal", "merged"]
)
BLOW = _blowdown(50, 13)
_PERTURBED = {"wx0": 0.003, "wy0": -0.002, "phi_x0": 0.004, "phi_y0": -0.003, "phi_z0": 1.0}
SINGLE = pd.DataFrame([_galileo_start(), _galileo_start(**_PERTURBED)], index=["galileo", "perturbed"])
SINGLE[["Mx", "My", "Mz", "t_f"]] = [*UP, GALILEO["t_f"]]


@pytest.fixture(scope="module")
def analytic():
    """The closed form of the spin-up, coast, despin cases (the zero-duration despin, a layout of its
    own, left out): 59 cases, two layouts."""
    return sm.final_state(pd.concat([NAMED.drop(index="no_despin"), FAR, CROSS]), sequence=S3)


@pytest.fixture(scope="module")
def numerical():
    """The diffrax truth of every spin-up, coast, despin case: 125 cases, one batch of 128."""
    return sm.final_state(pd.concat([NAMED, FAR, CROSS, TILTED]), "numerical", sequence=S3)


@pytest.fixture(scope="module")
def blowdown():
    return sm.final_state(pd.concat([EQUAL, BLOW]), sequence=BLOWDOWN)


@pytest.fixture(scope="module")
def single():
    return sm.final_state(SINGLE)


def _row(frame, name, phase=None):
    """``(state (6,), unit H (3,))`` of the row ``name`` at the end of ``phase`` (None: the last)."""
    r = frame.loc[name]
    col = (lambda c: c) if phase is None else (lambda c: at(c, phase))  # noqa: E731
    return r[[col(c) for c in STATE]].to_numpy(float), r[[col(c) for c in H]].to_numpy(float)


def _ends(frame, name, sequence):
    """``_row`` at the end of every phase of ``sequence``."""
    return [_row(frame, name, p.name) for p in sequence.phases[:-1]] + [_row(frame, name)]


def _dop853(case, sequence, start=None):
    """DOP853 from ``case``'s start (or ``start``) through ``sequence``: ``_ends`` of the reference."""
    inertia = case[["Ix", "Iy", "Iz"]].to_numpy(float)
    phases = [([case[c] for c in p.torque] if p.torque else (0.0, 0.0, 0.0), case[p.duration]) for p in sequence.phases]
    y0 = case[list(START)].to_numpy(float) if start is None else start
    return [(y, dop853.direction(dop853.momentum(inertia, y))) for y in dop853.phase_ends(inertia, phases, y0)]


def _errors(case, got, ref):
    """The largest errors of ``got`` against ``ref`` (both ``_ends``) over the phase ends, each with the
    scale it is judged on: the H direction against the largest pointing excursion (the angle of H from
    its start, or from its reversal for a spin through zero, plus the nutation: the tilt the angles
    carry), the transverse rates and the tilt against their largest values; wz and phi_z absolute."""
    inertia = case[["Ix", "Iy", "Iz"]].to_numpy(float)
    h0 = dop853.direction(dop853.momentum(inertia, case[list(START)].to_numpy(float)))
    err = {k: 0.0 for k in ("h", "w", "wz", "tilt", "phi_z", "h_scale", "w_scale", "tilt_scale")}
    for (y, h), (y_ref, h_ref) in zip(got, ref):
        d = np.abs(y - y_ref)
        turn = dop853.angle(h_ref, h0)
        nutation = np.arctan2(np.hypot(*(inertia[:2] * y_ref[:2])), abs(inertia[2] * y_ref[2]))
        for key, value in (
            ("h", dop853.angle(h, h_ref)),
            ("w", max(d[:2])),
            ("wz", d[2]),
            ("tilt", max(d[3:5])),
            ("phi_z", d[5]),
            ("h_scale", min(turn, np.pi - turn) + nutation),
            ("w_scale", np.hypot(*y_ref[:2])),
            ("tilt_scale", np.hypot(*y_ref[3:5])),
        ):
            err[key] = max(err[key], value)
    return err


# --- 1. the Galileo chain against DOP853 -----------------------------------------------------------


@pytest.fixture(scope="module")
def chain_reference():
    return _dop853(NAMED.loc["chain"], S3)


def test_chain_matches_dop853(analytic, chain_reference):
    """Galileo's spin-up, 1800 s coast and despin (1.1, -0.9, -13.5) N m back to 0.33 rad/s. Measured at
    the spin-up, coast and despin ends: H direction 1.1e-6, 1.1e-6, 4.2e-6 rad; wz -7.6e-7, -7.6e-7,
    -3.6e-7 rad/s; phi_z -7.9e-5 rad after the spin-up. The spin bound 2e-6 rad/s is the second-order
    term's own truncation: ``model.spin.far`` leaves out terms smaller by ``wz' / (sigma x^2)`` (0.06 at
    0.33 rad/s) than the 4.2e-5 rad/s it adds over the spin-up."""
    got = _ends(analytic, "chain", S3)
    for (y, h), (y_ref, h_ref) in zip(got, chain_reference):
        assert dop853.angle(h, h_ref) < 2e-5
        assert abs(y[2] - y_ref[2]) < 2e-6
    assert abs(got[0][0][5] - chain_reference[0][0][5]) < 2e-4


def test_truth_matches_dop853(numerical, chain_reference):
    """The diffrax truth (rtol 1e-10), phase by phase, on the chain and on two dispersed cases of each
    kind (the shortest coasts, for time): measured 1.6e-10 rad in H, 1.6e-10 in every state at most."""
    picks = [*FAR.duration_coast.nsmallest(2).index, *CROSS.duration_coast.nsmallest(2).index]
    refs = {"chain": chain_reference} | {name: _dop853(pd.concat([FAR, CROSS]).loc[name], S3) for name in picks}
    for name, ref in refs.items():
        for (y, h), (y_ref, h_ref) in zip(_ends(numerical, name, S3), ref):
            assert dop853.angle(h, h_ref) < 1e-9, name
            np.testing.assert_allclose(y, y_ref, rtol=0, atol=1e-9, err_msg=name)


# --- 2. back-to-back burns -------------------------------------------------------------------------


@jax.jit
def _one_burn_first_order(c):
    """The closed form of one burn at first order (``sm.rates_and_angles``, Faddeeva functions at both
    ends, no layout shared with the kernels): ``(wx, wy, wz, phi_x, phi_y, phi_z)``."""
    body = body_constants(c["Ix"], c["Iy"], c["Iz"], c["Mx"], c["My"], c["Mz"])
    z0, psi0 = c["wx0"] + 1j * body.k * c["wy0"], c["phi_x0"] + 1j * c["phi_y0"]
    z, psi, wz, phi_z = sm.rates_and_angles(
        body, c["wz0"], z0, psi0, c["t_f"], general=False, phi_z0=c["phi_z0"], second_order=False
    )
    return jax.numpy.stack([z.real, z.imag / body.k, wz, psi.real, psi.imag, phi_z])


def test_back_to_back_burns_compose_exactly_at_first_order(chain_reference):
    """Eqs. (5), (68)-(70) solve linear equations exactly, so a burn split in two is the same burn in its
    rates: Galileo's spin-up in 0.4 and 0.6 of its duration against the one burn, to 1e-12 of each
    state's scale (measured 1.5e-15). Its angles move by what the second burn's own frame adds
    (``model.frames``): the second-order kinematics that one linear burn leaves out, below the tilt
    squared (measured 2.6e-7 rad in the tilt and 3.1e-5 rad in phi_z, against a largest tilt of 9.9e-3). And that
    first order is far from the truth where the second order is not (so the chain's bounds can fail): it
    misses the spin by 4.2e-5 rad/s and phi_z by 2.7e-3 rad after the spin-up (the second order: 7.6e-7,
    7.9e-5), which in the chain turns the despin's torque and leaves H 2.3e-4 rad off after it (4.2e-6:
    ``pipelines/_validate/sequence.py``)."""
    two = SINGLE[list(START) + ["Ix", "Iy", "Iz"]].copy()
    for name, fraction in (("first", 0.4), ("second", 0.6)):
        two = two.assign(**_burn(name, UP, fraction * GALILEO["t_f"]))
    got = sm.final_state(two, sequence=TWO_BURNS, second_order=False)
    for name in SINGLE.index:
        ref = np.asarray(_one_burn_first_order(SINGLE.loc[name].to_dict()))
        scale = np.repeat([np.hypot(*ref[:2]), abs(ref[2])], [2, 1])
        y = _row(got, name)[0]
        np.testing.assert_array_less(np.abs(y[:3] - ref[:3]), 1e-12 * scale)
        np.testing.assert_array_less(np.abs(y[3:6] - ref[3:6]), got.loc[name, "phi_xy_max"] ** 2)
    y, truth = _row(got, "galileo")[0], chain_reference[0][0]  # the chain starts as Galileo
    assert abs(y[2] - truth[2]) > 2e-5 and abs(y[5] - truth[5]) > 1e-3


def test_back_to_back_burns_at_second_order(blowdown, single):
    """The second-order spin terms integrate each burn from its own start, so splitting a burn moves the
    state by about the closed form's own error. Galileo's spin-up in four burns (to 0.5, 0.7, 0.95,
    1.047 rad/s; the first, 22 rad of spin, is a short burn that the core takes whole) against DOP853,
    measured: transverse rates 1.3e-7 rad/s, wz 2.1e-8 rad/s, phi_x, phi_y 5.8e-7 rad, phi_z 7.3e-5 rad,
    H 7.7e-7 rad; the one burn's own errors: 3.8e-7 rad/s, 7.6e-7 rad/s, 5.7e-7 rad, 9.3e-5 rad, 3.3e-7
    rad (the four burns' with the first far too: 1.9e-7, 7.7e-7, 1.1e-6, 8.6e-5, 9.6e-7)."""
    y_ref, h_ref = _dop853(EQUAL.loc["equal"], BLOWDOWN)[-1]
    for (y, h), rates, spin in ((_row(blowdown, "equal"), 2e-7, 5e-8), (_row(single, "galileo"), 5e-7, 1e-6)):
        d = np.abs(y - y_ref)
        assert max(d[:2]) < rates and d[2] < spin and max(d[3:5]) < 1e-6 and d[5] < 1.2e-4
        assert dop853.angle(h, h_ref) < 1.2e-6
    d = np.abs(_row(blowdown, "equal")[0] - _row(single, "galileo")[0])
    assert max(d) > 1e-9  # not to rounding: the bounds above state a level, not an identity


# --- 3. zero durations and one phase ---------------------------------------------------------------


def _assert_same(a, b):
    np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-12, atol=1e-15)


def _at(phase):
    return [at(c, phase) for c in OUT]


def test_zero_duration_phases_are_the_identity(analytic, numerical, blowdown, single):
    """A coast of 0 s and a burn of 0 s leave the state as it was (measured: bit for bit): burn + coast(0)
    is the single burn, coast + burn(0) ends where the coast ended (the truth; the closed form's zero
    burn after a burn, in the blowdown's layout)."""
    for frame in (analytic, numerical):
        r = frame.loc["no_coast"]
        _assert_same(r[_at("coast")], r[_at("spin_up")])
    _assert_same(analytic.loc["no_coast", _at("coast")], single.loc["galileo", OUT])
    r = numerical.loc["no_despin"]
    _assert_same(r[OUT], r[_at("coast")])
    _assert_same(r[_at("coast")], numerical.loc["chain", _at("coast")])
    r = blowdown.loc["merged"]
    _assert_same(r[OUT], r[_at("burn_3")])


@pytest.mark.parametrize("method", ["analytic"])  # the truth's phase loop is the chain's (test_truth_matches_dop853)
def test_one_phase_sequence_is_the_single_burn(method):
    """``Sequence.of(("spin_up", "burn"))`` reads other columns but is today's burn (measured: bit for bit)."""
    names = {"Mx": "torque_x_spin_up", "My": "torque_y_spin_up", "Mz": "torque_z_spin_up", "t_f": "duration_spin_up"}
    one = sm.final_state(SINGLE.rename(columns=names), method, sequence=ONE_BURN)
    ref = sm.final_state(SINGLE, method, sequence=SINGLE_BURN)
    _assert_same(one[OUT + ["phi_xy_max"]], ref[OUT + ["phi_xy_max"]])
    assert list(one.columns) == list(ref.columns)


# --- 4. a torque-free coast ------------------------------------------------------------------------


def _free_nutation(y):
    """``|z| = |wx + i k wy|``: ``d|z|^2/dt = 2 wx wy wz (k^2 lambda2 - lambda1) = 0`` with no torque."""
    ix, iy, iz = GALILEO["Ix"], GALILEO["Iy"], GALILEO["Iz"]
    k2 = (iz - iy) / ix / ((iz - ix) / iy)
    return np.hypot(y[0], np.sqrt(k2) * y[1])


def test_coast_keeps_h_fixed_and_the_free_nutation(analytic, numerical):
    """Galileo's spin-up, then 10,000 s (1,700 revolutions) with no torque: H stays fixed in inertial
    space. Measured: the truth's H moves 3.0e-10 rad, the closed form's 1.8e-8 rad; |z| is kept to
    2.5e-11 by the truth and exactly by the closed form; wz changes by 6.64e-8 rad/s in both (the
    second-order term ``-(Iy - Ix) wx wy / Iz``, which they agree on to 6e-11 rad/s), within the
    amplitude ``|Iy - Ix| |z|^2 / (2 k Iz |sigma wz|)`` = 1.5e-6 rad/s of its oscillation."""
    (y0, h0), (y1, h1) = _row(numerical, "long_coast", "spin_up"), _row(numerical, "long_coast", "coast")
    assert dop853.angle(h0, h1) < 1e-9
    assert abs(_free_nutation(y1) / _free_nutation(y0) - 1) < 1e-9
    (x0, g0), (x1, g1) = _row(analytic, "long_coast", "spin_up"), _row(analytic, "long_coast", "coast")
    assert dop853.angle(g0, g1) < 5e-8
    assert abs(_free_nutation(x1) / _free_nutation(x0) - 1) < 1e-12
    ix, iy, iz = GALILEO["Ix"], GALILEO["Iy"], GALILEO["Iz"]
    lam1, lam2 = (iz - iy) / ix, (iz - ix) / iy
    amplitude = abs(iy - ix) * _free_nutation(x0) ** 2 / (2 * np.sqrt(lam1 / lam2) * iz * np.sqrt(lam1 * lam2) * x0[2])
    assert abs(x1[2] - x0[2]) <= amplitude and abs(y1[2] - y0[2]) <= amplitude
    assert abs((x1[2] - x0[2]) - (y1[2] - y0[2])) < 3e-10


def test_coast_matches_dop853_from_the_same_start(analytic):
    """The closed form's 10,000 s coast against DOP853 from the closed form's own state at the end of
    the spin-up (so only the coast is judged). Measured: H 1.8e-8 rad, wx, wy 2.5e-11 rad/s, wz
    7.6e-10 rad/s, phi_x, phi_y 2.1e-8 rad, phi_z 6.2e-7 rad (the mean second-order spin is right
    to 6e-11 rad/s)."""
    case = NAMED.loc["long_coast"]
    start, _ = _row(analytic, "long_coast", "spin_up")
    coast_only = Sequence.of(("coast", "coast"))
    [(y_ref, h_ref)] = _dop853(case, coast_only, start=start)
    y, h = _row(analytic, "long_coast", "coast")
    d = np.abs(y - y_ref)
    assert dop853.angle(h, h_ref) < 5e-8
    assert max(d[:2]) < 1e-10 and d[2] < 3e-9 and max(d[3:5]) < 6e-8 and d[5] < 2e-6


# --- 5. dispersed cases ----------------------------------------------------------------------------


def test_dispersed_spin_up_coast_despin(analytic, numerical):
    """40 cases clear of zero spin and 16 through it against the truth (checked against DOP853 above).
    The H direction is judged against the pointing excursion (``_errors``). Measured worst, clear of
    zero: H 4.3e-4 of its scale (1.3e-5 rad), transverse rates 1.2e-3 and tilt 3.8e-3 of their
    scales, wz 8.2e-7 rad/s, phi_z 0.49 of 1e-4 rad + 1e-6 rad/s t_f (the spin error carried through
    the coast: up to 3.3e-3 rad). Through zero (torques 300 times smaller): H 4.2e-4 of its scale,
    rates 8.7e-8 and tilt 2.5e-5 of their scales, wz 1.5e-10 rad/s, phi_z 3.6e-5 rad (3.0e-7 while
    the core kept the 3-1-2 twist, before a0254ec)."""
    assert not analytic.loc[FAR.index, "spin_through_zero"].any() and analytic.loc[FAR.index, "valid"].all()
    assert analytic.loc[CROSS.index, "spin_through_zero"].all() and analytic.loc[CROSS.index, "valid"].all()
    assert np.all(np.sign(numerical.loc[CROSS.index, "wz"]) == -np.sign(CROSS.wz0))
    assert FAR.duration_coast.max() > 9000 and CROSS.duration_coast.max() > 9000
    for family, (h, w, tilt, wz, phi_z) in (
        (FAR, (1.2e-3, 3e-3, 1e-2, 2e-6, lambda t_f: 1e-4 + 1e-6 * t_f)),
        (CROSS, (1.2e-3, 2.5e-7, 6e-5, 5e-10, lambda t_f: 1e-4)),
    ):
        for name, case in family.iterrows():
            e = _errors(case, _ends(analytic, name, S3), _ends(numerical, name, S3))
            t_f = case.duration_spin_up + case.duration_coast + case.duration_despin
            assert e["h"] < h * e["h_scale"], name
            assert e["w"] < w * e["w_scale"] and e["tilt"] < tilt * e["tilt_scale"], name
            assert e["wz"] < wz and e["phi_z"] < phi_z(t_f), name


def test_blowdown_matches_dop853(blowdown):
    """Four burns of equal duration at 1.0, 0.93, 0.87, 0.81 of a dispersed Galileo torque, 50 cases,
    against DOP853. Measured worst: H 3.3e-4 of the pointing scale (1.1e-3 of the largest h_angle,
    6e-6 rad), transverse rates 1.7e-4 and tilt 5.1e-4 of their scales, wz 1.6e-6 rad/s (from the
    first burn, at the slowest spin, where ``model.spin.far`` is least exact), phi_z 6.3e-4 rad."""
    assert np.all(np.abs(blowdown.loc[BLOW.index, "wz"] - GALILEO_WZ_FINAL) < 1e-3)
    for name, case in BLOW.iterrows():
        e = _errors(case, _ends(blowdown, name, BLOWDOWN), _dop853(case, BLOWDOWN))
        assert e["h"] < 1e-3 * e["h_scale"], name
        assert e["w"] < 5e-4 * e["w_scale"] and e["tilt"] < 1.5e-3 * e["tilt_scale"], name
        assert e["wz"] < 4e-6 and e["phi_z"] < 1.5e-3, name


# --- 6. method="auto" ------------------------------------------------------------------------------


def test_auto_repropagates_the_cases_outside_the_limits(analytic, numerical):
    """The 65 chains tilted by 0.2 rad leave the small-angle limit: ``auto`` gives the truth's rows
    there (the whole sequence again) and the closed form's elsewhere (measured: bit for bit)."""
    cases = pd.concat([FAR, CROSS, TILTED])
    auto = sm.final_state(cases, "auto", sequence=S3)
    outside = cases.index.isin(TILTED.index)
    assert auto.method_used.tolist() == np.where(outside, "numerical", "analytic").tolist()
    cols = list(S3.outputs) + ["phi_xy_max"]
    np.testing.assert_allclose(
        auto.loc[TILTED.index, cols].to_numpy(float), numerical.loc[TILTED.index, cols].to_numpy(float), rtol=1e-13
    )
    inside = cases.index[~outside]
    pd.testing.assert_frame_equal(auto.loc[inside, cols], analytic.loc[inside, cols])
    assert np.all(auto.loc[TILTED.index, "phi_xy_max"] > 0.1) and not auto.loc[TILTED.index, "valid"].any()

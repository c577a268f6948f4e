"""Dispersions: moments of each distribution, correlation, determinism, JAX's streams, bad specifications."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from spinup_mc.dispersions import sampling
from spinup_mc.galileo import GALILEO
from spinup_mc.model import noise, threefry

SPACECRAFT = {k: v for k, v in GALILEO.items() if k != "t_f"}
SPIN_UP = {"kind": "final_spin", "wz_final": 1.047}


def _plan(dispersions=None, correlated=None, spacecraft=None, maneuver=None):
    return sampling.make_plan(
        spacecraft or SPACECRAFT,
        maneuver or SPIN_UP,
        {"dispersions": dispersions or {}, "correlated": correlated or []},
    )


def test_distribution_moments():
    plan = _plan(
        {
            "Mx": {"dist": "normal", "scale": 0.2},
            "My": {"dist": "truncnormal", "scale": 0.3, "low": -1.0, "high": 2.0},
            "wx0": {"dist": "uniform", "scale": 0.01},
            "Mz": {"dist": "lognormal", "scale": 0.1},
            "wz0": {"dist": "normal", "scale": 0.01, "relative": True},
        }
    )
    s = sampling.sample(plan, seed=1, case_ids=np.arange(40000))
    n = np.sqrt(40000)
    assert abs(s["Mx"].mean() - GALILEO["Mx"]) < 4 * 0.2 / n
    assert abs(s["Mx"].std() - 0.2) < 4 * 0.2 / n
    tn = stats.truncnorm(-1.0, 2.0, loc=GALILEO["My"], scale=0.3)
    assert s["My"].min() >= GALILEO["My"] - 0.3 and s["My"].max() <= GALILEO["My"] + 0.6
    assert abs(s["My"].mean() - tn.mean()) < 4 * tn.std() / n
    assert stats.kstest(s["My"][:5000], tn.cdf).pvalue > 1e-3
    assert np.all(np.abs(s["wx0"]) <= 0.01) and abs(s["wx0"].std() - 0.01 / np.sqrt(3)) < 2e-4
    assert abs(np.median(s["Mz"]) / GALILEO["Mz"] - 1) < 3e-3
    assert abs(np.log(s["Mz"]).std() - 0.1) < 3e-3
    assert abs(s["wz0"].std() - 0.0033) < 1e-4
    assert np.all(s["Ix"] == GALILEO["Ix"])  # not dispersed


def test_correlated_group():
    corr = [[1.0, 0.8, -0.3], [0.8, 1.0, 0.0], [-0.3, 0.0, 1.0]]
    plan = _plan(
        correlated=[{"names": ["Ix", "Iy", "Iz"], "scale": [0.01, 0.02, 0.01], "relative": True, "correlation": corr}]
    )
    s = sampling.sample(plan, seed=2, case_ids=np.arange(40000))
    x = np.stack([s["Ix"], s["Iy"], s["Iz"]])
    np.testing.assert_allclose(np.corrcoef(x), corr, atol=0.02)
    np.testing.assert_allclose(x.std(axis=1), [29.85, 54.58, 41.83], rtol=0.02)


def test_misalignment_parametrisation():
    plan = _plan(
        {"theta": {"dist": "uniform", "scale": np.pi}}, spacecraft={**SPACECRAFT, "torque_model": "misalignment"}
    )
    s = sampling.sample(plan, seed=3, case_ids=np.arange(2000))
    np.testing.assert_allclose(np.hypot(s["Mx"], s["My"]), np.hypot(GALILEO["Mx"], GALILEO["My"]), rtol=1e-12)
    assert np.ptp(np.arctan2(s["My"], s["Mx"])) > 6.0


def test_spin_rate_cutoff_reaches_target():
    plan = _plan(
        {"Mz": {"dist": "normal", "scale": 0.05, "relative": True}}, maneuver={**SPIN_UP, "cutoff": "spin_rate"}
    )
    s = sampling.sample(plan, seed=4, case_ids=np.arange(100))
    np.testing.assert_allclose(s["wz0"] + s["Mz"] / s["Iz"] * s["t_f"], 1.047, rtol=1e-12)


def test_case_draw_depends_only_on_seed_and_id():
    plan = _plan({"Mx": {"dist": "normal", "scale": 0.2}, "Iz": {"dist": "uniform", "scale": 10.0}})
    full = sampling.sample(plan, seed=5, case_ids=np.arange(1000))
    part = sampling.sample(plan, seed=5, case_ids=np.arange(500, 700))
    one = sampling.sample(plan, seed=5, case_ids=[777])
    assert np.array_equal(full["Mx"][500:700], part["Mx"]) and full["Iz"][777] == one["Iz"][0]
    other = sampling.sample(plan, seed=6, case_ids=np.arange(1000))
    assert not np.any(other["Mx"] == full["Mx"])
    # dispersing another variable does not change this one's draws
    more = _plan({"Mx": {"dist": "normal", "scale": 0.2}, "My": {"dist": "normal", "scale": 0.2}})
    assert np.array_equal(sampling.sample(more, seed=5, case_ids=np.arange(1000))["Mx"], full["Mx"])


def test_a_batch_draws_in_pieces_of_a_few_shapes_and_each_case_as_alone():
    """Batches of any length share the sampler's five programs (``sampling._piece_size``), and a case's
    draw is the same in a batch across pieces, at a piece's end or padded, as drawn alone."""
    plan = _plan({"Mx": {"dist": "normal", "scale": 0.2}, "Iz": {"dist": "uniform", "scale": 10.0}})  # (as above)
    ids = np.arange(3, 3 + sampling.PIECE + 5)  # a whole piece and a padded one (1024)
    whole = sampling.sample(plan, seed=9, case_ids=ids)
    before = sampling._draw.cache_size()
    for n in (1, 7, 1000, 1025, 2000):  # padded to 1024, 1024, 1024, 2048, 2048: one built (five without pieces)
        part = sampling.sample(plan, seed=9, case_ids=ids[-n:])
        assert all(np.array_equal(part[k], whole[k][-n:]) for k in whole) and len(part["Mx"]) == n
    assert sampling._draw.cache_size() - before <= 1
    alone = [sampling.sample(plan, seed=9, case_ids=[i]) for i in (ids[0], ids[sampling.PIECE - 1], ids[-1])]
    assert [a["Iz"][0] for a in alone] == [whole["Iz"][0], whole["Iz"][sampling.PIECE - 1], whole["Iz"][-1]]
    assert {k: len(v) for k, v in sampling.sample(plan, seed=9, case_ids=[]).items()} == dict.fromkeys(whole, 0)


def test_threefry_gives_jax_randoms_bits():
    """Every function of ``model.threefry`` against ``jax.random``'s own, bit for bit, on many keys."""
    seeds = np.random.default_rng(0).integers(0, 2**32, 300, dtype=np.uint64)
    data = np.random.default_rng(1).integers(0, 2**32, 300, dtype=np.uint64)

    def reference(seed, d):
        key = jax.random.fold_in(jax.random.key(seed), d)
        return (
            jax.random.key_data(key),
            jax.random.bits(key, (3,), jnp.uint64),
            jax.random.uniform(key, (3,), jnp.float64, -2.0, 5.0),
            jax.random.normal(key, (3,), jnp.float64),
        )

    def mine(seed, d):
        key = threefry.fold_in(threefry.key(seed), d)
        bits = threefry.bits64(key, jnp.arange(3))
        normal = threefry.normal_of(threefry.from_bits(bits, threefry.NORMAL_LOW, 1.0))
        return jnp.stack(key), bits, threefry.from_bits(bits, -2.0, 5.0), normal

    want = jax.jit(jax.vmap(reference))(seeds, data)
    got = jax.jit(jax.vmap(mine))(seeds, data)
    for a, b in zip(want, got):
        assert np.array_equal(np.asarray(a).view(np.uint64), np.asarray(b).view(np.uint64))


def _jax_random_draw(plan, seed, case_id):
    """The streams as the sampler's module docstring defines them, with ``jax.random`` itself."""
    key = jax.random.fold_in(jax.random.key(seed), case_id)
    values = {k: jnp.asarray(v) for k, v in plan.nominal}
    for d in plan.dispersions:
        stream = jax.random.fold_in(key, sampling._stream(d.name))
        if d.dist == "uniform":
            values[d.name] = values[d.name] + d.scale * jax.random.uniform(stream, minval=-1.0, maxval=1.0)
        elif d.dist == "truncnormal":
            lo, hi = jax.scipy.special.ndtr(d.low), jax.scipy.special.ndtr(d.high)
            u = jax.random.uniform(stream)
            values[d.name] = values[d.name] + d.scale * jax.scipy.special.ndtri(lo + (hi - lo) * u)
        elif d.dist == "lognormal":
            values[d.name] = values[d.name] * jnp.exp(d.scale * jax.random.normal(stream))
        else:
            values[d.name] = values[d.name] + d.scale * jax.random.normal(stream)
    for i, g in enumerate(plan.groups):
        z = jax.random.normal(jax.random.fold_in(key, sampling._GROUP_STREAM + i), (len(g.names),))
        delta = jnp.asarray(g.factor) @ z
        for j, name in enumerate(g.names):
            values[name] = values[name] + delta[j]
    return sampling.to_kernel(plan, values)


def test_the_sampler_draws_jax_randoms_streams():
    """The sampler's unrolled threefry (``model.threefry``) gives the draws of ``jax.random``'s, bit
    for bit: every distribution, a correlated group, a derived torque, ids up to 2**32 - 1."""
    plan = _plan(
        {
            "Mt": {"dist": "normal", "scale": 0.2},
            "theta": {"dist": "uniform", "scale": 3.0},
            "wx0": {"dist": "truncnormal", "scale": 1e-3, "low": -1.0, "high": 2.5},
            "Mz": {"dist": "lognormal", "scale": 0.1},
            "t_f": {"dist": "normal", "scale": 0.5},
        },
        [{"names": ["Ix", "Iy", "Iz"], "scale": [20.0, 20.0, 30.0], "correlation": np.eye(3).tolist()}],
        spacecraft={**SPACECRAFT, "torque_model": "misalignment"},
    )
    ids = np.r_[np.arange(2000), 2**32 - np.arange(1, 50)].astype(np.uint32)
    got = sampling.sample(plan, seed=11, case_ids=ids)
    want = jax.jit(jax.vmap(lambda i: _jax_random_draw(plan, 11, i)))(ids)
    for name in got:
        assert np.array_equal(got[name].view(np.uint64), np.asarray(want[name]).view(np.uint64)), name


def test_a_pulse_noise_draws_from_its_key_as_jax_random():
    """A pulse's draw (``model.noise``): pulse ``j`` folds ``j`` into the key the column's bits hold."""
    u = np.random.default_rng(3).uniform(0.0, 1.0, 200)
    j = np.arange(200) % 7
    shape = noise.Noise("width_noise", "normal")
    got = jax.vmap(lambda x, k: noise._pulse_draw(shape, x, k))(u, j)

    def key(x, k):
        return jax.random.fold_in(jax.random.wrap_key_data(jax.lax.bitcast_convert_type(x, jnp.uint32)), k)

    want = jax.vmap(jax.random.normal)(jax.vmap(key)(u, j))
    assert np.array_equal(np.asarray(got), np.asarray(want))


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"dispersions": {"Mx": {"dist": "normal", "scale": 0.0}}}, r"uncertainty.dispersions.Mx.scale: must be > 0"),
        ({"dispersions": {"Mx": {"dist": "normal", "scale": -1.0}}}, r"Mx.scale: must be > 0"),
        (
            {"dispersions": {"Mx": {"dist": "truncnormal", "scale": 1.0, "low": 2.0, "high": -2.0}}},
            r"Mx.low: truncation bounds must satisfy low < high",
        ),
        ({"dispersions": {"Mx": {"dist": "gaussian", "scale": 1.0}}}, r"Mx.dist: unknown distribution 'gaussian'"),
        ({"dispersions": {"Mx": {"dist": "lognormal", "scale": 0.1}}}, r"lognormal needs a nominal > 0"),
        ({"dispersions": {"Mt": {"dist": "normal", "scale": 0.1}}}, r"Mt: cannot be dispersed here"),
        (
            {
                "dispersions": {"Ix": {"dist": "normal", "scale": 1.0}},
                "correlated": [{"names": ["Ix", "Iy"], "scale": [1, 1], "correlation": [[1, 0], [0, 1]]}],
            },
            r"Ix: is dispersed twice",
        ),
        (
            {"correlated": [{"names": ["Ix", "Iy"], "scale": [1, 1], "correlation": [[1, 2], [2, 1]]}]},
            r"correlation: must be symmetric with unit diagonal",
        ),
        (
            {
                "correlated": [
                    {
                        "names": ["Ix", "Iy", "Iz"],
                        "scale": [1, 1, 1],
                        "correlation": [[1, 0.9, -0.9], [0.9, 1, 0.9], [-0.9, 0.9, 1]],
                    }
                ]
            },
            r"must be positive semi-definite",
        ),
    ],
)
def test_bad_uncertainty(spec, message):
    with pytest.raises(ValueError, match=message):
        sampling.make_plan(SPACECRAFT, SPIN_UP, spec)


def test_bad_nominal_and_maneuver():
    with pytest.raises(ValueError, match=r"spacecraft \(nominal\): Iz: triangle inequality"):
        sampling.make_plan({**SPACECRAFT, "Iz": 9000.0}, SPIN_UP, {})
    with pytest.raises(ValueError, match=r"maneuver.wz_final: 0.1 rad/s cannot be reached .* \(sign of Mz\)"):
        sampling.make_plan(SPACECRAFT, {"kind": "final_spin", "wz_final": 0.1}, {})
    with pytest.raises(ValueError, match=r"spacecraft \(nominal\): t_f: must be > 0"):
        sampling.make_plan(SPACECRAFT, {"kind": "duration", "duration": -5.0}, {})

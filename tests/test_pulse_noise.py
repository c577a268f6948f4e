"""A pulse train's noise per pulse (``model.noise``): each pulse's own width, thrust and trigger error,
drawn from one key per case and noise. References: scipy's DOP853 through the train with each pulse's
errors (``dop853.train_end``), scipy.stats' distributions of the draws, the Monte Carlo covariance of
the draws against the linear covariance (one derivative per pulse), and the budget's sources."""

from functools import partial

import dop853
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats
from test_targets import SPACECRAFT, _allowance, _maneuver

import spinup_mc as sm
from spinup_mc.analysis.allocation import linear_prediction, scaled_values
from spinup_mc.analysis.linear import plan_linear_covariance, sources
from spinup_mc.analysis.requirements import Requirement
from spinup_mc.analysis.sobol import problem
from spinup_mc.dispersions.sampling import make_plan, nominal_columns, sample, to_kernel
from spinup_mc.dispersions.targets import aimed
from spinup_mc.model.noise import KINDS, pulse_noise, scale_of
from spinup_mc.model.sequence import Train

COUNT = 6
NOISE = {  # one of each distribution; small enough that the outputs are linear in them
    "width_noise_turn": {"dist": "normal", "scale": 0.02},
    "thrust_noise_turn": {"dist": "uniform", "scale": 0.05},
    "jitter_turn": {"dist": "truncnormal", "scale": 0.1, "low": -1.0, "high": 2.0},
}
REFERENCES = {
    "width_noise": scipy.stats.norm(0.0, 0.02),
    "thrust_noise": scipy.stats.uniform(-0.05, 0.1),
    "jitter": scipy.stats.truncnorm(-1.0, 2.0, 0.0, 0.1),
}


def _plan(dispersions, count=COUNT):
    maneuver = _maneuver("nominal", count=count, width=0.4, fire_at=20.0)
    return aimed(make_plan(SPACECRAFT, maneuver, {"dispersions": dispersions}))


@partial(jax.jit, static_argnums=(0, 2))
def _by_pulse(noise, keys, count):
    draws = jax.vmap(jax.vmap(lambda c, j: pulse_noise(noise, c, j, -1.0), (0, None)), (None, 0))
    return draws(keys, jnp.arange(count))


def _errors(plan, cols, count):
    """Each case's errors of pulses ``0 .. count - 1`` by ``model.noise`` (the draws the kernel makes)."""
    train = plan.sequence.phases[0].train
    keys = {k: cols[f"{k}_turn"] for k in KINDS} | {scale_of(k): cols[f"{k}_scale_turn"] for k in KINDS}
    return {k: np.asarray(v).T for k, v in _by_pulse(train.noise, keys, count).items()}  # (cases, pulses)


def test_each_pulse_fires_with_its_own_errors_as_dop853_through_the_same_pulses():
    plan = _plan(NOISE)
    cols = sample(plan, 3, np.arange(3))
    errors = _errors(plan, cols, COUNT)
    assert all(np.ptp(errors[k], axis=1).min() > 0 for k in KINDS)  # a draw of its own for each pulse
    analytic = sm.final_state(cols, sequence=plan.sequence)
    truth = sm.final_state(cols, sequence=plan.sequence, method="numerical")
    quiet = sm.final_state(
        nominal_columns(plan, 3) | {k: cols[k] for k in ("width_turn", "fire_at_turn")}, sequence=plan.sequence
    )
    waits = {}
    for i in range(3):
        y, waits[i] = dop853.train_end(cols, i, Train(COUNT), name="turn", errors={k: v[i] for k, v in errors.items()})
        h = dop853.momentum((cols["Ix"][i], cols["Iy"][i], cols["Iz"][i]), y)
        allowance = _allowance(dop853.angle(h, [0.0, 0.0, 1.0]))
        for out in (analytic, truth):
            assert dop853.angle(out[["hx", "hy", "hz"]].to_numpy()[i], h) < 0.1 * allowance
        assert dop853.angle(quiet[["hx", "hy", "hz"]].to_numpy()[i], h) > 0.2 * allowance  # without them: a miss
    # rerun.py's trajectory fires the same pulses one program call each (their widths and waits written out)
    ends = sm.phase_ends({k: v[0] for k, v in cols.items()}, sequence=plan.sequence)
    np.testing.assert_allclose(
        ends[list(sm.OUTPUTS)].to_numpy()[-1], analytic[list(sm.OUTPUTS)].to_numpy()[0], atol=1e-12
    )
    lasts = np.sum(waits[0]) + np.sum(cols["width_turn"][0] + errors["width_noise"][0])  # DOP853's, case 0
    assert abs(ends.t.iloc[-1] - lasts) < 1e-4


def test_the_draws_have_their_distribution_independent_pulse_to_pulse_and_case_to_case():
    n, plan = 3000, _plan(NOISE)
    cols = sample(plan, 7, np.arange(n))
    errors = _errors(plan, cols, 4)
    for kind, reference in REFERENCES.items():
        assert scipy.stats.kstest(errors[kind].ravel(), reference.cdf).pvalue > 1e-3, kind
        assert abs(np.corrcoef(errors[kind][:, 0], errors[kind][:, 3])[0, 1]) < 5 / np.sqrt(n)
    assert abs(np.corrcoef(errors["jitter"][:, 1], errors["width_noise"][:, 1])[0, 1]) < 5 / np.sqrt(n)
    # a case's keys from (seed, case id) alone: any chunk draws its cases' pulses alike
    again = sample(plan, 7, np.arange(n - 5, n + 5))
    np.testing.assert_array_equal(again["jitter_turn"][:5], cols["jitter_turn"][-5:])
    assert not np.any(_errors(plan, nominal_columns(plan, 2), 4)["jitter"])  # the nominal: none


def test_the_linear_covariance_takes_each_pulses_derivative_as_the_monte_carlo_varies_them():
    """Small errors (the outputs linear in them): the covariance ``sum_j var g_j g_j^T`` over the pulses
    against the sample covariance of 1500 cases, each output's std within 4 standard errors (7 %)."""
    plan = _plan(NOISE, count=4)
    cols = sample(plan, 11, np.arange(1500))
    out = sm.final_state(cols, sequence=plan.sequence)
    names = ["hx", "hy", "wz", "phi_z"]
    linear = plan_linear_covariance(plan, tuple(names), chunk_size=256)
    np.testing.assert_allclose(out[names].std(ddof=1).to_numpy(), linear.std[names].to_numpy(), rtol=0.07)
    assert [(s.name, len(s.variables)) for s in sources(plan)] == [(n, 4) for n in NOISE]
    # a tolerance search's factor scales each noise on the same keys (common random numbers): at 0 none, at
    # 0.5 half the change that 1 makes
    scaled = [
        sm.final_state(to_kernel(plan, scaled_values(plan, cols, list(NOISE), f)), sequence=plan.sequence)[names]
        for f in (0.0, 0.5)
    ]
    quiet = sm.final_state(nominal_columns(plan, len(cols["Ix"])), sequence=plan.sequence)[names]
    np.testing.assert_array_equal(scaled[0].to_numpy(), quiet.to_numpy())
    change = [(o - quiet).abs().to_numpy().mean(axis=0) for o in (scaled[1], out[names])]
    np.testing.assert_allclose(change[0], 0.5 * change[1], rtol=0.02)
    # the linear prediction of the noises' largest factor: their pulses are the group (twice the room, twice
    # the factor); it was 0 when a pulse's variable did not count as the noise's (all of it outside the group)
    room = [float(linear.mean["hx"] + r * linear.std["hx"]) for r in (1, 2)]
    spec = {"name": "hx", "variable": "hx", "probability": 0.99, "confidence": 0.95}
    factors = [linear_prediction(plan, tuple(NOISE), [Requirement.of(spec | {"max": b})], 1000)[0] for b in room]
    assert 0 < factors[0] < np.inf and abs(factors[1] - 2 * factors[0]) < 1e-9 * factors[0]
    assert problem(plan)["num_vars"] == 3  # one factor of Sobol per noise, whatever the count


@pytest.mark.parametrize(
    "dispersions, message",
    [
        ({"jitter_turn": {"dist": "lognormal", "scale": 0.1}}, r"jitter_turn.dist: a noise per pulse is drawn about 0"),
        (
            {"width_noise_turn": {"dist": "normal", "scale": 0.1, "relative": True}},
            r"width_noise_turn.relative: a noise per pulse",
        ),
        ({"width_noise_other": {"dist": "normal", "scale": 0.1}}, r"width_noise_other: is not an input"),
    ],
)
def test_a_bad_noise_is_refused_by_name(dispersions, message):
    with pytest.raises(ValueError, match=message):
        _plan(dispersions)


def test_a_noise_in_a_correlated_group_is_refused_by_name():
    group = {"names": ["width_turn", "width_noise_turn"], "scale": [0.01, 0.01], "correlation": np.eye(2).tolist()}
    maneuver = _maneuver("nominal", count=3, width=0.4, fire_at=20.0)
    with pytest.raises(ValueError, match=r"correlated\[0\].names: 'width_noise_turn' is a noise per pulse"):
        make_plan(SPACECRAFT, maneuver, {"correlated": [group]})

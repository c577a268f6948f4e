"""Linear covariance: its central differences against jacfwd and against finite differences of
final_state, J Sigma J^T against Monte Carlo, budgets."""

import copy
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats

import spinup_mc as sm
from spinup_mc.analysis import budget, linear
from spinup_mc.dispersions import sampling
from spinup_mc.galileo import GALILEO
from spinup_mc.propagation import kernels

SPACECRAFT = {
    "name": "galileo",
    "Ix": 2985.0,
    "Iy": 2729.0,
    "Iz": 4183.0,
    "Mx": -1.253,
    "My": -1.494,
    "Mz": 13.5,
    "wx0": 0.0,
    "wy0": 0.0,
    "wz0": 0.33,
}
SPIN_UP = {"kind": "final_spin", "wz_final": 1.047, "cutoff": "timer"}
DEFAULT = {  # conf/uncertainty/galileo_default.yaml
    "dispersions": {
        "Mx": {"dist": "normal", "scale": 0.2},
        "My": {"dist": "normal", "scale": 0.2},
        "Mz": {"dist": "normal", "scale": 0.02, "relative": True},
        "wx0": {"dist": "normal", "scale": 1e-3},
        "wy0": {"dist": "normal", "scale": 1e-3},
        "wz0": {"dist": "truncnormal", "scale": 3e-3, "low": -3, "high": 3},
        "t_f": {"dist": "normal", "scale": 0.5},
    },
    "correlated": [
        {
            "names": ["Ix", "Iy", "Iz"],
            "scale": [0.01] * 3,
            "relative": True,
            "correlation": [[1, 0.5, 0.5], [0.5, 1, 0.5], [0.5, 0.5, 1]],
        }
    ],
}


def _scaled(factor):
    u = copy.deepcopy(DEFAULT)
    for spec in u["dispersions"].values():
        spec["scale"] *= factor
    u["correlated"][0]["scale"] = [s * factor for s in u["correlated"][0]["scale"]]
    return sampling.make_plan(SPACECRAFT, SPIN_UP, u)


def _central_difference(cases_of, x0, names, rel=1e-6):
    cols = []
    for i in range(len(names)):
        # a floor of 1e-8 on the steps of inputs at 0 (the rates): below it the rounding of hz ~ 1
        # over 2 h reaches 1e-5 of its derivative
        h = rel * max(abs(x0[i]), 1e-2)
        up, down = x0.copy(), x0.copy()
        up[i] += h
        down[i] -= h
        f = sm.final_state(cases_of(np.stack([up, down])), checkpoints=1)
        cols.append((f.iloc[0][list(sm.OUTPUTS)] - f.iloc[1][list(sm.OUTPUTS)]).to_numpy(dtype=float) / (2 * h))
    return np.stack(cols, axis=1)


def test_jacfwd_matches_central_differences_of_final_state():
    names = ["Ix", "Iy", "Iz", "Mx", "My", "Mz", "wx0", "wy0", "wz0", "t_f"]
    mean, jac = sm.analysis.jacobian(GALILEO, names)
    x0 = np.array([GALILEO[n] for n in names])
    fd = _central_difference(lambda x: dict(zip(names, x.T)), x0, names)
    scale = np.maximum(np.abs(fd).max(axis=1, keepdims=True), 1e-9)
    assert np.max(np.abs(jac.to_numpy() - fd) / scale) < 1e-5
    ref = sm.final_state({k: [v] for k, v in GALILEO.items()}, checkpoints=1).iloc[0]
    np.testing.assert_allclose(mean.to_numpy(), ref[list(sm.OUTPUTS)].to_numpy(dtype=float), rtol=1e-12, atol=1e-15)


def test_jacfwd_through_misalignment_torque_and_spin_rate_cutoff():
    """Mt, theta and t_f = (wz_final - wz0) Iz / Mz are differentiated as the sampler maps them."""
    plan = sampling.make_plan(
        {**SPACECRAFT, "torque_model": "misalignment"},
        {**SPIN_UP, "cutoff": "spin_rate"},
        {
            "dispersions": {
                "Mt": {"dist": "lognormal", "scale": 0.3},
                "theta": {"dist": "normal", "scale": 0.1},
                "wz0": {"dist": "normal", "scale": 3e-3},
                "Mz": {"dist": "normal", "scale": 0.02, "relative": True},
            }
        },
    )
    names = ["Mt", "theta", "wz0", "Mz"]
    _, jac = sm.analysis.jacobian(plan.nominal_dict, names, torque_model="misalignment", wz_final=1.047)
    nominal = plan.nominal_dict

    def cases_of(x):
        mt, theta, wz0, mz = x.T
        return {
            **{k: np.full(len(x), nominal[k]) for k in sm.REQUIRED_INPUTS},
            "Mx": mt * np.cos(theta),
            "My": mt * np.sin(theta),
            "wz0": wz0,
            "Mz": mz,
            "t_f": (1.047 - wz0) * nominal["Iz"] / mz,
        }

    fd = _central_difference(cases_of, np.array([nominal[n] for n in names]), names)
    scale = np.maximum(np.abs(fd).max(axis=1, keepdims=True), 1e-9)
    assert np.max(np.abs(jac.to_numpy() - fd) / scale) < 1e-5
    # the burn ends at wz_final whatever wz0 to first order (eq. 4 sets the cutoff); Euler's wx wy term
    # (model.spin) leaves d wz / d wz0 = 1.6e-4, the derivative of its 4.2e-5 rad/s shortfall
    assert 1e-5 < np.abs(jac.loc["wz", "wz0"]) < 1e-3


def _nominal(plan):
    """The plan's nominal: its kernel-input columns, and by name those and the variables they come from."""
    values, cols = linear._nominal_inputs(plan.nominal_dict, plan.torque_model, plan.wz_final, plan.thrusters, ())
    return {**{k: float(v[0]) for k, v in cols.items()}, **values}, cols


@functools.cache
def _galileo_jacobian():
    """jacfwd of the outputs of the Galileo defaults' plan (torque components, the burn's end by eq. 4)
    with respect to the kernel inputs it disperses, through the fused single-burn kernel
    (``kernels.final_case``) at the nominal's own layout: ``(names, nominal, jacobian)``, computed once
    (XLA compiles it in 25-30 s) for every plan of the same nominal."""
    plan = _scaled(1.0)
    names = tuple(linear.input_covariance(plan)[0])
    base, cols = _nominal(plan)
    layout = linear._layout(cols, sm.SINGLE_BURN)

    def f(x):
        out = kernels.final_case({**base, **dict(zip(names, x))}, method="analytic", checkpoints=1, layout=layout)
        return jnp.stack([out[k] for k in sm.OUTPUTS])

    x = np.array([base[n] for n in names])
    return names, x, np.asarray(jax.jit(jax.jacfwd(f))(x))


def _jacfwd(plan, names):
    """The Jacobian of the plan's outputs: the kernel's (``_galileo_jacobian``, whose nominal the plan's
    kernel inputs are, to the last bits of its torque's components) times that of the sampler's map from
    the plan's variables to the kernel's inputs, both by forward-mode differentiation."""
    kernel_names, kernel_nominal, kernel_jacobian = _galileo_jacobian()
    base, _ = _nominal(plan)

    def to_kernel(x):
        p = sampling.kernel_inputs({**base, **dict(zip(names, x))}, plan.torque_model, plan.wz_final, plan.thrusters)
        return jnp.stack([jnp.asarray(p[k], jnp.float64) for k in kernel_names])

    x = np.array([base[n] for n in names])
    at, d_inputs = jax.jit(lambda x: (to_kernel(x), jax.jacfwd(to_kernel)(x)))(x)  # one program a plan
    np.testing.assert_allclose(np.asarray(at), kernel_nominal, rtol=1e-15)
    return kernel_jacobian @ np.asarray(d_inputs)


@pytest.mark.parametrize("torque_model", ["components", "misalignment"])
def test_central_differences_give_the_covariance_of_jacfwd(torque_model):
    """The covariance J Sigma J^T of the central differences within 1e-6 of that of jacfwd (relative
    to sqrt(C_ii C_jj)); each nonzero derivative within 1e-6 of its row's largest."""
    plan = _scaled(1.0)
    if torque_model == "misalignment":
        u = {"dispersions": {"Mt": {"dist": "lognormal", "scale": 0.3}, "theta": {"dist": "normal", "scale": 0.1}}}
        u["dispersions"] |= {k: v for k, v in DEFAULT["dispersions"].items() if k not in ("Mx", "My", "t_f")}
        plan = sampling.make_plan({**SPACECRAFT, "torque_model": torque_model}, {**SPIN_UP, "cutoff": "spin_rate"}, u)
    names, sigma = linear.input_covariance(plan)
    lin = linear.plan_linear_covariance(plan)
    ref = _jacfwd(plan, names)
    scale = np.abs(ref).max(axis=1, keepdims=True)
    assert np.max(np.abs(lin.jacobian.to_numpy() - ref) / scale) < 1e-6
    cov, cov_ref = lin.covariance.to_numpy(), ref @ sigma @ ref.T
    norm = np.sqrt(np.outer(np.diag(cov_ref), np.diag(cov_ref)))
    assert np.max(np.abs(cov - cov_ref) / norm) < 1e-6


def test_exact_input_variances_against_the_sampler():
    plan = sampling.make_plan(
        SPACECRAFT,
        SPIN_UP,
        {
            "dispersions": {
                "Mx": {"dist": "truncnormal", "scale": 0.2, "low": -1.0, "high": 2.0},
                "My": {"dist": "uniform", "scale": 0.3},
                "Mz": {"dist": "lognormal", "scale": 0.2},
                "wx0": {"dist": "normal", "scale": 1e-3},
            }
        },
    )
    names, sigma = sm.analysis.input_covariance(plan)
    draws = sampling.sample(plan, 5, np.arange(200_000))
    n = len(draws["Mx"])
    for i, name in enumerate(names):
        x = draws[name]
        se = np.sqrt((np.mean((x - x.mean()) ** 4) - x.var() ** 2) / n)  # standard error of the variance
        assert abs(sigma[i, i] - x.var()) < 4 * se, name
    assert np.isclose(sigma[2, 2], scipy.stats.lognorm(0.2, scale=13.5).var())


def _mc_and_linear(factor, n=20000):
    plan = _scaled(factor)
    lin = linear.plan_linear_covariance(plan)
    draws = sampling.sample(plan, 11, np.arange(n))
    out = sm.final_state({k: draws[k] for k in sm.INPUTS}, checkpoints=1)
    return lin, out[list(sm.OUTPUTS)]


def test_linear_covariance_matches_monte_carlo_for_small_dispersions_and_departs_as_they_grow():
    n = 20000
    lin, mc = _mc_and_linear(0.05, n)
    se = 1 / np.sqrt(2 * (n - 1))  # relative standard error of a std
    ratio = lin.std / mc.std()
    assert np.all(np.abs(ratio - 1) < 4 * se), ratio
    # the (hx, hy) covariance, not only the stds: correlation within its standard error
    r_mc = np.corrcoef(mc.hx, mc.hy)[0, 1]
    r_lin = lin.covariance.loc["hx", "hy"] / (lin.std["hx"] * lin.std["hy"])
    assert abs(r_mc - r_lin) < 4 * (1 - r_mc**2) / np.sqrt(n)
    # the disagreement grows with the dispersions; at the defaults wx and h_angle fail the check
    devs = []
    for factor in (0.05, 0.4, 1.0):
        lin, mc = _mc_and_linear(factor, n)
        devs.append(np.abs(lin.std / mc.std() - 1)[["wx", "phi_x", "h_angle", "nutation"]].to_numpy())
    devs = np.array(devs)
    assert np.all(np.diff(devs[:, :3], axis=0) > 0) and np.all(devs[-1] > 0.1) and np.all(devs[0] < 0.01)


def test_linear_budget_sums_to_one_and_groups_are_one_source():
    plan = _scaled(1.0)
    lin = linear.plan_linear_covariance(plan)
    table = budget.linear_budget(lin.jacobian, linear.sources(plan))
    assert list(table.columns) == list(budget.COLUMNS) and set(table.method) == {"linear"}
    assert "Ix,Iy,Iz" in set(table.source) and not {"Ix", "Iy", "Iz"} & set(table.source)
    sums = table.groupby("variable").variance_fraction.sum()
    np.testing.assert_allclose(sums.to_numpy(), 1.0, rtol=1e-12)
    var = (table.std_contribution**2).groupby(table.variable).sum()
    np.testing.assert_allclose(var[list(sm.OUTPUTS)].to_numpy(), lin.std[list(sm.OUTPUTS)].to_numpy() ** 2, rtol=1e-10)


def test_linear_covariance_api_rejects_bad_input():
    with pytest.raises(ValueError, match="input_cov: must be 2x2"):
        sm.analysis.linear_covariance(GALILEO, np.eye(3), ["Mx", "My"])
    with pytest.raises(ValueError, match="positive semi-definite"):
        sm.analysis.linear_covariance(GALILEO, [[1.0, 2.0], [2.0, 1.0]], ["Mx", "My"])
    with pytest.raises(ValueError, match=r"names: \['Mq'\]"):
        sm.analysis.linear_covariance(GALILEO, np.eye(1), ["Mq"])


def test_one_at_a_time_fractions_of_an_additive_model_are_its_variance_shares():
    plan = _scaled(1.0)
    coef = {"Mx": 1.0, "My": -2.0, "wx0": 300.0, "t_f": 0.4, "Ix": 0.01, "Iz": -0.01}
    model = lambda v: {"y": sum(c * np.asarray(v[k]) for k, c in coef.items())}  # noqa: E731
    srcs = linear.sources(plan)
    table = budget.one_at_a_time(plan, model, 20000, 0, srcs).set_index("source")
    names, sigma = linear.input_covariance(plan)
    g = np.array([coef.get(n, 0.0) for n in names])
    for s in srcs:
        gs = np.array([coef.get(v, 0.0) for v in s.variables])
        assert abs(table.loc[s.name, "variance_fraction"] - gs @ s.covariance @ gs / (g @ sigma @ g)) < 0.02, s.name
    assert set(table.method) == {"one_at_a_time"} and abs(table.variance_fraction.sum() - 1) < 0.03

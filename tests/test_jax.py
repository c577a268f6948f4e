"""jit / vmap / grad behaviour of the array kernels (the fused one, ``sm.propagate``, and the chained
segment programs)."""

import jax
import jax.numpy as jnp
import numpy as np
from conftest import random_cases

import spinup_mc as sm
from spinup_mc.propagation.chain import propagate_columns


def _params(cases):
    return {k: np.asarray(v) for k, v in sm.as_columns(cases).items()}


def _mixed_batch():
    up, down = random_cases(6, seed=21), random_cases(6, seed=22, spin_down=True)
    cases = {k: np.concatenate([up[k], down[k]]) for k in up}
    cases["t_f"][-2:] *= 3.0  # two spin-downs run on through zero spin
    cases["wz0"][0] = 0.0  # one starts at rest
    return cases


def test_vmap_equals_python_loop():
    """A case's numbers are the same alone as in a batch (the chained segment programs; the fused
    kernel's vmap in the gradient tests below)."""
    cols = sm.as_columns(_mixed_batch())
    batch = propagate_columns(cols)
    for i in range(len(cols["Ix"])):
        one = propagate_columns({k: v[i : i + 1] for k, v in cols.items()})
        for col in sm.OUTPUTS:
            np.testing.assert_allclose(one[col][0], batch[col][i], rtol=1e-12, atol=1e-16)  # XLA may reassociate


@jax.jit
def _weighted_sum(p, weights):
    """sum_c weights[c] * sum(outputs[c]) at second order, through the falling segment and the core
    (the general layout without its rising segment, which is a far segment too, the same code, its
    start moved off zero where it is empty). Every output takes part (a zero weight is a zero
    cotangent, not a pruned one), so the tests share one compiled backward pass: XLA compiles it in
    50-60 s (one far segment's in 30 s, the whole three-segment layout's in about 100 s)."""
    o = sm.propagate(p, checkpoints=1, general=True, rise=False)  # no checkpoint loops
    return sum(weights[c] * jnp.sum(o[c]) for c in sm.OUTPUTS)


def test_no_nan_in_values_or_gradients():
    params = _params(_mixed_batch())
    out = sm.propagate(params)
    for col in sm.OUTPUTS + ("phi_xy_max",):
        assert np.all(np.isfinite(out[col])), col

    grads = jax.grad(_weighted_sum)(params, {c: 1.0 for c in sm.OUTPUTS})
    for name, g in grads.items():
        assert np.all(np.isfinite(g)), name
    assert np.any(np.abs(grads["Mx"]) > 0)


def test_gradient_matches_finite_difference():
    """Spin-ups and spin-downs through the falling segment and the core: the backward pass of the
    test above. (Not the two spin-downs run on through zero: this layout stops them at the end of the
    core, without their rising segment.)"""
    params = _params(_mixed_batch())
    weights = {c: float(c == "h_angle") for c in sm.OUTPUTS}
    g = np.asarray(jax.grad(_weighted_sum)(params, weights)["Mx"])
    h = 1e-6
    for i in (1, 2, 3, 7, 8):  # (6-11: the spin-downs)
        e = np.zeros(len(params["Mx"]))
        e[i] = h
        up, down = {**params, "Mx": params["Mx"] + e}, {**params, "Mx": params["Mx"] - e}
        fd = (float(_weighted_sum(up, weights)) - float(_weighted_sum(down, weights))) / (2 * h)
        np.testing.assert_allclose(g[i], fd, rtol=1e-5)


def test_new_chunk_of_same_shape_does_not_recompile():
    a, b = _params(random_cases(32, seed=24)), _params(random_cases(32, seed=25))
    sm.propagate(a, general=False)
    size = sm.propagate._cache_size()
    out = sm.propagate(b, general=False)
    assert sm.propagate._cache_size() == size
    assert not np.allclose(out["hx"], sm.propagate(a, general=False)["hx"])


def test_general_and_fast_layouts_agree():
    """The three-segment layout, one far segment, and the large-spin series at the fast end all
    give the same numbers where each applies."""
    cases = random_cases(16, seed=26)
    cases["t_f"] *= 3.0  # spin-ups to 4.5-9x: the end is fast enough for the series
    cols = sm.as_columns(cases)
    layout = sm.Layout.of(cols)
    assert not layout.general and layout.series[1]
    results = [propagate_columns(cols, layout=lay) for lay in (sm.Layout(), sm.Layout(False), layout)]
    for other in results[1:]:
        for col in sm.OUTPUTS:
            np.testing.assert_allclose(other[col], results[0][col], rtol=1e-11, atol=1e-15)

"""Speed machinery that must not change the numbers: per-case layout buckets, bucketed shapes,
the compilation cache and the overlapped Monte Carlo stages."""

import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
from conftest import use_shared_cache

import spinup_mc as sm
from spinup_mc.galileo import GALILEO
from spinup_mc.model.longuski import case_layouts
from spinup_mc.model.truth import DEFAULT_RTOL
from spinup_mc.propagation import segments
from spinup_mc.propagation.buckets import bucket_size
from spinup_mc.propagation.chain import propagate_columns
from spinup_mc.propagation.compilation import (
    AtomicFileCache,
    CompileTimer,
    disable_compilation_cache,
    enable_compilation_cache,
)

FINAL_STATE = {"method": "analytic", "checkpoints": 8, "rtol": DEFAULT_RTOL, "limits": sm.ValidityLimits()}


def _galileo_like(n, seed, **changes):
    rng = np.random.default_rng(seed)
    cols = {k: np.full(n, v) for k, v in GALILEO.items()}
    for name in ("Ix", "Iy", "Iz", "wz0"):
        cols[name] = cols[name] * rng.uniform(0.99, 1.01, n)
    cols["Mx"] = cols["Mx"] + rng.normal(0, 0.2, n)
    cols["My"] = cols["My"] + rng.normal(0, 0.2, n)
    cols["wx0"], cols["wy0"] = rng.normal(0, 1e-3, n), rng.normal(0, 1e-3, n)
    cols.update({k: np.broadcast_to(v, n).astype(float) for k, v in changes.items()})
    return pd.DataFrame(cols)


def _mixed():
    """Galileo spin-ups with a few from rest, a few through zero spin, a few ending at rest."""
    galileo, rest = _galileo_like(40, 1), _galileo_like(5, 2, wz0=0.0)
    through, to_rest = _galileo_like(5, 3, Mz=-13.5), _galileo_like(4, 4, Mz=-13.5)
    to_rest["t_f"] = to_rest["wz0"] * to_rest["Iz"] / 13.5  # despin that ends at zero spin
    parts = [galileo, rest, through, to_rest]
    order = np.random.default_rng(5).permutation(sum(len(p) for p in parts))
    mixed = pd.concat(parts, ignore_index=True).iloc[order].reset_index(drop=True)
    return mixed, parts, order


def test_each_case_gets_its_own_layout():
    mixed, parts, _ = _mixed()
    codes, layouts = case_layouts(sm.as_columns(mixed))
    assert len(layouts) >= 4
    kinds = {(lay.general, lay.fall, lay.rise) for lay in layouts}
    # (the despins to rest turn the body by 17 rad of spin: short burns, the core's whole)
    assert {(False, True, True), (True, False, True), (True, True, True), (True, False, False)} <= kinds
    assert sm.Layout.of(sm.as_columns(parts[0])) == sm.Layout(False, (False, True))


def test_mixed_batch_equals_its_parts_alone():
    mixed, parts, order = _mixed()
    together = sm.final_state(mixed)
    alone = pd.concat([sm.final_state(p) for p in parts], ignore_index=True).iloc[order].reset_index(drop=True)
    for col in sm.OUTPUTS + ("phi_xy_max",):
        np.testing.assert_allclose(together[col], alone[col], rtol=1e-14, atol=1e-300)
    assert (together["spin_through_zero"] == alone["spin_through_zero"]).all()
    # and one general layout for the whole batch (another evaluation; the shape and layout of the
    # through-zero bucket, so nothing new compiles) agrees to rounding
    cols = sm.as_columns(mixed)
    one = propagate_columns(cols, layout=sm.Layout.of(cols), **FINAL_STATE)
    for col in sm.OUTPUTS:
        np.testing.assert_allclose(together[col], one[col], rtol=1e-10, atol=1e-14)


_ONE_DEVICE = """
import sys, numpy as np, pandas as pd, spinup_mc as sm
from spinup_mc.propagation.chain import propagate_columns
cols = sm.as_columns(pd.read_parquet(sys.argv[1]))
out = propagate_columns(cols, chunk_size=1024, method="analytic", checkpoints=8)
np.savez(sys.argv[2], **{k: out[k] for k in sm.OUTPUTS + ("phi_xy_max",)})
"""


def test_numbers_do_not_depend_on_chunk_size_or_devices(tmp_path):
    """Bit for bit: every layout (core included), pieces of 16 cases (less than one step, padded to
    two) and of 1024 (many steps), two devices here and one in a fresh process."""
    mixed = pd.concat([_mixed()[0], _galileo_like(300, 6, Mz=-13.5)], ignore_index=True)  # 300: pieces of many steps
    cols = sm.as_columns(mixed)
    runs = [propagate_columns(cols, chunk_size=c, **FINAL_STATE) for c in (16, 1024)]
    mixed.to_parquet(tmp_path / "cases.parquet")
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=1"}
    subprocess.run(
        [sys.executable, "-c", _ONE_DEVICE, str(tmp_path / "cases.parquet"), str(tmp_path / "one.npz")],
        check=True,
        env=env,
        timeout=600,
    )
    runs.append(dict(np.load(tmp_path / "one.npz")))
    for col in sm.OUTPUTS + ("phi_xy_max",):
        for other in runs[1:]:
            np.testing.assert_array_equal(runs[0][col], other[col], err_msg=col)


def test_bucketed_shapes_do_not_recompile():
    assert [bucket_size(n, 1024) for n in (1, 129, 476, 512, 1000, 5000)] == [256, 256, 512, 512, 1024, 1024]
    assert [bucket_size(n, 100) for n in (1, 100)] == [256, 256]  # small chunks share one shape
    assert bucket_size(10_000, 10_000) == 10_240  # not 16384: less than MIN_BUCKET of padding
    cols = sm.as_columns(_galileo_like(600, 6))
    first = propagate_columns({k: v[:300] for k, v in cols.items()}, chunk_size=256, **FINAL_STATE)  # 256 + 256
    size = segments.built()
    with CompileTimer() as timer:
        second = propagate_columns(cols, chunk_size=256, **FINAL_STATE)  # 256 + 256 + 88 -> 256
    assert segments.built() == size and timer.seconds == 0.0
    np.testing.assert_array_equal(second["hx"][:300], first["hx"])


def test_compile_timer_sees_a_compilation():
    with CompileTimer() as timer:
        jax.jit(lambda x: jnp.sin(x) * 3.25)(jnp.arange(7.0)).block_until_ready()
    assert timer.seconds > 0


def test_compilation_cache_on_and_off(tmp_path):
    on, off = tmp_path / "on", tmp_path / "off"
    try:
        assert enable_compilation_cache(on) == on
        jax.jit(lambda x: jnp.cos(x) * 1.75 + 0.5)(jnp.arange(5.0)).block_until_ready()
        assert any(on.iterdir())
        enable_compilation_cache(off)
        disable_compilation_cache()
        jax.jit(lambda x: jnp.tanh(x) * 2.5 - 0.25)(jnp.arange(6.0)).block_until_ready()
        assert not any(off.iterdir())
    finally:
        use_shared_cache()


def test_the_compilation_cache_writes_each_entry_whole(tmp_path):
    """Entries are renamed into place (a concurrent reader never sees half of one), and a key
    already there is not written again."""
    try:
        enable_compilation_cache(tmp_path / "cache")
        jax.jit(lambda x: jnp.cos(x) * 4.25 - 0.5)(jnp.arange(4.0)).block_until_ready()
        from jax._src import compilation_cache as jax_cache

        assert isinstance(jax_cache._cache, AtomicFileCache)
    finally:
        use_shared_cache()
    cache = AtomicFileCache(str(tmp_path / "direct"), max_size=-1)
    cache.put("k", b"first")
    cache.put("k", b"second")
    assert cache.get("k") == b"first"
    assert sorted(p.name for p in (tmp_path / "direct").iterdir()) == ["k-cache"]  # no temporary left
    entries = list((tmp_path / "cache").glob("*-cache"))
    assert entries and not list((tmp_path / "cache").glob(".*.tmp"))

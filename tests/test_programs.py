"""Kernels traced once per machine (``propagation.programs``): a later process loads the stored
program instead of tracing, and its numbers are those of the direct call, bit for bit."""

import json
import os
import subprocess
import sys
import textwrap
from functools import partial

import jax
import numpy as np
from conftest import random_cases, use_shared_cache

import spinup_mc as sm
from spinup_mc.propagation import segments
from spinup_mc.propagation.batching import over_cases
from spinup_mc.propagation.buckets import pack
from spinup_mc.propagation.programs import Program, _load

# One process: the closed form over 256 Galileo cases, the truth on 4 and the Jacobian at Galileo, with
# the cache in argv[1]; prints the functions it traced and a digest of the outputs.
_CHILD = textwrap.dedent(
    """
    import hashlib, json, sys
    import numpy as np
    import jax
    from jax._src import dispatch
    from jax import monitoring
    import spinup_mc as sm
    from spinup_mc.propagation.chain import propagate_columns
    from spinup_mc.analysis.linear import jacobian
    from spinup_mc.galileo import GALILEO
    traced = []
    monitoring.register_event_duration_secs_listener(
        lambda event, d, **kw: traced.append(kw.get("fun_name")) if event == dispatch.JAXPR_TRACE_EVENT else None
    )
    sm.enable_compilation_cache(sys.argv[1])
    cases = {k: np.full(256, v) for k, v in GALILEO.items()}
    cases["Mx"] = np.linspace(-2.0, 2.0, 256)  # one layout: one program
    out = propagate_columns(sm.as_columns(cases), chunk_size=256)
    truth = propagate_columns(sm.as_columns({k: v[:4] for k, v in cases.items()}), method="numerical", checkpoints=4)
    out.update({f"truth_{k}": v for k, v in truth.items()})
    mean, jac = jacobian(GALILEO, ["Mx", "My", "Iz"])
    digest = hashlib.sha256(b"".join(np.ascontiguousarray(out[k]).tobytes() for k in sorted(out)))
    digest.update(jac.to_numpy().tobytes())
    print(json.dumps({"traced": traced, "digest": digest.hexdigest()}))
    """
)


def _child(cache):
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    done = subprocess.run(
        [sys.executable, "-c", _CHILD, str(cache)], capture_output=True, text=True, env=env, timeout=600
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_later_process_loads_the_programs_and_gets_the_same_numbers(tmp_path):
    first = _child(tmp_path / "cache")
    stored = {p.name.split("-")[0] for p in (tmp_path / "cache" / "exported").glob("*.jaxexport")}
    assert stored == {"far", "outputs", "truth"}  # the Jacobian reuses the closed form's programs
    second = _child(tmp_path / "cache")
    assert {"far", "outputs", "truth"} <= set(first["traced"])
    assert not {"far", "outputs", "truth"} & set(second["traced"]), second["traced"]
    assert second["digest"] == first["digest"]
    # a damaged program is not loaded (and is then traced and stored again)
    path = next((tmp_path / "cache" / "exported").glob("far-*"))
    assert _load(path) is not None
    path.write_bytes(path.read_bytes()[:-1] + b"x")
    assert _load(path) is None


def test_the_stored_program_gives_the_direct_calls_numbers(tmp_path):
    cols = sm.as_columns(random_cases(256, 4, spin_down=True))
    n = len(cols["Ix"])
    state = {k: cols[k + "0"] for k in ("wx", "wy", "wz", "phi_x", "phi_y", "phi_z")}
    segment = {**{k: cols[k] for k in ("Ix", "Iy", "Iz", "Mx", "My", "Mz")}, **state, "duration": cols["t_f"]}
    segment |= {"offsets": np.linspace(0.0, 1.0, 3) * cols["t_f"][:, None], "inside": np.ones((n, 3), dtype=bool)}
    x, columns = pack(segment)
    static = dict(columns=columns, second_order=True)
    direct = np.asarray(jax.jit(partial(segments.core.fn, **static))(x))
    sm.enable_compilation_cache(tmp_path)
    try:
        stored = np.asarray(Program(segments.core.fn, over_cases=True)(x, **static))
    finally:
        use_shared_cache()
    assert list((tmp_path / "exported").glob("core-*.jaxexport"))
    np.testing.assert_array_equal(stored, direct)


def test_two_batches_choose_and_record_their_shapes_at_once():
    """Two batches run at once (``chain.propagate_columns``): one thread reads the shapes built while
    the other records one. The choice and the record are one step under a lock: every shape chosen is
    recorded, and no read sees the set change size under it (a ``RuntimeError`` before)."""
    import sys
    import threading

    from spinup_mc.propagation import buckets

    key = ("two batches",)
    buckets._BUILT[key] = set(range(3, 200_000, 2))  # odd shapes, all smaller than any piece below
    chosen, errors = [], []

    def batch(offset):
        try:
            for n in range(200_000 + offset, 200_000 + offset + 40 * 4096, 4096):
                chosen.append(buckets._shape(key, n, chunk_size=1 << 30, reuse=False))
        except RuntimeError as err:  # "Set changed size during iteration"
            errors.append(err)

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=batch, args=(offset,)) for offset in (0, 2048)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(interval)
        built = buckets._BUILT.pop(key)
    assert not errors
    assert len(chosen) == 80 and set(chosen) <= built


def _steps(c):
    """A loop of ``duration`` steps, as the truth's integrator takes: its trip count is the case's own."""
    steps, y = jax.lax.while_loop(
        lambda s: s[0] < c["duration"], lambda s: (s[0] + 1.0, s[1] * 1.5 - c["x"]), (0.0, c["x"])
    )
    return {"steps": steps, "y": y}


def test_an_idle_padding_leaves_every_case_as_it_was():
    """``over_cases(..., idle=)`` gives the padding of its blocks (a device's cases up to two steps of
    ``BLOCK``) the idle values, so that a padded case of no duration takes no steps: the cases' own
    results are those of the unpadded vmap, bit for bit, with the idle padding as without (3 cases:
    253 padded; 130: a block of 2 cases and 126 padded)."""
    rng = np.random.default_rng(7)
    for n in (3, 130):
        params = {"duration": rng.integers(1, 40, n).astype(np.float64), "x": rng.normal(size=n)}
        want = jax.vmap(_steps)(params)
        for idle in (None, {"duration": 0.0}):
            got = jax.jit(partial(over_cases, _steps, idle=idle))(params)
            for k in want:
                np.testing.assert_array_equal(np.asarray(got[k]).view(np.int64), np.asarray(want[k]).view(np.int64))

"""Kernels traced once per machine (``propagation.programs``): a later process loads the stored
program instead of tracing, and its numbers are those of the direct call, bit for bit."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
from conftest import random_cases, use_shared_cache

import spinup_mc as sm
from spinup_mc.propagation import kernels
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
    assert stored == {"_kernel_jacobian", "propagate"}
    second = _child(tmp_path / "cache")
    assert "propagate" in first["traced"] and "_kernel_jacobian" in first["traced"]
    assert "propagate" not in second["traced"] and "_kernel_jacobian" not in second["traced"], second["traced"]
    assert second["digest"] == first["digest"]
    # a damaged program is not loaded (and is then traced and stored again)
    path = next((tmp_path / "cache" / "exported").glob("propagate-*"))
    assert _load(path) is not None
    path.write_bytes(path.read_bytes()[:-1] + b"x")
    assert _load(path) is None


def test_the_stored_program_gives_the_direct_calls_numbers(tmp_path):
    cols = sm.as_columns(random_cases(256, 4, spin_down=True))
    layout = sm.Layout.of(cols)
    direct = {k: np.asarray(v) for k, v in kernels.propagate(cols, **layout._asdict()).items()}
    sm.enable_compilation_cache(tmp_path)
    try:
        stored = Program(kernels.propagate, over_cases=True)(cols, **layout._asdict())
    finally:
        use_shared_cache()
    assert list((tmp_path / "exported").glob("propagate-*.jaxexport"))
    for k, v in direct.items():
        np.testing.assert_array_equal(np.asarray(stored[k]), v, err_msg=k)

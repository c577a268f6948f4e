"""Compiling ahead (``montecarlo.ahead``): the truth's head start, its phases cut short, builds the programs
that the truth of the uncut nominal then calls, and no others (checked in a new process, whose programs
are its own)."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from conftest import PIPELINE_CACHE, UPDOWN

ROOT = Path(__file__).resolve().parents[1]

_CHILD = textwrap.dedent(
    """
    import json, sys
    sys.path.insert(0, sys.argv[1] + "/pipelines")
    from hydra import compose, initialize_config_dir
    from _run_mc.schema import register
    import spinup_mc as sm
    from spinup_mc.dispersions.sampling import nominal_columns
    from spinup_mc.montecarlo import ahead
    from spinup_mc.propagation import segments
    from spinup_mc.propagation.chain import propagate_columns
    from spinup_mc.settings import load_settings

    register()
    sm.enable_compilation_cache(sys.argv[2])
    with initialize_config_dir(config_dir=sys.argv[1] + "/conf", version_base="1.3"):
        settings = load_settings(compose(config_name="config", overrides=json.loads(sys.argv[3])))
    plan, s = settings.plan, settings.run
    before = segments.built()
    ahead._truth(plan, s)
    ahead_built = segments.built()
    options = dict(checkpoints=s.checkpoints, rtol=s.truth_rtol, sequence=plan.sequence)
    propagate_columns(nominal_columns(plan), method="numerical", **options)
    print(json.dumps([before, ahead_built, segments.built()]))
    """
)


@pytest.mark.parametrize("overrides", [(), UPDOWN], ids=["single burn", "up-coast-down"])
def test_the_truths_head_start_builds_the_programs_the_truth_then_calls(overrides):
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    args = [sys.executable, "-c", _CHILD, str(ROOT), str(PIPELINE_CACHE), json.dumps(list(overrides))]
    done = subprocess.run(args, capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Warning" not in done.stderr, done.stderr[-3000:]
    before, ahead_built, after = json.loads(done.stdout.strip().splitlines()[-1])
    assert ahead_built > before and after == ahead_built

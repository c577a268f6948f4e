"""Compiling ahead (``montecarlo.ahead``, ``analyse.prepare_sobol``): each head start builds the programs its
stage then calls, and no others: the truth's, its phases cut short, also when it starts before the burns are
timed; the sampler's keys and bits; the Sobol stage's two (checked in a new process, whose programs are its
own)."""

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
    untimed = []
    with initialize_config_dir(config_dir=sys.argv[1] + "/conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=json.loads(sys.argv[3]))
        settings = load_settings(cfg, before_timing=lambda plan, run: untimed.append((plan, run)))
    plan, s = settings.plan, settings.run
    before = segments.built()
    ahead._truth(*(untimed[0] if sys.argv[4] == "untimed" else (plan, s)))
    ahead_built = segments.built()
    options = dict(checkpoints=s.checkpoints, rtol=s.truth_rtol, sequence=plan.sequence)
    propagate_columns(nominal_columns(plan), method="numerical", **options)
    after = segments.built()
    same_key = ahead._truth_key(*untimed[0]) == ahead._truth_key(plan, s)  # compile_ahead skips the truth then
    from spinup_mc.dispersions import sampling
    from spinup_mc.montecarlo.chunks import SampledCases
    sampler = [[sampling._case_keys.cache_size(), sampling._bits.cache_size()]]
    ahead._sampler(*untimed[0])  # before the timing, as compile_before_timing starts it
    sampler.append([sampling._case_keys.cache_size(), sampling._bits.cache_size()])
    SampledCases(plan, s).chunk(0)
    sampler.append([sampling._case_keys.cache_size(), sampling._bits.cache_size()])
    stage = []
    if sys.argv[4] == "timed":  # the Sobol stage's head start (run_mc.py's prepare_sobol), then the stage
        import tempfile
        from pathlib import Path
        from spinup_mc.analysis import sobol
        from spinup_mc.montecarlo.analyse import _sobol, prepare_sobol
        stage = [[sobol._unit_values.cache_size(), sobol._to_kernel.cache_size()]]
        prepare_sobol(settings)
        stage.append([sobol._unit_values.cache_size(), sobol._to_kernel.cache_size()])
        with tempfile.TemporaryDirectory() as where:
            _sobol(Path(where) / "sobol.parquet", settings)
        stage.append([sobol._unit_values.cache_size(), sobol._to_kernel.cache_size()])
    print(json.dumps([before, ahead_built, after, same_key, sampler, stage]))
    """
)


@pytest.mark.parametrize("plan", ["timed", "untimed"])
@pytest.mark.parametrize("overrides", [(), UPDOWN], ids=["single burn", "up-coast-down"])
def test_each_head_start_builds_the_programs_its_stage_then_calls(overrides, plan):
    """``plan``: the settings' (``compile_ahead``'s), or the one ``load_settings`` had before it timed the
    burns (``compile_before_timing``'s, ``run_mc.py``'s). The sampler's head start, from the plan before
    the timing, builds the keys' and bits' programs that the first chunk's draw then calls; the Sobol
    stage's, from the settings, the two programs the stage then calls."""
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    args = [sys.executable, "-c", _CHILD, str(ROOT), str(PIPELINE_CACHE), json.dumps(list(overrides)), plan]
    done = subprocess.run(args, capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Warning" not in done.stderr, done.stderr[-3000:]
    before, ahead_built, after, same_key, sampler, stage = json.loads(done.stdout.strip().splitlines()[-1])
    assert ahead_built > before and after == ahead_built
    assert same_key
    assert sampler[0] == [0, 0] and sampler[1] == [1, 1] and sampler[2] == sampler[1]
    assert plan == "untimed" or (stage[0] == [0, 0] and stage[1] == [1, 1] and stage[2] == stage[1])


def test_the_interpreter_waits_for_the_head_starts():
    """Head starts are not daemons: the interpreter's exit joins them. A daemon thread still compiling
    when the interpreter finalised (the truth of ``method=auto``, which a run of cases inside the model
    never calls, on an empty cache) aborted the process inside XLA after the run had written everything:
    ``run_mc.py n_samples=300 truth_check.n_cases=0 analysis.sobol.n_base=0`` exited 134 in 2 of 3 runs,
    139 in another."""
    from spinup_mc.montecarlo import ahead

    threads = ahead._started([lambda plan, s: None], None, None)
    for thread in threads:
        thread.join()
    assert threads and not any(thread.daemon for thread in threads)

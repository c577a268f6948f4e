import os
import sys
from pathlib import Path

# The pipelines' helper packages (_run_mc, _bench, ...) and commands, importable from any test module.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "pipelines"))

# Two CPU devices, as the pipelines use, so that the sharded path is what the tests exercise.
os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)  # the tests' own float64 switch (the package sets it too)

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from spinup_mc.galileo import GALILEO  # noqa: E402
from spinup_mc.propagation.compilation import default_cache_dir, enable_compilation_cache  # noqa: E402

# The pipelines' persistent compilation cache, shared by the test processes (both xdist workers) and
# the pipelines they start: a kernel of one shape and layout compiles once per machine, not once per
# process. The tests of the cache itself use directories of their own and call ``use_shared_cache``.
PIPELINE_CACHE = default_cache_dir()


def use_shared_cache():
    enable_compilation_cache(PIPELINE_CACHE)


use_shared_cache()


# The up-coast-down example's config groups (docs/monte-carlo.md, "A sequence")
UPDOWN = (
    "spacecraft=galileo_thrusters_updown",
    "uncertainty=galileo_thrusters_updown",
    "maneuver=galileo_up_coast_down",
    "requirements=galileo_up_coast_down",
)


@pytest.fixture
def galileo():
    return dict(GALILEO)


def random_cases(n, seed, *, spin_down=False, asymmetry=0.05, prolate=False):
    """Near-symmetric cases in the model's domain: both spin signs, small transverse torques."""
    rng = np.random.default_rng(seed)
    it = rng.uniform(2000, 3500, n)
    ratio = rng.uniform(0.45, 0.6, n) if prolate else rng.uniform(1.3, 1.6, n)
    iz = it * ratio
    d = rng.uniform(-asymmetry, asymmetry, n)
    ix, iy = it * (1 + d), it * (1 - d)
    sign = rng.choice([-1.0, 1.0], n)
    wz0 = sign * rng.uniform(0.3, 1.0, n)
    mz = sign * rng.uniform(5, 20, n) * (-1 if spin_down else 1)
    wz_target = np.abs(wz0) * (rng.uniform(0.3, 0.8, n) if spin_down else rng.uniform(1.5, 3.0, n))
    t_f = np.abs((sign * wz_target - wz0) * iz / mz)
    return {
        "Ix": ix,
        "Iy": iy,
        "Iz": iz,
        "Mx": rng.normal(0, 1.0, n),
        "My": rng.normal(0, 1.0, n),
        "Mz": mz,
        "wx0": rng.normal(0, 0.005, n),
        "wy0": rng.normal(0, 0.005, n),
        "wz0": wz0,
        "t_f": t_f,
        "phi_x0": rng.normal(0, 0.005, n),
        "phi_y0": rng.normal(0, 0.005, n),
        "phi_z0": rng.uniform(-3, 3, n),
    }


def plan_and_run(cfg):
    """``(plan, run settings)`` of a plain Monte Carlo config, as the job receives them."""
    from spinup_mc.settings import load_settings

    settings = load_settings(cfg)
    return settings.plan, settings.run

"""spinup_mc: Monte Carlo error analysis of spin-rate maneuvers (Longuski 1984 closed forms).

>>> import spinup_mc as sm
>>> out = sm.final_state(cases, method="analytic")   # or "numerical", "bodewadt"
>>> hist = sm.trajectory(case, t)
"""

import os

import jax

jax.config.update("jax_enable_x64", True)  # float64 physics everywhere, set once for the package


def _one_cpu_device_per_core():
    """Every core by default: one XLA CPU device per core (``final_state`` splits each chunk across
    them), unless ``XLA_FLAGS`` already sets the count or ``SPINUP_MC_CPU_DEVICES`` names it (``1``:
    one device). Possible only before JAX's first operation; after it the devices stay as they are."""
    if "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return
    wanted = int(os.environ.get("SPINUP_MC_CPU_DEVICES") or len(os.sched_getaffinity(0)) or 1)
    try:
        jax.config.update("jax_num_cpu_devices", wanted)
    except RuntimeError:  # JAX already started: keep its devices
        pass


_one_cpu_device_per_core()

from .api import device_batch, final_state, trajectory  # noqa: E402
from .compilation import enable_compilation_cache  # noqa: E402
from .columns import INPUTS, METHODS, OPTIONAL_INPUTS, OUTPUTS, REQUIRED_INPUTS, VALIDITY  # noqa: E402
from .kernels import history, propagate  # noqa: E402
from .longuski import Layout, body_constants, needs_core, rates_and_angles  # noqa: E402
from .validation import ValidityLimits, as_columns  # noqa: E402
from .rundir import read_run  # noqa: E402
from . import analysis  # noqa: E402  (sm.analysis: verdicts, linear covariance, budgets, Sobol)

__all__ = [
    "final_state", "trajectory", "propagate", "device_batch", "history", "rates_and_angles", "body_constants",
    "enable_compilation_cache", "needs_core", "Layout", "as_columns", "ValidityLimits", "read_run", "analysis",
    "INPUTS", "REQUIRED_INPUTS", "OPTIONAL_INPUTS", "OUTPUTS", "VALIDITY", "METHODS",
]

"""spinup_mc: Monte Carlo error analysis of spin-rate maneuvers (Longuski 1984 closed forms).

>>> import spinup_mc as sm
>>> out = sm.final_state(cases, method="analytic")   # or "numerical", "bodewadt", "auto"
>>> hist = sm.trajectory(case, t)

Subpackages, each importing only those below it (the import contract in ``pyproject.toml``):
``montecarlo`` (the job and its run directory) > ``reporting`` | ``settings`` > ``analysis`` >
``dispersions`` > ``propagation`` > ``model``; ``galileo`` holds Table 1.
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

from . import analysis  # noqa: E402  (sm.analysis: verdicts, linear covariance, budgets, Sobol)
from .model.columns import INPUTS, METHODS, OPTIONAL_INPUTS, OUTPUTS, REQUIRED_INPUTS, VALIDITY  # noqa: E402
from .model.longuski import Layout, rates_and_angles  # noqa: E402
from .model.sequence import SINGLE_BURN, Phase, Sequence  # noqa: E402
from .model.validation import ValidityLimits, as_columns  # noqa: E402
from .montecarlo.rundir import read_run  # noqa: E402
from .propagation.api import final_state, trajectory  # noqa: E402
from .propagation.compilation import enable_compilation_cache  # noqa: E402
from .propagation.kernels import propagate  # noqa: E402

__all__ = [
    "final_state",
    "trajectory",
    "propagate",
    "rates_and_angles",
    "Layout",
    "Sequence",
    "Phase",
    "SINGLE_BURN",
    "as_columns",
    "ValidityLimits",
    "read_run",
    "analysis",
    "enable_compilation_cache",
    "INPUTS",
    "REQUIRED_INPUTS",
    "OPTIONAL_INPUTS",
    "OUTPUTS",
    "VALIDITY",
    "METHODS",
]

"""spinup_mc: Monte Carlo error analysis of spin-rate maneuvers (Longuski 1984 closed forms).

>>> import spinup_mc as sm
>>> out = sm.final_state(cases, method="analytic")   # or "numerical", "bodewadt", "auto"
>>> hist = sm.trajectory(case, t)

Subpackages, each importing only those below it (the import contract in ``pyproject.toml``):
``montecarlo`` (the job and its run directory) > ``reporting`` | ``settings`` > ``analysis`` >
``dispersions`` > ``propagation`` > ``model``; ``galileo`` holds Table 1, ``lazy`` the first-use imports.
"""

import os
import sys

# One OpenBLAS thread (unless the user says otherwise; in effect only before NumPy's first import):
# the statistics' small products (a block's comoments) run 10x faster on one thread than on threads
# that contend with XLA's, and the bits do not depend on the machine's core count.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _system_memory_pool():
    """Arrow's buffers from the C library's ``malloc``, unless ``ARROW_DEFAULT_MEMORY_POOL`` names a pool:
    pyarrow's default (mimalloc) returns freed memory to the system and faults it in again at every part
    read or written, which cost ``aggregate.py`` on a 10^6 run 1.0-1.9 s of system time (0.5-0.65 s on
    ``malloc``). Set in the environment (child processes too), and on pyarrow itself when it is already
    loaded (by pandas, before this package)."""
    if os.environ.setdefault("ARROW_DEFAULT_MEMORY_POOL", "system") == "system" and "pyarrow" in sys.modules:
        import pyarrow

        pyarrow.set_memory_pool(pyarrow.system_memory_pool())


_system_memory_pool()

import jax  # noqa: E402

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

from .lazy import lazy_names  # noqa: E402

# The public names, imported on first use (PEP 562): ``import spinup_mc`` costs JAX's import and no
# more, and each command pays only for what its stages use. Module -> the names it defines.
_MODULES = {
    ".analysis": ("analysis",),  # sm.analysis: verdicts, linear covariance, budgets, Sobol
    ".model.columns": (
        "INPUTS",
        "METHODS",
        "OPTIONAL_INPUTS",
        "OUTPUTS",
        "PRODUCTS",
        "REQUIRED_INPUTS",
        "STATE",
        "TILTS",
        "VALIDITY",
    ),
    ".model.longuski": ("Layout", "rates_and_angles"),
    ".model.pointing": ("Pointing",),
    ".model.sequence": ("SINGLE_BURN", "Phase", "Sequence", "Train"),
    ".model.validation": ("ValidityLimits", "as_columns"),
    ".montecarlo.rundir": ("read_run",),
    ".propagation.api": ("final_state", "h_path", "phase_ends", "trajectory"),
    ".propagation.compilation": ("enable_compilation_cache",),
    ".propagation.kernels": ("propagate",),
}

__all__ = [
    "final_state",
    "h_path",
    "phase_ends",
    "trajectory",
    "propagate",
    "rates_and_angles",
    "Layout",
    "Sequence",
    "Phase",
    "Train",
    "Pointing",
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
    "STATE",
    "PRODUCTS",
    "TILTS",
    "VALIDITY",
    "METHODS",
]

__getattr__, __dir__ = lazy_names(globals(), _MODULES)

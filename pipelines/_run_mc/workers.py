"""Give JAX, before it starts in a launcher's worker, one XLA CPU device per core the job was granted;
and leave the process without collecting what it loaded (``exit_quickly``)."""

import gc
import os
import sys

DEVICE_FLAG = "--xla_force_host_platform_device_count"


def granted_cpus(launcher_cfg=None) -> int:
    """Cores granted to this job: Ray's assignment, SLURM's cpus-per-task, the launcher's
    ``cpus_per_task`` (submitit_local), else the cores this process may run on."""
    usable = len(os.sched_getaffinity(0))
    if "ray" in sys.modules:
        import ray

        if ray.is_initialized() and ray.get_runtime_context().worker.mode == ray.WORKER_MODE:  # not the driver
            cpus = ray.get_runtime_context().get_assigned_resources().get("CPU")
            if cpus:
                return max(1, min(usable, int(cpus)))
    if os.environ.get("SLURM_CPUS_PER_TASK"):
        return max(1, min(usable, int(os.environ["SLURM_CPUS_PER_TASK"])))
    cpus = (launcher_cfg or {}).get("cpus_per_task")
    return max(1, min(usable, int(cpus))) if cpus else usable


def grant_xla_devices(launcher_cfg=None) -> None:
    """Set XLA's host device count from the granted cores, unless JAX has started or the user set it."""
    flags = os.environ.get("XLA_FLAGS", "")
    if "jax" in sys.modules or DEVICE_FLAG in flags:
        return
    os.environ["XLA_FLAGS"] = f"{flags} {DEVICE_FLAG}={granted_cpus(launcher_cfg)}".strip()


def exit_quickly() -> None:
    """Let the interpreter exit without a last garbage collection of every object the process holds
    (``gc.freeze``): with JAX, SciPy, pandas and Matplotlib loaded that took 0.35-0.5 s of a 5 s run.
    The atexit handlers still run (logging's flush, Ray's shutdown), and every file is closed by then."""
    gc.freeze()

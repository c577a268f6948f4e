"""Rerun chosen cases of a Monte Carlo run: re-create them exactly, check the stored rows bit for
bit, and write ``rerun/case-NNNNNN/trajectory.parquet`` and ``trajectory.png`` (closed form and
numerical truth over time).

    python pipelines/rerun.py dir=outputs/2026-12-12/14-00-00 case_ids=[3,17]
    python pipelines/rerun.py dir=outputs/2026-12-12/14-00-00 worst=10 by=h_angle
"""

import os
import sys
from pathlib import Path

# The same XLA CPU devices as run_mc.py, so the chunk is recomputed the way the run computed it.
os.environ.setdefault("XLA_FLAGS", f"--xla_force_host_platform_device_count={os.cpu_count() or 1}")

import hydra  # noqa: E402
from omegaconf import DictConfig  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _run_mc.workers import exit_quickly  # noqa: E402


def rerun(run_dir: Path, case_ids, points: int = 401, rtol: float = 1e-10) -> list[Path]:
    from _rerun.plots import figure, trajectories

    from spinup_mc.montecarlo.aggregation import aggregate_run, run_settings
    from spinup_mc.montecarlo.rundir import case_inputs, recreate_cases
    from spinup_mc.reporting.dictionary import write_table

    rows = recreate_cases(run_dir, case_ids)
    plan = run_settings(run_dir).plan
    written = []
    for case_id, row in rows.iterrows():
        out = run_dir / "rerun" / f"case-{case_id:06d}"
        out.mkdir(parents=True, exist_ok=True)
        frame = trajectories(case_inputs(row, plan.inputs), points, rtol, plan.sequence)
        write_table(frame, out / "trajectory.parquet")
        figure(
            frame,
            out / "trajectory.png",
            f"case {case_id}: closed form (solid) and numerical truth (dashed); method_used: "
            f"{row.get('method_used', 'n/a')}",
        )
        written.append(out)
    aggregate_run(run_dir)  # the report links the reruns
    return written


@hydra.main(config_path="../conf", config_name="rerun", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from spinup_mc.montecarlo.rundir import worst_cases
    from spinup_mc.propagation.compilation import use_compilation_cache

    use_compilation_cache(cfg.compilation_cache.enabled, cfg.compilation_cache.dir)
    run_dir = Path(hydra.utils.to_absolute_path(cfg.dir))
    if bool(cfg.case_ids) == (cfg.worst is not None):
        raise ValueError("rerun: give either case_ids=[...] or worst=N (with by=COLUMN)")
    ids = list(cfg.case_ids) if cfg.case_ids else worst_cases(run_dir, int(cfg.worst), cfg.by)
    for out in rerun(run_dir, ids, cfg.points, cfg.rtol):
        print(f"spinup_mc: {out / 'trajectory.png'}")
    print(f"spinup_mc: {len(ids)} cases reproduced bit for bit and rerun; report {run_dir / 'report.md'}")


if __name__ == "__main__":
    main()
    exit_quickly()

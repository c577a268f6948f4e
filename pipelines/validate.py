"""Reproduce Longuski (1984) for the Galileo case: Figs. 1-4 (and their wy / phi_y twins, the phi_z
error, the H direction), the accuracy table against the paper's statements, and the regions of
validity of Bodewadt's attitude solution exp(U) beside Longuski's small-angle solution.

    python pipelines/validate.py                     # full resolution, writes results/paper/
    python pipelines/validate.py resolution=low out_dir=/tmp/paper
"""

import sys
import time
from pathlib import Path

import hydra
from omegaconf import DictConfig

sys.path.insert(0, str(Path(__file__).resolve().parent))  # sibling modules, whatever the cwd

from _run_mc.workers import exit_quickly  # noqa: E402
from _validate import accuracy, figures, readme, regions, sequence  # noqa: E402  (the package beside this file)

from spinup_mc.galileo import GALILEO  # noqa: E402
from spinup_mc.model.validation import ValidityLimits  # noqa: E402
from spinup_mc.propagation.compilation import use_compilation_cache  # noqa: E402
from spinup_mc.reporting.markdown import write_generated  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def settings(cfg):
    """``(n_times, grid, plans, out_dir)`` from the preset of ``cfg.resolution`` and explicit overrides
    (``plans``: the names of the sequence plans of ``sequence.PLANS`` that the sequence table takes)."""
    if cfg.resolution not in cfg.presets:
        raise ValueError(f"resolution: must be one of {list(cfg.presets)}, got {cfg.resolution!r}")
    preset = cfg.presets[cfg.resolution]
    n_times = int(cfg.n_times if cfg.n_times is not None else preset.n_times)
    grid = int(cfg.grid if cfg.grid is not None else preset.grid)
    if n_times < 10 or grid < 2:
        raise ValueError(f"need n_times >= 10 and grid >= 2, got {n_times}, {grid}")
    coast = float(cfg.longest_coast if cfg.longest_coast is not None else preset.longest_coast)
    plans = tuple(name for name, (length, _) in sequence.PLANS.items() if length <= coast)
    if not plans:
        raise ValueError(f"longest_coast: {coast} s leaves no sequence plan (their coasts: {list(sequence.PLANS)})")
    out = Path(cfg.out_dir)
    return n_times, grid, plans, out if out.is_absolute() else REPO / out


@hydra.main(config_path="../conf", config_name="validate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    n_times, grid, plans, out = settings(cfg)
    use_compilation_cache(cfg.compilation_cache.enabled, cfg.compilation_cache.dir)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()

    hist = accuracy.histories(GALILEO, n_times, cfg.rtol)
    table = accuracy.accuracy_table(hist, GALILEO)
    table.to_csv(out / "accuracy.csv", index=False)
    (out / "accuracy.md").write_text(accuracy.markdown(table))
    shown = figures.paper_figures(hist, out, cfg.dpi)

    r = cfg.regions
    maps = regions.compute(GALILEO, grid, tuple(r.tilt_deg), tuple(r.sphere_tilt_deg), tuple(r.torque), cfg.rtol)
    regions.figure(maps, out / "fig7_validity_regions.png", cfg.dpi, ValidityLimits().small_angle, r.error_level)
    regions.to_frame(maps).to_csv(out / "validity_regions.csv", index=False)
    shown.append("fig7_validity_regions.png")

    chained = sequence.accuracy_table(cfg.rtol, plans)
    chained.to_csv(out / "sequence_accuracy.csv", index=False)
    text = readme.section(table, maps, shown, r.error_level) + readme.sequence_section(sequence.markdown(chained))
    (out / "README_SECTION.md").write_text(text)
    if out == REPO / readme.FIGURE_DIR:  # the committed figures: their page follows them
        write_generated(REPO / "docs" / "paper.md", "paper", text)
    print(f"validate: n_times={n_times} grid={grid} -> {out} ({time.perf_counter() - start:.0f} s)")
    print(table[["quantity", "max_rel_error", "paper_value"]].to_string(index=False))


if __name__ == "__main__":
    main()
    exit_quickly()

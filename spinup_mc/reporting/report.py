"""report.md and its PNG plots for one run directory."""

from pathlib import Path

import numpy as np
import pandas as pd

from . import figures
from .analysis_sections import analysis_sections, budget_figures, linear_h_direction, requirement_section
from .markdown import markdown_table
from .plotting import draw
from .sky import sky_figure, sky_section

_SCATTER_POINTS = 5000


def _running_std(values):
    n = np.arange(1, len(values) + 1)
    mean = np.cumsum(values) / n
    var = np.maximum(np.cumsum(values**2) / n - mean**2, 0) * n / np.maximum(n - 1, 1)
    return n[1:], np.sqrt(var[1:])


def _thinned(n, std):
    """About 1000 points of a running std: what a log axis shows (the rest only cost drawing time)."""
    if len(n) > 2000:
        at = np.unique(np.geomspace(1, len(n), 1000).astype(np.int64)) - 1
        n, std = n[at], std[at]
    return n, std


def _truth_section(truth: pd.DataFrame | None) -> list[str]:
    if truth is None:
        return ["## Truth check", "", "Disabled (truth_check.n_cases = 0) or not applicable.", ""]
    cols = ["h_direction_error", "h_angle_error", "nutation_error", "wx_error", "wy_error", "wz_error", "phi_x_error"]
    phases = [c.removeprefix("h_direction_error_at_") for c in truth.columns if c.startswith("h_direction_error_at_")]
    for p in phases:  # a sequence: every phase's end too
        cols += [f"h_direction_error_at_{p}", f"nutation_at_{p}_error", f"wz_at_{p}_error"]
    rows = []
    for c in cols:
        err = np.abs(truth[c].to_numpy())
        rows.append(
            {
                "quantity": c,
                "median |error|": np.median(err),
                "p99 |error|": np.percentile(err, 99),
                "max |error|": err.max(),
            }
        )
    scale = np.median(np.abs(truth["h_angle_numerical"]))
    return [
        "## Truth check",
        "",
        f"{len(truth)} random cases propagated again with the numerical truth (diffrax"
        f"{', phase by phase through ' + ', '.join(phases + ['the last phase']) if phases else ''}); "
        f"analytic minus numerical (rad, rad/s). Median h_angle is {scale:.4g} rad, so the "
        f"largest H-direction error is {100 * truth['h_direction_error'].max() / scale:.2g} % of it.",
        "",
        markdown_table(pd.DataFrame(rows)),
        "",
    ]


def _cases_lines(counts: dict) -> list[str]:
    lines = []
    if "cases_file" in counts:
        f = counts["cases_file"]
        filled = ", ".join(f"{k} = {v:.6g}" for k, v in f["filled"].items()) or "none"
        per_row = "; t_f per row from the target spin rate" if f["t_f_from_wz_final"] else ""
        lines += [
            f"- cases from the file `{f['path']}` ({f['rows']} rows, sha256 `{f['sha256']}`); "
            f"columns taken from the nominal: {filled}{per_row}"
        ]
    if counts.get("method") == "auto":
        lines += [
            f"- method=auto: {counts['truth']} of {counts['accepted']} cases "
            f"({counts['truth'] / max(counts['accepted'], 1):.2%}) were outside the validity limits and "
            "were propagated with the numerical truth (`method_used`)"
        ]
    return lines


def _worst_section(run_dir: Path, data, n=10, by="h_angle") -> list[str]:
    rows = []
    for case_id, value in data.worst(n, by)[["case_id", "value"]].itertuples(index=False):
        case = f"case-{int(case_id):06d}"
        link = f"[{case}](rerun/{case}/trajectory.png)" if (run_dir / "rerun" / case).is_dir() else "not rerun yet"
        rows.append({"case_id": int(case_id), by: value, "trajectory": link})
    return [
        "## Worst cases",
        "",
        f"The {len(rows)} cases with the largest {by}; `python pipelines/rerun.py dir={run_dir} worst={n} "
        f"by={by}` re-creates them bit for bit and writes their trajectories (closed form and truth).",
        "",
        markdown_table(pd.DataFrame(rows)),
        "",
    ]


def case_figures(run_dir: Path, data) -> list:
    """The figures of the cases alone (histograms, convergence), sent to the figure process as soon as
    the aggregation has the cases: it draws them while the analysis runs. From the kept rows where there
    are any, else from the statistics of every case. Their futures, for ``write_report``."""
    run_dir = Path(run_dir)
    futures = []
    for name, title in (("h_angle", "Angle between final and initial H"), ("nutation", "Final nutation angle")):
        values, weights = data.column(name), None
        if values is None:
            values, weights = data.stats.sketches[name].histogram()
        counts, edges = np.histogram(values * 1e3, bins=60, weights=weights)
        futures.append(draw(figures.histogram, run_dir / f"{name}_hist.png", counts, edges, f"{name} (mrad)", title))
    h_angle = data.column("h_angle")
    running = _running_std(h_angle) if h_angle is not None else data.stats.cumulative("h_angle")
    futures.append(draw(figures.convergence, run_dir / "convergence.png", *_thinned(*running)))
    return futures


def analysis_figures(run_dir: Path, data, moments, analysis=None, sky=None) -> list:
    """The figures that need the analysis (the H direction's linear ellipse, the budget) and the sky,
    sent to the figure process; their futures, for ``write_report``."""
    run_dir = Path(run_dir)
    i, j = moments.names.index("hx"), moments.names.index("hy")
    cov = moments.covariance()[np.ix_([i, j], [i, j])]
    hx, hy = data.column("hx"), data.column("hy")
    if hx is not None:
        hx, hy = hx[:_SCATTER_POINTS], hy[:_SCATTER_POINTS]
    mean, linear = moments.mean[[i, j]], linear_h_direction(analysis)
    futures = [draw(figures.h_direction, run_dir / "h_direction.png", hx, hy, mean, cov, linear)]
    if sky is not None:
        futures.append(sky_figure(run_dir / "sky.png", sky))
    return futures + budget_figures(run_dir, analysis)


def write_report(
    run_dir: Path, table: pd.DataFrame, counts: dict, truth, data, moments, analysis=None, sky=None, figures=None
) -> Path:
    """report.md: ``data`` is the aggregation's view of the run (``montecarlo.aggregation.RunData``);
    ``sky``: the paths of H of a maneuver with a target (``sky.Sky``), or None; ``figures``: the futures
    of ``case_figures`` and ``analysis_figures`` when they were sent already (sent here if None).
    Returns once every figure is saved."""
    run_dir = Path(run_dir)
    if figures is None:
        figures = case_figures(run_dir, data) + analysis_figures(run_dir, data, moments, analysis, sky)
    rejected = "; ".join(f"{k}: {v}" for k, v in counts["rejected"].items()) or "none"
    lines = [
        "# spinup_mc Monte Carlo report",
        "",
        f"- cases drawn: {counts['drawn']}, accepted: {counts['accepted']}, rejected: {rejected}",
        f"- accepted cases inside the validity limits (`valid`): {counts['valid']} "
        f"({counts['valid'] / max(counts['accepted'], 1):.2%})",
        *_cases_lines(counts),
        f"- kept: {counts['retention']}",
        "",
        *requirement_section(analysis),
        "## Summary (SI units: rad, rad/s)",
        "",
        markdown_table(table[["variable", "mean", "std", "p0.135", "p50", "p99.865", "three_sigma", "se_std"]]),
        "",
        "## Final angular momentum direction",
        "",
        "Ellipses at Mahalanobis distance 1 and 3 of the (hx, hy) covariance "
        "(they hold 39 % and 99 % of a normal sample).",
        "",
        "![H direction](h_direction.png)",
        "",
        "![h_angle](h_angle_hist.png)",
        "",
        "![nutation](nutation_hist.png)",
        "",
        "![convergence](convergence.png)",
        "",
        *sky_section(sky),
        *_truth_section(truth),
        *analysis_sections(analysis, table),
        *_worst_section(run_dir, data),
    ]
    for future in figures:
        future.result()
    path = run_dir / "report.md"
    path.write_text("\n".join(lines))
    return path

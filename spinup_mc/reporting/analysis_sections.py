"""report.md sections for the analysis outputs, and the budget bar chart."""

from pathlib import Path

import numpy as np
import pandas as pd

from . import figures
from .markdown import markdown_table
from .plotting import draw

BUDGET_PLOT_OUTPUTS = ("h_angle", "hx", "hy", "nutation")


def linear_h_direction(res):
    """``(mean, cov)`` of the linear (hx, hy), for the H-direction plot; None without it."""
    if res is None or res.linear is None:
        return None
    h = ["hx", "hy"]
    return np.asarray(res.linear.mean[h]), res.linear.covariance.loc[h, h].to_numpy()


def requirement_section(res) -> list[str]:
    if res is None or res.requirements is None:
        return []
    req = res.requirements
    lines = [
        "## Requirements",
        "",
        "`pass`: the one-sided Clopper-Pearson lower bound on the probability of meeting the "
        "requirement, at the stated confidence, reaches the required probability; `fail`: the upper "
        "bound is below it; otherwise `undecided`. `n_needed`: cases that would decide it at the "
        "observed rate; `tolerance_bound`: the order statistic that bounds the variable in "
        "`probability` of cases with `confidence` (NaN: too few cases).",
        "",
        markdown_table(req.astype({"n_needed": object}).fillna({"n_needed": "never"})),
        "",
    ]
    lines += stopping_lines(res.stopping, req)
    for row in req.itertuples():
        sign = "<=" if row.bound == "max" else ">="
        lines.append(
            f"- **{row.name}**: {row.variable} {sign} {row.threshold:.4g} in {row.probability:.4%} of "
            f"cases with {row.confidence:.0%} confidence{_at_look(row)}: **{row.verdict}** "
            f"({row.n_violations} of {row.n} cases violate it; p in [{row.p_lower:.5f}, {row.p_upper:.5f}])"
        )
    return lines + [""]


def _at_look(row) -> str:
    c = getattr(row, "confidence_at_look", None)
    return "" if c is None else f" (judged at {c:.4%} at look {row.look}, {row.n_at_look:,} cases)"


def _needed(name: str, needed, looks) -> str:
    """An undecided requirement, its n_needed and the look that reaches it (if the rate holds)."""
    if needed is None:
        return f"{name} (n_needed: never)"
    look = next((f"look {k}" for k, n in enumerate(looks) if n >= needed), "past n_samples")
    return f"{name} (n_needed {needed:,}: {look})"


def stopping_lines(record: dict | None, req: pd.DataFrame) -> list[str]:
    """A decided run: each look judged, and at which look and why it stopped (or that it reached n_samples)."""
    if not record or "stop" not in record:
        return []
    stop, looks = record["stop"], record["looks"]
    c = req["confidence_at_look"].iloc[0] if len(req) else float("nan")
    lines = [
        f"`stopping.rule=decided`: looks at {', '.join(f'{n:,}' for n in looks)} cases; each judges at the "
        f"confidence 1 - (1 - confidence) / {len(looks)} ({c:.4g} for the first requirement), so a wrong verdict, "
        "whenever the run stops, has probability at most 1 - confidence.",
        "",
    ]
    for e in record["evaluated"]:
        still = [_needed(name, e["n_needed"][name], looks) for name in e["undecided"]] + e["imprecise"]
        errors = "".join(f"; {key} relative se {v:.3g}" for key, v in e["precision"].items())
        lines.append(
            f"- look {e['look']} ({e['n']:,} cases): "
            + ", ".join(f"{name} {v}" for name, v in e["verdicts"].items())
            + errors
            + (f": open {', '.join(still)}" if still else ": decided")
        )
    if stop["reason"] == "decided":
        why = f"**Stopped at look {stop['look']} ({stop['n']:,} cases)**: every requirement is `pass` or `fail`"
        why += " and every precision target met." if record["evaluated"][-1]["precision"] else "."
    else:
        needed = ", ".join(f"{r.name} n_needed {r.n_needed}" for r in req.itertuples() if r.verdict == "undecided")
        why = f"**Reached n_samples ({stop['n']:,} cases) undecided** ({needed or 'precision targets not met'})."
    return lines + ["", why, ""]


def _linear_section(res, table) -> list[str]:
    stats = table.set_index("variable")
    frame = pd.DataFrame(
        {
            "variable": list(res.ratio.index),
            "std": stats.loc[res.ratio.index, "std"].to_numpy(),
            "std_linear": res.linear.std[res.ratio.index].to_numpy(),
            "ratio": res.ratio.to_numpy(),
        }
    )
    frame["linear holds"] = np.where(res.holds.to_numpy(), "yes", "**no**")
    bad = [v for v, ok in res.holds.items() if not ok]
    tol = res.settings.tolerance
    verdict = (
        f"The linearisation does **not** hold for {', '.join(bad)}: their linear std is outside "
        f"[{1 - tol:g}, {1 + tol:g}] times the Monte Carlo std, so their linear covariance is not to be "
        "used"
        + (
            "; their budget rows come from the Sobol indices."
            if res.sobol is not None
            else ", nor their (linear) budget rows."
        )
        if bad
        else f"The linearisation holds for every output (linear std within [{1 - tol:g}, {1 + tol:g}] "
        "times the Monte Carlo std)."
    )
    return [
        "## Linear covariance against Monte Carlo",
        "",
        "The Jacobian of the closed form at the nominal (central differences), `J Sigma J^T` with the exact input "
        "covariance (`linear_covariance.parquet`); `ratio` = `std_linear / std`.",
        "",
        markdown_table(frame),
        "",
        verdict,
        "",
    ]


def _plotted(budget: pd.DataFrame) -> list[str]:
    """The outputs of ``budget.png``."""
    return [v for v in BUDGET_PLOT_OUTPUTS if v in set(budget["variable"])]


def budget_figures(run_dir: Path, res) -> list:
    """``budget.png`` sent to the figure process: its future, or none without a budget to plot."""
    shown = [] if res is None or res.budget is None else _plotted(res.budget)
    if not shown:
        return []
    budget = res.budget
    panels = []
    for name in shown:
        rows = budget[budget["variable"] == name]
        panels.append((name, rows["method"].iloc[0], list(rows["source"]), rows["variance_fraction"].to_numpy()))
    longest = max(len(str(s)) for s in budget["source"])
    return [draw(figures.budget, Path(run_dir) / "budget.png", panels, longest)]


def _budget_section(res) -> list[str]:
    budget = res.budget
    shown = budget[budget["variable"].isin(BUDGET_PLOT_OUTPUTS)]
    lines = [
        "## Error budget",
        "",
        "`budget.parquet`: each source's share of an output's variance. `linear`: the source's block "
        "of `J Sigma J^T` (independent sources add in variance; the fractions sum to 1). `sobol`: the "
        "first-order Sobol index S1 times the Monte Carlo variance, used where the linearisation does not "
        "hold; `interactions` is 1 - sum(S1).",
    ]
    if res.holds is not None and res.sobol is None and not res.holds.all():
        lines += [
            "",
            "Sobol indices are off (`analysis.sobol.n_base: 0`), so the outputs where the "
            "linearisation does not hold keep their linear rows: **do not use them**; set "
            "`analysis.sobol.n_base` (a power of 2) for a variance-based budget.",
        ]
    lines += ["", markdown_table(shown), ""]
    if _plotted(budget):
        lines += ["![budget](budget.png)", ""]
    return lines


def _sobol_section(res) -> list[str]:
    info = res.sobol_info
    return [
        "## Sobol indices",
        "",
        f"Saltelli's sampling and estimators (SALib's, vectorised: `analysis.sobol_estimators`), "
        f"{info['cases']} cases ({res.settings.sobol_n_base} base points) propagated in {info['seconds']:.1f} s"
        f"{' (when the run was aggregated first)' if info.get('reused') else ''}; S1 first-order, ST total; "
        "`_conf`: half width of the "
        f"{res.settings.sobol_conf_level:.0%} bootstrap interval (`sobol.parquet`).",
        "",
        markdown_table(res.sobol),
        "",
    ]


def analysis_sections(res, table: pd.DataFrame) -> list[str]:
    if res is None:
        return []
    lines = []
    if res.linear is not None:
        lines += _linear_section(res, table)
    if res.budget is not None:
        lines += _budget_section(res)
    if res.sobol is not None:
        lines += _sobol_section(res)
    return lines

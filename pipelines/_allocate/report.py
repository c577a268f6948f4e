"""allocation.md and allocation.png: the allocation table, each input's allowed scale, and for each group
the lower confidence bound of its limiting requirement against the factor."""

import numpy as np

from spinup_mc.reporting.dictionary import unit
from spinup_mc.reporting.markdown import markdown_table
from spinup_mc.reporting.plotting import pyplot

ENGINEERING = {"rad": ("deg", 180.0 / np.pi), "m": ("mm", 1e3)}  # what a tolerance is quoted in


def _engineering(inputs):
    """The scales again in degrees and millimetres where the unit is rad or m."""
    conv = [ENGINEERING.get(u, (u, 1.0)) for u in inputs.unit]
    factor = np.array([f for _, f in conv])
    return inputs.assign(
        **{"in": [u for u, _ in conv], "nominal_in": inputs.scale_nominal * factor, "max_in": inputs.scale_max * factor}
    )


def figure(result, path) -> bool:
    table, evals = result.table, result.evaluations
    if table.empty:
        return False
    plt = pyplot()
    fig, axes = plt.subplots(1, len(table), figsize=(3.6 * len(table), 3.4), squeeze=False)
    for ax, row in zip(axes[0], table.itertuples()):
        rows = evals[(evals.group == row.group) & (evals.requirement == row.limiting_requirement)]
        rows = rows.sort_values("factor")
        for passed, marker in ((True, "o"), (False, "x")):
            pick = rows[rows.passed == passed]
            ax.semilogx(pick.factor, pick.p_lower, marker, ls="", label="pass" if passed else "not pass")
        if len(rows):
            ax.axhline(rows.probability.iloc[0], color="k", lw=0.8, label="required probability")
        if np.isfinite(row.scale_max):
            ax.axvline(row.scale_max, color="C3", lw=0.8, ls="--", label="scale_max")
        ax.set(
            title=f"{row.group}", xlabel="factor on the group's scales", ylabel=f"p_lower ({row.limiting_requirement})"
        )
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def _stopping_lines(looks) -> list[str]:
    if not looks:
        return []
    return [
        f"`stopping.rule=decided`: each evaluation stops at the first look ({', '.join(f'{n:,}' for n in looks)} "
        f"cases) where every requirement is decided, each look judged at 1 - (1 - confidence) / {len(looks)}; "
        "`cases`: what the evaluations used (`n` per evaluation in allocation_evaluations.parquet).",
        "",
    ]


def markdown(result, command, n_samples, seed, requirements, figure_name, looks=None) -> str:
    """allocation.md; ``looks``: the look sizes of ``stopping.rule=decided`` (None: fixed)."""
    table = result.table.assign(linear_over_answer=result.table.linear_prediction / result.table.scale_max)
    shown = table[
        [
            "group",
            "scale_max",
            "status",
            "limiting_requirement",
            "p_lower_at_max",
            "linear_prediction",
            "linear_over_answer",
            "evaluations",
            "cases",
            "seconds",
        ]
    ]
    inputs = _engineering(result.inputs.assign(unit=[unit(n) for n in result.inputs.input]))
    reqs = "\n".join(
        f"- `{r.name}`: {r.variable} {'<=' if r.bound == 'max' else '>='} {r.threshold:g} in "
        f"{r.probability:.4%} of cases with {r.confidence:.0%} confidence"
        for r in requirements
    )
    lines = [
        "# Allocation of tolerances",
        "",
        f"`{command}`: {n_samples} cases per evaluation (seed {seed}), the "
        "same cases at every factor (common random numbers); every other dispersion as configured.",
        "",
        *_stopping_lines(looks),
        "Requirements, all of which must `pass` (the one-sided Clopper-Pearson lower bound at the confidence "
        "reaches the probability):",
        "",
        reqs,
        "",
        "`scale_max`: the largest factor on the group's 1-sigma scales with every requirement `pass` (to "
        "`allocate.rtol`); `limiting_requirement`: the one with the least margin just above it; "
        "`linear_prediction`: the factor at which the linear covariance's normal tolerance bound meets the "
        "threshold (where the search started).",
        "",
        markdown_table(shown),
        "",
        "Each input's 1-sigma scale, configured and allowed (SI units, and again in the unit `in`: degrees for "
        "angles, millimetres for lengths):",
        "",
        markdown_table(inputs[["group", "input", "unit", "scale_nominal", "scale_max", "in", "nominal_in", "max_in"]]),
        "",
    ]
    if figure_name:
        lines += [f"![allocation]({figure_name})", ""]
    return "\n".join(lines)

"""sweep_report.md: for every requirement, its tolerance bound against each swept parameter (the
threshold drawn, the points marked by verdict; a 2-D sweep as a map of the margin), and the sweep table."""

from pathlib import Path

import numpy as np
import pandas as pd

from .markdown import markdown_table
from .plotting import pyplot

VERDICT_STYLE = {"pass": ("o", "C2"), "undecided": ("s", "C1"), "fail": ("x", "C3")}


def swept_parameters(frame: pd.DataFrame, overrides) -> list[str]:
    """The overrides that take more than one numeric value over the jobs."""
    out = []
    for key in overrides:
        values = pd.to_numeric(frame[key], errors="coerce")
        if values.notna().all() and values.nunique() > 1:
            out.append(key)
    return out


def requirement_names(frame: pd.DataFrame) -> list[str]:
    return [c[: -len("_verdict")] for c in frame.columns if c.endswith("_verdict")]


def _line(ax, frame, name, param, threshold):
    order = frame.sort_values(param)
    x = pd.to_numeric(order[param])
    ax.plot(x, order[f"{name}_tolerance_bound"], "-", color="0.6", lw=1)
    for verdict, (marker, color) in VERDICT_STYLE.items():
        pick = order[order[f"{name}_verdict"] == verdict]
        ax.plot(pd.to_numeric(pick[param]), pick[f"{name}_tolerance_bound"], marker, color=color, ls="", label=verdict)
    ax.axhline(threshold, color="k", lw=0.8, ls="--", label="threshold")
    ax.set(xlabel=param, ylabel=f"{name}: tolerance bound")


def _map(ax, frame, name, px, py):
    plt = pyplot()
    margin = frame[f"{name}_margin"].to_numpy(dtype=float)
    lim = np.nanmax(np.abs(margin)) if np.isfinite(margin).any() else 1.0
    points = ax.scatter(
        pd.to_numeric(frame[px]), pd.to_numeric(frame[py]), c=margin, cmap="RdYlGn", vmin=-lim, vmax=lim, s=160
    )
    for verdict, (marker, _) in VERDICT_STYLE.items():
        pick = frame[frame[f"{name}_verdict"] == verdict]
        ax.plot(pd.to_numeric(pick[px]), pd.to_numeric(pick[py]), marker, color="k", ms=4, ls="", label=verdict)
    plt.colorbar(points, ax=ax, label=f"{name}: margin (threshold - tolerance bound)")
    ax.set(xlabel=px, ylabel=py)


def write_sweep_report(sweep_dir: Path, frame: pd.DataFrame, overrides, thresholds: dict) -> Path:
    """``sweep_report.md`` and one ``sweep_<requirement>.png`` per requirement; ``thresholds``: name -> value."""
    sweep_dir = Path(sweep_dir)
    params = swept_parameters(frame, overrides)
    lines = [
        "# Sweep report",
        "",
        f"{len(frame)} jobs; swept: {', '.join(params) or 'nothing numeric'}. Margin: "
        "threshold - tolerance bound for a `max` requirement, the reverse for `min` (> 0: met with room).",
        "",
    ]
    for name in requirement_names(frame):
        if not params or name not in thresholds:
            continue
        plt = pyplot()
        if len(params) == 2:
            fig, ax = plt.subplots(figsize=(6, 4.5))
            _map(ax, frame, name, *params)
            axes = [ax]
        else:
            fig, axes = plt.subplots(1, len(params), figsize=(5 * len(params), 3.8), squeeze=False)
            axes = list(axes[0])
            for ax, param in zip(axes, params):
                _line(ax, frame, name, param, thresholds[name])
        axes[0].legend(fontsize=7)
        fig.suptitle(f"requirement {name}")
        fig.tight_layout()
        fig.savefig(sweep_dir / f"sweep_{name}.png", dpi=100)
        plt.close(fig)
        lines += [f"## {name}", "", f"![{name}](sweep_{name}.png)", ""]
    shown = [c for c in frame.columns if c in ("job", *params) or c.endswith(("_verdict", "_margin"))]
    lines += [
        "## The sweep",
        "",
        markdown_table(frame[shown]),
        "",
        "Every column (statistics, p_lower, tolerance bounds): `sweep_summary.parquet`.",
        "",
    ]
    path = sweep_dir / "sweep_report.md"
    path.write_text("\n".join(lines))
    return path

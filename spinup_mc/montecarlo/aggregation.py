"""Aggregate a run directory's Parquet parts: summary, covariance, sensitivity, truth check, sweeps.

Everything here reads what ``chunks.run_cases`` wrote, part by part, so re-aggregating an
existing run (or a resumed one) gives the same numbers without recomputing a case.
"""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.dataset as ds
import yaml

from ..analysis.moments import Moments, covariance_table, sensitivity_table, summary
from ..model.columns import INPUTS, METHOD_USED, OUTPUTS, VALIDITY
from ..propagation.buckets import propagate_columns
from ..reporting.dictionary import SUMMARY, unit, write_table
from ..reporting.report import write_report
from ..reporting.sweep import write_sweep_report
from ..settings import Settings, load_settings
from .analyse import analyse_run
from .chunks import META_PREFIX, part_info, parts, run_config
from .shards import manifest, require_complete

KEY_OUTPUTS = ("h_angle", "nutation", "hx", "hy", "wx", "wy", "wz")


def run_settings(run_dir: Path) -> Settings | None:
    """The settings of the run's stored config; None when it is not a Monte Carlo config."""
    cfg = run_config(run_dir)
    return load_settings(cfg) if isinstance(cfg, dict) and "spacecraft" in cfg else None


def _column(run_dir: Path, name: str) -> np.ndarray:
    table = ds.dataset([str(p) for p in parts(run_dir)], format="parquet").to_table(columns=[name])
    return table.column(name).to_numpy()


def dispersed_inputs(first_part: pd.DataFrame) -> list[str]:
    """The inputs that vary: the kernel's and the physical ones they derive from (Mt, theta; the thrusters')."""
    results = set(OUTPUTS + VALIDITY + ("case_id", METHOD_USED))
    names = [c for c in first_part.columns if c not in results]
    return [c for c in names if first_part[c].nunique() > 1]


def _moments(run_dir: Path):
    files = parts(run_dir)
    inputs = dispersed_inputs(pd.read_parquet(files[0]))
    moments = Moments(tuple(inputs) + OUTPUTS)
    drawn, rejected, valid, truth = 0, {}, 0, 0
    for path in files:
        frame = pd.read_parquet(path, columns=list(moments.names) + ["valid"])
        moments.update(frame)
        valid += int(frame["valid"].sum())
        chunk = json.loads(part_info(path)[f"{META_PREFIX}chunk"])
        drawn += chunk["drawn"]
        truth += chunk.get("truth", 0)
        for rule, count in chunk["rejected"].items():
            rejected[rule] = rejected.get(rule, 0) + count
    info = part_info(files[0])
    config = yaml.safe_load(info[f"{META_PREFIX}config"])
    counts = {
        "drawn": drawn,
        "accepted": moments.n,
        "valid": valid,
        "rejected": rejected,
        "truth": truth,
        "method": config.get("method") if isinstance(config, dict) else None,
    }
    if f"{META_PREFIX}cases_file" in info:
        counts["cases_file"] = json.loads(info[f"{META_PREFIX}cases_file"])
    return moments, inputs, counts


def truth_check(run_dir: Path, n_cases: int, seed: int, rtol: float, checkpoints: int) -> pd.DataFrame | None:
    """Re-propagate a random subsample with the numerical truth; one row per case and output."""
    if n_cases == 0:
        return None
    ids = _column(run_dir, "case_id")
    rng = np.random.default_rng([seed, 0x7275])  # its own stream, independent of the case draws
    chosen = np.sort(rng.choice(ids, size=min(n_cases, len(ids)), replace=False))
    table = ds.dataset([str(p) for p in parts(run_dir)], format="parquet").to_table(
        filter=ds.field("case_id").isin(chosen)
    )
    rows = table.to_pandas().sort_values("case_id").reset_index(drop=True)
    cols = {k: rows[k].to_numpy(dtype=np.float64) for k in INPUTS}
    truth = propagate_columns(cols, method="numerical", checkpoints=checkpoints, rtol=rtol)
    out = pd.DataFrame({"case_id": rows["case_id"]})
    for name in OUTPUTS:
        out[f"{name}_analytic"] = rows[name].to_numpy()
        out[f"{name}_numerical"] = np.asarray(truth[name])
        out[f"{name}_error"] = out[f"{name}_analytic"] - out[f"{name}_numerical"]
    h = ["hx", "hy", "hz"]
    dot = np.sum(rows[h].to_numpy() * np.stack([np.asarray(truth[k]) for k in h], axis=1), axis=1)
    out["h_direction_error"] = np.arccos(np.clip(dot, -1.0, 1.0))
    return out


def aggregate_run(run_dir: Path, truth: pd.DataFrame | None = None) -> dict:
    """Write summary.parquet/.csv, covariance.parquet, sensitivity.parquet, report.md and the analysis
    outputs of the run's stored config (``analyse``: requirements, linear covariance, budget, Sobol)."""
    run_dir = Path(run_dir)
    require_complete(run_dir)  # a sharded run with parts missing gets no summary
    moments, inputs, counts = _moments(run_dir)
    table = summary(moments, lambda name: _column(run_dir, name))
    analysis = _analysis(run_dir, table)  # adds std_linear to the table
    table.insert(1, "unit", [unit(name) for name in table["variable"]])
    write_table(table, run_dir / "summary.parquet", entries=SUMMARY)
    table.to_csv(run_dir / "summary.csv", index=False)
    covariance_table(moments, OUTPUTS).to_parquet(run_dir / "covariance.parquet", index=False)
    sensitivity_table(moments, inputs, OUTPUTS).to_parquet(run_dir / "sensitivity.parquet", index=False)
    truth_path = run_dir / "truth_check.parquet"
    if truth is not None:
        truth.to_parquet(truth_path, index=False)
    elif truth_path.exists():
        truth = pd.read_parquet(truth_path)
    write_report(run_dir, table, counts, truth, lambda name: _column(run_dir, name), analysis)
    return {"summary": table, "counts": counts, "analysis": analysis}


def _analysis(run_dir: Path, table: pd.DataFrame):
    settings = run_settings(run_dir)
    if settings is None:
        return None
    return analyse_run(run_dir, settings, table, lambda name: _column(run_dir, name))


def finish_run(run_dir: Path) -> dict:
    """Check completeness, run the truth check if the run has none yet, write the aggregate files."""
    run_dir = Path(run_dir)
    require_complete(run_dir)
    truth = None  # aggregate_run keeps an existing truth_check.parquet
    if manifest(run_dir) is not None and not (run_dir / "truth_check.parquet").exists():
        s = run_settings(run_dir).run
        if s.method != "numerical":
            truth = truth_check(run_dir, s.truth_cases, s.seed, s.truth_rtol, s.checkpoints)
    return aggregate_run(run_dir, truth)


def _overrides(job_dir: Path) -> dict:
    path = job_dir / ".hydra" / "overrides.yaml"
    items = yaml.safe_load(path.read_text()) or []
    out = {}
    for item in items:
        key, _, value = item.partition("=")
        out[key.lstrip("+~")] = yaml.safe_load(value)
    return out


def _verdict_columns(job_dir: Path) -> dict:
    """``<name>_verdict``, ``_p_lower``, ``_tolerance_bound`` and ``_margin`` of each requirement of a job
    (margin: threshold - tolerance bound for a ``max`` requirement, the reverse for ``min``: > 0 is met
    with room)."""
    path = job_dir / "requirements.parquet"
    if not path.exists():
        return {}
    out = {}
    for r in pd.read_parquet(path).itertuples():
        margin = r.threshold - r.tolerance_bound if r.bound == "max" else r.tolerance_bound - r.threshold
        out.update(
            {
                f"{r.name}_verdict": r.verdict,
                f"{r.name}_p_lower": r.p_lower,
                f"{r.name}_tolerance_bound": r.tolerance_bound,
                f"{r.name}_margin": margin,
            }
        )
    return out


def aggregate_sweep(sweep_dir: Path) -> pd.DataFrame:
    """``sweep_summary.parquet``/``.csv``: one row per job of a multirun, its overrides, key statistics and
    the verdict columns of every requirement; ``sweep_report.md`` with a figure per requirement."""
    sweep_dir = Path(sweep_dir)
    jobs = sorted(p for p in sweep_dir.iterdir() if (p / ".hydra" / "overrides.yaml").exists())
    if not jobs:
        raise FileNotFoundError(f"{sweep_dir}: no job directories with .hydra/overrides.yaml")
    rows = []
    for job in jobs:
        if not (job / "summary.parquet").exists():
            aggregate_run(job)
        stats = pd.read_parquet(job / "summary.parquet").set_index("variable")
        row = {"job": job.name, **_overrides(job)}
        for name in KEY_OUTPUTS:
            for col in ("mean", "std", "p99.865"):
                row[f"{name}_{col}"] = stats.loc[name, col]
        row["n"] = int(stats["n"].iloc[0])
        rows.append({**row, **_verdict_columns(job)})
    frame = pd.DataFrame(rows)
    frame.to_parquet(sweep_dir / "sweep_summary.parquet", index=False)
    frame.to_csv(sweep_dir / "sweep_summary.csv", index=False)
    overrides = list(dict.fromkeys(k for job in jobs for k in _overrides(job)))
    write_sweep_report(sweep_dir, frame, overrides, _thresholds(jobs))
    return frame


def _thresholds(jobs) -> dict:
    found = {}
    for job in jobs:
        path = job / "requirements.parquet"
        if path.exists():
            found.update(pd.read_parquet(path, columns=["name", "threshold"]).set_index("name")["threshold"])
    return found

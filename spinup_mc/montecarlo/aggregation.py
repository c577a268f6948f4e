"""Aggregate a run directory: summary, covariance, sensitivity, truth check, analysis, report; sweeps.

Everything comes from the shards' merged statistics (``statistics``), in every retention mode; the
rows are read only for the exact percentiles and tolerance bounds of ``retention.rows=all`` and for
the plots. Every file is verified (page checksums) before anything is written, so a corrupt file
is named and the run directory is left as it was; a run that has just written every part passes its
float columns in memory instead (``retention.HeldColumns``). Re-aggregating a run, or a resumed one,
gives the same files byte for byte.
"""

import json
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds
import yaml

from ..analysis.moments import PERCENTILES, covariance_table, exact_percentiles, sensitivity_table, summary
from ..analysis.requirements import Requirement, order_statistic_index, tolerance_bound, verdict
from ..model.sequence import SINGLE_BURN, outputs_among
from ..propagation.chain import propagate_columns
from ..reporting.dictionary import SUMMARY, unit, write_table
from ..reporting.report import analysis_figures, case_figures, write_report
from ..reporting.sweep import write_sweep_report
from ..settings import Settings, load_settings, memo, solved_nominal
from .analyse import analyse_run
from .chunks import META_PREFIX, parts, run_config_yaml
from .looks import settings_at_stop, stopped
from .retention import COLUMNS_IN_MEMORY, truth_positions
from .shards import manifest, require_complete
from .sky import run_sky
from .statfiles import load_run, read_parquet
from .timings import stage

KEY_OUTPUTS = ("h_angle", "nutation", "hx", "hy", "wx", "wy", "wz")
NOMINAL = "nominal.json"  # the run's solved nominal (``memo``)


_SETTINGS: dict[str, Settings] = {}  # a stored config (its text) -> its settings, loaded once per process


def run_settings(run_dir: Path) -> Settings | None:
    """The settings of the run's stored config; None when it is not a Monte Carlo config. Its nominal as
    the closed form solved it comes from ``nominal.json`` when the same config and code wrote it
    (``memo``, ``keep_nominal``), and goes there otherwise."""
    text = run_config_yaml(run_dir)
    cfg = yaml.safe_load(text)
    if not (isinstance(cfg, dict) and "spacecraft" in cfg):
        return None
    if text not in _SETTINGS:
        held = memo.recall(Path(run_dir) / NOMINAL, text)
        _SETTINGS[text] = load_settings(cfg, solved=held)
        if held is None:
            keep_nominal(run_dir, text, _SETTINGS[text])
    return _SETTINGS[text]


def keep_nominal(run_dir: Path, config_yaml: str, settings: Settings) -> None:
    """``nominal.json``: the run's nominal as ``settings`` solved it, keyed by the config its parts store
    (``config_yaml``: ``run_settings`` recalls it by that), unless its cases come from a file, whose
    columns shape the plan."""
    if settings.run.cases is None:
        memo.keep(Path(run_dir) / NOMINAL, config_yaml, solved_nominal(settings))


class RunData:
    """A complete run as the aggregation reads it: the merged statistics and the rows its retention
    policy kept, every file verified on opening (``statfiles.CorruptFileError`` names a bad one), but
    the blocks' moments, verified by the fold that reads them (``moments()``, ``aggregate_run``'s first
    step). ``columns``: the float columns of every row when the caller holds them (``retention.HeldColumns``);
    the parts are then not read for them."""

    def __init__(self, run_dir: Path, columns: dict[str, np.ndarray] | None = None):
        self.run_dir = Path(run_dir)
        loaded = load_run(self.run_dir)
        if loaded is None:
            raise FileNotFoundError(
                f"{run_dir}: no stats/ (not a spinup_mc run directory, or one written by a spinup_mc "
                "that kept no statistics: run it again)"
            )
        self.stats, self.meta = loaded
        self.mode = self.stats.rows_mode
        self.files = parts(self.run_dir) if self.mode == "all" else []
        self._floats: list[str] = list(columns or ())  # the parts' float columns, in their order
        if columns is not None:  # the run's own, in memory (chunks.run_cases): its parts are not read back
            self._columns = columns
        else:
            self._columns = self._read_from(None, whole=True) if self.files else {}
        self.kept = self.stats.kept_rows()

    def column(self, name: str) -> np.ndarray | None:
        """Every value of ``name`` (rows=all), the sample's (rows=sample), or None (rows=none)."""
        if self.mode == "all":
            if name not in self._columns:
                self._columns = self._read_from(name)
            return self._columns[name]
        if self.mode == "sample" and self.kept is not None:
            return self.kept[name].to_numpy()
        return None

    def _read_from(self, name: str | None, whole: bool = False) -> dict[str, np.ndarray]:
        """``name`` (None: the first) and the float columns after it in the parts, as many as
        ``COLUMNS_IN_MEMORY`` hold: one pass over the parts for a batch of columns (the summary asks for them
        in order), and memory bounded. ``whole``: every column of every part read, so verified, part by part
        (``CorruptFileError`` names a bad one), keeping the first batch: the first pass, which the other
        batches' scans (every part at once, in threads) need not repeat."""
        width = max(1, COLUMNS_IN_MEMORY // (8 * max(self.stats.counts()["accepted"], 1)))
        if not whole:
            fmt = ds.ParquetFileFormat(
                default_fragment_scan_options=ds.ParquetFragmentScanOptions(page_checksum_verification=True)
            )
            batch = self._batch(name, width)
            table = ds.dataset([str(p) for p in self.files], format=fmt).to_table(columns=batch)
            return {n: table.column(n).to_numpy() for n in batch}
        pieces: dict[str, list[np.ndarray]] = {}
        for path in self.files:
            table = read_parquet(path)
            if not self._floats:
                self._floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
            for n in self._batch(name, width):
                pieces.setdefault(n, []).append(table.column(n).to_numpy())
        return {n: np.concatenate(p) for n, p in pieces.items()}

    def _batch(self, name: str | None, width: int) -> list[str]:
        """``name`` and the float columns after it, ``width`` in all (the first ``width`` for None)."""
        start = self._floats.index(name) if name in self._floats else 0
        batch = self._floats[start : start + width]
        return batch if name is None or name in batch else [name, *batch[: width - 1]]

    def percentiles(self, names) -> dict:
        """``{name: (values at PERCENTILES, "exact" or "sketch", relative accuracy)}`` of each of ``names``:
        of a quantile sketch, or of the rows, those of the columns in memory at once one column a core
        (NumPy's partition releases the GIL: 0.6 s of a 10^6 run's 30 columns take 0.3)."""
        if self.mode != "all":
            sketches = self.stats.sketches
            return {n: (sketches[n].percentiles(PERCENTILES), "sketch", sketches[n].accuracy) for n in names}
        out = {}
        with ThreadPoolExecutor(len(os.sched_getaffinity(0)) or 1) as pool:
            for name in names:
                if name not in out:
                    self.column(name)  # its batch read, here: the columns in memory stay within bounds
                    batch = [n for n in names if n not in out and n in self._columns]
                    out.update(zip(batch, pool.map(exact_percentiles, [self._columns[n] for n in batch])))
        return out

    def requirement(self, req: Requirement, n: int) -> dict:
        """The row of ``requirements.parquet``: exact counts; the tolerance bound from the rows, or the
        conservative end of its sketch bin."""
        if self.mode == "all":
            bound = tolerance_bound(self.column(req.variable), req.probability, req.confidence, req.bound)
        else:
            bound = sketch_bound(self.stats.sketches[req.variable], n, req)
        return verdict(req, n, self.stats.violations[req.name], bound)

    def worst(self, n: int, by: str) -> pd.DataFrame:
        """``case_id``, ``chunk`` and ``|by|`` of the ``n`` cases with the largest ``|by|``."""
        return self.stats.worst.largest_abs(by, n)

    def retention(self) -> str:
        """The report's line on what the run kept."""
        accuracy = self.stats.sketches[self.stats.names[0]].accuracy
        kept = 0 if self.kept is None else len(self.kept)
        return {
            "all": "every case as a row (`retention.rows=all`): exact percentiles and tolerance bounds",
            "sample": f"a sample of {kept} cases as rows (`retention.rows=sample`); percentiles and tolerance "
            f"bounds from quantile sketches of every case, within {accuracy:.3g} relative",
            "none": f"no rows (`retention.rows=none`) but {kept} truth-check cases; percentiles and tolerance "
            f"bounds from quantile sketches of every case, within {accuracy:.3g} relative",
        }[self.mode]


def sketch_bound(sketch, n: int, req: Requirement) -> float:
    """The tolerance bound from a sketch: the conservative end of the bin of the order statistic
    ``tolerance_bound`` takes; NaN counts against the bound, as there."""
    k = order_statistic_index(n, req.probability, req.confidence)
    if k is None:
        return float("nan")
    if req.bound == "max":
        return sketch.bound(k - 1, "max")  # NaN sorts last: above every value
    nan = sketch.n_nan
    return float("-inf") if n - k < nan else sketch.bound(n - k - nan, "min")


def _counts(data: RunData) -> dict:
    counts = data.stats.counts()
    config = yaml.safe_load(data.meta[f"{META_PREFIX}config"])
    counts["method"] = config.get("method") if isinstance(config, dict) else None
    if f"{META_PREFIX}cases_file" in data.meta:
        counts["cases_file"] = json.loads(data.meta[f"{META_PREFIX}cases_file"])
    counts["retention"] = data.retention()
    return counts


def truth_check(rows: pd.DataFrame | None, rtol: float, checkpoints: int, sequence=SINGLE_BURN) -> pd.DataFrame | None:
    """Re-propagate ``rows`` (the truth check's cases) with the numerical truth, phase by phase through
    ``sequence``; one row per case, with each output's closed-form, numerical and error columns."""
    if rows is None or len(rows) == 0:
        return None
    rows = rows.sort_values("case_id").reset_index(drop=True)
    cols = {k: rows[k].to_numpy(dtype=np.float64) for k in sequence.inputs}
    truth = propagate_columns(cols, method="numerical", checkpoints=checkpoints, rtol=rtol, sequence=sequence)
    out = {"case_id": rows["case_id"].to_numpy()}
    for name in sequence.outputs:
        out[f"{name}_analytic"] = rows[name].to_numpy()
        out[f"{name}_numerical"] = np.asarray(truth[name])
        out[f"{name}_error"] = out[f"{name}_analytic"] - out[f"{name}_numerical"]
    for suffix in [""] + [f"_at_{phase.name}" for phase in sequence.phases[:-1]]:
        h = [f"{k}{suffix}" for k in ("hx", "hy", "hz")]
        dot = np.sum(rows[h].to_numpy() * np.stack([np.asarray(truth[k]) for k in h], axis=1), axis=1)
        out[f"h_direction_error{suffix}"] = np.arccos(np.clip(dot, -1.0, 1.0))
    return pd.DataFrame(out)


def aggregate_run(
    run_dir: Path, truth: pd.DataFrame | Callable[[], pd.DataFrame] | None = None, data: RunData | None = None
) -> dict:
    """Write summary.parquet/.csv, covariance.parquet, sensitivity.parquet, report.md and the analysis
    outputs of the run's stored config (``analyse``: requirements, linear covariance, budget, Sobol).
    ``truth``: the truth check's table, or the function that computes it, called once the analysis'
    figures are sent (the figure process draws them meanwhile); None keeps truth_check.parquet."""
    run_dir = Path(run_dir)
    require_complete(run_dir)  # a sharded run with parts missing gets no summary
    data = data or RunData(run_dir)  # every file verified before anything is written
    moments = data.stats.moments()
    counts = _counts(data)
    table = summary(moments, data.percentiles(moments.names).__getitem__)
    figures = case_figures(run_dir, data)  # drawn in the figure process while the analysis runs
    outputs = outputs_among(moments.names)
    inputs = [name for name in moments.names if name not in outputs]
    analysis = _analysis(run_dir, table, data, moments.n)  # adds std_linear to the table
    table.insert(1, "unit", [unit(name) for name in table["variable"]])
    write_table(table, run_dir / "summary.parquet", entries=SUMMARY)
    table.to_csv(run_dir / "summary.csv", index=False)
    covariance_table(moments, outputs).to_parquet(run_dir / "covariance.parquet", index=False)
    sensitivity_table(moments, inputs, outputs).to_parquet(run_dir / "sensitivity.parquet", index=False)
    with stage("report"):
        settings = run_settings(run_dir)
        sky = run_sky(settings, data) if settings is not None else None
        figures += analysis_figures(run_dir, data, moments, analysis, sky)
    truth_path = run_dir / "truth_check.parquet"
    if callable(truth):
        with stage("truth_check"):
            truth = truth()
    if truth is not None:
        truth.to_parquet(truth_path, index=False)
    elif truth_path.exists():
        truth = pd.read_parquet(truth_path)
    with stage("report"):
        write_report(run_dir, table, counts, truth, data, moments, analysis, sky, figures)
    return {"summary": table, "counts": counts, "analysis": analysis}


def _analysis(run_dir: Path, table: pd.DataFrame, data: RunData, n: int):
    settings = run_settings(run_dir)
    if settings is None:
        return None
    return analyse_run(run_dir, settings, table, lambda req: data.requirement(req, n))


def finish_run(run_dir: Path, columns: dict[str, np.ndarray] | None = None) -> dict:
    """Check completeness, run the truth check if the run has none yet, write the aggregate files.
    ``columns``: the float columns of every row, when the caller holds them (``chunks.run_cases``)."""
    run_dir = Path(run_dir)
    with stage("aggregate"):
        require_complete(run_dir)
        data = RunData(run_dir, columns)
        truth = None  # aggregate_run keeps an existing truth_check.parquet
        if manifest(run_dir) is not None and not (run_dir / "truth_check.parquet").exists():
            settings = run_settings(run_dir)
            s = settings_at_stop(run_dir, settings.run)  # a decided run: its stopping look's truth cases
            if s.method != "numerical" and data.kept is not None:
                rows = data.kept[data.kept["position"].isin(truth_positions(s))]
                truth = partial(truth_check, rows, s.truth_rtol, s.checkpoints, settings.plan.sequence)
        return aggregate_run(run_dir, truth, data)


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
        stop = stopped(job)
        if stop is not None:  # a decided point: the cases it stopped at, and the look
            row.update(n_cases=stop["n"], look=stop["look"])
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

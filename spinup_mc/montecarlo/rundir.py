"""Reading a run directory back: ``read_run`` and the exact re-creation of chosen cases."""

import json
import re
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq
import yaml

from ..model.columns import INPUTS, OUTPUTS
from ..settings import load_settings
from .chunks import META_PREFIX, case_source, chunk_rows, parts, run_config, run_metadata_of
from .statfiles import load_run
from .statistics import RunStatistics

_PART = re.compile(r"part-(\d+)\.parquet$")


class Run(NamedTuple):
    cases: "ds.Dataset | pd.DataFrame"  # the rows the run kept (see ``retention``), one per case
    summary: pd.DataFrame
    config: dict  # the resolved config the run was made with
    retention: str = "all"  # all: every case; sample: the sample's; none: only the truth check's cases


def _kept(run_dir) -> tuple[pd.DataFrame | None, str, RunStatistics]:
    loaded = load_run(run_dir)
    if loaded is None:
        raise FileNotFoundError(f"{run_dir}: no stats/ (not a spinup_mc run directory)")
    stats = loaded[0]
    return stats.kept_rows(), stats.rows_mode, stats


def read_run(run_dir, as_pandas: bool = False) -> Run:
    """The rows a run kept as a pyarrow dataset (``as_pandas``: a DataFrame), its summary and config.
    ``retention.rows=all``: every case; ``sample``: the sample; ``none``: the truth check's cases."""
    kept, mode, _ = _kept(run_dir)
    if mode == "all":
        cases = ds.dataset([str(p) for p in parts(run_dir)], format="parquet")
    else:
        frame = kept.drop(columns=["chunk", "position"]) if kept is not None else pd.DataFrame()
        cases = ds.dataset(pa.Table.from_pandas(frame, preserve_index=False))
    summary_path = Path(run_dir) / "summary.parquet"
    summary = pd.read_parquet(summary_path) if summary_path.exists() else pd.DataFrame()
    return Run(cases.to_table().to_pandas() if as_pandas else cases, summary, run_config(run_dir), mode)


def worst_cases(run_dir, n: int, by: str) -> list[int]:
    """The ``n`` case ids with the largest ``|by|``: from the worst cases every run keeps for its
    outputs (``retention.worst`` per side), or, for another column, from every row (rows=all)."""
    _, mode, stats = _kept(run_dir)
    if by in OUTPUTS and n <= stats.worst.n:
        return [int(i) for i in stats.worst.largest_abs(by, n)["case_id"]]
    if mode != "all":
        raise ValueError(
            f"worst={n} by={by}: this run (retention.rows={mode}) kept the {stats.worst.n} largest and smallest "
            f"cases of each of {OUTPUTS} (retention.worst)"
        )
    table = read_run(run_dir).cases.to_table(columns=["case_id", by])
    values = np.abs(table.column(by).to_numpy())
    order = np.argsort(-values, kind="stable")[:n]
    return [int(i) for i in table.column("case_id").to_numpy()[order]]


def _stored_rows(run_dir, case_ids) -> pd.DataFrame:
    """The rows the run kept of ``case_ids`` (with their chunk), indexed by case id."""
    ids = [int(i) for i in case_ids]
    kept, mode, _ = _kept(run_dir)
    frames = []
    if mode == "all":
        for path in parts(run_dir):
            table = pq.read_table(path, filters=[("case_id", "in", ids)])
            if table.num_rows:
                frames.append(table.to_pandas().assign(chunk=int(_PART.search(path.name).group(1))))
    elif kept is not None:
        frames.append(kept[kept["case_id"].isin(ids)].drop(columns="position"))
    if not frames:
        return pd.DataFrame(columns=["case_id", "chunk"]).set_index("case_id")
    return pd.concat(frames, ignore_index=True).set_index("case_id")


def _worst_values(stats: RunStatistics, case_ids) -> pd.DataFrame:
    """``case_id``, ``chunk``, ``output``, ``value`` of the worst-case entries of ``case_ids``."""
    frame = stats.worst.frame()
    return frame[frame["case_id"].isin([int(i) for i in case_ids])].drop_duplicates(["case_id", "output"])


def _same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind == "f":
        return a.shape == b.shape and np.array_equal(a.view(np.int64), b.astype(np.float64).view(np.int64))
    return np.array_equal(a, b)


def recreate_cases(run_dir, case_ids) -> pd.DataFrame:
    """The rows of ``case_ids`` recomputed from the run's own metadata (seed and config, or the cases
    file and its sha256), after checking that they give every value the run kept of them bit for bit
    (its rows, or for retention.rows=none the worst-case values)."""
    run_dir = Path(run_dir)
    info = run_metadata_of(run_dir)
    config = yaml.safe_load(info[f"{META_PREFIX}config"])
    if f"{META_PREFIX}cases_file" in info:  # the resolved path, whatever the cwd of the run was
        config["uncertainty"]["path"] = json.loads(info[f"{META_PREFIX}cases_file"])["path"]
    settings = load_settings(config)
    plan, s = settings.plan, settings.run
    sha = info.get(f"{META_PREFIX}cases_sha256")
    if sha is not None and s.cases.sha256 != sha:
        raise ValueError(
            f"{s.cases.path}: changed since the run (sha256 {s.cases.sha256}, the run used {sha}); "
            "its cases cannot be re-created"
        )
    s = replace(s, max_truth_fraction=1.0)  # the run passed its stop rule already
    stored = _stored_rows(run_dir, case_ids)
    worst = _worst_values(_kept(run_dir)[2], case_ids)
    known = set(stored.index) | set(worst["case_id"])
    missing = sorted(set(int(i) for i in case_ids) - known)
    if missing:
        raise ValueError(
            f"case_ids: {missing} are not in {run_dir} (rejected, outside 0..n_samples-1, or not kept by its "
            "retention policy)"
        )
    chunks = {**dict(zip(worst["case_id"], worst["chunk"])), **stored["chunk"].to_dict()}
    source = case_source(plan, s)
    out = {}
    for chunk in sorted(set(int(c) for c in chunks.values())):
        # every case takes its own layout, so the chunk's cases alone reproduce it
        frame = pd.DataFrame(chunk_rows(source, plan, s, chunk)[0]).set_index("case_id")
        for case_id in [i for i, c in chunks.items() if c == chunk]:
            expected = list(stored.drop(columns="chunk").loc[case_id].items()) if case_id in stored.index else []
            expected += list(worst[worst["case_id"] == case_id].set_index("output")["value"].items())
            for name, value in expected:
                if not _same_bits(frame.loc[case_id, name], value):
                    raise RuntimeError(
                        f"case {case_id}: {name} recomputed as {frame.loc[case_id, name]!r}, "
                        f"stored {value!r}: not reproduced bit for bit"
                    )
            out[case_id] = frame.loc[case_id]
    rows = pd.DataFrame([out[int(i)] for i in case_ids])
    rows.index = pd.Index([int(i) for i in case_ids], name="case_id")
    if len(stored):
        rows = rows[[c for c in stored.columns if c != "chunk"]].astype(stored.drop(columns="chunk").dtypes)
    return rows


def case_inputs(row: pd.Series, inputs=INPUTS) -> dict[str, float]:
    """The kernel inputs of one row (``inputs``: the plan's, ``plan.inputs``)."""
    return {k: float(row[k]) for k in inputs}

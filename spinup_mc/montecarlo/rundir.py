"""Reading a run directory back: ``read_run`` and the exact re-creation of chosen cases."""

import json
import re
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd
import pyarrow.dataset as ds
import pyarrow.parquet as pq
import yaml

from ..model.columns import INPUTS
from ..settings import load_settings
from .chunks import META_PREFIX, _chunk_frame, case_source, part_info, parts, run_config

_PART = re.compile(r"part-(\d+)\.parquet$")


class Run(NamedTuple):
    cases: "ds.Dataset | pd.DataFrame"  # one row per case (see the README's data dictionary)
    summary: pd.DataFrame
    config: dict  # the resolved config the run was made with


def read_run(run_dir, as_pandas: bool = False) -> Run:
    """The cases of a run as a pyarrow dataset (``as_pandas``: a DataFrame), its summary and config."""
    files = parts(run_dir)
    cases = ds.dataset([str(p) for p in files], format="parquet")
    summary_path = Path(run_dir) / "summary.parquet"
    summary = pd.read_parquet(summary_path) if summary_path.exists() else pd.DataFrame()
    return Run(cases.to_table().to_pandas() if as_pandas else cases, summary, run_config(run_dir))


def worst_cases(run_dir, n: int, by: str) -> list[int]:
    """The ``n`` case ids with the largest ``|by|``."""
    table = read_run(run_dir).cases.to_table(columns=["case_id", by])
    values = np.abs(table.column(by).to_numpy())
    order = np.argsort(-values, kind="stable")[:n]
    return [int(i) for i in table.column("case_id").to_numpy()[order]]


def _stored_rows(files, case_ids) -> pd.DataFrame:
    ids = [int(i) for i in case_ids]
    frames = []
    for path in files:
        table = pq.read_table(path, filters=[("case_id", "in", ids)])
        if table.num_rows:
            frames.append(table.to_pandas().assign(chunk=int(_PART.search(path.name).group(1))))
    if not frames:
        return pd.DataFrame(columns=["case_id", "chunk"]).set_index("case_id")
    return pd.concat(frames, ignore_index=True).set_index("case_id")


def _same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind == "f":
        return a.shape == b.shape and np.array_equal(a.view(np.int64), b.astype(np.float64).view(np.int64))
    return np.array_equal(a, b)


def recreate_cases(run_dir, case_ids) -> pd.DataFrame:
    """The stored rows of ``case_ids``, after checking that recomputing them from the run's own
    metadata (seed and config, or the cases file and its sha256) gives every column bit for bit."""
    run_dir = Path(run_dir)
    files = parts(run_dir)
    info = part_info(files[0])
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
    stored = _stored_rows(files, case_ids)
    missing = sorted(set(int(i) for i in case_ids) - set(stored.index))
    if missing:
        raise ValueError(f"case_ids: {missing} are not in {run_dir} (rejected, or outside 0..n_samples-1)")
    source = case_source(plan, s)
    for chunk, group in stored.groupby("chunk"):
        # every case takes its own layout, so the chunk's cases alone reproduce it
        frame = _chunk_frame(source, plan, s, int(chunk))[0].set_index("case_id")
        for case_id, row in group.iterrows():
            for name in frame.columns:
                if not _same_bits(frame.loc[case_id, name], row[name]):
                    raise RuntimeError(
                        f"case {case_id}: {name} recomputed as {frame.loc[case_id, name]!r}, "
                        f"stored {row[name]!r}: not reproduced bit for bit"
                    )
    return stored.loc[[int(i) for i in case_ids]].drop(columns="chunk")


def case_inputs(row: pd.Series) -> dict[str, float]:
    return {k: float(row[k]) for k in INPUTS}

"""Cases from a file (Parquet or CSV): one row per case, read in chunks, validated before any work.

Columns: any of the plan's inputs (``INPUTS``, or for a torque model of misalignment or thrusters its
physical inputs, ``Mt, theta`` or ``thrust_<name>, tilt_<name>, azimuth_<name>, cg_x, cg_y, cg_z``,
instead of the torques they give) and an optional integer ``case_id`` (default: the row number, from
0, header not counted). A column left out takes the nominal value; with ``cutoff: spin_rate`` and no
``t_f`` column, each row's burn ends at ``wz_final``. ``CaseFile.tables`` yields rows
``[c * size, (c + 1) * size)`` as chunk ``c``, so chunking and resume work as for sampled cases.
"""

import hashlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from ..model.columns import INPUTS
from ..model.validation import physics_violations
from .sampling import Plan, derived_inputs, kernel_inputs, physical_inputs

CASE_ID = "case_id"
FORMATS = {".parquet": "parquet", ".pq": "parquet", ".csv": "csv"}
_SCAN_ROWS = 65536


@dataclass(frozen=True)
class CaseFile:
    """A validated file of cases (see ``open_cases``)."""

    path: str
    sha256: str
    n_rows: int
    columns: tuple[str, ...]  # input columns present in the file
    filled: tuple[tuple[str, float], ...]  # input columns taken from the nominal, and their values
    wz_final: float | None = None  # t_f per row from the spin rate (cutoff: spin_rate, no t_f column)
    plan: Plan | None = None  # its torque model maps the physical columns to the torques

    def tables(self, size: int) -> Iterator[tuple[int, pa.Table]]:
        """``(first row, table)`` of the chunks of ``size`` rows, in order."""
        return _tables(self.path, size)

    def inputs(self, table: pa.Table, first: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """``(case_ids, input columns)`` of the rows of ``table`` (the first is row ``first``)."""
        n = table.num_rows
        cols = {name: _floats(table, name, first, self.path) for name in self.columns}
        cols.update({name: np.full(n, value) for name, value in self.filled})
        plan = self.plan
        if plan is not None:
            cols.update(kernel_inputs(cols, plan.torque_model, self.wz_final, plan.thrusters, plan.phases))
        elif self.wz_final is not None:
            cols["t_f"] = (self.wz_final - cols["wz0"]) * cols["Iz"] / cols["Mz"]
        ids = _ids(table, first, self.path) if CASE_ID in table.column_names else np.arange(first, first + n)
        names = plan.inputs + physical_inputs(plan) if plan is not None else INPUTS
        return ids, {k: np.asarray(cols[k], dtype=np.float64) for k in names}


def sha256(path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _format(path: str) -> str:
    fmt = FORMATS.get(Path(path).suffix.lower())
    if fmt is None:
        raise ValueError(f"uncertainty.path: {path}: must end in {tuple(FORMATS)} (Parquet or CSV)")
    return fmt


def column_names(path) -> list[str]:
    """The columns of a case file (none for a path that is not a file: ``open_cases`` says so)."""
    path = str(Path(path).resolve())
    return _names(path) if Path(path).is_file() else []


def _names(path: str) -> list[str]:
    if _format(path) == "parquet":
        return pq.read_schema(path).names
    return pacsv.open_csv(path).schema.names


def _batches(path: str, batch_rows: int):
    if _format(path) == "parquet":
        yield from pq.ParquetFile(path).iter_batches(batch_size=batch_rows)
        return
    # every column as text: a bad value is then found and named here, by row, not by the CSV parser
    text = pacsv.ConvertOptions(column_types={name: pa.string() for name in _names(path)})
    yield from pacsv.open_csv(path, convert_options=text, read_options=pacsv.ReadOptions(block_size=1 << 22))


def _tables(path: str, size: int):
    """``(first row, table)`` of exactly ``size`` rows each (the last may be shorter)."""
    pending, held, first = [], 0, 0
    for batch in _batches(path, size):
        pending.append(batch)
        held += batch.num_rows
        while held >= size:
            table = pa.Table.from_batches(pending).combine_chunks()
            yield first, table.slice(0, size)
            rest = table.slice(size)
            pending, held, first = rest.to_batches(), rest.num_rows, first + size
    if held:
        yield first, pa.Table.from_batches(pending)


def _row_error(path, row, name, rule, value):
    return ValueError(f"{path}: row {row}, column {name}: {rule} (value {value!r})")


def _floats(table: pa.Table, name: str, first: int, path: str) -> np.ndarray:
    """A column as float64; a missing or non-numeric value is named by its row."""
    column = table.column(name)
    if column.null_count:
        row = int(np.flatnonzero(column.is_null().to_numpy(zero_copy_only=False))[0])
        raise _row_error(path, first + row, name, "missing value", None)
    try:
        return pc.cast(column, pa.float64()).to_numpy()
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        values = column.to_pandas()
        parsed = pd.to_numeric(values, errors="coerce")
        row = int(np.flatnonzero(parsed.isna().to_numpy())[0]) if parsed.isna().any() else 0
        raise _row_error(path, first + row, name, "must be a number", values.iloc[row]) from None


def _ids(table: pa.Table, first: int, path: str) -> np.ndarray:
    values = _floats(table, CASE_ID, first, path)
    bad = ~((values >= 0) & (values == np.floor(values)) & (values < 2**63))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise _row_error(path, first + row, CASE_ID, "must be a non-negative integer", values[row])
    return values.astype(np.int64)


def _check_rows(cols: dict, first: int, path: str, sequence) -> None:
    for rule, (field, bad) in physics_violations(cols, sequence).items():
        if np.any(bad):
            row = int(np.flatnonzero(bad)[0])
            raise _row_error(path, first + row, field, rule.partition(": ")[2], float(cols[field][row]))


def _check_unique(ids: np.ndarray, path: str) -> None:
    order = np.argsort(ids, kind="stable")
    same = np.flatnonzero(ids[order][1:] == ids[order][:-1])
    if len(same):
        a, b = sorted(order[same[0] : same[0] + 2])
        raise _row_error(path, int(b), CASE_ID, f"duplicate id (also in row {a})", int(ids[b]))


def open_cases(path, plan: Plan, wz_final: float | None = None) -> CaseFile:
    """Check the file in one streaming pass (columns, values, the model's rules, unique ids) and
    return it as a ``CaseFile`` of ``plan``'s inputs (its nominals fill the columns left out); every
    error names the row, the column and the rule."""
    path = str(Path(path).resolve())
    if not Path(path).is_file():
        raise ValueError(f"uncertainty.path: {path}: no such file")
    names = _names(path)
    derived = derived_inputs(plan)
    allowed = [n for n in plan.inputs + physical_inputs(plan) if n not in derived]
    unknown = [n for n in names if n not in allowed + [CASE_ID]]
    if unknown:
        rule = f"derived from {physical_inputs(plan)}" if unknown[0] in derived else "unknown column"
        raise ValueError(f"{path}: column {unknown[0]}: {rule}; allowed: {allowed + [CASE_ID]}")
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: columns {names}: a column name appears twice")
    present = tuple(n for n in allowed if n in names)
    per_row_tf = wz_final if "t_f" not in present else None
    nominal = plan.nominal_dict
    filled = tuple((n, float(nominal[n])) for n in allowed if n not in present and not (n == "t_f" and per_row_tf))
    case_file = CaseFile(path, "", 0, present, filled, per_row_tf, plan)
    ids, n = [], 0
    for first, table in _tables(path, _SCAN_ROWS):
        chunk_ids, cols = case_file.inputs(table, first)
        _check_rows(cols, first, path, plan.sequence)
        ids.append(chunk_ids)
        n += table.num_rows
    if n == 0:
        raise ValueError(f"{path}: holds no cases (one row per case)")
    _check_unique(np.concatenate(ids), path)
    return CaseFile(path, sha256(path), n, present, filled, per_row_tf, plan)

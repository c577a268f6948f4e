"""The retention policy: which cases keep their rows (``retention.rows``: all, sample, none).

The sample and the truth check's cases are chosen from the seed alone, as positions (case ids, or
rows of a cases file) in ``[0, n_samples)``, before the run: the same cases whatever the chunk
size, the shards or a resume. The truth check's cases are drawn from the sample, so a ``sample``
run keeps them in its rows; a case rejected by the model's rules keeps no row. ``HeldColumns``: a
``rows=all`` run's float columns kept in memory for its own aggregation, as many as it would read back.
"""

import numpy as np

from ..settings import RunSettings

COLUMNS_IN_MEMORY = 256 * 2**20  # bytes: the float columns of rows=all that the aggregation holds at once
_SAMPLE_STREAM = 0x73616D70  # "samp": its own stream, independent of the case draws
_TRUTH_STREAM = 0x7275


def sample_positions(s: RunSettings) -> np.ndarray:
    """The sorted positions of the sample (``retention.sample_size`` of them, at most ``n_samples``)."""
    size = min(s.retention.sample_size, s.n_samples)
    rng = np.random.default_rng([s.seed, _SAMPLE_STREAM])
    return np.sort(rng.choice(s.n_samples, size=size, replace=False)).astype(np.int64)


def truth_positions(s: RunSettings) -> np.ndarray:
    """The sorted positions of the truth check's cases: ``truth_check.n_cases`` of the sample (of
    every case when the sample is empty)."""
    if s.truth_cases == 0 or s.method == "numerical":
        return np.zeros(0, np.int64)
    pool = sample_positions(s)
    rng = np.random.default_rng([s.seed, _TRUTH_STREAM])
    if len(pool) == 0:
        return np.sort(rng.choice(s.n_samples, size=min(s.truth_cases, s.n_samples), replace=False)).astype(np.int64)
    return np.sort(rng.choice(pool, size=min(s.truth_cases, len(pool)), replace=False))


def kept_positions(s: RunSettings) -> np.ndarray:
    """The positions whose rows the statistics keep: the sample (``rows=sample``), else the truth cases.
    A ``decided`` run keeps those of a fixed run of every look's cases (it stops at one of them)."""
    if s.stopping.rule == "decided":
        return np.unique(np.concatenate([kept_positions(s.at(n)) for n in s.looks]))
    if s.retention.rows == "sample":
        return np.union1d(sample_positions(s), truth_positions(s))
    return truth_positions(s)


class HeldColumns:
    """The float columns of the rows of every chunk of a run, in chunk order, when they fit in
    ``COLUMNS_IN_MEMORY``: the run's own aggregation takes them instead of reading back the parts it
    has just written (the same values in the same order; ``aggregate.py`` and a resumed run read them).
    Copied into one array of ``n_rows`` (at most: the run's cases) per column: one allocation (which
    NumPy asks the kernel to back with huge pages), so that each chunk's buffers are freed and reused
    as before."""

    def __init__(self, n_rows: int):
        self.n_rows, self.filled = n_rows, 0
        self.names: list[str] | None = None
        self.values: np.ndarray | None = None  # (columns, n_rows)
        self.fits = True

    def add(self, rows: dict[str, np.ndarray]) -> None:
        if not self.fits:
            return
        if self.names is None:
            self.names = [k for k, v in rows.items() if v.dtype.kind == "f"]
            if 8 * len(self.names) * self.n_rows > COLUMNS_IN_MEMORY:
                self.fits = False  # the aggregation reads the parts in batches instead
                return
            self.values = np.empty((len(self.names), self.n_rows))
        n = len(rows["case_id"])
        for row, name in zip(self.values, self.names):
            row[self.filled : self.filled + n] = rows[name]
        self.filled += n

    def columns(self) -> dict[str, np.ndarray] | None:
        """``{name: every row's value}``, or None when they did not fit."""
        if not self.fits or self.names is None:
            return None
        return {name: row[: self.filled] for row, name in zip(self.values, self.names)}

"""The mergeable statistics of a run: what every shard keeps, whatever its retention policy.

``RunStatistics`` is updated chunk by chunk and merged shard by shard. Everything in it merges
exactly (integer counts, min and max, the quantile sketches, the worst cases ordered by value then
case id, rows keyed by case id), except the moments: those are kept per block of ``BLOCK`` case ids
(``[b BLOCK, (b + 1) BLOCK)``, whatever the chunk size) and folded in block order by the
aggregation, so their bits do not depend on how the run was chunked or sharded either. A block that
straddles two chunks keeps its rows (``edges``) until the aggregation completes it; a chunk size
that is a multiple of ``BLOCK`` (the default 16384 is) keeps none.
"""

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..analysis.moments import Moments
from ..analysis.quantiles import QuantileSketch, bins_per_octave
from ..analysis.requirements import Requirement, violations
from ..model.columns import OUTPUTS

BLOCK = 4096


def _block_runs(positions):
    """``(block, lo, hi)`` for each run of ascending ``positions`` in one block (none for no positions)."""
    if len(positions) == 0:
        return []
    b = positions // BLOCK
    cuts = np.flatnonzero(np.diff(b)) + 1
    return [(int(b[lo]), lo, hi) for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, len(b)])]


def _top(values, ids, chunks, n, largest, ascending_ids=False):
    """The ``n`` entries with the largest (smallest) values, ties to the smaller case id; NaN last."""
    v = np.where(np.isnan(values), np.inf, -values if largest else values)
    if ascending_ids and len(v) > n:  # partition first; the ids ascend, so the first ties are the smaller ids
        t = np.partition(v, n - 1)[n - 1]
        below = np.flatnonzero(v < t)
        pick = np.concatenate([below, np.flatnonzero(v == t)[: n - len(below)]])
        values, ids, chunks, v = values[pick], ids[pick], chunks[pick], v[pick]
    order = np.lexsort((ids, v))[:n]
    return values[order], ids[order], chunks[order]


def _reaching(values, last, largest):
    """The positions of ``values`` at or beyond ``last`` in ``_top``'s order (ties kept: the smaller
    case id decides), or None for all of them (``last`` is NaN, or infinite the wrong way). A chunk's
    candidates are a few of its values: one comparison a value, where ``_top`` partitions them all."""
    if np.isnan(last) or (last == -np.inf if largest else last == np.inf):
        return None
    return np.flatnonzero(values >= last if largest else values <= last)  # NaN compares false: it is last


@dataclass
class Worst:
    """Per output and side (``max``, ``min``): the ``n`` extreme values with their case ids and chunks."""

    n: int
    entries: dict = field(default_factory=dict)  # (output, side) -> (values, ids, chunks)

    def update(self, output, side, values, ids, chunks, ascending_ids=False) -> None:
        old = self.entries.get((output, side))
        if old is not None and len(old[0]) == self.n:  # full: only what reaches the n-th can enter
            pick = _reaching(values, old[0][-1], side == "max")
            if pick is not None:
                if not len(pick):
                    return
                values, ids, chunks = values[pick], ids[pick], chunks[pick]
        new = _top(values, ids, chunks, self.n, side == "max", ascending_ids)
        if old is not None:
            new = _top(*(np.concatenate([a, b]) for a, b in zip(old, new)), self.n, side == "max")
        self.entries[(output, side)] = new

    def frame(self) -> pd.DataFrame:
        rows = [
            pd.DataFrame({"output": o, "side": s, "rank": np.arange(len(v)), "case_id": i, "chunk": c, "value": v})
            for (o, s), (v, i, c) in sorted(self.entries.items())
        ]
        cols = ["output", "side", "rank", "case_id", "chunk", "value"]
        return pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(columns=cols)

    def largest_abs(self, output: str, n: int) -> pd.DataFrame:
        """``case_id``, ``chunk`` and ``value`` (|output|) of the ``n`` cases with the largest ``|output|``,
        ties to the smaller id: the same cases as a sort of every row by ``|output|``."""
        empty = (np.zeros(0), np.zeros(0, np.int64), np.zeros(0, np.int64))
        frame = pd.concat(
            [
                pd.DataFrame(dict(zip(("value", "case_id", "chunk"), self.entries.get((output, side), empty))))
                for side in ("max", "min")
            ]
        ).drop_duplicates("case_id")
        frame["value"] = np.abs(frame["value"])
        return frame.sort_values(["value", "case_id"], ascending=[False, True]).head(n).reset_index(drop=True)

    @classmethod
    def from_frame(cls, n, frame: pd.DataFrame) -> "Worst":
        out = cls(n)
        for (o, s), g in frame.groupby(["output", "side"], sort=True):
            out.entries[(o, s)] = (
                g["value"].to_numpy(np.float64),
                g["case_id"].to_numpy(np.int64),
                g["chunk"].to_numpy(np.int64),
            )
        return out


class RunStatistics:
    """Counts, moments per block, sketches, violation counts, worst cases and kept rows of some chunks.

    ``names``: the variables of the moments (the varying inputs and ``OUTPUTS``); ``keep``: the
    cases whose rows are kept here (the sample, or the truth check's cases). A case's position is
    its index in the run (its case id, or its row in a cases file): blocks are blocks of positions."""

    def __init__(self, names, requirements, accuracy: float, worst: int, n_samples: int, keep=(), rows="all"):
        """``keep``: the sorted positions (case ids, or rows of a cases file) whose rows are kept;
        ``rows``: the run's ``retention.rows``."""
        self.names, self.rows_mode = tuple(names), rows
        self.requirements = tuple(Requirement.of(r) for r in requirements)
        self.sketched = tuple(dict.fromkeys(self.names + tuple(r.variable for r in self.requirements)))
        self.n_per_octave = bins_per_octave(accuracy)
        self.n_samples = n_samples
        self.keep = np.asarray(keep, np.int64)
        self.chunks: dict[int, dict] = {}
        self.blocks: dict[int, tuple[int, np.ndarray]] = {}  # block -> (n, Moments.pack()): compact
        self.unsaved: set[int] = set()  # blocks not in a file yet (statfiles writes only those)
        self.filed: set[int] = set()  # blocks held by saved_in's files only, not in memory (``drop_saved``)
        self.saved_in = None  # the generation this shard last saved or resumed from
        self.on_disk: list = []  # block files of a stored run, read as the fold reaches them (``statfiles.BlockFile``)
        self._fold = None  # (moments, n and variances after each block): computed once, for a complete run
        self.edges: list[pd.DataFrame] = []
        self.rows: list[dict] = []  # the kept rows of some chunks, each a mapping of columns
        self.sketches = {name: QuantileSketch(self.n_per_octave) for name in self.sketched}
        self.violations = {r.name: 0 for r in self.requirements}
        self.worst = Worst(worst)

    def update(self, chunk: int, first: int, end: int, rows, positions, counts: dict) -> None:
        """Add chunk ``chunk``: its positions ``[first, end)``, its accepted rows ``rows`` (a mapping
        of column arrays: the kernel's, no DataFrame) at ``positions`` (ascending) and its counts
        (drawn, rejected per rule, truth)."""
        ids = np.asarray(rows["case_id"], np.int64)
        positions = np.asarray(positions, np.int64)
        self._fold = None  # the moments change
        self.chunks[chunk] = {**counts, "accepted": len(ids), "valid": int(np.sum(rows["valid"]))}
        columns = {name: np.asarray(rows[name], np.float64) for name in self.sketched}
        x = np.stack([columns[name] for name in self.names], axis=1)
        self._blocks(x, positions, first, end)
        for name, sketch in self.sketches.items():
            sketch.add(columns[name])
        for r in self.requirements:
            self.violations[r.name] += violations(columns[r.variable], r)
        chunk_of = np.full(len(ids), chunk, np.int64)
        ascending = bool(np.all(np.diff(ids) > 0))
        if self.worst.n:
            for name in OUTPUTS:
                for side in ("max", "min"):
                    self.worst.update(name, side, columns[name], ids, chunk_of, ascending)
        kept = np.isin(positions, self.keep, assume_unique=True)
        if kept.any():  # a few rows: the sample, the truth check's cases (columns: a DataFrame costs 5 ms)
            picked = {name: np.asarray(v)[kept] for name, v in rows.items()}
            self.rows.append(picked | {"chunk": chunk_of[kept], "position": positions[kept]})

    def _blocks(self, x, positions, first, end):
        for block, lo, hi in _block_runs(positions):
            start, stop = block * BLOCK, min((block + 1) * BLOCK, self.n_samples)
            if start >= first and stop <= end:
                self.blocks[block] = (hi - lo, Moments.of(self.names, x[lo:hi]).pack())
                self.unsaved.add(block)
            else:  # completed by the aggregation from the rows of every chunk it straddles
                self.edges.append(pd.DataFrame(x[lo:hi], columns=list(self.names)).assign(position=positions[lo:hi]))

    def drop_saved(self) -> None:
        """Forget the moments of the blocks a file holds (after a save): a shard's memory then holds the
        blocks since its last save, not 2.4 kB for every 4096 cases of the run (0.6 GB at 10^9). Only a
        save needs them again, and it links their files (``statfiles``); the aggregation reads the files."""
        self.filed |= set(self.blocks) - self.unsaved
        self.blocks = {b: v for b, v in self.blocks.items() if b in self.unsaved}

    def merge(self, other: "RunStatistics") -> None:
        """Add the chunks of ``other`` (another shard's, or the same shard's from before a resume)."""
        self.chunks.update(other.chunks)
        self.blocks.update(other.blocks)
        self.on_disk += other.on_disk
        self.edges += other.edges
        self.rows += other.rows
        for name, sketch in self.sketches.items():
            sketch.merge(other.sketches[name])
        for name in self.violations:
            self.violations[name] += other.violations[name]
        for (output, side), entries in other.worst.entries.items():
            self.worst.update(output, side, *entries)

    def _all_blocks(self):
        """Every block's moments in block order, one at a time; the straddling blocks completed from their
        rows, and those of ``on_disk`` read file by file as the fold reaches them (each file's moments in
        memory from its first block to its last: a stored run of 10^8 Galileo cases holds 57 MB of them)."""
        completed = {}
        edges = self.edge_rows()
        if len(edges):
            x = edges[list(self.names)].to_numpy(np.float64)
            for block, lo, hi in _block_runs(edges["position"].to_numpy()):
                completed[block] = Moments.of(self.names, x[lo:hi])
        stored = {block: held for held in self.on_disk for block in held.blocks}
        for block in sorted(set(self.blocks) | set(completed) | set(stored)):
            if block in completed:
                yield completed[block]
            elif block in self.blocks:
                yield Moments.unpack(self.names, *self.blocks[block])
            else:
                yield Moments.unpack(self.names, *stored[block].take(block))

    def moments(self) -> Moments:
        """The run's moments: every block's, folded in block order (once; ``cumulative`` reads the same fold)."""
        if self.filed:
            raise RuntimeError("these statistics dropped the blocks they saved: load their generation instead")
        if self._fold is None:
            total, ns, variances = Moments(self.names), [], []
            for m in self._all_blocks():
                total.merge(m)
                ns.append(total.n)
                variances.append(np.diag(total.comoment) / max(total.n - 1, 1))
            self._fold = total, np.array(ns), np.array(variances).reshape(len(ns), len(self.names))
        return self._fold[0]

    def cumulative(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """``(n, std)`` of ``name`` after each block, in case-id order (the convergence plot)."""
        self.moments()
        _, ns, variances = self._fold
        return ns, np.sqrt(variances[:, self.names.index(name)])

    def edge_rows(self) -> pd.DataFrame:
        if not self.edges:
            return pd.DataFrame({name: np.zeros(0) for name in self.names}).assign(position=np.zeros(0, np.int64))
        return pd.concat(self.edges, ignore_index=True).sort_values("position", kind="stable", ignore_index=True)

    def keep_rows(self, frame: pd.DataFrame) -> None:
        """The kept rows as ``frame`` (a stored shard's, a cut of them), instead of any before."""
        self.rows = [{name: v.to_numpy() for name, v in frame.items()}]

    def kept_rows(self) -> pd.DataFrame | None:
        if not self.rows:
            return None
        frame = pd.DataFrame({name: np.concatenate([r[name] for r in self.rows]) for name in self.rows[0]})
        return frame.sort_values("case_id", kind="stable").reset_index(drop=True)

    def counts(self) -> dict:
        """Drawn, accepted, valid, truth, rejected per rule: the sums over the chunks."""
        out = {"drawn": 0, "accepted": 0, "valid": 0, "truth": 0, "rejected": {}}
        for chunk in sorted(self.chunks):
            c = self.chunks[chunk]
            for key in ("drawn", "accepted", "valid", "truth"):
                out[key] += c.get(key, 0)
            for rule, n in sorted(c["rejected"].items()):
                out["rejected"][rule] = out["rejected"].get(rule, 0) + n
        return out

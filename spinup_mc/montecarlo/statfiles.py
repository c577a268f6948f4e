"""A shard's statistics on disk, and the checksummed Parquet every file of a run is written as.

Shard ``i`` of ``k`` keeps its ``statistics.RunStatistics`` in ``stats/shard-IIIII-of-KKKKK.gNNNNNN/``:
each save writes a new generation to a hidden directory, renames it into place (atomic) and then
removes the older ones, so a killed job leaves its last complete generation and a resume starts from
it. Every file carries Parquet page checksums and is read with verification: a flipped byte is
``CorruptFileError``, which names the file.
"""

import json
import re
import shutil
import uuid
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ..analysis.moments import Moments
from ..analysis.quantiles import QuantileSketch
from .statistics import BLOCK, RunStatistics, Worst

STATS = "stats"
_GENERATION = re.compile(r"^(shard-\d{5}-of-\d{5})\.g(\d{6})$")
_INFO = b"spinup_mc.statistics"


class CorruptFileError(ValueError):
    """A file of the run fails its page checksums or cannot be read."""


def write_parquet(table: pa.Table, path: Path) -> None:
    pq.write_table(table, path, write_page_checksum=True)


def read_parquet(path: Path, columns=None) -> pa.Table:
    """The table at ``path``, its pages verified; ``CorruptFileError`` naming the file if they fail."""
    try:
        return pq.read_table(path, columns=columns, page_checksum_verification=True)
    except (OSError, pa.ArrowException) as error:
        raise CorruptFileError(f"{path}: corrupt ({error}); remove it and run the job again to recompute it") from error


def shard_name(index: int, count: int) -> str:
    return f"shard-{index:05d}-of-{count:05d}"


def generations(run_dir: Path) -> dict[str, list[Path]]:
    """``{shard name: its generation directories, newest first}``."""
    found = {}
    for path in sorted((Path(run_dir) / STATS).glob("shard-*")):
        match = _GENERATION.match(path.name)
        if match and path.is_dir():
            found.setdefault(match.group(1), []).append((int(match.group(2)), path))
    return {name: [p for _, p in sorted(gens, reverse=True)] for name, gens in found.items()}


def _table(frame: pd.DataFrame) -> pa.Table:
    return pa.Table.from_pandas(frame, preserve_index=False)


def _blocks_table(stats: RunStatistics) -> pa.Table:
    k = len(stats.names)
    upper = np.triu_indices(k)
    blocks = sorted(stats.blocks)
    rows = [stats.blocks[b] for b in blocks]

    def lists(arrays, width):
        flat = np.concatenate(arrays) if arrays else np.zeros(0)
        return pa.FixedSizeListArray.from_arrays(pa.array(flat, pa.float64()), width)

    return pa.table(
        {
            "block": pa.array(blocks, pa.int64()),
            "n": pa.array([m.n for m in rows], pa.int64()),
            "mean": lists([m.mean for m in rows], k),
            "comoment": lists([m.comoment[upper] for m in rows], len(upper[0])),
            "low": lists([m.low for m in rows], k),
            "high": lists([m.high for m in rows], k),
        }
    )


def _blocks(table: pa.Table, names) -> dict[int, Moments]:
    k = len(names)
    upper = np.triu_indices(k)

    def matrix(column, width):
        return table.column(column).combine_chunks().flatten().to_numpy().reshape(-1, width)

    mean, low, high = matrix("mean", k), matrix("low", k), matrix("high", k)
    comoment = matrix("comoment", len(upper[0]))
    out = {}
    for i, (block, n) in enumerate(zip(table.column("block").to_pylist(), table.column("n").to_pylist())):
        m = Moments(tuple(names))
        full = np.zeros((k, k))
        full[upper] = comoment[i]
        full.T[upper] = comoment[i]
        m.n, m.mean, m.comoment, m.low, m.high = n, mean[i].copy(), full, low[i].copy(), high[i].copy()
        out[block] = m
    return out


def _sketch_frame(stats: RunStatistics) -> pd.DataFrame:
    frames = []
    for name in stats.sketched:
        k, c = stats.sketches[name].counts()
        frames.append(pd.DataFrame({"variable": name, "key": k, "count": c}))
    return pd.concat(frames, ignore_index=True)


def _info(stats: RunStatistics) -> dict:
    reqs = [{"name": r.name, "variable": r.variable, r.bound: r.threshold, "probability": r.probability,
             "confidence": r.confidence} for r in stats.requirements]  # fmt: skip
    return {
        "names": list(stats.names),
        "requirements": reqs,
        "n_per_octave": stats.n_per_octave,
        "worst": stats.worst.n,
        "n_samples": stats.n_samples,
        "block": BLOCK,
        "rows": stats.rows_mode,
    }


def save(run_dir: Path, name: str, stats: RunStatistics, meta: dict[str, str]) -> Path:
    """Write a new generation of shard ``name``'s statistics; remove the older ones."""
    root = Path(run_dir) / STATS
    root.mkdir(parents=True, exist_ok=True)
    tmp = root / f".{name}.{uuid.uuid4().hex}.tmp"
    tmp.mkdir()
    try:
        chunks = pd.DataFrame(
            [
                {
                    "chunk": c,
                    **{k: v for k, v in d.items() if k != "rejected"},
                    "rejected": json.dumps(d["rejected"], sort_keys=True),
                }
                for c, d in sorted(stats.chunks.items())
            ],  # fmt: skip
            columns=["chunk", "drawn", "truth", "accepted", "valid", "rejected"],
        )
        table = _table(chunks)
        info = {**meta, _INFO.decode(): json.dumps(_info(stats), sort_keys=True)}
        write_parquet(table.replace_schema_metadata({**(table.schema.metadata or {}), **info}), tmp / "chunks.parquet")
        write_parquet(_blocks_table(stats), tmp / "blocks.parquet")
        write_parquet(_table(stats.edge_rows()), tmp / "edges.parquet")
        rows = stats.kept_rows()
        if rows is not None:
            write_parquet(_table(rows), tmp / "rows.parquet")
        write_parquet(_table(_sketch_frame(stats)), tmp / "sketches.parquet")
        write_parquet(_table(stats.worst.frame()), tmp / "worst.parquet")
        names, counts = list(stats.violations), list(stats.violations.values())
        violations = pd.DataFrame(
            {"requirement": pd.Series(names, dtype=str), "n_violations": pd.Series(counts, dtype="int64")}
        )
        write_parquet(_table(violations), tmp / "violations.parquet")
        held = generations(run_dir).get(name, [])
        gen = int(_GENERATION.match(held[0].name).group(2)) + 1 if held else 0
        while True:
            target = root / f"{name}.g{gen:06d}"
            try:
                tmp.rename(target)  # atomic; a duplicate job that took this generation first: take the next
                break
            except OSError:
                gen += 1
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    for old in generations(run_dir).get(name, [])[1:]:
        if old != target:
            shutil.rmtree(old, ignore_errors=True)
    return target


def metadata(path: Path) -> dict[str, str]:
    """The key-value metadata of a generation (the run's config, seed, versions)."""
    try:
        meta = pq.read_schema(Path(path) / "chunks.parquet").metadata or {}
    except (OSError, pa.ArrowException) as error:
        raise CorruptFileError(f"{path}: corrupt ({error})") from error
    return {k.decode(): v.decode() for k, v in meta.items()}


def load(path: Path) -> RunStatistics:
    """A generation's statistics, every file verified (``CorruptFileError`` names the one that fails)."""
    path = Path(path)
    chunks = read_parquet(path / "chunks.parquet")
    info = json.loads(chunks.schema.metadata[_INFO])
    accuracy = 1.0 / (2 * info["n_per_octave"] + 1)
    stats = RunStatistics(
        info["names"], info["requirements"], accuracy, info["worst"], info["n_samples"], rows=info["rows"]
    )
    for row in chunks.to_pylist():
        row["rejected"] = json.loads(row["rejected"])
        stats.chunks[row.pop("chunk")] = row
    stats.blocks = _blocks(read_parquet(path / "blocks.parquet"), stats.names)
    edges = read_parquet(path / "edges.parquet").to_pandas()
    stats.edges = [edges] if len(edges) else []
    if (path / "rows.parquet").exists():
        stats.rows = [read_parquet(path / "rows.parquet").to_pandas()]
    sketches = read_parquet(path / "sketches.parquet").to_pandas()
    for name, group in sketches.groupby("variable", sort=False):
        stats.sketches[name] = QuantileSketch.from_counts(stats.n_per_octave, group["key"], group["count"])
    stats.worst = Worst.from_frame(info["worst"], read_parquet(path / "worst.parquet").to_pandas())
    violations = read_parquet(path / "violations.parquet").to_pandas()
    stats.violations = dict(zip(violations["requirement"], violations["n_violations"].astype(int)))
    return stats


def info(path: Path) -> dict:
    """What a generation says of itself: its variables, requirements, accuracy, retention, chunks."""
    table = read_parquet(Path(path) / "chunks.parquet", columns=["chunk"])
    return {**json.loads(table.schema.metadata[_INFO]), "chunks": table.column("chunk").to_pylist()}


def load_run(run_dir: Path) -> tuple[RunStatistics, dict[str, str]] | None:
    """Every shard's newest generation merged, and the run's metadata; None without ``stats/``."""
    gens = generations(run_dir)
    if not gens:
        return None
    total, meta = None, None
    for name in sorted(gens):
        stats = load(gens[name][0])
        meta = meta or metadata(gens[name][0])
        if total is None:
            total = stats
        else:
            total.merge(stats)
    return total, meta

"""A shard's statistics on disk, and the checksummed Parquet every file of a run is written as.

Shard ``i`` of ``k`` keeps its ``statistics.RunStatistics`` in ``stats/shard-IIIII-of-KKKKK.gNNNNNN/``:
each save writes a new generation to a hidden directory, renames it into place (atomic) and then
removes the older ones, so a killed job leaves its last complete generation and a resume starts from
it. Every file carries Parquet page checksums and is read with verification: a flipped byte is
``CorruptFileError``, which names the file.
"""

import json
import os
import re
import shutil
import uuid
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ..analysis.quantiles import QuantileSketch
from ..reporting.dictionary import CODEC
from .statistics import BLOCK, RunStatistics, Worst

STATS = "stats"
_GENERATION = re.compile(r"^(shard-\d{5}-of-\d{5})\.g(\d{6})$")
_INFO = b"spinup_mc.statistics"


class CorruptFileError(ValueError):
    """A file of the run fails its page checksums or cannot be read."""


def write_parquet(table: pa.Table, path: Path) -> None:
    pq.write_table(table, path, write_page_checksum=True, compression=CODEC)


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


def _blocks_table(stats: RunStatistics, blocks) -> pa.Table:
    """``block``, ``n`` and ``moments`` (``Moments.pack``: mean, co-moments' upper triangle, min, max)."""
    k = len(stats.names)
    width = 3 * k + k * (k + 1) // 2
    blocks = sorted(blocks)
    flat = np.concatenate([stats.blocks[b][1] for b in blocks]) if blocks else np.zeros(0)
    return pa.table(
        {
            "block": pa.array(blocks, pa.int64()),
            "n": pa.array([stats.blocks[b][0] for b in blocks], pa.int64()),
            "moments": pa.FixedSizeListArray.from_arrays(pa.array(flat, pa.float64()), width),
        }
    )


def _blocks(table: pa.Table, names) -> dict[int, tuple[int, np.ndarray]]:
    k = len(names)
    packed = table.column("moments").combine_chunks().flatten().to_numpy().reshape(-1, 3 * k + k * (k + 1) // 2)
    return {
        b: (n, packed[i])
        for i, (b, n) in enumerate(zip(table.column("block").to_pylist(), table.column("n").to_pylist()))
    }


class BlockFile:
    """The blocks of one block file, their moments read at the first ``take`` and released at the last
    (``RunStatistics.on_disk``: a stored run's fold, in block order, holds a file's moments at a time)."""

    def __init__(self, path: Path, names):
        self.path, self.names = Path(path), names
        self.blocks = read_parquet(self.path, columns=["block"]).column("block").to_pylist()
        self._held, self._left = None, len(self.blocks)

    def take(self, block: int) -> tuple[int, np.ndarray]:
        """``(n, Moments.pack())`` of ``block``; each block once."""
        if self._held is None:
            self._held = _blocks(read_parquet(self.path), self.names)
        held = self._held[block]
        self._left -= 1
        if not self._left:
            self._held = None
        return held


def _link_blocks(stats: RunStatistics, tmp: Path) -> set[int]:
    """Hard-link the block files of the generation this shard saved last into ``tmp``; the blocks
    they hold (none when that generation is gone, e.g. removed by a duplicate job of this shard: then
    the blocks dropped from memory are read back from a generation that holds them)."""
    source = stats.saved_in
    files = sorted(Path(source).glob("blocks-*.parquet")) if source is not None and Path(source).is_dir() else []
    try:
        for f in files:
            os.link(f, tmp / f.name)
    except OSError:
        for f in tmp.glob("blocks-*.parquet"):
            f.unlink()
        files = []
    if files:
        return (set(stats.blocks) | stats.filed) - stats.unsaved
    _recover_filed(stats, tmp.parent)
    return set()


def _recover_filed(stats: RunStatistics, root: Path) -> None:
    """The moments of the blocks ``stats`` dropped, back into memory from the shard's generations on disk
    (a duplicate job's hold the same bits: the same cases); an error if one is nowhere, so that no
    generation claims chunks without their moments."""
    if not stats.filed:
        return
    name = _GENERATION.match(Path(stats.saved_in).name).group(1)
    for gen in generations(root.parent).get(name, []):
        for f in sorted(gen.glob("blocks-*.parquet")):
            try:
                found = _blocks(read_parquet(f), stats.names)
            except (CorruptFileError, OSError):  # removed meanwhile, or damaged: another may hold them
                continue
            stats.blocks.update({b: v for b, v in found.items() if b in stats.filed})
            stats.filed -= set(found)
    if stats.filed:
        raise RuntimeError(
            f"{stats.saved_in}: removed by another job of this shard, with the moments of {len(stats.filed)} blocks "
            "no other generation holds; run the job again to resume from the newest generation"
        )
    stats.unsaved |= set(stats.blocks)  # all written again, into the new generation


def _sketch_frame(stats: RunStatistics) -> pd.DataFrame:
    frames = []
    for name in stats.sketched:
        k, c = stats.sketches[name].counts()
        frames.append(pd.DataFrame({"variable": name, "key": k, "count": c}))
    return pd.concat(frames, ignore_index=True)


def _info(stats: RunStatistics) -> dict:
    keys = ("name", "variable", "probability", "confidence")
    reqs = [{**{k: getattr(r, k) for k in keys}, r.bound: r.threshold} for r in stats.requirements]
    return {
        "names": list(stats.names),
        "requirements": reqs,
        "n_per_octave": stats.n_per_octave,
        "worst": stats.worst.n,
        "n_samples": stats.n_samples,
        "block": BLOCK,
        "rows": stats.rows_mode,
    }


def _chunks_table(stats: RunStatistics, meta: dict[str, str]) -> pa.Table:
    rows = [
        {
            **{k: v for k, v in d.items() if k != "rejected"},
            "chunk": c,
            "rejected": json.dumps(d["rejected"], sort_keys=True),
        }
        for c, d in sorted(stats.chunks.items())
    ]
    table = _table(pd.DataFrame(rows, columns=["chunk", "drawn", "truth", "accepted", "valid", "rejected"]))
    info = {**meta, _INFO.decode(): json.dumps(_info(stats), sort_keys=True)}
    return table.replace_schema_metadata({**(table.schema.metadata or {}), **info})


def _tables(stats: RunStatistics, meta: dict[str, str]) -> dict[str, pa.Table]:
    """The files of a generation."""
    violations = pd.DataFrame(
        {
            "requirement": pd.Series(list(stats.violations), dtype=str),
            "n_violations": pd.Series(list(stats.violations.values()), dtype="int64"),
        }
    )
    rows = stats.kept_rows()
    return {
        "chunks.parquet": _chunks_table(stats, meta),
        "edges.parquet": _table(stats.edge_rows()),
        **({"rows.parquet": _table(rows)} if rows is not None else {}),
        "sketches.parquet": _table(_sketch_frame(stats)),
        "worst.parquet": _table(stats.worst.frame()),
        "violations.parquet": _table(violations),
    }


def save(run_dir: Path, name: str, stats: RunStatistics, meta: dict[str, str]) -> Path:
    """Write a new generation of shard ``name``'s statistics; remove the older ones."""
    if stats.on_disk:
        raise RuntimeError("statistics loaded for reading (load(stored=True)) are not saved: load them to resume")
    root = Path(run_dir) / STATS
    root.mkdir(parents=True, exist_ok=True)
    tmp = root / f".{name}.{uuid.uuid4().hex}.tmp"
    tmp.mkdir()
    try:
        for file, table in _tables(stats, meta).items():
            write_parquet(table, tmp / file)
        linked = _link_blocks(stats, tmp)  # a block file is written once, then linked (first: it may read some back)
        new = set(stats.blocks) - linked
        if new:
            write_parquet(_blocks_table(stats, new), tmp / f"blocks-{min(new):09d}.parquet")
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
    stats.unsaved.clear()
    stats.saved_in = target
    stats.drop_saved()
    return target


def metadata(path: Path) -> dict[str, str]:
    """The key-value metadata of a generation (the run's config, seed, versions)."""
    try:
        meta = pq.read_schema(Path(path) / "chunks.parquet").metadata or {}
    except (OSError, pa.ArrowException) as error:
        raise CorruptFileError(f"{path}: corrupt ({error})") from error
    return {k.decode(): v.decode() for k, v in meta.items()}


def load(path: Path, stored: bool = False) -> RunStatistics:
    """A generation's statistics, every file verified (``CorruptFileError`` names the one that fails).
    ``stored``: for reading only (not resuming, not saving): the blocks' moments stay in their files
    (``BlockFile``) until the fold reads them."""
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
    for f in sorted(path.glob("blocks-*.parquet")):
        if stored:
            stats.on_disk.append(BlockFile(f, stats.names))
        else:
            stats.blocks.update(_blocks(read_parquet(f), stats.names))
    stats.saved_in = path
    edges = read_parquet(path / "edges.parquet").to_pandas()
    stats.edges = [edges] if len(edges) else []
    if (path / "rows.parquet").exists():
        stats.keep_rows(read_parquet(path / "rows.parquet").to_pandas())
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
        stats = load(gens[name][0], stored=True)
        meta = meta or metadata(gens[name][0])
        if total is None:
            total = stats
        else:
            total.merge(stats)
    return total, meta

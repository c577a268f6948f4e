"""Shards of one Monte Carlo run: one run directory, its manifest, completeness.

Shard ``i`` of ``k`` (``settings.Shard``) computes the chunks ``c`` with ``c % k == i`` (round robin: every shard gets
the same number of chunks within one, whatever the run's size). A case's draw depends only on
(seed, case id), and chunk ``c`` always holds the same ids, so the parts do not depend on how the
run was split. The run directory holds ``run.json`` (the configuration without ``shard.index``,
the number of chunks and shards, the overrides that rebuild it), claimed by the first job with an
atomic link, so a job of another configuration is refused before it computes anything.
"""

import fcntl
import json
import os
import shlex
import uuid
from pathlib import Path

from .chunks import META_PREFIX, PART_GLOB, part_info
from .looks import stopped
from .statfiles import generations, info, metadata

MANIFEST = "run.json"


class IncompleteRunError(RuntimeError):
    """Some chunks of a sharded run have no complete part yet."""


def manifest(run_dir: Path) -> dict | None:
    path = Path(run_dir) / MANIFEST
    return json.loads(path.read_text()) if path.exists() else None


def claim(run_dir: Path, config_yaml: str, n_chunks: int, count: int, overrides: list[str]) -> dict:
    """Create ``run.json`` or check that the directory holds this configuration."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    held = manifest(run_dir)
    if held is None and _parts_config(run_dir) in (None, config_yaml):
        mine = {"config": config_yaml, "n_chunks": n_chunks, "shard_count": count, "overrides": overrides}
        tmp = run_dir / f".{MANIFEST}.{uuid.uuid4().hex}.tmp"
        tmp.write_text(json.dumps(mine, indent=1))
        try:
            os.link(tmp, run_dir / MANIFEST)  # atomic: exactly one job creates it
        except FileExistsError:
            pass
        finally:
            tmp.unlink()
        held = manifest(run_dir)
    if held is None or held["config"] != config_yaml or held["shard_count"] != count:
        raise ValueError(
            f"run_dir: {run_dir} holds a run with a different configuration (see its {MANIFEST} "
            "or its parts' metadata); choose another run_dir (or hydra.run.dir / hydra.sweep.dir)"
        )
    return held


def shard_label(index: int, count: int) -> str:
    """The name of a job's entry in ``run.json``'s timings: ``run``, or ``shard i of k``."""
    return "run" if count == 1 else f"shard {index} of {count}"


def record_timings(run_dir: Path, name: str, seconds: dict[str, float]) -> None:
    """Store ``seconds`` (``timings.Timings.table``) as ``run.json``'s ``timings[name]`` (a shard's
    job, or an aggregation): under a lock, as shards finish together; replaced atomically."""
    path = Path(run_dir) / MANIFEST
    if not path.exists():
        return
    with open(path.with_name(f".{MANIFEST}.lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        held = json.loads(path.read_text())
        held.setdefault("timings", {})[name] = seconds
        tmp = path.with_name(f".{MANIFEST}.{uuid.uuid4().hex}.tmp")
        tmp.write_text(json.dumps(held, indent=1))
        os.replace(tmp, path)


def _parts_config(run_dir: Path) -> str | None:
    """The configuration stored in the statistics or the first readable part (a run without run.json)."""
    for gens in generations(run_dir).values():
        return metadata(gens[0]).get(f"{META_PREFIX}config")
    for path in sorted((Path(run_dir) / "cases").glob(PART_GLOB)):
        info = part_info(path)
        if info is not None:
            return info.get(f"{META_PREFIX}config")
    return None


def _present(run_dir: Path) -> set[int]:
    """The chunks in the newest statistics of every shard (and, for retention.rows=all, with a part)."""
    covered, rows = set(), None
    for gens in generations(run_dir).values():
        held = info(gens[0])  # a corrupt one raises here, naming the file
        covered |= set(held["chunks"])
        rows = held["rows"]
    if rows == "all":
        covered &= {int(p.name[5:10]) for p in (Path(run_dir) / "cases").glob(PART_GLOB) if part_info(p) is not None}
    return covered


def _ids(values) -> str:
    values = list(values)
    text = ", ".join(map(str, values[:12]))
    return text + (f", ... ({len(values)} in all)" if len(values) > 12 else "")


def missing(run_dir: Path) -> dict[int, list[int]]:
    """``{shard index: [chunks without a complete part]}``; empty when the run is complete."""
    held = manifest(run_dir)
    if held is None:
        return {}  # a run written before shards existed: every part it has is the run
    present = _present(run_dir)
    count = held["shard_count"]
    stop = stopped(run_dir)  # a decided run that stopped at a look has that look's chunks
    out = {}
    for c in range(held["n_chunks"] if stop is None else stop["n_chunks"]):
        if c not in present:
            out.setdefault(c % count, []).append(c)
    return out


def completion_command(run_dir: Path, shards) -> str:
    held = manifest(run_dir)
    shards = sorted(shards)
    index = f"shard.index={shards[0]}" if len(shards) == 1 else f"shard.index={','.join(map(str, shards))}"
    words = ["python", "pipelines/run_mc.py"] + (["-m"] if len(shards) > 1 else [])
    words += held["overrides"] + [index, f"run_dir={Path(run_dir).resolve()}"]
    return " ".join(shlex.quote(w) for w in words)


def require_complete(run_dir: Path) -> None:
    """Raise ``IncompleteRunError`` naming the missing shards and chunks and the command that completes them."""
    gaps = missing(run_dir)
    if not gaps:
        return
    count = manifest(run_dir)["shard_count"]
    lines = [f"shard {i} of {count}: chunks {_ids(chunks)}" for i, chunks in sorted(gaps.items())]
    raise IncompleteRunError(
        f"{run_dir}: incomplete run, no summary written; missing parts:\n  "
        + "\n  ".join(lines)
        + "\ncomplete it with (add hydra/launcher=... to run the shards in parallel):\n  "
        + completion_command(run_dir, gaps)
    )

"""What a config and the code alone determine, computed once and kept.

- Beside a run's outputs, so that reading the run again (``aggregate.py``, a re-aggregation, the end of
  a multirun) loads no program of the closed form for it (0.5-0.8 s, warm): Sobol's indices
  (``sobol.json`` beside ``sobol.parquet``), the plan's nominal as the closed form solved it
  (``nominal.json``: its timed burns and aimed train, ``solved_nominal``) and the linear covariance at it
  (``linear_covariance.json``).
- Beside the machine's compilation cache (``on_machine``), as its programs are: a plan's solved nominal,
  so that a later run of the same plan starts without solving it (``load_settings``: the closed form's
  load and four propagations of a chunk, about 0.5 s of a warm run's start), and the Sobol base points
  of a sample (``recall_array``), so that a later run does not import ``scipy.stats`` to draw them again
  (1.1-1.5 s of CPU).

A record holds the key of the config and the code (``code_digest``): an edit to either, or a damaged
record, computes it again. The key stays out of the Parquet files, which a sharded run must write byte
for byte as one job does.
"""

import contextlib
import hashlib
import json
import os
import uuid
from pathlib import Path

import numpy as np

from ..propagation.programs import cache_path, code_digest


def record_key(config_yaml: str) -> str:
    return hashlib.sha256((config_yaml + code_digest()).encode()).hexdigest()


def on_machine(kind: str, text: str, suffix: str = ".json") -> Path | None:
    """Where this machine keeps its record of ``text`` (``records/`` in the compilation cache, named by
    the key); None while that cache is off (as the programs are, ``propagation.programs``)."""
    records = cache_path("records")
    return None if records is None else records / f"{kind}-{record_key(text)}{suffix}"


def recall(path: Path | None, config_yaml: str) -> dict | None:
    """The record at ``path`` if the same config and code wrote it, else None."""
    if path is None:
        return None
    try:
        held = json.loads(Path(path).read_text())
    except (OSError, ValueError):  # none, or half of one (a process killed before the rename was not)
        return None
    return held if isinstance(held, dict) and held.get("key") == record_key(config_yaml) else None


def keep(path: Path, config_yaml: str, record: dict) -> None:
    """``record`` (JSON: floats as their shortest repr, so they come back bit for bit) with its key at
    ``path``, replaced atomically (the shards of a run may write the same record at once)."""
    _replace(Path(path), lambda tmp: tmp.write_text(json.dumps({"key": record_key(config_yaml), **record})))


def keep_on_machine(path: Path | None, keep_record) -> None:
    """``keep_record(path)`` (``keep`` or ``keep_array`` of a path) for a record of ``on_machine``: nothing
    while the cache is off, and nothing if this process may not write it (the next run computes it again)."""
    if path is not None:
        with contextlib.suppress(OSError):
            keep_record(path)


def recall_array(path: Path | None) -> np.ndarray | None:
    """The array kept at ``path`` (``on_machine(kind, text, ".npy")``: the key is its name), or None."""
    if path is None:
        return None
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError):  # none, or a damaged one
        return None


def keep_array(path: Path, array: np.ndarray) -> None:
    """``array`` at ``path`` (``.npy``: bit for bit), replaced atomically."""

    def write(tmp):
        with open(tmp, "wb") as f:  # (a file, not a name: np.save would add ".npy" to the temporary's)
            np.save(f, array, allow_pickle=False)

    _replace(Path(path), write)


def _replace(path: Path, write) -> None:
    """``write(tmp)`` then ``tmp`` renamed to ``path``: a reader sees the old file or the new one, whole."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    write(tmp)
    os.replace(tmp, path)

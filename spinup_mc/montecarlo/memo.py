"""What a run's config and the code alone determine, kept beside the run's outputs so that reading the
run again (``aggregate.py``, a re-aggregation, the end of a multirun) computes it once: Sobol's indices
(``sobol.json`` beside ``sobol.parquet``), the plan's nominal as the closed form solved it
(``nominal.json``: its timed burns and aimed train, ``settings.solved_nominal``) and the linear covariance at it
(``linear_covariance.json``). Without them a later process loads the closed form's program for them
alone (0.5-0.8 s, warm).

A record holds the key of the config and the code (``code_digest``): an edit to either, or a damaged
record, computes it again. The key stays out of the Parquet files, which a sharded run must write byte
for byte as one job does.
"""

import hashlib
import json
import os
import uuid
from pathlib import Path

from ..propagation.programs import code_digest


def record_key(config_yaml: str) -> str:
    return hashlib.sha256((config_yaml + code_digest()).encode()).hexdigest()


def recall(path: Path, config_yaml: str) -> dict | None:
    """The record at ``path`` if the same config and code wrote it, else None."""
    try:
        held = json.loads(Path(path).read_text())
    except (OSError, ValueError):  # none, or half of one (a process killed before the rename was not)
        return None
    return held if isinstance(held, dict) and held.get("key") == record_key(config_yaml) else None


def keep(path: Path, config_yaml: str, record: dict) -> None:
    """``record`` (JSON: floats as their shortest repr, so they come back bit for bit) with its key at
    ``path``, replaced atomically (the shards of a run may write the same record at once)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    tmp.write_text(json.dumps({"key": record_key(config_yaml), **record}))
    os.replace(tmp, path)

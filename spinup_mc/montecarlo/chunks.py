"""The Monte Carlo job: sample -> propagate -> write Parquet parts, chunk by chunk, resumable.

Chunk ``c`` holds the case ids ``[c * chunk_size, (c + 1) * chunk_size)``; every chunk has that
one shape (the last is filled with the following ids and trimmed) and its cases are propagated in
bucketed shapes per layout (`propagation.buckets.propagate_columns`), so each kernel compiles once.
A part is written to a temporary name and renamed, so a crash leaves only complete parts, and a
rerun into the same directory keeps them and computes the rest.
"""

import itertools
import json
import subprocess
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import jax
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import yaml
from tqdm import tqdm

from ..dispersions.casefile import CaseFile
from ..dispersions.sampling import Plan, sample
from ..model.columns import METHOD_USED, OUTPUTS, VALIDITY
from ..propagation.compilation import CompileTimer
from ..propagation.screening import closed_form, refined
from ..reporting.dictionary import write_table
from ..settings import RunSettings

PART_GLOB = "part-*.parquet"
META_PREFIX = "spinup_mc."


def _git_commit():
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5, cwd=Path(__file__).resolve().parent
        )
        return out.stdout.strip() if out.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def run_metadata(config_yaml: str, seed: int) -> dict[str, str]:
    from importlib.metadata import version

    return {
        f"{META_PREFIX}config": config_yaml,
        f"{META_PREFIX}seed": str(seed),
        f"{META_PREFIX}version": version("spinup_mc"),
        "jax.version": jax.__version__,
        "jaxlib.version": version("jaxlib"),
        "git.commit": _git_commit(),
    }


class SampledCases:
    """Chunk ``c``: the case ids ``[c * chunk_size, (c + 1) * chunk_size)`` drawn from the plan."""

    def __init__(self, plan: Plan, s: RunSettings):
        self.plan, self.s = plan, s

    def metadata(self) -> dict[str, str]:
        return {}

    def chunk(self, c: int):
        """``(case ids, input columns, mask of the real cases)``, ``chunk_size`` long."""
        ids = np.arange(c * self.s.chunk_size, (c + 1) * self.s.chunk_size, dtype=np.int64)
        return ids, sample(self.plan, self.s.seed, ids), ids < self.s.n_samples


class FileCases:
    """Chunk ``c``: the rows ``[c * chunk_size, (c + 1) * chunk_size)`` of a validated file, the
    last chunk padded with its final row; read sequentially (a resumed run skips forward)."""

    def __init__(self, cases: CaseFile, chunk_size: int):
        self.cases, self.size, self._tables, self._next = cases, chunk_size, None, 0

    def metadata(self) -> dict[str, str]:
        info = {
            "path": self.cases.path,
            "sha256": self.cases.sha256,
            "rows": self.cases.n_rows,
            "filled": dict(self.cases.filled),
            "t_f_from_wz_final": self.cases.wz_final is not None,
        }
        return {f"{META_PREFIX}cases_file": json.dumps(info), f"{META_PREFIX}cases_sha256": self.cases.sha256}

    def chunk(self, c: int):
        if self._tables is None or c < self._next:  # a shard's chunks ascend: skip forward, never reread
            self._tables, self._next = self.cases.tables(self.size), 0
        for _ in range(c - self._next):
            next(self._tables)
        first, table = next(self._tables)
        ids, cols = self.cases.inputs(table, first)
        self._next = c + 1
        pad = self.size - len(ids)
        real = np.arange(self.size) < len(ids)
        return (
            np.concatenate([ids, np.repeat(ids[-1:], pad)]),
            {k: np.concatenate([v, np.repeat(v[-1:], pad)]) for k, v in cols.items()},
            real,
        )


def case_source(plan: Plan, s: RunSettings):
    return FileCases(s.cases, s.chunk_size) if s.cases is not None else SampledCases(plan, s)


def _closed_form_chunk(source, plan: Plan, s: RunSettings, chunk: int):
    """Draw or read, reject and propagate one chunk with the kernel (for ``method=auto`` the
    analytic pass); needs nothing of the chunks before, so it may run ahead in a thread."""
    ids, cols, real = source.chunk(chunk)
    keep, safe, out, counts = closed_form(cols, real, plan.nominal_dict, s)
    return ids, cols, real, keep, safe, out, counts


def _chunk_frame(source, plan: Plan, s: RunSettings, chunk: int, done=(0, 0), computed=None):
    """One chunk's accepted rows and counts: ``computed`` (``_closed_form_chunk``'s result, or
    computed here), refined by the truth for ``method=auto``. ``done``: (cases, truth cases) of the
    chunks before, for the ``max_truth_fraction`` stop."""
    ids, cols, real, keep, safe, out, counts = computed or _closed_form_chunk(source, plan, s, chunk)
    out = refined(safe, out, keep, s, n_cases=done[0] + int(keep.sum()), n_truth_before=done[1])
    frame = pd.DataFrame({"case_id": ids[keep], **{k: v[keep] for k, v in cols.items()}})
    for name in OUTPUTS + VALIDITY + (METHOD_USED,):
        frame[name] = out[name][keep]
    return frame, counts, int(real.sum())


def _write_part(path: Path, frame: pd.DataFrame, meta: dict[str, str]):
    write_table(frame, path, meta)  # with each column's unit and description (hidden temp file, renamed)


def part_info(path: Path) -> dict | None:
    """Metadata of a complete part, or None if it cannot be read."""
    try:
        meta = pq.read_schema(path).metadata or {}
    except (OSError, pa.ArrowException):
        return None
    return {k.decode(): v.decode() for k, v in meta.items()}


def parts(run_dir: Path) -> list[Path]:
    found = sorted((Path(run_dir) / "cases").glob(PART_GLOB))
    if not found:
        raise FileNotFoundError(f"{run_dir}: no cases/{PART_GLOB} (not a spinup_mc run directory)")
    return found


def run_config(run_dir: Path) -> dict:
    """The resolved config stored in the parts' metadata."""
    return yaml.safe_load(part_info(parts(run_dir)[0])[f"{META_PREFIX}config"])


def _check_same_run(info: dict, meta: dict, path: Path):
    if info.get(f"{META_PREFIX}config") != meta[f"{META_PREFIX}config"]:
        raise ValueError(
            f"{path.parent.parent}: holds a run with a different configuration; choose another hydra.run.dir"
        )
    sha = f"{META_PREFIX}cases_sha256"
    if info.get(sha) != meta.get(sha):
        raise ValueError(
            f"{path.parent.parent}: holds a run of a different cases file (sha256 "
            f"{info.get(sha)}, now {meta.get(sha)}): a changed file is a different run; "
            "choose another hydra.run.dir"
        )


def _prefetched(fn, items, depth=1):
    """``fn(item)`` for each item in order, computed up to ``depth`` items ahead in a thread."""
    items = iter(items)
    with ThreadPoolExecutor(1, thread_name_prefix="spinup_mc-compute") as pool:
        ahead = deque(pool.submit(fn, item) for item in itertools.islice(items, depth + 1))
        while ahead:
            result = ahead.popleft().result()
            ahead.extend(pool.submit(fn, item) for item in itertools.islice(items, 1))
            yield result


class _Writer:
    """Parquet parts written in a thread while the next chunks compute; at most ``depth`` queued."""

    def __init__(self, depth=2):
        self.pool = ThreadPoolExecutor(1, thread_name_prefix="spinup_mc-writer")
        self.queued, self.depth = deque(), depth

    def submit(self, *args):
        self.queued.append(self.pool.submit(_write_part, *args))
        while len(self.queued) > self.depth:
            self.queued.popleft().result()

    def close(self):
        try:
            while self.queued:
                self.queued.popleft().result()
        finally:
            self.pool.shutdown()


def _progress_postfix(bar, computed, seconds, compile_s):
    if computed and seconds > compile_s:
        bar.set_postfix_str(
            f"{computed / (seconds - compile_s):,.0f} cases/s after compilation, compile {compile_s:.1f} s",
            refresh=False,
        )


def run_cases(plan: Plan, s: RunSettings, out_dir: Path, config_yaml: str, progress=True, chunks=None) -> dict:
    """Write ``out_dir/cases/part-NNNNN.parquet`` for every chunk not already complete. Sampling and
    propagation run one chunk ahead in a thread and parts are written in another, so the stages
    overlap; memory stays bounded by a few chunks whatever ``n_samples``.

    ``chunks``: the chunk indices this job computes (a shard's, ``shards.Shard.chunks``); default all.
    """
    parts_dir = Path(out_dir) / "cases"
    parts_dir.mkdir(parents=True, exist_ok=True)
    source = case_source(plan, s)
    meta = {**run_metadata(config_yaml, s.seed), **source.metadata()}
    mine = list(range(s.n_chunks) if chunks is None else chunks)
    paths = [parts_dir / f"part-{chunk:05d}.parquet" for chunk in mine]
    infos = [part_info(path) if path.exists() else None for path in paths]
    todo = [chunk for chunk, info in zip(mine, infos) if info is None]
    # the closed form runs a chunk ahead; method=auto's truth pass stays here, in order (its stop
    # rule counts the truth cases of the chunks before)
    ahead = _prefetched(lambda c: _closed_form_chunk(source, plan, s, c), todo)
    drawn = rejected = computed = truth = 0
    bar = tqdm(total=min(s.n_samples, len(mine) * s.chunk_size), unit="case", disable=not progress, smoothing=0.1)
    start = time.perf_counter()
    writer = _Writer()
    with CompileTimer() as compiling:
        try:
            for chunk, path, info in zip(mine, paths, infos):
                if info is not None:
                    _check_same_run(info, meta, path)
                    stats = json.loads(info[f"{META_PREFIX}chunk"])
                else:
                    frame, counts, n_real = _chunk_frame(source, plan, s, chunk, (drawn - rejected, truth), next(ahead))
                    stats = {
                        "drawn": n_real,
                        "rejected": counts,
                        "truth": int((frame[METHOD_USED] == "numerical").sum()) if s.method == "auto" else 0,
                    }
                    writer.submit(path, frame, {**meta, f"{META_PREFIX}chunk": json.dumps(stats)})
                    computed += n_real
                drawn += stats["drawn"]
                rejected += sum(stats["rejected"].values())
                truth += stats.get("truth", 0)
                _progress_postfix(bar, computed, time.perf_counter() - start, compiling.seconds)
                bar.update(stats["drawn"])
                if rejected > s.max_rejected_fraction * drawn:
                    raise RuntimeError(
                        f"max_rejected_fraction: {rejected} of {drawn} samples ({rejected / drawn:.1%}) break "
                        f"the model's rules, more than the limit {s.max_rejected_fraction:.1%}; see "
                        f"{path} metadata or narrow the dispersions"
                    )
        finally:
            ahead.close()
            writer.close()
    bar.close()
    elapsed = time.perf_counter() - start
    return {
        "chunks": s.n_chunks,
        "drawn": drawn,
        "rejected": rejected,
        "computed": computed,
        "truth": truth,
        "seconds": elapsed,
        "compile_seconds": compiling.seconds,
    }

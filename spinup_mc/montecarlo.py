"""The Monte Carlo job: sample -> propagate -> write Parquet parts, chunk by chunk, resumable.

Chunk ``c`` holds the case ids ``[c * chunk_size, (c + 1) * chunk_size)``; every chunk has that
one shape (the last is filled with the following ids and trimmed) and its cases are propagated in
bucketed shapes per layout (`api.propagate_columns`), so each kernel compiles once.
A part is written to a temporary name and renamed, so a crash leaves only complete parts, and a
rerun into the same directory keeps them and computes the rest.
"""

import itertools
import json
import subprocess
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import jax
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from tqdm import tqdm

from . import auto
from .analysis.run import settings as analysis_settings
from .api import propagate_columns
from .casefile import CaseFile, open_cases
from .columns import INPUTS, METHOD_USED, METHODS, OUTPUTS, VALIDITY
from .compilation import CompileTimer
from .dictionary import write_table
from .sampling import Plan, make_plan, sample
from .validation import ValidityLimits, physics_violations

PART_GLOB = "part-*.parquet"
META_PREFIX = "spinup_mc."


@dataclass(frozen=True)
class RunSettings:
    n_samples: int
    seed: int
    chunk_size: int
    method: str = "analytic"
    checkpoints: int = 8
    max_rejected_fraction: float = 0.05
    truth_cases: int = 200
    truth_rtol: float = 1e-10
    max_truth_fraction: float = 0.05  # method=auto: stop when more cases than this need the truth
    cases: CaseFile | None = None  # cases from a file (uncertainty=from_file) instead of sampled


def _positive_int(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name}: must be a positive integer, got {value!r}")


def check_settings(s: RunSettings) -> None:
    _positive_int("n_samples", s.n_samples)
    _positive_int("chunk_size", s.chunk_size)
    _positive_int("checkpoints", s.checkpoints)
    if s.n_samples >= 2**32:
        raise ValueError(f"n_samples: must be < 2**32 (case ids are 32-bit), got {s.n_samples}")
    if isinstance(s.seed, bool) or not isinstance(s.seed, (int, np.integer)) or not 0 <= s.seed < 2**32:
        raise ValueError(f"seed: must be an integer in [0, 2**32), got {s.seed!r}")
    if s.method not in METHODS:
        raise ValueError(f"method: must be one of {METHODS}, got {s.method!r}")
    if not 0.0 <= s.max_truth_fraction <= 1.0:
        raise ValueError(f"max_truth_fraction: must be in [0, 1], got {s.max_truth_fraction}")
    if not 0.0 <= s.max_rejected_fraction <= 1.0:
        raise ValueError(f"max_rejected_fraction: must be in [0, 1], got {s.max_rejected_fraction}")
    if isinstance(s.truth_cases, bool) or not isinstance(s.truth_cases, (int, np.integer)) or s.truth_cases < 0:
        raise ValueError(f"truth_check.n_cases: must be an integer >= 0, got {s.truth_cases!r}")


def _git_commit():
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5,
                             cwd=Path(__file__).resolve().parent)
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
        info = {"path": self.cases.path, "sha256": self.cases.sha256, "rows": self.cases.n_rows,
                "filled": dict(self.cases.filled), "t_f_from_wz_final": self.cases.wz_final is not None}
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
        return (np.concatenate([ids, np.repeat(ids[-1:], pad)]),
                {k: np.concatenate([v, np.repeat(v[-1:], pad)]) for k, v in cols.items()}, real)


def case_source(plan: Plan, s: RunSettings):
    return FileCases(s.cases, s.chunk_size) if s.cases is not None else SampledCases(plan, s)


def _closed_form_chunk(source, plan: Plan, s: RunSettings, chunk: int):
    """Draw or read, reject and propagate one chunk with the kernel (for ``method=auto`` the
    analytic pass); needs nothing of the chunks before, so it may run ahead in a thread. Each case
    is propagated in its own layout (``longuski.case_layouts``): a chunk is reproducible from its
    cases alone."""
    ids, cols, real = source.chunk(chunk)
    bad = np.zeros(len(ids), dtype=bool)
    counts = {}
    for rule, (_, mask) in physics_violations(cols).items():
        new = mask & ~bad & real
        if new.any():
            counts[rule] = int(new.sum())
        bad |= mask
    nominal = plan.nominal_dict
    safe = {k: np.where(bad, nominal[k], cols[k]) for k in INPUTS}
    method = "analytic" if s.method == "auto" else s.method
    out = propagate_columns(safe, chunk_size=len(ids), method=method, checkpoints=s.checkpoints,
                            rtol=s.truth_rtol)
    return ids, cols, real, real & ~bad, safe, out, counts


def _chunk_frame(source, plan: Plan, s: RunSettings, chunk: int, done=(0, 0), computed=None):
    """One chunk's accepted rows and counts: ``computed`` (``_closed_form_chunk``'s result, or
    computed here), refined by the truth for ``method=auto``. ``done``: (cases, truth cases) of the
    chunks before, for the ``max_truth_fraction`` stop."""
    ids, cols, real, keep, safe, out, counts = computed or _closed_form_chunk(source, plan, s, chunk)
    if s.method != "auto":
        out = {**out, METHOD_USED: np.full(len(keep), s.method, dtype=object)}
    else:
        out = auto.refine(safe, out, rows=keep, checkpoints=s.checkpoints, rtol=s.truth_rtol,
                          limits=ValidityLimits(), max_truth_fraction=s.max_truth_fraction,
                          n_cases=done[0] + int(keep.sum()), n_truth_before=done[1])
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


def _check_same_run(info: dict, meta: dict, path: Path):
    if info.get(f"{META_PREFIX}config") != meta[f"{META_PREFIX}config"]:
        raise ValueError(f"{path.parent.parent}: holds a run with a different configuration; "
                         "choose another hydra.run.dir")
    sha = f"{META_PREFIX}cases_sha256"
    if info.get(sha) != meta.get(sha):
        raise ValueError(f"{path.parent.parent}: holds a run of a different cases file (sha256 "
                         f"{info.get(sha)}, now {meta.get(sha)}): a changed file is a different run; "
                         "choose another hydra.run.dir")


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
        bar.set_postfix_str(f"{computed / (seconds - compile_s):,.0f} cases/s after compilation, "
                            f"compile {compile_s:.1f} s", refresh=False)


def n_chunks(s: RunSettings) -> int:
    return -(-s.n_samples // s.chunk_size)


def run_cases(plan: Plan, s: RunSettings, out_dir: Path, config_yaml: str, progress=True, chunks=None) -> dict:
    """Write ``out_dir/cases/part-NNNNN.parquet`` for every chunk not already complete. Sampling and
    propagation run one chunk ahead in a thread and parts are written in another, so the stages
    overlap; memory stays bounded by a few chunks whatever ``n_samples``.

    ``chunks``: the chunk indices this job computes (a shard's, ``shards.Shard.chunks``); default all.
    """
    check_settings(s)
    parts_dir = Path(out_dir) / "cases"
    parts_dir.mkdir(parents=True, exist_ok=True)
    source = case_source(plan, s)
    meta = {**run_metadata(config_yaml, s.seed), **source.metadata()}
    mine = list(range(n_chunks(s)) if chunks is None else chunks)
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
                    frame, counts, n_real = _chunk_frame(source, plan, s, chunk, (drawn - rejected, truth),
                                                         next(ahead))
                    stats = {"drawn": n_real, "rejected": counts,
                             "truth": int((frame[METHOD_USED] == "numerical").sum()) if s.method == "auto" else 0}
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
                        f"{path} metadata or narrow the dispersions")
        finally:
            ahead.close()
            writer.close()
    bar.close()
    elapsed = time.perf_counter() - start
    return {"chunks": n_chunks(s), "drawn": drawn, "rejected": rejected, "computed": computed,
            "truth": truth, "seconds": elapsed, "compile_seconds": compiling.seconds}


def make_plan_from_config(cfg: dict) -> tuple[Plan, RunSettings]:
    """Plan and settings from the plain-dict form of the Hydra config."""
    truth = cfg.get("truth_check") or {}
    settings = RunSettings(
        n_samples=cfg["n_samples"], seed=cfg["seed"], chunk_size=cfg["chunk_size"], method=cfg["method"],
        checkpoints=cfg.get("checkpoints", 8), max_rejected_fraction=cfg.get("max_rejected_fraction", 0.05),
        truth_cases=truth.get("n_cases", 200), truth_rtol=truth.get("rtol", 1e-10),
        max_truth_fraction=cfg.get("max_truth_fraction", 0.05),
    )
    check_settings(settings)
    analysis_settings(cfg)  # requirements and analysis options fail here too, before any case is drawn
    uncertainty = cfg["uncertainty"]
    if not uncertainty.get("path"):
        return make_plan(cfg["spacecraft"], cfg["maneuver"], uncertainty), settings
    if uncertainty.get("dispersions") or uncertainty.get("correlated"):
        raise ValueError("uncertainty.path: cases from a file take no dispersions or correlated groups")
    plan = make_plan(cfg["spacecraft"], cfg["maneuver"], {})
    spin_cutoff = cfg["maneuver"].get("cutoff", "timer") == "spin_rate"
    cases = open_cases(uncertainty["path"], plan.nominal_dict, plan.wz_final if spin_cutoff else None)
    return plan, replace(settings, n_samples=cases.n_rows, cases=cases)

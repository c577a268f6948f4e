"""The Monte Carlo job: sample -> propagate -> statistics (and Parquet parts), chunk by chunk, resumable.

Chunk ``c`` holds the case ids ``[c * chunk_size, (c + 1) * chunk_size)``; every chunk has that
one shape (the last is filled with the following ids and trimmed) and its cases are propagated in
bucketed shapes per layout (`propagation.chain.propagate_columns`), so each kernel compiles once.
Each chunk is merged into its shard's statistics (``statistics``, saved now and then by
``statfiles``) and, with ``retention.rows=all``, written as a part. Both are written to a temporary
name and renamed, so a crash leaves only complete files, and a rerun into the same directory keeps
them (verified) and computes the rest.
"""

import itertools
import json
import logging
import subprocess
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import jax
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import yaml
from tqdm import tqdm

from ..analysis.requirements import parse_requirements
from ..dispersions.casefile import CaseFile
from ..dispersions.phases import noise_inputs
from ..dispersions.sampling import Plan, sample
from ..model.columns import METHOD_USED, VALIDITY
from ..propagation.chain import CHUNKS_IN_FLIGHT
from ..propagation.compilation import CompileTimer
from ..propagation.screening import closed_form, refined
from ..reporting.dictionary import write_table
from ..settings import RunSettings
from . import timings
from .ahead import compile_ahead
from .retention import HeldColumns, kept_positions
from .statfiles import CorruptFileError, generations, load, metadata, read_parquet, save, shard_name
from .statistics import RunStatistics

log = logging.getLogger(__name__)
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

    def probe(self) -> dict[str, np.ndarray]:
        """The inputs of the first cases (at most 256), drawn in the chunks' shape (no new compile)."""
        _, cols, real = self.chunk(0)
        n = min(int(real.sum()), 256)
        return {k: v[:n] for k, v in cols.items()}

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

    def probe(self) -> dict[str, np.ndarray]:
        first, table = next(self.cases.tables(256))
        return self.cases.inputs(table, first)[1]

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


def varying_inputs(source, keys=()) -> tuple[str, ...]:
    """The inputs that vary (the kernel's and the physical ones they derive from), from the first cases;
    not the ``keys`` (a train's noise per pulse, ``model.noise``: a key has no moments to speak of)."""
    return tuple(k for k, v in source.probe().items() if len(np.unique(v)) > 1 and k not in keys)


def _drawn(source, chunk: int):
    """Chunk ``chunk``'s ``(case ids, input columns, mask of the real cases)``, drawn or read."""
    with timings.stage("sample"):
        return source.chunk(chunk)


def _propagated(plan: Plan, s: RunSettings, drawn):
    """Reject and propagate a drawn chunk with the kernel (for ``method=auto`` the analytic pass);
    needs nothing of the chunks before, so it may run ahead in a thread."""
    ids, cols, real = drawn
    with timings.stage("propagate"):
        keep, safe, out, counts = closed_form(cols, real, plan.nominal_dict, s, plan.sequence)
    return ids, cols, real, keep, safe, out, counts


def _closed_form_chunk(source, plan: Plan, s: RunSettings, chunk: int):
    return _propagated(plan, s, _drawn(source, chunk))


def chunk_rows(source, plan: Plan, s: RunSettings, chunk: int, done=(0, 0), computed=None):
    """One chunk's accepted rows (column arrays, straight from the kernel: no DataFrame), their
    positions in the run, its counts (drawn, rejected per rule, truth): ``computed``
    (``_closed_form_chunk``'s result, or computed here), refined by the truth for ``method=auto``.
    ``done``: (cases, truth cases) of the chunks before, for the ``max_truth_fraction`` stop."""
    ids, cols, real, keep, safe, out, rules = computed or _closed_form_chunk(source, plan, s, chunk)
    n_cases = done[0] + int(keep.sum())
    with timings.stage("truth_auto"):
        out, n_truth = refined(safe, out, keep, s, n_cases=n_cases, n_truth_before=done[1], sequence=plan.sequence)
    columns = {"case_id": ids, **cols, **{name: out[name] for name in plan.outputs + VALIDITY + (METHOD_USED,)}}
    accepted = slice(None) if keep.all() else keep  # every case accepted (the usual chunk): views, no copy
    rows = {k: np.asarray(v)[accepted] for k, v in columns.items()}
    positions = chunk * s.chunk_size + np.flatnonzero(keep)
    return rows, positions, {"drawn": int(real.sum()), "rejected": rules, "truth": n_truth}


def _write_part(path: Path, rows: dict, meta: dict[str, str]):
    with timings.stage("write"):  # with each column's unit and description (hidden temp file, renamed)
        write_table(rows, path, meta)


def _update(stats: RunStatistics, *args):
    with timings.stage("statistics"):
        stats.update(*args)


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


def run_metadata_of(run_dir: Path) -> dict[str, str]:
    """The metadata a run stored (config, seed, cases file, versions): from its statistics, or its first part."""
    gens = generations(run_dir)
    if gens:
        return metadata(gens[sorted(gens)[0]][0])
    return part_info(parts(run_dir)[0])


def run_config_yaml(run_dir: Path) -> str:
    """The resolved config the run stored, as its parts store it (its identity: ``Settings.config_yaml``)."""
    return run_metadata_of(run_dir)[f"{META_PREFIX}config"]


def run_config(run_dir: Path) -> dict:
    """The resolved config the run stored."""
    return yaml.safe_load(run_config_yaml(run_dir))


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


def _prefetched(fn, items, depth=1, threads=1):
    """``fn(item)`` for each item in order, computed up to ``depth`` items ahead in ``threads`` threads."""
    items = iter(items)
    with ThreadPoolExecutor(threads, thread_name_prefix="spinup_mc-compute") as pool:
        ahead = deque(pool.submit(fn, item) for item in itertools.islice(items, depth + 1))
        while ahead:
            result = ahead.popleft().result()
            ahead.extend(pool.submit(fn, item) for item in itertools.islice(items, 1))
            yield result


class _Writer:
    """Calls made in order in a thread of their own while the next chunks compute; at most ``depth`` queued."""

    def __init__(self, name, depth=2):
        self.pool = ThreadPoolExecutor(1, thread_name_prefix=f"spinup_mc-{name}")
        self.queued, self.depth = deque(), depth

    def submit(self, fn, *args):
        self.queued.append(self.pool.submit(fn, *args))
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


class _Saver:
    """Saves a shard's statistics now and then: when 20 times as long as the last save took has
    passed, so the saves cost at most 5 % of the run whatever their size; and at the end."""

    def __init__(self, out_dir, name, meta):
        self.out_dir, self.name, self.meta = out_dir, name, meta
        self.last, self.took, self.dirty = time.perf_counter(), 0.0, False

    def maybe(self, stats):
        self.dirty = True
        if time.perf_counter() - self.last > 20 * self.took:
            self.save(stats)

    def save(self, stats):
        start = time.perf_counter()
        save(self.out_dir, self.name, stats, self.meta)
        self.last, self.took, self.dirty = time.perf_counter(), time.perf_counter() - start, False


def _resumed(out_dir, name, meta) -> RunStatistics | None:
    """The newest readable generation of this shard's statistics (a corrupt one is recomputed)."""
    for path in generations(out_dir).get(name, []):
        try:
            _check_same_run(metadata(path), meta, path)
            return load(path)
        except CorruptFileError as error:
            log.warning(f"spinup_mc: {error}: its chunks are computed again")
    return None


def _config_requirements(config_yaml: str):
    cfg = yaml.safe_load(config_yaml)
    entries = (cfg.get("requirements") or {}).get("entries") if isinstance(cfg, dict) else None
    return parse_requirements(entries)


def _new_statistics(source, plan: Plan, s: RunSettings, requirements) -> RunStatistics:
    names = varying_inputs(source, noise_inputs(plan.phases)) + plan.outputs
    r = s.retention
    return RunStatistics(names, requirements, r.quantile_accuracy, r.worst, s.n_samples, kept_positions(s), r.rows)


def _part_ok(path: Path, meta) -> bool:
    """A part that reads back whole (its page checksums verified) and belongs to this run."""
    info = part_info(path) if path.exists() else None
    if info is None:
        return False
    _check_same_run(info, meta, path)
    try:
        read_parquet(path)
    except CorruptFileError as error:
        log.warning(f"spinup_mc: {error}: computing it again")
        return False
    return True


def run_cases(
    plan: Plan,
    s: RunSettings,
    out_dir: Path,
    config_yaml: str,
    progress=True,
    chunks=None,
    requirements=None,
    shard=(0, 1),
) -> dict:
    """Compute every chunk of this shard not already done: its statistics into the shard's
    ``stats/`` (``statfiles``) and, for ``retention.rows=all``, its rows into
    ``out_dir/cases/part-NNNNN.parquet``. Sampling runs ahead in a thread of its own, propagation
    in two (two chunks at once), statistics and parts each in one more, so the stages overlap;
    memory stays bounded by a few chunks (and the statistics) whatever ``n_samples``.

    ``chunks``: the chunk indices this job computes (a shard's, ``shards.Shard.chunks``); default all.
    The result's ``columns``: the rows' float columns when this call wrote every part of the run and they
    fit in memory (``retention.HeldColumns``), for ``aggregation.finish_run``; else None.
    ``requirements``: counted exactly chunk by chunk (default: the config's). ``shard``: ``(index,
    count)``, whose statistics it keeps.
    """
    compile_ahead(plan, s)  # from the first moment (a run with nothing left to compute costs little)
    out_dir = Path(out_dir)
    source = case_source(plan, s)
    meta = {**run_metadata(config_yaml, s.seed), **source.metadata()}
    name = shard_name(*shard)
    if requirements is None:
        requirements = _config_requirements(config_yaml)
    stats = _resumed(out_dir, name, meta) or _new_statistics(source, plan, s, requirements)
    stats.keep = kept_positions(s)  # a resumed shard keeps the rows of its chunks still to compute too
    all_rows = s.retention.rows == "all"
    mine = list(range(s.n_chunks) if chunks is None else chunks)
    paths = {chunk: out_dir / "cases" / f"part-{chunk:05d}.parquet" for chunk in mine}
    if all_rows:
        (out_dir / "cases").mkdir(parents=True, exist_ok=True)
    part_done = {chunk: all_rows and _part_ok(paths[chunk], meta) for chunk in mine}
    todo = [chunk for chunk in mine if chunk not in stats.chunks or (all_rows and not part_done[chunk])]
    pending = set(todo)
    # drawing runs ahead in a thread of its own (so sampling does not stall the kernel), and the closed
    # form of two chunks at once, so that one chunk's host work (its rules, layouts and packing: a third
    # of its CPU time, on one core) runs beside the other's kernels (10^7 rows=none: 699k -> 885k cases/s);
    # method=auto's truth pass stays here, in order (its stop rule counts the truth cases of the chunks before)
    held = HeldColumns(s.n_samples) if all_rows and len(todo) == s.n_chunks else None  # every part written now
    draws = _prefetched(lambda c: _drawn(source, c), todo, depth=CHUNKS_IN_FLIGHT)
    ahead = _prefetched(lambda d: _propagated(plan, s, d), draws, depth=CHUNKS_IN_FLIGHT, threads=CHUNKS_IN_FLIGHT)
    drawn = rejected = computed = truth = 0
    bar = tqdm(total=min(s.n_samples, len(mine) * s.chunk_size), unit="case", disable=not progress, smoothing=0.1)
    start = time.perf_counter()
    # parts and statistics each in a thread of their own (a resume recomputes a chunk whose part is missing)
    writer, statistics, saver = _Writer("writer"), _Writer("statistics"), _Saver(out_dir, name, meta)
    with CompileTimer() as compiling:
        try:
            for chunk in mine:
                if chunk not in pending:
                    counts = stats.chunks[chunk]
                else:
                    rows, positions, counts = chunk_rows(source, plan, s, chunk, (drawn - rejected, truth), next(ahead))
                    if held is not None:
                        held.add(rows)
                    if all_rows and not part_done[chunk]:
                        writer.submit(
                            _write_part, paths[chunk], rows, {**meta, f"{META_PREFIX}chunk": json.dumps(counts)}
                        )
                    if chunk not in stats.chunks:
                        first, end = chunk * s.chunk_size, min((chunk + 1) * s.chunk_size, s.n_samples)
                        statistics.submit(_update, stats, chunk, first, end, rows, positions, dict(counts))
                        statistics.submit(saver.maybe, stats)
                    computed += counts["drawn"]
                drawn += counts["drawn"]
                rejected += sum(counts["rejected"].values())
                truth += counts.get("truth", 0)
                _progress_postfix(bar, computed, time.perf_counter() - start, compiling.seconds)
                bar.update(counts["drawn"])
                if rejected > s.max_rejected_fraction * drawn:
                    raise RuntimeError(
                        f"max_rejected_fraction: {rejected} of {drawn} samples ({rejected / drawn:.1%}) break "
                        f"the model's rules, more than the limit {s.max_rejected_fraction:.1%}; see "
                        f"{out_dir / 'stats'} or narrow the dispersions"
                    )
        finally:
            ahead.close()
            draws.close()
            try:
                writer.close()
            finally:
                try:
                    statistics.close()
                finally:
                    if saver.dirty or not generations(out_dir).get(name):
                        saver.save(stats)  # what is complete is kept, also when the run stops early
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
        "columns": None if held is None else held.columns(),  # for finish_run (rows=all, every part written now)
    }

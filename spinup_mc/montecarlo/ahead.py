"""Compiling ahead: on a machine whose cache lacks them, the programs a run needs compile in
background threads from its first moment, the closed form at the shape of the run's chunks, the truth
at the shape of its truth check (and of ``method=auto``'s truth pass) and the sampler's keys and bits,
so that their compiles overlap each other's on the cores instead of queueing.
Each is an ordinary call, on copies of the nominal case (the truth's with its phases cut short) or on
the first chunk's case ids: it builds exactly the programs the run then calls (``propagation.programs``:
each is built once, whichever thread asks first; ``tests/test_ahead.py``), and its numbers go nowhere."""

import logging
import threading

import numpy as np

from ..dispersions.sampling import PIECE, Plan, nominal_columns, piece_bits
from ..model.sequence import PULSES
from ..model.validation import as_columns
from ..propagation.chain import propagate_columns
from ..settings import RunSettings

log = logging.getLogger(__name__)
CUT = 1e-6  # of each phase's duration, for the truth's programs (see ``_truth``)


def _closed_form(plan: Plan, s: RunSettings):
    """A chunk of copies of the nominal, as ``screening.closed_form`` propagates a chunk."""
    chunk = nominal_columns(plan, s.chunk_size)
    kernel = "analytic" if s.method == "auto" else s.method
    options = dict(checkpoints=s.checkpoints, rtol=s.truth_rtol, sequence=plan.sequence)
    propagate_columns(chunk, chunk_size=s.chunk_size, method=kernel, **options)


def _truth(plan: Plan, s: RunSettings):
    """The nominal by the truth, as ``aggregation.truth_check`` and ``auto.truth_rows`` call it, each burn
    and coast cut to ``CUT`` of its duration: the same programs (shapes and static arguments), a few steps
    of the integrator each instead of the whole phase (on the defaults, 0.4 s of both cores, as long as
    the truth check itself, spent on numbers that go nowhere)."""
    options = dict(checkpoints=s.checkpoints, rtol=s.truth_rtol, sequence=plan.sequence)
    cut = {p.duration for p in plan.sequence.phases if p.kind != PULSES}  # (a train's gates follow its state)
    cols = {k: CUT * v if k in cut else v for k, v in nominal_columns(plan).items() if k in cut or k != "t_f"}
    propagate_columns(as_columns(cols, plan.sequence), method="numerical", **options)  # (t_f: their total)


def _sampler(plan: Plan, s: RunSettings):
    """The bits of the first chunk's first piece, as ``sampling.sample`` draws them: its keys' and bits'
    programs (which the plan's timing leaves as they are)."""
    piece_bits(plan, s.seed, np.arange(min(s.chunk_size, PIECE)))


def _quietly(call, plan, s):
    try:
        call(plan, s)
    except Exception:  # only a head start: the run itself raises whatever is wrong
        log.debug("compiling ahead failed", exc_info=True)


_TRUTHS_STARTED: set = set()  # the truths compiled ahead in this process: (sequence, checkpoints, rtol)


def _truth_key(plan: Plan, s: RunSettings):
    return plan.sequence, s.checkpoints, s.truth_rtol


def _needs_truth(s: RunSettings) -> bool:
    return bool(s.truth_cases) or s.method in ("auto", "numerical")


def _started(calls, plan: Plan, s: RunSettings) -> list[threading.Thread]:
    if _truth in calls:
        _TRUTHS_STARTED.add(_truth_key(plan, s))
    # not daemons: the interpreter's exit waits for them, where it would cut a compile off inside XLA and
    # the process would abort (rc 134 or 139) after the run had written everything (method=auto's truth,
    # say, on an empty cache, when every case is inside the model); what they compile serves the next run
    threads = [threading.Thread(target=_quietly, args=(call, plan, s)) for call in calls]
    for thread in threads:
        thread.start()
    return threads


def compile_before_timing(plan: Plan, s: RunSettings) -> list[threading.Thread]:
    """Start compiling the truth and the sampler's first programs before the burns are timed
    (``load_settings(before_timing=...)``), so that their compiles overlap the closed form's, which the
    timing waits for on the main thread (an empty cache's ``n_samples=100`` run: the truth's 2 s of
    tracing and 2 s of XLA began only after the closed form's 3.7 s, and the sampler's 0.75 s after both).
    The durations the timing solves are values, not shapes: the truth's programs are those the run then
    calls, but for a plan with a target, whose aimed train's gates are yet to come; the sampler's depend
    on the plan's draws only (not for cases from a file)."""
    calls = [_sampler] if s.cases is None else []
    if plan.target is None and _needs_truth(s):
        calls.append(_truth)
    return _started(calls, plan, s)


def compile_ahead(plan: Plan, s: RunSettings) -> list[threading.Thread]:
    """Start compiling the run's closed form and its truth (unless ``compile_before_timing`` has) in
    threads; returns them."""
    calls = [_closed_form] if s.method != "numerical" else []
    if _needs_truth(s) and _truth_key(plan, s) not in _TRUTHS_STARTED:
        calls.append(_truth)
    return _started(calls, plan, s)

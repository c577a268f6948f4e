"""Section 11: maneuver sequences (``model.sequence``) through ``propagation.chain.propagate_columns``.

The single Galileo-like spin-up, the same spin-up as a one-burn sequence, a coast alone, spin-up +
coast, and spin-up + coast + despin, all on the same dispersed cases (``cases.galileo_up_coast_down``),
in one process. Each compiles first (the JIT caches cleared once, so every variant's first call
compiles its own program; compile_s = first call - best steady call); then the steady calls go round
robin over the variants, every other round in reverse order, so that a change of the machine's load
hits every row alike. Each round also times each variant's compiled program alone on its pieces
(cut beforehand) and its host-side layouts, so the time splits into kernel and host. Each ratio is
computed within each round and the median over the rounds kept: ``ratio`` from the process CPU time
of the ``propagate_columns`` calls (the cost: a shared machine's other load, which moves the wall
clock by tens of percent from call to call, is not counted), ``ratio_kernel`` from the CPU time of
the kernels alone, ``ratio_wall_rounds`` from the wall time, ``ratio_wall_best`` from the best wall
call of each variant; ``meets`` judges ``ratio`` against its target.
"""

import time
from functools import partial

import jax
import numpy as np
import pandas as pd

import spinup_mc as sm
from spinup_mc.model.longuski import case_layouts
from spinup_mc.model.sequence import BURN, COAST, SINGLE_BURN, Sequence, phase_layouts
from spinup_mc.propagation.chain import Options, propagate_columns

from .cases import COAST_S, galileo_like, galileo_up_coast_down
from .timing import timed

CHUNK = Options().chunk_size
CHECKPOINTS = 8  # the kernels' default: tilt samples per phase

SINGLE = "spin-up, single burn (Mx, My, Mz, t_f)"
UP = "spin-up (a one-burn sequence)"
COAST_ONLY = f"coast {COAST_S:.0f} s alone"
UP_COAST = f"spin-up + coast {COAST_S:.0f} s"
THREE = f"spin-up + coast {COAST_S:.0f} s + despin"
VARIANTS = {
    SINGLE: SINGLE_BURN,
    UP: Sequence.of(("spin_up", BURN)),
    COAST_ONLY: Sequence.of(("coast", COAST)),
    UP_COAST: Sequence.of(("spin_up", BURN), ("coast", COAST)),
    THREE: Sequence.of(("spin_up", BURN), ("coast", COAST), ("despin", BURN)),
}
# (label, the ratio from each variant's call time t, target, whether the target is a lower bound)
RATIOS = (
    ("three-phase / single spin-up: cases/s", lambda t: t[SINGLE] / t[THREE], 0.4, True),
    (
        "coast / burn: (spin-up + coast - single burn) / single burn",
        lambda t: t[UP_COAST] / t[SINGLE] - 1.0,
        0.2,
        False,
    ),
    (
        "coast / burn in the chain: (spin-up + coast - spin-up) / (three-phase - spin-up + coast)",
        lambda t: (t[UP_COAST] - t[UP]) / (t[THREE] - t[UP_COAST]),
        0.2,
        False,
    ),
    ("coast / burn alone: coast alone / one-burn sequence", lambda t: t[COAST_ONLY] / t[UP], 0.2, False),
)


def _columns(sequence, single, phases):
    """Validated columns of one variant: the single burn's own, or the sequence's phase columns."""
    if sequence.single:
        return sm.as_columns(single)
    return sm.as_columns({name: phases[name] for name in sequence.inputs if name in phases}, sequence)


def _layouts(cols, sequence):
    """Host-side: ``(codes, layouts)`` as ``propagate_columns`` finds them."""
    return case_layouts(cols) if sequence.single else phase_layouts(cols, sequence)


def _timed_wall_cpu(fn):
    """Wall and process CPU seconds of one call (CPU: every thread of this process, so time lost to
    other processes on a shared machine is not counted)."""
    wall, cpu = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - wall, time.process_time() - cpu


NO_KERNEL = {"flops_per_case": np.nan, "transcendentals_per_case": np.nan}


def _first_calls(n, seed):
    """Every variant's first call (it compiles) and what the steady rounds time: ``{name: row}`` and
    ``{name: {"columns": ..., "layouts": ...}}``."""
    single, phases = galileo_like(n, seed), galileo_up_coast_down(n, seed)
    calls, rows = {}, {}
    jax.clear_caches()  # every variant's first call compiles what it needs that an earlier variant did not build
    for name, sequence in VARIANTS.items():
        cols = _columns(sequence, single, phases)
        run = partial(propagate_columns, cols, method="analytic", checkpoints=CHECKPOINTS, sequence=sequence)
        first = timed(run)
        layouts = len(_layouts(cols, sequence)[1])
        calls[name] = {"columns": run, "layouts": partial(_layouts, cols, sequence)}
        rows[name] = {
            "variant": name,
            "phases": len(sequence.phases),
            "n": n,
            "layouts": layouts,
            "outputs": len(run()),
            "first_s": first,
            **NO_KERNEL,  # every variant shares the segment programs
        }
        print(f"bench: sequences {name}: first call {first:.2f} s", flush=True)
    return rows, calls


def _median(values):
    return float(np.median(values)) if values else np.nan


def _cpu_us(rounds, name, what, n):
    """Median CPU microseconds per case of one of a variant's timed calls over the rounds."""
    return 1e6 * _median([t[name, what][1] for t in rounds if (name, what) in t]) / n


def sequence_table(s):
    """One row per variant (cases/s, compile, CPU time per case through ``propagate_columns``, of its
    kernel alone and of its host-side layouts, XLA's cost per case), then one per ratio with its target."""
    n = s["n_sequences"]
    rows, calls = _first_calls(n, s["seed"])
    order, rounds = list(VARIANTS), []  # rounds[r][(name, what)] = (wall, cpu)
    for r in range(max(s["sequence_repeats"], 1)):
        rounds.append({})
        for name in order if r % 2 == 0 else order[::-1]:
            for what, call in calls[name].items():
                rounds[-1][name, what] = _timed_wall_cpu(call)

    def times(what, clock):  # per round, {name: seconds}
        return [{name: t[name, what][clock] for name in order if (name, what) in t} for t in rounds]

    wall, cpu, kernel_cpu = times("columns", 0), times("columns", 1), times("kernel", 1)
    table = []
    for name, r in rows.items():
        steady = [w[name] for w in wall]
        best, median = min(steady), _median(steady)
        table.append(
            {
                **r,
                "repeats": len(steady),
                "steady_s": median,
                "best_s": best,
                "compile_s": r["first_s"] - best,
                "cases_per_s": n / median,
                "cases_per_s_best": n / best,
                "us_per_case_best": 1e6 * best / n,
                "cpu_us_per_case": _cpu_us(rounds, name, "columns", n),
                "kernel_cpu_us_per_case": _cpu_us(rounds, name, "kernel", n),
                "layouts_cpu_us_per_case": _cpu_us(rounds, name, "layouts", n),
            }
        )
    frame = pd.DataFrame(table)
    frame["vs_single"] = frame.cases_per_s_best / frame.set_index("variant").loc[SINGLE, "cases_per_s_best"]
    best = dict(zip(frame.variant, frame.best_s))
    ratios = []
    for label, f, target, at_least in RATIOS:
        cost = _median([f(c) for c in cpu])
        ratios.append(
            {
                "variant": label,
                "ratio": cost,
                "ratio_kernel": _median([f(c) for c in kernel_cpu if len(c) == len(order)]),
                "ratio_wall_rounds": _median([f(w) for w in wall]),
                "ratio_wall_best": f(best),
                "target": f"{'>=' if at_least else '<='} {target:g}",
                "meets": bool(cost >= target if at_least else cost <= target),
            }
        )
    for row in frame.itertuples():
        print(
            f"bench: sequences {row.variant}: {row.cases_per_s_best:,.0f} cases/s (best), "
            f"{row.cpu_us_per_case:.2f} us of CPU per case ({row.kernel_cpu_us_per_case:.2f} in the kernel), "
            f"compile {row.compile_s:.2f} s",
            flush=True,
        )
    for row in ratios:
        print(
            f"bench: sequences {row['variant']}: {row['ratio']:.3f} (target {row['target']}; "
            f"kernel alone {row['ratio_kernel']:.3f}, wall {row['ratio_wall_rounds']:.3f})",
            flush=True,
        )
    return pd.concat([frame, pd.DataFrame(ratios)], ignore_index=True)

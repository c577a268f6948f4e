"""The CI gate, ``gate=none|fail|undecided``: with ``fail`` a run whose verdict table has a
``fail`` exits with status ``EXIT_STATUS`` after writing everything, one line per failing
requirement; with ``undecided`` an undecided verdict fails it too. ``none`` (the default) never does."""

import sys
from pathlib import Path

import pandas as pd

GATES = {"none": (), "fail": ("fail",), "undecided": ("fail", "undecided")}  # gate -> the verdicts it fails on
EXIT_STATUS = 3


def check_gate(gate) -> str:
    """``gate`` itself, or a ValueError naming the field and the rule (before any work)."""
    if gate not in GATES:
        raise ValueError(f"gate: must be one of {list(GATES)}, got {gate!r}")
    return gate


def failures(table: pd.DataFrame, gate: str) -> list[str]:
    """One line per requirement of ``requirements.parquet``'s ``table`` that ``gate`` fails on."""
    bad = table[table["verdict"].isin(GATES[gate])]
    return [
        f"spinup_mc: gate={gate}: {r.name} is {r.verdict}: P({r.variable} {'<=' if r.bound == 'max' else '>='} "
        f"{r.threshold:g}) in [{r.p_lower:.5f}, {r.p_upper:.5f}] against {r.probability:g} at confidence "
        f"{r.confidence:g} ({r.n_violations} of {r.n} cases break it; tolerance bound {r.tolerance_bound:.6g})"
        for r in bad.itertuples()
    ]


def apply_gate(run_dirs, gate: str) -> None:
    """Print every failing requirement of the runs in ``run_dirs`` and exit with ``EXIT_STATUS``
    if there is one; return otherwise (also where a run has no verdicts)."""
    lines = []
    for run_dir in run_dirs:
        path = Path(run_dir) / "requirements.parquet"
        if gate != "none" and path.exists():
            lines += failures(pd.read_parquet(path), gate)
    if lines:
        print("\n".join(lines))
        sys.exit(EXIT_STATUS)

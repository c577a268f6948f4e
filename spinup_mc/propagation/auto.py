"""``method="auto"``: the closed form for every case, the numerical truth for the cases outside
``ValidityLimits`` (large tilt, asymmetry, a spin through zero if the limits exclude it)."""

import numpy as np

from ..model.columns import METHOD_USED, method_used
from ..model.sequence import SINGLE_BURN
from .chain import propagate_columns

# The truth batch is padded to a power of two in [MIN, MAX] (several MAX batches beyond), so the
# diffrax kernel compiles a few times per process, not once per count of cases outside the limits.
_TRUTH_BATCH_MIN, _TRUTH_BATCH_MAX = 8, 1024


def check_truth_fraction(n_truth: int, n_cases: int, max_truth_fraction: float) -> None:
    if n_truth > max_truth_fraction * n_cases:
        raise RuntimeError(
            f"max_truth_fraction: {n_truth} of {n_cases} cases ({n_truth / n_cases:.1%}) are outside the "
            f"closed form's validity limits, more than the limit {max_truth_fraction:.1%}: the dispersions "
            "are far outside the model; use method=numerical, narrow the dispersions or raise "
            "max_truth_fraction"
        )


def truth_rows(cols: dict, rows: np.ndarray, *, checkpoints: int, rtol: float, limits, sequence=SINGLE_BURN) -> dict:
    """Numerical-truth outputs of the cases ``rows`` of ``cols``."""
    n = len(rows)
    size = min(max(_TRUTH_BATCH_MIN, 1 << (n - 1).bit_length()), _TRUTH_BATCH_MAX)
    idx = np.concatenate([rows, np.repeat(rows[-1:], -n % size)])
    out = propagate_columns(
        {k: v[idx] for k, v in cols.items()},
        chunk_size=size,
        method="numerical",
        checkpoints=checkpoints,
        rtol=rtol,
        limits=limits,
        sequence=sequence,
    )
    return {k: v[:n] for k, v in out.items()}


def outside(out: dict, rows=None) -> np.ndarray:
    """The cases of ``rows`` (a mask, default all) outside the validity limits in ``out`` (the closed
    form's): those the truth propagates."""
    consider = np.ones(len(out["valid"]), dtype=bool) if rows is None else np.asarray(rows)
    return np.flatnonzero(consider & ~np.asarray(out["valid"], dtype=bool))


def refine(
    cols: dict,
    out: dict,
    *,
    rows=None,
    checkpoints: int,
    rtol: float,
    limits,
    max_truth_fraction: float = 1.0,
    n_cases: int | None = None,
    n_truth_before: int = 0,
    sequence=SINGLE_BURN,
) -> dict:
    """Replace the closed-form rows of ``out`` outside the limits by the numerical truth.

    ``rows``: mask of the cases to consider (default all). The stop rule counts
    ``n_truth_before`` + this batch's truth cases against ``max_truth_fraction * n_cases``
    (``n_cases`` defaults to the cases considered), before any truth case is computed.
    Returns the new columns, with ``method_used`` ("analytic" or "numerical"). A case of a
    ``sequence`` outside the limits in any phase is propagated again whole.
    """
    truth = outside(out, rows)
    if n_cases is None:
        n_cases = len(out["valid"]) if rows is None else int(np.sum(rows))
    check_truth_fraction(n_truth_before + len(truth), n_cases, max_truth_fraction)
    used = method_used(len(out["valid"]), "analytic")
    if not len(truth):  # the closed form's columns as they are (a copy of each costs 2 ms a chunk)
        return {**{k: np.asarray(v) for k, v in out.items()}, METHOD_USED: used}
    new = {k: np.array(v) for k, v in out.items()}
    for k, v in truth_rows(cols, truth, checkpoints=checkpoints, rtol=rtol, limits=limits, sequence=sequence).items():
        new[k][truth] = v
    used[truth] = "numerical"
    new[METHOD_USED] = used
    return new

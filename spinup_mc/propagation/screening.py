"""A batch of drawn cases as the Monte Carlo propagates it: the cases that break the model's rules
are counted per rule, propagated as the nominal (so the batch keeps its shape and compiled kernel)
and dropped; for ``method="auto"`` the others are then refined by the numerical truth under the
``max_truth_fraction`` stop rule. Each case takes its own layout, so a batch is reproducible from
its cases alone."""

import numpy as np

from ..model.columns import METHOD_USED, method_used
from ..model.sequence import SINGLE_BURN
from ..model.validation import ValidityLimits, physics_violations
from . import auto
from .chain import propagate_columns


def closed_form(cols, real, nominal, run, sequence=SINGLE_BURN):
    """``(keep, safe, out, counts)``: the accepted real cases, the columns the kernel saw, its outputs
    (for ``auto``, the analytic pass) and ``{rule: cases}`` of the real cases that broke a rule.
    ``run``: the run's settings (``method``, ``checkpoints``, ``truth_rtol``, ``max_truth_fraction``);
    ``sequence``: the maneuver's phases."""
    bad = np.zeros(len(real), dtype=bool)
    counts = {}
    for rule, (_, mask) in physics_violations(cols, sequence).items():
        new = mask & ~bad & real
        if new.any():
            counts[rule] = int(new.sum())
        bad |= mask
    safe = {k: np.where(bad, nominal[k], cols[k]) for k in sequence.inputs}
    kernel_method = "analytic" if run.method == "auto" else run.method
    out = propagate_columns(
        safe,
        chunk_size=len(real),
        method=kernel_method,
        checkpoints=run.checkpoints,
        rtol=run.truth_rtol,
        sequence=sequence,
    )
    return real & ~bad, safe, out, counts


def refined(safe, out, keep, run, *, n_cases, n_truth_before, sequence=SINGLE_BURN):
    """``(out with method_used, its truth cases)``; for ``auto`` the kept cases outside the validity
    limits replaced by the truth, and counted (``auto.outside``: no string compared). ``n_cases``,
    ``n_truth_before``: the stop rule's counts (this batch included, and the truth cases of the
    batches before); raises ``RuntimeError`` past ``max_truth_fraction``."""
    if run.method != "auto":
        return {**out, METHOD_USED: method_used(len(keep), run.method)}, 0
    n_truth = len(auto.outside(out, keep))
    return auto.refine(
        safe,
        out,
        rows=keep,
        checkpoints=run.checkpoints,
        rtol=run.truth_rtol,
        limits=ValidityLimits(),
        max_truth_fraction=run.max_truth_fraction,
        n_cases=n_cases,
        n_truth_before=n_truth_before,
        sequence=sequence,
    ), n_truth

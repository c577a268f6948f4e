"""The paths of H on the sky of a run whose maneuver has a target and a pulse train (``reporting.sky``):
the nominal's and the first kept cases', by the closed form (``h_path``)."""

import numpy as np

from ..dispersions.sampling import nominal_columns
from ..propagation.api import h_path
from ..reporting.sky import Sky
from ..settings import Settings

SKY_CASES = 20  # the kept cases whose whole path is drawn (every kept case's end is)


def run_sky(settings: Settings, data) -> Sky | None:
    """The run's ``Sky`` (``data``: its ``aggregation.RunData``), or None for a maneuver without a
    target or a train."""
    plan = settings.plan
    if plan.pointing is None or not plan.sequence.trains:
        return None
    cols, kept, h = nominal_columns(plan), data.kept, [data.column(k) for k in ("hx", "hy", "hz")]
    if kept is not None and len(kept):
        rows = kept.sort_values("case_id").head(SKY_CASES)
        cols = {k: np.concatenate([cols[k], rows[k].to_numpy(np.float64)]) for k in plan.inputs}
    ends = None if h[0] is None else np.stack(h, axis=1)
    paths = h_path(cols, sequence=plan.sequence, checkpoints=settings.run.checkpoints)
    reference = next(p.train.reference for p in plan.sequence.phases if p.train)
    reqs = settings.analysis.requirements
    circles = tuple((r.name, r.threshold) for r in reqs if r.variable == "h_error" and r.bound == "max")
    return Sky(paths, ends, plan.pointing, reference, circles)

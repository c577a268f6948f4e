"""Allocation of tolerances: for each group of error sources, the largest factor ``scale_max`` on the
group's dispersion scales with every requirement verified (``pass``) at its confidence, every other
dispersion as configured.

Common random numbers: every evaluation uses the same cases (the same seed and case ids, so the same
standard deviates) and only the group's scales change, so a verdict is a deterministic function of
the factor and the search is reproducible. A normal, truncated normal, uniform or correlated input
moves as ``nominal + f (x - nominal)``, a lognormal one as ``nominal (x / nominal)**f``: exactly the
draw of the plan whose scales are multiplied by ``f``. The search starts at the factor the linear
covariance predicts (where the normal tolerance bound of the linear mean and std meets the threshold),
brackets it within ``[scale_low, scale_high]`` and bisects the factor's logarithm to ``rtol``.
"""

import math
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.special import nctdtrit, ndtri  # scipy.stats' norm.ppf and nct.ppf, without its import

from ..dispersions.phases import train_of
from ..dispersions.sampling import Plan, sample, to_kernel
from ..model.noise import pulse_of
from ..propagation.screening import closed_form, refined
from .linear import input_covariance, jacobian
from .requirements import Requirement, verify_all
from .stopping import verify_in_looks

ALL = "all"  # the group of every dispersion at once
COLUMNS = (
    "group",
    "scale_max",
    "status",
    "limiting_requirement",
    "p_lower_at_max",
    "linear_prediction",
    "linear_limiting",
    "evaluations",
    "n_samples",
    "cases",  # propagated over the evaluations (fewer than evaluations x n_samples with stopping.rule=decided)
    "seconds",
)
INPUT_COLUMNS = ("group", "input", "scale_nominal", "scale_max")
EVALUATION_COLUMNS = ("group", "factor", "passed", "reason", "requirement", "verdict", "p_lower", "probability", "n")


class OutsideModel(RuntimeError):
    """An evaluation's cases are rejected or leave the closed form beyond the run's limits."""


def group_inputs(plan: Plan, group, field="allocate.groups") -> tuple[str, ...]:
    """The dispersed inputs of ``group`` (a list of names; ``all``: every dispersed input)."""
    names = list(group)
    if not names:
        raise ValueError(f"{field}: a group must name at least one dispersed input")
    if ALL in names:
        if names != [ALL]:
            raise ValueError(f"{field}: '{ALL}' stands alone (every dispersion at once), got {names}")
        return plan.dispersed
    unknown = [n for n in names if n not in plan.dispersed]
    if unknown:
        raise ValueError(f"{field}: {unknown} are not dispersed; dispersed inputs: {list(plan.dispersed)}")
    if len(set(names)) != len(names):
        raise ValueError(f"{field}: {names} names an input twice")
    return tuple(names)


def input_scales(plan: Plan, names) -> dict[str, float]:
    """Each input's configured 1-sigma scale (absolute units; a correlated input: its own std)."""
    scales = {d.name: d.scale for d in plan.dispersions}
    for g in plan.groups:
        for name, row in zip(g.names, g.factor):
            scales[name] = float(np.linalg.norm(row))
    return {n: float(scales[n]) for n in names}


def scaled_values(plan: Plan, values: dict, names, factor: float) -> dict:
    """The draw ``values`` of ``plan`` with the dispersions of ``names`` scaled by ``factor``."""
    nominal = plan.nominal_dict
    lognormal = {d.name for d in plan.dispersions if d.dist == "lognormal"}
    per_pulse = {d.name for d in plan.dispersions if d.per_pulse}
    out = dict(values)
    for name in names:
        if name in per_pulse:  # its key stays (the same pulses' draws), its scale input scales
            scale = train_of(plan.phases, name).noise_scale(name)
            out[scale] = factor * np.asarray(values[scale])
            continue
        x, x0 = np.asarray(values[name]), nominal[name]
        # written as the change from x, so that factor 1 gives the plan's own draw bit for bit
        out[name] = x * np.exp((factor - 1) * np.log(x / x0)) if name in lognormal else x + (factor - 1) * (x - x0)
    return out


def screened_model(plan: Plan, run, variables):
    """``values -> {variable: values of the accepted cases}`` as the Monte Carlo job computes them:
    chunks of ``run.chunk_size`` cases, rule-breaking cases dropped, ``method=auto``'s truth, and the
    job's stop rules (``max_rejected_fraction``, ``max_truth_fraction``, checked chunk by chunk),
    which raise ``OutsideModel``."""

    def model(values):
        cols = to_kernel(plan, values)
        cols = {k: np.asarray(cols[k], dtype=np.float64) for k in plan.inputs}
        n, size = len(cols["Ix"]), run.chunk_size
        kept, drawn, rejected, cases, truth = {v: [] for v in variables}, 0, 0, 0, 0
        for start in range(0, n, size):
            ids = np.arange(start, start + size)
            take = np.minimum(ids, n - 1)
            chunk, real = {k: v[take] for k, v in cols.items()}, ids < n
            keep, safe, out, counts = closed_form(chunk, real, plan.nominal_dict, run, plan.sequence)
            try:
                n_cases, sequence = cases + int(keep.sum()), plan.sequence
                out, n_truth = refined(safe, out, keep, run, n_cases=n_cases, n_truth_before=truth, sequence=sequence)
            except RuntimeError as err:
                raise OutsideModel("max_truth_fraction") from err
            drawn, rejected = drawn + int(real.sum()), rejected + sum(counts.values())
            cases, truth = cases + int(keep.sum()), truth + n_truth
            if rejected > run.max_rejected_fraction * drawn:
                raise OutsideModel("max_rejected_fraction")
            for v in variables:
                kept[v].append(np.asarray(out[v])[keep])
        return {v: np.concatenate(parts) for v, parts in kept.items()}

    return model


def _tolerance_factor(n: int, probability: float, confidence: float) -> float:
    """One-sided normal tolerance factor: mean + k std bounds ``probability`` of a normal population
    with ``confidence`` from ``n`` samples (the noncentral t quantile)."""
    z = ndtri(probability)
    return float(nctdtrit(n - 1, z * math.sqrt(n), confidence) / math.sqrt(n))


def linear_prediction(plan: Plan, names, requirements, n_samples: int) -> tuple[float, str | None]:
    """``(factor, requirement)``: the smallest factor on ``names`` at which the linear tolerance bound
    (linear mean +- k linear std) of a requirement meets its threshold; ``(nan, None)`` when no
    requirement is on an output of the linearisation."""
    inputs, sigma = input_covariance(plan)
    outputs = sorted({r.variable for r in requirements} & set(plan.outputs))
    if not outputs:
        return float("nan"), None
    mean, jac = jacobian(
        plan.nominal_dict,
        inputs,
        torque_model=plan.torque_model,
        wz_final=plan.wz_final,
        thrusters=plan.thrusters,
        outputs=tuple(outputs),
        phases=plan.phases,
        pointing=plan.pointing,
        scales=np.sqrt(np.diag(sigma)),
    )
    in_group = np.array([(pulse_of(name) or (name,))[0] in names for name in inputs])  # (a noise's pulses too)
    best, limiting = float("inf"), None
    for r in requirements:
        if r.variable not in outputs:
            continue
        j = jac.loc[r.variable].to_numpy()
        jo, jg = np.where(in_group, 0.0, j), np.where(in_group, j, 0.0)
        a, b, c = jo @ sigma @ jo, jo @ sigma @ jg, jg @ sigma @ jg  # var(f) = a + 2 b f + c f^2
        room = (r.threshold - mean[r.variable]) if r.bound == "max" else (mean[r.variable] - r.threshold)
        t2 = (room / _tolerance_factor(n_samples, r.probability, r.confidence)) ** 2 if room > 0 else -1.0
        if t2 < a:
            factor = 0.0
        elif c <= 0:
            factor = float("inf")
        else:
            factor = (-b + math.sqrt(b * b - c * (a - t2))) / c
        if factor < best:
            best, limiting = factor, r.name
    return best, limiting


@dataclass
class Allocation:
    table: pd.DataFrame  # allocation.parquet: COLUMNS, one row per group
    inputs: pd.DataFrame  # allocation_inputs.parquet: INPUT_COLUMNS
    evaluations: pd.DataFrame  # every evaluation: EVALUATION_COLUMNS, one row per requirement


class _Search:
    """The evaluations of one group, in order: factor -> passed, with the verdict rows kept."""

    def __init__(self, label, evaluate, n_samples):
        self.label, self.evaluate, self.rows, self.results = label, evaluate, [], {}
        self.n_samples, self.n = n_samples, {}

    def passes(self, factor: float) -> bool:
        if factor not in self.results:
            try:
                verdicts, reason = self.evaluate(factor), ""
            except OutsideModel as err:
                verdicts, reason = None, str(err)
            passed = verdicts is not None and bool((verdicts["verdict"] == "pass").all())
            self.results[factor] = (passed, verdicts, reason)
            # the cases the evaluation stopped at
            n = 0 if verdicts is None else int(verdicts["n_at_look"].iloc[0]) if "look" in verdicts else self.n_samples
            self.n[factor] = n
            for r in [] if verdicts is None else verdicts.itertuples():
                self.rows.append((self.label, factor, passed, reason, r.name, r.verdict, r.p_lower, r.probability, n))
            if verdicts is None:
                self.rows.append((self.label, factor, False, reason, "", "", float("nan"), float("nan"), 0))
        return self.results[factor][0]

    def cases(self) -> int:
        """The cases the evaluations used (an evaluation stopped by the model's rules counts none)."""
        return int(sum(self.n.values()))

    def limiting(self, factor: float) -> str:
        """The requirement with the least margin ``p_lower - probability`` at ``factor`` (or the stop rule)."""
        _, verdicts, reason = self.results[factor]
        if verdicts is None:
            return reason
        return str(verdicts.loc[(verdicts["p_lower"] - verdicts["probability"]).idxmin(), "name"])

    def p_lower(self, factor: float, name: str) -> float:
        verdicts = self.results[factor][1]
        if verdicts is None or name not in set(verdicts["name"]):
            return float("nan")
        return float(verdicts.set_index("name").loc[name, "p_lower"])


def _bracket(search: _Search, start: float, low: float, high: float) -> tuple[float | None, float | None]:
    """``(passing, failing)`` factors around the answer, growing the step from 1.25 (None: not found)."""
    step = 1.25
    if search.passes(start):
        lo = start
        while lo < high:
            hi = min(lo * step, high)
            if not search.passes(hi):
                return lo, hi
            lo, step = hi, step * step
        return lo, None
    hi = start
    while hi > low:
        lo = max(hi / step, low)
        if search.passes(lo):
            return lo, hi
        hi, step = lo, step * step
    return None, hi


def search_factor(search: _Search, start: float, low: float, high: float, rtol: float):
    """``(scale_max, status)``: the largest passing factor found with a failing one within
    ``1 + rtol`` above it, and checked to fail at ``scale_max (1 + 2 rtol)``."""
    lo, hi = _bracket(search, min(max(start, low), high), low, high)
    while lo is not None and hi is not None:
        while hi / lo > 1 + rtol:
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if search.passes(mid) else (lo, mid)
        check = lo * (1 + 2 * rtol)
        if check >= high or not search.passes(check):
            break
        lo, hi = _bracket(search, check, low, high)  # the verdict is not monotone here: search above
    if lo is None:
        return float("nan"), "fails at scale_low"
    if hi is None:
        return lo, "passes at scale_high"
    return lo, "ok"


def check_options(plan: Plan, requirements, groups, rtol, scale_low, scale_high) -> list[tuple[str, ...]]:
    """Each group's inputs, after checking the options; a bad one raises ``ValueError`` naming the field."""
    if not requirements:
        raise ValueError("requirements.entries: an allocation needs at least one requirement")
    if not 0 < rtol < 1:
        raise ValueError(f"allocate.rtol: must be in (0, 1), got {rtol}")
    if not 0 < scale_low < scale_high:
        raise ValueError(
            f"allocate.scale_low, scale_high: must be 0 < scale_low < scale_high, got {scale_low}, {scale_high}"
        )
    return [group_inputs(plan, g, f"allocate.groups[{i}]") for i, g in enumerate(groups)]


def allocate(
    plan: Plan, requirements, groups, run, *, model=None, rtol=0.01, scale_low=0.01, scale_high=100.0, progress=None
) -> Allocation:
    """The allocation of ``groups`` (lists of dispersed inputs, or ``[all]``) under ``requirements``.

    ``run``: the Monte Carlo's settings (``n_samples``, ``seed``, ``chunk_size``, ``method``,
    ``checkpoints``, ``truth_rtol``, ``max_rejected_fraction``, ``max_truth_fraction``, ``stopping``;
    a ``spinup_mc.settings.RunSettings``). With ``stopping.rule=decided`` each evaluation stops at the
    first look where every requirement is decided (``analysis.stopping``; the stop rules then count
    each look's new cases); ``evaluations.n`` is the cases it used.
    ``model``: ``values -> {variable: values}`` instead of the closed form (default ``screened_model``, the
    job's evaluation); it may raise ``OutsideModel``.
    """
    reqs = tuple(map(Requirement.of, requirements))
    members = check_options(plan, reqs, groups, rtol, scale_low, scale_high)
    variables = sorted({r.variable for r in reqs})
    own_model = model is None
    model = model or screened_model(plan, run, variables)
    base = sample(plan, run.seed, np.arange(run.n_samples))  # the common random numbers
    rows, inputs, evaluations = [], [], []
    for names in members:
        label = ",".join(names)
        started = time.perf_counter()

        def evaluate(factor, names=names):
            values = scaled_values(plan, base, names, factor)
            if run.stopping.rule == "decided":  # the looks' cases, each computed once
                return verify_in_looks(lambda a, b: model({k: v[a:b] for k, v in values.items()}), reqs, run.looks)
            out = model(values)
            return verify_all(lambda v: out[v], reqs)

        search = _Search(label, evaluate, run.n_samples)
        # the linearisation is the closed form's: it says nothing of another model
        prediction, linear_limiting = (
            linear_prediction(plan, names, reqs, run.n_samples) if own_model else (float("nan"), None)
        )
        start = prediction if math.isfinite(prediction) and prediction > 0 else 1.0
        scale_max, status = search_factor(search, start, scale_low, scale_high, rtol)
        failing = [f for f, (ok, *_) in search.results.items() if not ok and not f < scale_max]
        # what stops it: the least margin at the nearest failing factor above the answer (or at the answer)
        limiting = search.limiting(min(failing) if status == "ok" or not math.isfinite(scale_max) else scale_max)
        p_lower = search.p_lower(scale_max, limiting) if math.isfinite(scale_max) else float("nan")
        rows.append(
            (
                label,
                scale_max,
                status,
                limiting,
                p_lower,
                prediction,
                linear_limiting or "",
                len(search.results),
                run.n_samples,
                search.cases(),
                time.perf_counter() - started,
            )
        )
        for name, scale in input_scales(plan, names).items():
            inputs.append((label, name, scale, scale * scale_max))
        evaluations += search.rows
        if progress:
            progress(rows[-1])
    return Allocation(
        pd.DataFrame(rows, columns=list(COLUMNS)),
        pd.DataFrame(inputs, columns=list(INPUT_COLUMNS)),
        pd.DataFrame(evaluations, columns=list(EVALUATION_COLUMNS)),
    )

"""The Monte Carlo job's analysis step: requirement verdicts, linear covariance, budget, Sobol.

``analyse_run`` writes ``requirements.parquet``, ``linear_covariance.parquet``, ``budget.parquet``
and ``sobol.parquet`` from the settings of a run's stored config, so re-aggregating a run
re-creates them (the linear covariance and Sobol's indices from their records, ``memo``).
"""

import importlib.metadata
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..analysis import sobol_estimators
from ..analysis.budget import combined_budget, linear_budget, linear_holds, sobol_budget
from ..analysis.linear import LinearCovariance, covariance_long, plan_linear_covariance, sources
from ..analysis.requirements import COLUMNS, STOPPING_COLUMNS, requirements_table
from ..analysis.sobol import kernel_model, prepare, sobol_indices
from ..analysis.stopping import judged_at_look
from ..settings import AnalysisSettings, Settings, memo
from .looks import read_stopping
from .timings import stage


@dataclass
class AnalysisResult:
    requirements: pd.DataFrame | None = None
    linear: object = None  # LinearCovariance
    ratio: pd.Series | None = None  # std_linear / std per output
    holds: pd.Series | None = None
    budget: pd.DataFrame | None = None
    sobol: pd.DataFrame | None = None
    sobol_info: dict | None = None
    settings: AnalysisSettings | None = None
    stopping: dict | None = None  # stopping.json of a decided run: its looks and where it stopped


def sobol_points(n_columns: int, n_base: int, seed) -> np.ndarray:
    """``sobol_estimators.base``, kept on this machine (``memo.on_machine``): a later run of the same
    sample recalls its points bit for bit instead of importing ``scipy.stats`` (1.1-1.5 s of CPU)."""
    text = json.dumps(["sobol base", n_columns, n_base, seed, importlib.metadata.version("scipy")])
    path = memo.on_machine("sobol-base", text, ".npy")
    points = memo.recall_array(path)
    if points is None or points.shape != (n_base, n_columns):
        points = sobol_estimators.base(n_columns, n_base, seed)
        memo.keep_on_machine(path, lambda where: memo.keep_array(where, points))
    return points


def prepare_sobol(settings: Settings) -> None:
    """Have the Sobol stage's base points ready (recalled, or drawn and kept: ``scipy.stats`` imported
    while the run computes, whose XLA programs release the GIL) and its two programs built (an empty
    cache's defaults compiled them after the loop, 0.4-0.7 s); nothing for a run without the stage."""
    s, plan = settings.analysis, settings.plan
    if s.sobol_n_base > 0 and plan.dispersed:
        prepare(plan, s.sobol_n_base, settings.run.seed, points=sobol_points)


def _sobol(path: Path, settings: Settings):
    """``sobol.parquet`` and its info: computed, or read back when ``sobol.json`` says the same config
    and code computed it (``memo``: re-aggregating a run does not propagate its Sobol cases again)."""
    held = memo.recall(path.with_suffix(".json"), settings.config_yaml)
    if held is not None and path.exists():
        return pd.read_parquet(path), {**held["info"], "reused": True}
    s, plan, run = settings.analysis, settings.plan, settings.run
    method = "analytic" if run.method == "auto" else run.method  # Sobol samples stay near the nominal
    options = dict(method=method, checkpoints=run.checkpoints, chunk_size=run.chunk_size, rtol=run.truth_rtol)
    model = kernel_model(plan, **options)
    sobol, info = sobol_indices(
        plan,
        model,
        s.sobol_n_base,
        run.seed,
        num_resamples=s.sobol_resamples,
        conf_level=s.sobol_conf_level,
        points=sobol_points,
    )
    sobol.to_parquet(path, index=False)
    memo.keep(path.with_suffix(".json"), settings.config_yaml, {"info": info})
    return sobol, info


def _linear(path: Path, settings: Settings) -> LinearCovariance:
    """The linear covariance at the plan's nominal: computed, or read back from ``path`` when the same
    config and code computed it (``memo``)."""
    held = memo.recall(path, settings.config_yaml)
    if held is not None:
        return LinearCovariance.from_record(held)
    plan, run = settings.plan, settings.run
    linear = plan_linear_covariance(plan, plan.outputs, run.checkpoints, run.chunk_size)
    memo.keep(path, settings.config_yaml, linear.record())
    return linear


def _requirements(requirements, verify, stopping: dict | None) -> pd.DataFrame:
    """The verdicts; a decided run's at the confidence spent on its stopping look, with its columns."""
    stop = (stopping or {}).get("stop")
    if stop is None:
        return requirements_table(verify(r) for r in requirements)
    rows = judged_at_look(verify, requirements, stop["look"], stop["n"], len(stopping["looks"]))
    return requirements_table(rows, COLUMNS + STOPPING_COLUMNS)


def analyse_run(run_dir: Path, settings: Settings, table: pd.DataFrame, verify) -> AnalysisResult:
    """Write the analysis outputs of a run; adds ``std_linear`` to the summary ``table`` in place.
    ``verify(requirement)``: its row of ``requirements.parquet`` (``analysis.requirements.verdict``)."""
    run_dir = Path(run_dir)
    s, plan = settings.analysis, settings.plan
    res = AnalysisResult(settings=s, stopping=read_stopping(run_dir))
    if s.requirements:
        res.requirements = _requirements(s.requirements, verify, res.stopping)
        res.requirements.to_parquet(run_dir / "requirements.parquet", index=False)
    stats = table.set_index("variable")
    linear_rows = None
    if s.linear and plan.dispersed:
        with stage("linear"):
            res.linear = _linear(run_dir / "linear_covariance.json", settings)
        cov = res.linear.covariance
        covariance_long(cov).to_parquet(run_dir / "linear_covariance.parquet", index=False)
        std_linear = res.linear.std
        table["std_linear"] = table["variable"].map(std_linear).astype(float)
        mc = stats.loc[list(plan.outputs)]
        res.ratio = std_linear / mc["std"]
        # an output fixed by the maneuver (wz at a spin-rate cutoff) varies by rounding only: nothing to check
        tiny = 1e-12 * np.maximum(mc["mean"].abs(), 1.0)
        rounding = (mc["std"] <= tiny) & (std_linear <= tiny)
        res.holds = linear_holds(res.ratio, s.tolerance) | rounding
        linear_rows = linear_budget(res.linear.jacobian, sources(plan))
    if s.sobol_n_base > 0 and plan.dispersed:
        with stage("sobol"):
            res.sobol, res.sobol_info = _sobol(run_dir / "sobol.parquet", settings)
    sobol_rows = sobol_budget(res.sobol, stats["var"]) if res.sobol is not None else None
    if linear_rows is not None:
        res.budget = combined_budget(linear_rows, sobol_rows, res.holds)
    elif sobol_rows is not None:
        res.budget = sobol_rows
    if res.budget is not None:
        res.budget.to_parquet(run_dir / "budget.parquet", index=False)
    return res

"""The Monte Carlo job's analysis step: requirement verdicts, linear covariance, budget, Sobol.

``settings(cfg)`` validates the ``requirements`` and ``analysis`` config groups (called at plan
time, before any case is drawn); ``analyse_run`` writes ``requirements.parquet``,
``linear_covariance.parquet``, ``budget.parquet`` and ``sobol.parquet`` from a run's stored config,
so re-aggregating a run re-creates them.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..columns import OUTPUTS
from .budget import combined_budget, linear_budget, linear_holds, sobol_budget
from .linear import covariance_long, plan_linear_covariance, sources
from .requirements import Requirement, parse_requirements, verify_all
from .sobol import kernel_model, sobol_indices

REQUIREMENT_VARIABLES = OUTPUTS + ("phi_xy_max",)


@dataclass(frozen=True)
class AnalysisSettings:
    requirements: tuple[Requirement, ...] = ()
    linear: bool = True
    tolerance: float = 0.1  # the linearisation holds where std_linear / std is within 1 +- tolerance
    sobol_n_base: int = 0  # 0: no Sobol indices
    sobol_resamples: int = 100
    sobol_conf_level: float = 0.95


def settings(cfg: dict) -> AnalysisSettings:
    """Validated analysis settings from the plain config; errors name the field."""
    reqs = parse_requirements((cfg.get("requirements") or {}).get("entries"), "requirements.entries",
                              REQUIREMENT_VARIABLES)
    a = cfg.get("analysis") or {}
    sob = a.get("sobol") or {}
    tol = float(a.get("linear_tolerance", 0.1))
    if not 0 < tol < 1:
        raise ValueError(f"analysis.linear_tolerance: must be in (0, 1), got {tol}")
    n_base = sob.get("n_base", 0)
    if isinstance(n_base, bool) or not isinstance(n_base, int) or n_base < 0 or (n_base & (n_base - 1)):
        raise ValueError(f"analysis.sobol.n_base: must be 0 (off) or a power of 2 (Sobol sequence), got {n_base!r}")
    resamples = sob.get("num_resamples", 100)
    if isinstance(resamples, bool) or not isinstance(resamples, int) or resamples < 1:
        raise ValueError(f"analysis.sobol.num_resamples: must be a positive integer, got {resamples!r}")
    conf = float(sob.get("conf_level", 0.95))
    if not 0 < conf < 1:
        raise ValueError(f"analysis.sobol.conf_level: must be in (0, 1), got {conf}")
    return AnalysisSettings(reqs, bool(a.get("linear", True)), tol, n_base, resamples, conf)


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


def analyse_run(run_dir: Path, cfg, table: pd.DataFrame, column) -> AnalysisResult | None:
    """Write the analysis outputs of a run; adds ``std_linear`` to the summary ``table`` in place.
    ``None`` when the run's stored config is not a Monte Carlo config (nothing to analyse)."""
    from ..montecarlo import make_plan_from_config

    if not isinstance(cfg, dict) or "spacecraft" not in cfg:
        return None
    run_dir = Path(run_dir)
    s = settings(cfg)
    plan, run = make_plan_from_config(cfg)
    res = AnalysisResult(settings=s)
    if s.requirements:
        res.requirements = verify_all(column, s.requirements)
        res.requirements.to_parquet(run_dir / "requirements.parquet", index=False)
    stats = table.set_index("variable")
    linear_rows = None
    if s.linear and plan.dispersed:
        res.linear = plan_linear_covariance(plan)
        cov = res.linear.covariance
        covariance_long(cov).to_parquet(run_dir / "linear_covariance.parquet", index=False)
        std_linear = res.linear.std
        table["std_linear"] = table["variable"].map(std_linear).astype(float)
        mc = stats.loc[list(OUTPUTS)]
        res.ratio = std_linear / mc["std"]
        # an output fixed by the maneuver (wz at a spin-rate cutoff) varies by rounding only: nothing to check
        tiny = 1e-12 * np.maximum(mc["mean"].abs(), 1.0)
        rounding = (mc["std"] <= tiny) & (std_linear <= tiny)
        res.holds = linear_holds(res.ratio, s.tolerance) | rounding
        linear_rows = linear_budget(res.linear.jacobian, sources(plan))
    if s.sobol_n_base > 0 and plan.dispersed:
        method = "analytic" if run.method == "auto" else run.method  # Sobol samples stay near the nominal
        model = kernel_model(plan, method=method, checkpoints=run.checkpoints, chunk_size=run.chunk_size,
                             rtol=run.truth_rtol)
        res.sobol, res.sobol_info = sobol_indices(plan, model, s.sobol_n_base, run.seed,
                                                  num_resamples=s.sobol_resamples, conf_level=s.sobol_conf_level)
        res.sobol.to_parquet(run_dir / "sobol.parquet", index=False)
    sobol_rows = sobol_budget(res.sobol, stats["var"]) if res.sobol is not None else None
    if linear_rows is not None:
        res.budget = combined_budget(linear_rows, sobol_rows, res.holds)
    elif sobol_rows is not None:
        res.budget = sobol_rows
    if res.budget is not None:
        res.budget.to_parquet(run_dir / "budget.parquet", index=False)
    return res

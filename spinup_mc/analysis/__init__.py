"""Statistics and analysis, from a distribution to a verdict: streaming moments and summaries
(``moments``), mergeable quantile sketches of stated relative accuracy (``quantiles``), requirement
verification, linear covariance, error budgets, Sobol indices and the allocation of tolerances
(``allocation``).

Owns every statistic of a run; writes no file. May import ``dispersions``, ``propagation`` and ``model``.

>>> import spinup_mc as sm
>>> sm.analysis.verify(h_angle, {"name": "pointing", "variable": "h_angle", "max": 6e-3,
...                              "probability": 0.9973, "confidence": 0.95})
>>> lin = sm.analysis.linear_covariance(GALILEO, sigma, ["Mx", "My"])   # lin.covariance, lin.jacobian
"""

from ..lazy import lazy_names

# Each name imported on first use (PEP 562): the allocation (and whatever Sobol needs) loads only in
# the commands that use them. Module -> the names it defines.
_MODULES = {
    ".allocation": ("Allocation", "OutsideModel", "allocate"),
    ".budget": ("combined_budget", "linear_budget", "linear_holds", "one_at_a_time", "sobol_budget"),
    ".linear": (
        "LinearCovariance",
        "Source",
        "input_covariance",
        "jacobian",
        "linear_covariance",
        "plan_linear_covariance",
        "sources",
    ),
    ".quantiles": ("QuantileSketch",),
    ".requirements": (
        "Requirement",
        "cases_needed",
        "clopper_pearson",
        "order_statistic_index",
        "parse_requirements",
        "tolerance_bound",
        "verdict",
        "verify",
        "verify_all",
    ),
    ".sobol": ("kernel_model", "problem", "sobol_indices", "unit_to_values"),
}

__all__ = [
    "allocate",
    "Allocation",
    "OutsideModel",
    "verify",
    "verify_all",
    "verdict",
    "QuantileSketch",
    "Requirement",
    "parse_requirements",
    "clopper_pearson",
    "cases_needed",
    "tolerance_bound",
    "order_statistic_index",
    "linear_covariance",
    "plan_linear_covariance",
    "jacobian",
    "input_covariance",
    "sources",
    "Source",
    "LinearCovariance",
    "linear_budget",
    "sobol_budget",
    "one_at_a_time",
    "combined_budget",
    "linear_holds",
    "sobol_indices",
    "problem",
    "unit_to_values",
    "kernel_model",
]

__getattr__, __dir__ = lazy_names(globals(), _MODULES)

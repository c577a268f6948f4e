"""Error budgets: each independent source's share of an output's variance.

``linear``: the source's block of ``J Sigma J^T`` (independent sources add in variance, so the
fractions sum to 1). ``sobol``: the first-order index S1 of the source (its variance share without
interactions) times the Monte Carlo variance; the remainder ``1 - sum S1`` is the row ``interactions``.
An output whose linear std is outside ``[1 - tolerance, 1 + tolerance]`` of the Monte Carlo std takes
its budget from the Sobol indices when there are some.
"""

from dataclasses import replace

import numpy as np
import pandas as pd

from ..dispersions.sampling import sample

# significant: false for a Sobol row whose bootstrap interval contains zero (its share is not resolved)
COLUMNS = ("variable", "source", "std_contribution", "variance_fraction", "method", "significant")
INTERACTIONS = "interactions"


def linear_budget(jac: pd.DataFrame, sources) -> pd.DataFrame:
    """Rows ``COLUMNS`` with ``method = linear``, one per (output, source)."""
    rows = []
    for out in jac.index:
        parts = {}
        for s in sources:
            j = jac.loc[out, list(s.variables)].to_numpy()
            parts[s.name] = float(j @ s.covariance @ j)
        total = sum(parts.values())
        for name, var in parts.items():
            rows.append(
                {
                    "variable": out,
                    "source": name,
                    "std_contribution": np.sqrt(max(var, 0.0)),
                    "variance_fraction": var / total if total > 0 else np.nan,
                    "method": "linear",
                    "significant": True,
                }
            )
    return pd.DataFrame(rows, columns=list(COLUMNS))


def sobol_budget(sobol: pd.DataFrame, mc_variance: pd.Series) -> pd.DataFrame:
    """Rows ``COLUMNS`` with ``method = sobol`` from ``sobol.parquet``'s S1 and the Monte Carlo
    variance of each output; one extra row per output for the interactions. A share is
    ``max(S1, 0)`` (an estimate below zero is a zero share, never a negative one), and ``significant``
    says whether the bootstrap interval ``S1 +- S1_conf`` excludes zero."""
    rows = []
    for out, table in sobol.groupby("variable", sort=False):
        var = float(mc_variance[out])
        shares = table["S1"].clip(lower=0.0).to_numpy(dtype=float)
        conf = table["S1_conf"].to_numpy(dtype=float)
        for src, share, s1, c in zip(table["source"], shares, table["S1"], conf):
            rows.append(_sobol_row(out, src, share, var, bool(s1 - c > 0)))
        rest = max(1.0 - float(shares.sum()), 0.0)
        rows.append(_sobol_row(out, INTERACTIONS, rest, var, bool(rest > np.sqrt(np.sum(conf**2)))))
    return pd.DataFrame(rows, columns=list(COLUMNS))


def _sobol_row(out, source, share, var, significant):
    return {
        "variable": out,
        "source": source,
        "std_contribution": np.sqrt(share * var),
        "variance_fraction": share,
        "method": "sobol",
        "significant": significant,
    }


def linear_holds(ratio: pd.Series, tolerance=0.1) -> pd.Series:
    """True where ``std_linear / std`` is inside ``[1 - tolerance, 1 + tolerance]``."""
    return (ratio >= 1 - tolerance) & (ratio <= 1 + tolerance)


def combined_budget(linear: pd.DataFrame, sobol: pd.DataFrame | None, holds: pd.Series) -> pd.DataFrame:
    """The budget of each output: linear where the linearisation holds (or nothing else is known),
    Sobol where it does not."""
    parts = []
    for out in linear["variable"].unique():
        use_sobol = sobol is not None and not bool(holds.get(out, True)) and out in set(sobol["variable"])
        table = sobol if use_sobol else linear
        parts.append(table[table["variable"] == out])
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=list(COLUMNS))


def one_at_a_time(plan, model, n_cases: int, seed: int, sources) -> pd.DataFrame:
    """Rows ``COLUMNS`` with ``method = one_at_a_time``: each source dispersed alone (the others at
    their nominal) over the case ids ``0 .. n_cases - 1``; ``variance_fraction`` is that variance over
    the variance with every source dispersed. Each variable draws from its own stream, so a source's
    values are the same in its run as in the full one. The fractions add up to 1 only for an additive
    model: their sum shows how much the sources act together."""

    def variances(p):
        draws = sample(p, seed, np.arange(n_cases))
        return {k: float(np.var(v, ddof=1)) for k, v in model(draws).items()}

    full = variances(plan)
    rows = []
    for s in sources:
        alone = replace(
            plan,
            dispersions=tuple(d for d in plan.dispersions if d.name == s.name),
            groups=tuple(g for g in plan.groups if ",".join(g.names) == s.name),
        )
        for out, var in variances(alone).items():
            rows.append(
                {
                    "variable": out,
                    "source": s.name,
                    "std_contribution": np.sqrt(var),
                    "variance_fraction": var / full[out] if full[out] > 0 else np.nan,
                    "method": "one_at_a_time",
                    "significant": True,
                }
            )
    return pd.DataFrame(rows, columns=list(COLUMNS))

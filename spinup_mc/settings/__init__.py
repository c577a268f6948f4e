"""Settings: the one place where a resolved config becomes typed, validated settings (``load_settings``),
and the structured-config schema that Hydra checks at compose time (``schema``).

Owns: ``Settings`` (plan, run, analysis, shard, compilation cache), their validation and the run's
identity (the config its parts store). May import ``analysis``, ``dispersions`` and ``model``;
nothing above it.
"""

from .config import AnalysisSettings, CacheSettings, RunSettings, Settings, Shard, analysis_settings, load_settings

__all__ = [
    "Settings",
    "RunSettings",
    "AnalysisSettings",
    "CacheSettings",
    "Shard",
    "load_settings",
    "analysis_settings",
]

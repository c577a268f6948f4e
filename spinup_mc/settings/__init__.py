"""Settings: the one place where a resolved config becomes typed, validated settings (``load_settings``);
Hydra's structured-config schema (``pipelines/_run_mc/schema.py``) checks keys and types before it.

Owns: ``Settings`` (plan, run and its stopping rule, analysis, shard, compilation cache, allocation), their
validation, the run's identity (the config its parts store) and the records of what a config and the code
alone determine (``memo``). May import ``analysis``, ``dispersions``, ``propagation`` and ``model``; nothing
above it.
"""

from .config import (
    AllocateSettings,
    AnalysisSettings,
    CacheSettings,
    RetentionSettings,
    RunSettings,
    Settings,
    Shard,
    StoppingSettings,
    analysis_settings,
    cache_settings,
    load_settings,
    solved_nominal,
)

__all__ = [
    "Settings",
    "RunSettings",
    "RetentionSettings",
    "AnalysisSettings",
    "AllocateSettings",
    "CacheSettings",
    "Shard",
    "StoppingSettings",
    "load_settings",
    "solved_nominal",
    "cache_settings",
    "analysis_settings",
]

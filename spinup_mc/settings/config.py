"""A resolved config (the plain form of a Hydra config, or the one a run stored in its parts) into
typed, validated settings: the one place where config keys are read. Every entry point calls
``load_settings``; the Monte Carlo job and its analysis receive ``Settings``, never the raw dict.
A bad value raises ``ValueError`` naming the field and the rule, before anything is compiled."""

import json
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
from omegaconf import DictConfig, OmegaConf

from ..analysis.quantiles import bins_per_octave
from ..analysis.requirements import Requirement, parse_requirements
from ..analysis.stopping import PrecisionTarget, look_sizes, parse_precision
from ..dispersions.casefile import CaseFile, column_names, open_cases
from ..dispersions.sampling import Plan, make_plan
from ..dispersions.targets import aimed
from ..dispersions.timers import timed
from ..model.columns import METHODS, OUTPUTS, PRODUCTS, TILTS
from ..model.pointing import Pointing
from . import memo

REQUIREMENT_VARIABLES = OUTPUTS + ("phi_xy_max",)
# keys that do not change a run's numbers: left out of the configuration stored in its parts
_NOT_IDENTITY = ("progress", "run_dir", "compilation_cache", "allocate", "gate")


def _is_int(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, np.integer))


def _positive_int(name, value):
    if not _is_int(value) or value < 1:
        raise ValueError(f"{name}: must be a positive integer, got {value!r}")


def _fraction(name, value):
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{name}: must be in [0, 1], got {value}")


RETENTION_ROWS = ("all", "sample", "none")


@dataclass(frozen=True)
class RetentionSettings:
    """What a run keeps of its rows (``retention.*``); its statistics are kept whatever this says."""

    rows: str = "all"  # all: every case as a row; sample: sample_size cases chosen from the seed; none
    sample_size: int = 10000
    worst: int = 100  # per output, the ids and values of its largest and smallest cases
    quantile_accuracy: float = 1e-3  # relative accuracy of the percentiles when the rows are not all kept

    def __post_init__(self):
        if self.rows not in RETENTION_ROWS:
            raise ValueError(f"retention.rows: must be one of {RETENTION_ROWS}, got {self.rows!r}")
        if not _is_int(self.sample_size) or self.sample_size < 0:
            raise ValueError(f"retention.sample_size: must be an integer >= 0, got {self.sample_size!r}")
        if not _is_int(self.worst) or self.worst < 0:
            raise ValueError(f"retention.worst: must be an integer >= 0, got {self.worst!r}")
        bins_per_octave(self.quantile_accuracy)  # raises naming retention.quantile_accuracy


STOPPING_RULES = ("fixed", "decided")


@dataclass(frozen=True)
class StoppingSettings:
    """When a run stops (``stopping.*``): at ``n_samples`` (``fixed``), or at the first look of
    ``n_min 2^k`` cases where every requirement is decided and every precision target met."""

    rule: str = "fixed"
    n_min: int = 10000
    precision: tuple[PrecisionTarget, ...] = ()

    def __post_init__(self):
        if self.rule not in STOPPING_RULES:
            raise ValueError(f"stopping.rule: must be one of {STOPPING_RULES}, got {self.rule!r}")
        _positive_int("stopping.n_min", self.n_min)
        if self.precision and self.rule != "decided":
            raise ValueError("stopping.precision: waits for a precision only with stopping.rule=decided")


@dataclass(frozen=True)
class RunSettings:
    """How the cases of a run are drawn (or read) and propagated; checked on construction."""

    n_samples: int
    seed: int
    chunk_size: int
    method: str = "analytic"
    checkpoints: int = 8
    max_rejected_fraction: float = 0.05
    truth_cases: int = 200
    truth_rtol: float = 1e-10
    max_truth_fraction: float = 0.05  # method=auto: stop when more cases than this need the truth
    cases: CaseFile | None = None  # cases from a file (uncertainty=from_file) instead of sampled
    retention: RetentionSettings = RetentionSettings()
    stopping: StoppingSettings = StoppingSettings()

    def __post_init__(self):
        _positive_int("n_samples", self.n_samples)
        _positive_int("chunk_size", self.chunk_size)
        _positive_int("checkpoints", self.checkpoints)
        if self.n_samples >= 2**32:
            raise ValueError(f"n_samples: must be < 2**32 (case ids are 32-bit), got {self.n_samples}")
        if not _is_int(self.seed) or not 0 <= self.seed < 2**32:
            raise ValueError(f"seed: must be an integer in [0, 2**32), got {self.seed!r}")
        if self.method not in METHODS:
            raise ValueError(f"method: must be one of {METHODS}, got {self.method!r}")
        _fraction("max_truth_fraction", self.max_truth_fraction)
        _fraction("max_rejected_fraction", self.max_rejected_fraction)
        if not _is_int(self.truth_cases) or self.truth_cases < 0:
            raise ValueError(f"truth_check.n_cases: must be an integer >= 0, got {self.truth_cases!r}")
        if self.stopping.rule == "decided" and self.stopping.n_min > self.n_samples:
            raise ValueError(
                f"stopping.n_min: {self.stopping.n_min} is above n_samples ({self.n_samples}): no look to stop at"
            )

    @property
    def n_chunks(self) -> int:
        return -(-self.n_samples // self.chunk_size)

    @property
    def looks(self) -> tuple[int, ...]:
        """The cases at each look (one look, ``n_samples``, for ``stopping.rule=fixed``)."""
        if self.stopping.rule == "fixed":
            return (self.n_samples,)
        return look_sizes(self.stopping.n_min, self.n_samples, self.chunk_size)

    def at(self, n: int) -> "RunSettings":
        """The settings of a fixed run of the first ``n`` cases (a look's)."""
        return replace(self, n_samples=n, stopping=StoppingSettings())


@dataclass(frozen=True)
class AnalysisSettings:
    requirements: tuple[Requirement, ...] = ()
    linear: bool = True
    tolerance: float = 0.1  # the linearisation holds where std_linear / std is within 1 +- tolerance
    sobol_n_base: int = 0  # 0: no Sobol indices
    sobol_resamples: int = 100
    sobol_conf_level: float = 0.95


class Shard(NamedTuple):
    """Shard ``index`` of ``count`` computes the chunks ``c`` with ``c % count == index``."""

    index: int = 0
    count: int = 1

    def check(self) -> "Shard":
        for name, value in (("shard.count", self.count), ("shard.index", self.index)):
            if not _is_int(value):
                raise ValueError(f"{name}: must be an integer, got {value!r}")
        if self.count < 1:
            raise ValueError(f"shard.count: must be >= 1, got {self.count}")
        if not 0 <= self.index < self.count:
            raise ValueError(f"shard.index: must be in [0, shard.count) = [0, {self.count}), got {self.index}")
        return self

    def chunks(self, n_chunks: int) -> range:
        return range(self.index, n_chunks, self.count)


@dataclass(frozen=True)
class CacheSettings:
    enabled: bool = True  # JAX's persistent compilation cache
    dir: str | None = None  # None: $XDG_CACHE_HOME/spinup_mc/jax


@dataclass(frozen=True)
class AllocateSettings:
    """``pipelines/allocate.py``: the groups of dispersed inputs whose scale factor is searched."""

    groups: tuple[tuple[str, ...], ...] = ()
    rtol: float = 0.01
    scale_low: float = 0.01
    scale_high: float = 100.0


@dataclass(frozen=True)
class Settings:
    plan: Plan
    run: RunSettings
    analysis: AnalysisSettings
    shard: Shard = Shard()
    cache: CacheSettings = CacheSettings()
    progress: bool = True
    run_dir: str | None = None
    allocate: AllocateSettings = AllocateSettings()
    identity: dict = field(default_factory=dict, compare=False)  # the config stored in the run's parts

    @property
    def config_yaml(self) -> str:
        """The run's identity as YAML: what every part stores and a resumed run must match."""
        return OmegaConf.to_yaml(OmegaConf.create(self.identity))


def analysis_settings(cfg: dict, variables=REQUIREMENT_VARIABLES) -> AnalysisSettings:
    """The ``requirements`` and ``analysis`` config groups; errors name the field. ``variables``: what a
    requirement may name (a sequence's plan adds ``<output>_at_<phase>``)."""
    reqs = parse_requirements((cfg.get("requirements") or {}).get("entries"), "requirements.entries", variables)
    a = cfg.get("analysis") or {}
    sob = a.get("sobol") or {}
    tol = float(a.get("linear_tolerance", 0.1))
    if not 0 < tol < 1:
        raise ValueError(f"analysis.linear_tolerance: must be in (0, 1), got {tol}")
    n_base = sob.get("n_base", 0)
    if not _is_int(n_base) or n_base < 0 or (n_base & (n_base - 1)):
        raise ValueError(f"analysis.sobol.n_base: must be 0 (off) or a power of 2 (Sobol sequence), got {n_base!r}")
    resamples = sob.get("num_resamples", 100)
    if not _is_int(resamples) or resamples < 1:
        raise ValueError(f"analysis.sobol.num_resamples: must be a positive integer, got {resamples!r}")
    conf = float(sob.get("conf_level", 0.95))
    if not 0 < conf < 1:
        raise ValueError(f"analysis.sobol.conf_level: must be in (0, 1), got {conf}")
    return AnalysisSettings(reqs, bool(a.get("linear", True)), tol, n_base, resamples, conf)


def allocate_settings(cfg: dict, plan: Plan, analysis: AnalysisSettings) -> AllocateSettings:
    """The ``allocate`` group: every group names dispersed inputs of the plan (or ``all``)."""
    a = cfg.get("allocate") or {}
    groups = tuple(tuple(str(n) for n in g) for g in a.get("groups") or ())
    out = AllocateSettings(
        groups, float(a.get("rtol", 0.01)), float(a.get("scale_low", 0.01)), float(a.get("scale_high", 100.0))
    )
    if groups:  # only allocate.py's config has groups: the allocation module loads only for it
        from ..analysis.allocation import check_options

        check_options(plan, analysis.requirements, groups, out.rtol, out.scale_low, out.scale_high)
    return out


def _retention(cfg: dict) -> RetentionSettings:
    r = cfg.get("retention") or {}
    accuracy = r.get("quantile_accuracy", 1e-3)
    if isinstance(accuracy, bool) or not isinstance(accuracy, (int, float)):
        raise ValueError(f"retention.quantile_accuracy: must be a number, got {accuracy!r}")
    return RetentionSettings(r.get("rows", "all"), r.get("sample_size", 10000), r.get("worst", 100), float(accuracy))


def _stopping(cfg: dict, variables) -> StoppingSettings:
    st = cfg.get("stopping") or {}
    precision = parse_precision(st.get("precision"), variables)
    return StoppingSettings(st.get("rule", "fixed"), st.get("n_min", 10000), precision)


def _check_stopping(run: RunSettings, analysis: AnalysisSettings, shard: "Shard") -> None:
    if run.stopping.rule != "decided":
        return
    if not analysis.requirements:
        raise ValueError("stopping.rule: decided stops when every requirement is decided; no requirements.entries")
    if shard.count > 1:
        raise ValueError(f"stopping.rule: decided runs in one job (shard.count=1), got shard.count={shard.count}")


def _run_settings(cfg: dict) -> RunSettings:
    truth = cfg.get("truth_check") or {}
    return RunSettings(
        n_samples=cfg["n_samples"],
        seed=cfg["seed"],
        chunk_size=cfg["chunk_size"],
        method=cfg["method"],
        checkpoints=cfg.get("checkpoints", 8),
        max_rejected_fraction=cfg.get("max_rejected_fraction", 0.05),
        truth_cases=truth.get("n_cases", 200),
        truth_rtol=truth.get("rtol", 1e-10),
        max_truth_fraction=cfg.get("max_truth_fraction", 0.05),
        retention=_retention(cfg),
    )


def _plan(cfg: dict, run: RunSettings) -> tuple[Plan, RunSettings]:
    uncertainty = cfg["uncertainty"]
    if not uncertainty.get("path"):
        return make_plan(cfg["spacecraft"], cfg["maneuver"], uncertainty), run
    if uncertainty.get("dispersions") or uncertainty.get("correlated"):
        raise ValueError("uncertainty.path: cases from a file take no dispersions or correlated groups")
    plan = make_plan(cfg["spacecraft"], cfg["maneuver"], {}, column_names(uncertainty["path"]))
    spin_cutoff = cfg["maneuver"].get("cutoff", "timer") in ("spin_rate", "rate")
    cases = open_cases(uncertainty["path"], plan, plan.wz_final if spin_cutoff else None)
    return plan, replace(run, n_samples=cases.n_rows, cases=cases)


def cache_settings(cfg: dict | DictConfig) -> CacheSettings:
    """The persistent compilation cache of a config: an entry point turns it on before ``load_settings``,
    which propagates the nominal to time its burns (``dispersions.timers``)."""
    cache = cfg.get("compilation_cache") or {}
    return CacheSettings(bool(cache.get("enabled", True)), cache.get("dir"))


def _plan_text(plain: dict, run: RunSettings) -> str:
    """What a plan's solved nominal depends on (with the code): its sections, and the chunks' shape and
    checkpoints at which the closed form solves it."""
    parts = {k: plain[k] for k in ("spacecraft", "maneuver", "uncertainty")}
    text = {**parts, "chunk_size": run.chunk_size, "checkpoints": run.checkpoints}
    return json.dumps(text, sort_keys=True, default=repr)  # (repr: a library user's NumPy scalar)


def _timed(plan: Plan, run: RunSettings, solved: dict | None, plan_text: str) -> tuple[Plan, RunSettings]:
    """The plan with its timed burns' nominal durations and its train aimed at its target, from the
    closed form (``timers``, ``targets``), or from ``solved`` (``solved_nominal``: what that gave for
    the same config and code), or from this machine's record of the same plan (``memo.on_machine``: not
    for cases from a file, whose columns shape the plan); the cases file's filled columns with them."""
    record = memo.on_machine("nominal", plan_text) if solved is None and run.cases is None else None
    timed_plan = _recalled(plan, solved or memo.recall(record, plan_text))
    if timed_plan is None:
        timed_plan = aimed(timed(plan, run.chunk_size, run.checkpoints), run.checkpoints)
        if timed_plan is not plan:  # (a plan with nothing to solve keeps no record)
            memo.keep_on_machine(record, lambda where: memo.keep(where, plan_text, _solved(timed_plan)))
    if run.cases is not None and timed_plan is not plan:
        nominal = timed_plan.nominal_dict
        filled = tuple((name, nominal[name]) for name, _ in run.cases.filled)
        run = replace(run, cases=replace(run.cases, filled=filled, plan=timed_plan))
    return timed_plan, run


def solved_nominal(settings: Settings) -> dict:
    """What ``load_settings`` took from the closed form, as JSON: the plan's nominal (its timed burns, its
    aimed train) and pointing. ``load_settings(cfg, solved=...)`` takes it instead of solving again."""
    return _solved(settings.plan)


def _solved(plan: Plan) -> dict:
    pointing = plan.pointing
    return {"nominal": dict(plan.nominal), "pointing": None if pointing is None else list(pointing)}


def _recalled(plan: Plan, solved: dict | None) -> Plan | None:
    """``plan`` with ``solved``'s nominal and pointing; None without one, or with one of other inputs."""
    if solved is None or list(solved["nominal"]) != [name for name, _ in plan.nominal]:
        return None
    pointing = solved["pointing"] and Pointing(*(tuple(float(c) for c in v) for v in solved["pointing"]))
    return replace(plan, nominal=tuple((k, float(v)) for k, v in solved["nominal"].items()), pointing=pointing)


_TRAIN_KEYS = ("reference", "target", "count", "width", "fire_at", "every")


def _without_unset_trains(maneuver: dict) -> dict:
    """A maneuver without its unset pulse-train keys: the identity (and files) of before trains."""
    out = {k: v for k, v in maneuver.items() if not (k in _TRAIN_KEYS and v is None)}
    if isinstance(out.get("phases"), list):
        out["phases"] = [_without_unset_trains(p) if isinstance(p, dict) else p for p in out["phases"]]
    return out


def load_settings(cfg: dict | DictConfig, solved: dict | None = None, before_timing=None) -> Settings:
    """Validated settings from a Monte Carlo config (a ``DictConfig`` is resolved first). Every input
    error is raised here, before any case is drawn or any kernel compiled; a cases file is validated
    in one streaming pass. Then the timed burns' durations come from the closed form's nominal
    (``dispersions.timers``: the run's first programs, so turn the compilation cache on before), or
    from ``solved`` (``solved_nominal`` of the same config, by the same code). ``before_timing(plan,
    run)``: called once the config is valid, before the burns are timed (to start compiling what the
    timing does not need)."""
    plain = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
    shard = Shard(**(plain.get("shard") or {})).check()
    run = _run_settings(plain)
    plan, run = _plan(plain, run)
    analysis = analysis_settings(plain, plan.outputs + ("phi_xy_max",))  # before any case is drawn
    run = replace(run, stopping=_stopping(plain, plan.outputs))
    _check_stopping(run, analysis, shard)
    identity = {k: v for k, v in plain.items() if k not in _NOT_IDENTITY}
    if run.stopping.rule == "fixed":
        identity.pop("stopping", None)  # a fixed run's identity (and so its files) as before the rule existed
    if isinstance(identity.get("spacecraft"), dict):  # unset mass properties: the identity (and files) of before them
        unset = [k for k in PRODUCTS + TILTS if k in identity["spacecraft"] and identity["spacecraft"][k] is None]
        identity["spacecraft"] = {k: v for k, v in identity["spacecraft"].items() if k not in unset}
    if isinstance(identity.get("maneuver"), dict):
        identity["maneuver"] = _without_unset_trains(identity["maneuver"])
    if "shard" in identity:
        identity["shard"] = {"count": shard.count}  # every shard of a run has the same identity
    identity["n_samples"] = run.n_samples  # the number of rows, for cases from a file
    allocate = allocate_settings(plain, plan, analysis)
    if before_timing is not None:
        before_timing(plan, run)
    plan, run = _timed(plan, run, solved, _plan_text(plain, run))  # last: every input error is raised before it
    return Settings(
        plan=plan,
        run=run,
        analysis=analysis,
        shard=shard,
        cache=cache_settings(plain),
        progress=bool(plain.get("progress", True)),
        run_dir=plain.get("run_dir"),
        allocate=allocate,
        identity=identity,
    )

"""Structured-config schemas: a typo or a wrong type fails when Hydra composes the config."""

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING


@dataclass
class ThrusterConf:
    name: str = MISSING
    position: list[float] = MISSING  # m, body frame
    direction: list[float] = MISSING  # body frame, normalised on input
    thrust: float = MISSING  # N


@dataclass
class SpacecraftConf:
    name: str = MISSING
    Ix: float = MISSING  # kg m^2, the diagonal of the inertia matrix J in the body frame; z is the spin axis
    Iy: float = MISSING
    Iz: float = MISSING
    # J's off-diagonal entries in the body frame (kg m^2; a product P_xy = int x y dm enters as Ixy = -P_xy);
    # or (Basilisk's form) Ix, Iy, Iz principal and the principal frame turned from the body frame by
    # principal_tilt_x about body x, then principal_tilt_y about body y (rad). None: principal body axes.
    Ixy: float | None = None
    Ixz: float | None = None
    Iyz: float | None = None
    principal_tilt_x: float | None = None
    principal_tilt_y: float | None = None
    Mx: float | None = None  # N m, body-fixed (required unless torque_model=thrusters)
    My: float | None = None
    Mz: float | None = None
    wx0: float = 0.0  # rad/s
    wy0: float = 0.0
    wz0: float = MISSING
    phi_x0: float = 0.0  # rad, 3-1-2
    phi_y0: float = 0.0
    phi_z0: float = 0.0
    # "components": disperse Mx, My; "misalignment": Mt (magnitude) and theta; "thrusters": the thrusters'
    # thrust_<name>, tilt_<name>, azimuth_<name> and the centre of mass cg_x, cg_y, cg_z
    torque_model: str = "components"
    thrusters: list[ThrusterConf] = field(default_factory=list)
    cg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # m, body frame (torque_model=thrusters)


@dataclass
class PhaseConf:
    name: str = MISSING  # outputs at its end: <output>_at_<name>; its inputs: duration_<name>, thrust_scale_<name>
    kind: str = MISSING  # "final_spin" (a burn to wz_final), "duration" (a burn of `duration` s), "coast" or "pulses"
    wz_final: float | None = None  # rad/s
    duration: float | None = None  # s
    cutoff: str = "timer"  # "timer": duration from the nominal; "spin_rate" (or "rate"): each case stops at wz_final
    thrusters: list[str] | None = None  # torque_model=thrusters: the thrusters that fire (default all)
    torque: list[float] | None = None  # the torques models: its own [Mx, My, Mz] (N m; default the spacecraft's)
    thrust_scale: float = 1.0  # scales its thrust, and so its torque
    # kind: pulses (a pulse train): `count` pulses of `width` s, one every `every` revolutions, each centred on
    # the spin phase `fire_at` (deg, about the spin axis from the plane of H and maneuver.reference)
    count: int | None = None
    width: float | None = None  # s; solved with a commanded maneuver.target
    fire_at: float | None = None  # deg; solved with a commanded maneuver.target
    every: int | None = None  # default 1


@dataclass
class ManeuverConf:
    name: str = MISSING
    kind: str = "final_spin"  # "final_spin": to wz_final; "duration": for `duration` seconds
    wz_final: float | None = None  # rad/s
    duration: float | None = None  # s
    cutoff: str = "timer"  # "timer": t_f from the nominal; "spin_rate" (or "rate"): each case stops at wz_final
    phases: list[PhaseConf] = field(default_factory=list)  # a sequence of phases instead of one burn
    reference: list[float] | None = None  # the inertial direction a train's sun sensor measures from (default x)
    # the target of H: "nominal" (the nominal's end H; a train's default) or {precession, azimuth} (deg, from
    # the start's H and the reference's plane): outputs h_error and precession
    target: Any = None


@dataclass
class DistributionConf:
    dist: str = "normal"  # fixed | normal | truncnormal | uniform | lognormal
    scale: float = 0.0  # 1 sigma (uniform: half width; lognormal: std of ln x)
    relative: bool = False  # scale is a fraction of |nominal|
    low: float = -3.0  # truncnormal bounds, in sigmas
    high: float = 3.0


@dataclass
class CorrelatedConf:
    names: list[str] = MISSING
    scale: list[float] = MISSING
    correlation: list[list[float]] = MISSING
    relative: bool = False


@dataclass
class UncertaintyConf:
    name: str = MISSING
    description: str = ""
    # Dict[str, Any] so that `+uncertainty.dispersions.Iz={dist:normal,scale:0.01,relative:true}`
    # works on the command line; each entry's keys and types are checked as a DistributionConf.
    dispersions: dict[str, Any] = field(default_factory=dict)
    correlated: list[CorrelatedConf] = field(default_factory=list)
    path: str | None = None  # uncertainty=from_file: Parquet or CSV of cases, one row per case


@dataclass
class RequirementConf:
    name: str = MISSING
    variable: str = MISSING  # an output column, e.g. h_angle
    max: float | None = None  # exactly one of max (variable <= max) or min (variable >= min)
    min: float | None = None
    probability: float = MISSING  # fraction of cases that must meet it, e.g. 0.9973
    confidence: float = MISSING  # e.g. 0.95


@dataclass
class RequirementsConf:
    name: str = "none"
    description: str = ""
    entries: list[RequirementConf] = field(default_factory=list)


@dataclass
class SobolConf:
    n_base: int = 0  # SALib base sample (a power of 2); n_base * (sources + 2) cases; 0 = off
    num_resamples: int = 100  # bootstrap resamples for the confidence intervals
    conf_level: float = 0.95


@dataclass
class AnalysisConf:
    linear: bool = True  # linear covariance and budget from the Jacobian at the nominal (central differences)
    linear_tolerance: float = 0.1  # the linearisation holds where std_linear / std is in 1 +- this
    sobol: SobolConf = field(default_factory=SobolConf)


@dataclass
class TruthCheckConf:
    n_cases: int = 200  # random cases re-propagated with the numerical truth; 0 disables
    rtol: float = 1e-10


@dataclass
class CompilationCacheConf:
    enabled: bool = True  # JAX's persistent compilation cache: compile once per machine, not per run
    dir: str | None = None  # null: $XDG_CACHE_HOME/spinup_mc/jax (~/.cache/spinup_mc/jax)


@dataclass
class AllocateConf:
    # groups of dispersed inputs (the name `all`: every dispersion); pipelines/allocate.py finds, for each,
    # the largest factor on their scales with every requirement `pass`
    groups: list[list[str]] = field(default_factory=list)
    rtol: float = 0.01  # relative tolerance of the factor
    scale_low: float = 0.01  # the factors searched
    scale_high: float = 100.0


@dataclass
class RetentionConf:
    rows: str = "all"  # all | sample | none: the rows a run keeps (its statistics are always kept)
    sample_size: int = 10000  # rows=sample: cases kept, chosen from the seed (plots, truth check)
    worst: int = 100  # per output, the ids and values of its largest and smallest cases (rerun worst=)
    quantile_accuracy: float = 1.0e-3  # rows=sample|none: relative accuracy of the percentiles


@dataclass
class StoppingConf:
    rule: str = "fixed"  # fixed: n_samples cases; decided: stop at the first look where every requirement is decided
    n_min: int = 10000  # the first look (rounded up to whole chunks); then twice as many at each look
    # {variable.statistic: relative standard error}: decided also waits until each is below its target
    precision: dict[str, float] = field(default_factory=dict)


@dataclass
class ShardConf:
    index: int = 0  # this job computes the chunks c with c % count == index
    count: int = 1


@dataclass
class MonteCarloConf:
    spacecraft: SpacecraftConf = MISSING
    maneuver: ManeuverConf = MISSING
    uncertainty: UncertaintyConf = MISSING
    requirements: RequirementsConf = field(default_factory=RequirementsConf)
    analysis: AnalysisConf = field(default_factory=AnalysisConf)
    n_samples: int = 10000
    seed: int = 0
    chunk_size: int = 16384
    method: str = "auto"  # auto | analytic | bodewadt | numerical
    checkpoints: int = 8  # times per case at which the small-angle tilt is sampled
    max_rejected_fraction: float = 0.05
    max_truth_fraction: float = 0.05  # method=auto: stop when more cases need the numerical truth
    truth_check: TruthCheckConf = field(default_factory=TruthCheckConf)
    retention: RetentionConf = field(default_factory=RetentionConf)
    shard: ShardConf = field(default_factory=ShardConf)
    stopping: StoppingConf = field(default_factory=StoppingConf)
    run_dir: str | None = None  # where the parts go; default: the job's dir, the sweep dir for shards
    progress: bool = True
    gate: str = "none"  # none | fail | undecided: exit status 3 when a verdict is fail (or, undecided, not pass)
    compilation_cache: CompilationCacheConf = field(default_factory=CompilationCacheConf)
    allocate: AllocateConf = field(default_factory=AllocateConf)
    extras: dict[str, Any] = field(default_factory=dict)  # free-form notes carried into the metadata


def register() -> None:
    ConfigStore.instance().store(name="mc_schema", node=MonteCarloConf)

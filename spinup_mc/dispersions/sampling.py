"""Monte Carlo dispersions of the inputs, drawn per case from ``(seed, case_id)`` only.

Case ``i`` uses the key ``fold_in(key(seed), i)``, and each variable its own stream
``fold_in(case_key, VARIABLES.index(name))``, so a case's draw does not depend on the chunking,
on the number of workers, or on which other variables are dispersed. The keys and draws are
``jax.random``'s (threefry-2x32), computed by ``model.threefry`` in straight-line code, bit for bit.

Distributions (1-sigma convention: ``scale`` is one standard deviation, except ``uniform``):

* ``fixed``: the nominal value;
* ``normal``: nominal + scale * N(0, 1);
* ``truncnormal``: the same, truncated to ``[low, high]`` standard deviations (default -3, 3);
* ``uniform``: nominal + scale * U(-1, 1) (``scale`` is the half width);
* ``lognormal``: nominal * exp(scale * N(0, 1)) (nominal > 0 is the median, ``scale`` the std of ln x).

``relative: true`` multiplies ``scale`` by |nominal| (not for lognormal, which is relative already).
A correlated group draws a multivariate normal over several variables from their scales and a
correlation matrix. The transverse torque can be parametrised as components (Mx, My) or as a
thrust misalignment: magnitude ``Mt`` and direction ``theta`` (rad, from body x towards y).
"""

import zlib
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
import scipy.special
from jax.scipy.special import ndtr, ndtri

from ..model import noise, threefry
from ..model import thrusters as thr
from ..model.arrays import array_module
from ..model.columns import INPUTS, PRODUCTS, TILTS
from ..model.inertia import mass_form
from ..model.pointing import Pointing
from ..model.sequence import SINGLE_BURN, Sequence, at
from ..model.validation import as_columns, check_physics
from ..propagation.programs import Program
from .checks import check_mapping, fail
from .phases import (
    NOISE_DISTRIBUTIONS,
    PhaseSpec,
    check_names,
    dispersible,
    noise_inputs,
    parse_phases,
    parse_target,
    sequence_inputs,
    sequence_of,
    train_of,
    with_noise,
)

VARIABLES = (
    "Ix",
    "Iy",
    "Iz",
    "Mx",
    "My",
    "Mz",
    "Mt",
    "theta",
    "wx0",
    "wy0",
    "wz0",
    "phi_x0",
    "phi_y0",
    "phi_z0",
    "t_f",
    "Ixy",
    "Ixz",
    "Iyz",
    "principal_tilt_x",
    "principal_tilt_y",
)  # order = stream index (new variables go at the end: the streams of the others stay)
DISTRIBUTIONS = ("fixed", "normal", "truncnormal", "uniform", "lognormal")
TORQUE_MODELS = ("components", "misalignment", "thrusters")
_GROUP_STREAM = 1000  # correlated groups use streams 1000, 1001, ...
_NAMED_STREAM = 1 << 20  # a thruster's variables: streams from their names, above every other


def _stream(name: str) -> int:
    """The random stream of a variable: its place in VARIABLES, or a hash of its name (thrusters)."""
    return VARIABLES.index(name) if name in VARIABLES else _NAMED_STREAM + zlib.crc32(name.encode()) % (1 << 30)


@dataclass(frozen=True)
class Dispersion:
    name: str
    dist: str
    scale: float  # absolute
    low: float = -3.0
    high: float = 3.0
    per_pulse: bool = False  # a train's noise per pulse (``model.noise``): its input is a key


@dataclass(frozen=True)
class CorrelatedGroup:
    names: tuple[str, ...]
    factor: tuple[tuple[float, ...], ...]  # L with L L^T = covariance (absolute units)


@dataclass(frozen=True)
class Plan:
    """Everything sampling needs, validated and hashable (a static argument of the jit)."""

    nominal: tuple[tuple[str, float], ...]
    dispersions: tuple[Dispersion, ...]
    groups: tuple[CorrelatedGroup, ...]
    torque_model: str
    wz_final: float | None  # set when t_f follows each case's spin rate (cutoff: spin_rate)
    thrusters: tuple[thr.Thruster, ...] = ()  # torque_model: thrusters
    phases: tuple[PhaseSpec, ...] = ()  # maneuver.phases; () for a single burn
    mass: tuple[str, ...] = ()  # the mass-property inputs (PRODUCTS or TILTS); () for principal body axes
    timer: float | None = None  # a single burn timed to end the nominal at this spin (cutoff: timer)
    target: object = None  # ``targets.parse_target``'s: "nominal", (precession, azimuth) rad, or None
    pointing: Pointing | None = None  # the target's direction and the nominal's start H (``targets.aimed``)

    @property
    def nominal_dict(self):
        return dict(self.nominal)

    @property
    def sequence(self) -> Sequence:
        return sequence_of(self.phases, self.mass, self.pointing)

    @property
    def inputs(self) -> tuple[str, ...]:
        """The kernel's input columns (``INPUTS`` for a single burn)."""
        return self.sequence.inputs

    @property
    def outputs(self) -> tuple[str, ...]:
        """The output columns: ``OUTPUTS``, ``<output>_at_<phase>`` for a sequence, and ``POINTING``
        with a target (known before ``targets.aimed`` sets its direction: a pointing yet to come)."""
        sequence = self.sequence
        if self.target is not None and self.pointing is None:
            sequence = sequence._replace(pointing=Pointing(None, None))
        return sequence.outputs

    @property
    def timers(self) -> tuple[tuple[str, str, float, str], ...]:
        """The timed burns, ``(duration column, output of its end spin, target spin, its torque's z
        column)`` each, in phase order (``timers.timed`` sets their nominal durations)."""
        if not self.phases:
            return (("t_f", "wz", self.timer, "Mz"),) if self.timer is not None else ()
        last = self.phases[-1].name
        return tuple(
            (p.duration, "wz" if p.name == last else at("wz", p.name), p.timer, p.applied[2])
            for p in self.phases
            if p.timer is not None
        )

    @property
    def dispersed(self) -> tuple[str, ...]:
        names = [d.name for d in self.dispersions if d.dist != "fixed"]
        return tuple(names + [n for g in self.groups for n in g.names])


_fail, _mapping = fail, check_mapping


def mass_inputs(spacecraft, varying=()) -> tuple[str, ...]:
    """The mass-property inputs of a spacecraft (``PRODUCTS``, ``TILTS`` or none): those of its
    nonzero entries, or of the ``varying`` names (dispersed, or a case file's columns). A spacecraft
    without any takes its principal axes as the body axes (today's kernel, bit for bit)."""
    for k in PRODUCTS + TILTS:
        if spacecraft.get(k) is not None:
            _number(spacecraft[k], f"spacecraft.{k}", "kg m^2" if k in PRODUCTS else "rad")
    given = [k for k in PRODUCTS + TILTS if spacecraft.get(k) not in (None, 0, 0.0)]
    named = given + [k for k in varying if k in PRODUCTS + TILTS]
    try:
        return mass_form(named)
    except ValueError as err:
        field = f"spacecraft.{given[0]}" if given else "uncertainty"
        _fail(field, str(err))


def nominal_inputs(spacecraft, maneuver, mass=()):
    """Nominal input columns (1 case) and t_f from the maneuver; checked against the model."""
    values = {k: float(spacecraft.get(k) or 0.0) for k in INPUTS + mass if k != "t_f"}
    kind = maneuver.get("kind", "final_spin")
    if kind == "duration":
        t_f = float(maneuver["duration"])
    elif kind == "final_spin":
        wz_f = float(maneuver["wz_final"])
        if values["Mz"] == 0 or (wz_f - values["wz0"]) * values["Mz"] <= 0:
            _fail(
                "maneuver.wz_final",
                f"{wz_f} rad/s cannot be reached from wz0 = {values['wz0']} "
                f"rad/s with Mz = {values['Mz']} N m (sign of Mz)",
            )
        t_f = (wz_f - values["wz0"]) * spacecraft["Iz"] / values["Mz"]
    else:
        _fail("maneuver.kind", f"must be 'final_spin' or 'duration', got {kind!r}")
    values["t_f"] = t_f
    try:
        check_physics({k: np.array([v]) for k, v in values.items()}, SINGLE_BURN._replace(mass=mass))
    except ValueError as err:
        raise ValueError(f"spacecraft (nominal): {err}") from None
    return values


_DISPERSION_KEYS = ("dist", "scale", "relative", "low", "high")


def _dispersion(name, spec, nominal, per_pulse=False):
    field = f"uncertainty.dispersions.{name}"
    _mapping(spec, field, _DISPERSION_KEYS)
    dist = spec.get("dist", "normal")
    if dist not in DISTRIBUTIONS:
        _fail(f"{field}.dist", f"unknown distribution {dist!r}; expected one of {DISTRIBUTIONS}")
    if per_pulse and (dist not in NOISE_DISTRIBUTIONS or spec.get("relative")):
        _fail(
            f"{field}.{'relative' if dist in NOISE_DISTRIBUTIONS else 'dist'}",
            f"a noise per pulse is drawn about 0 in absolute units (s; a fraction of the thrust): one of "
            f"{NOISE_DISTRIBUTIONS[1:]}, not relative",
        )
    if dist == "fixed":
        return Dispersion(name, dist, 0.0)
    scale = float(spec.get("scale", 0.0))
    if not scale > 0:
        _fail(f"{field}.scale", f"must be > 0, got {scale}")
    relative = bool(spec.get("relative", False))
    if dist == "lognormal":
        if relative:
            _fail(f"{field}.relative", "lognormal is relative already (scale = std of ln x)")
        if not nominal > 0:
            _fail(field, f"lognormal needs a nominal > 0, got {nominal}")
    elif relative:
        if nominal == 0:
            _fail(f"{field}.relative", "a relative scale needs a nonzero nominal")
        scale *= abs(nominal)
    low, high = float(spec.get("low", -3.0)), float(spec.get("high", 3.0))
    if dist == "truncnormal" and not low < high:
        _fail(f"{field}.low", f"truncation bounds must satisfy low < high, got [{low}, {high}]")
    return Dispersion(name, dist, scale, low, high, per_pulse)


def _noise_nominals(phases, disp_specs, group_specs, nominal) -> tuple[str, ...]:
    """The trains' noise inputs (``phases.noise_inputs``), their nominal 0 (no noise) set in ``nominal``;
    none may be in a correlated group (each pulse draws its own)."""
    names = noise_inputs(phases)
    for i, g in enumerate(group_specs):
        for name in set(g.get("names") or ()) & set(names):
            _fail(f"uncertainty.correlated[{i}].names", f"{name!r} is a noise per pulse: each pulse draws its own")
    nominal.update({n: 0.0 for n in names if n in disp_specs})
    return names


def _noise_scales(phases, dispersions, nominal) -> None:
    """Set the nominal of each dispersed noise's scale input (``PhaseSpec.noise_scale``): its ``scale``."""
    for d in dispersions:
        if d.per_pulse and d.dist != "fixed":
            nominal[train_of(phases, d.name).noise_scale(d.name)] = d.scale


def _group(i, spec, nominal):
    field = f"uncertainty.correlated[{i}]"
    names = tuple(spec["names"])
    scales = np.asarray(spec["scale"], dtype=float)
    corr = np.asarray(spec["correlation"], dtype=float)
    n = len(names)
    if scales.shape != (n,) or corr.shape != (n, n):
        _fail(field, f"needs {n} scales and an {n}x{n} correlation matrix")
    if not np.all(scales > 0):
        _fail(f"{field}.scale", f"must all be > 0, got {scales.tolist()}")
    if spec.get("relative", False):
        absn = np.abs([nominal[k] for k in names])
        if np.any(absn == 0):
            _fail(f"{field}.relative", "a relative scale needs nonzero nominals")
        scales = scales * absn
    if not (np.allclose(corr, corr.T) and np.allclose(np.diag(corr), 1.0) and np.all(np.abs(corr) <= 1)):
        _fail(f"{field}.correlation", "must be symmetric with unit diagonal and entries in [-1, 1]")
    vals, vecs = np.linalg.eigh(corr)
    if vals.min() < -1e-10:
        _fail(f"{field}.correlation", f"must be positive semi-definite (eigenvalue {vals.min():.3g})")
    root = vecs * np.sqrt(np.clip(vals, 0, None))  # root @ root.T = corr, also when singular
    factor = scales[:, None] * root
    return CorrelatedGroup(names, tuple(map(tuple, factor)))


_THRUSTER_KEYS = ("name", "position", "direction", "thrust")


def _number(value, field, what):
    if value is None or value == "???" or isinstance(value, bool):
        _fail(field, f"missing ({what})")
    try:
        out = float(value)
    except (TypeError, ValueError):
        _fail(field, f"must be a number ({what}), got {value!r}")
    if not np.isfinite(out):
        _fail(field, f"must be finite, got {out}")
    return out


def _vector(value, field, what):
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        _fail(field, f"must be three numbers [x, y, z] ({what}), got {value!r}")
    return tuple(_number(v, f"{field}[{k}]", what) for k, v in enumerate(value))


def _thrusters(spacecraft) -> tuple[tuple[thr.Thruster, ...], dict[str, float]]:
    """The validated thrusters of ``spacecraft.thrusters`` and the nominals of their inputs and the cg."""
    entries = spacecraft.get("thrusters") or []
    if not entries:
        _fail("spacecraft.thrusters", "torque_model=thrusters needs at least one thruster")
    out, values = [], {}
    for i, e in enumerate(entries):
        field = f"spacecraft.thrusters[{i}]"
        _mapping(e, field, _THRUSTER_KEYS)
        name = e.get("name")
        if not isinstance(name, str) or not name.isidentifier():
            _fail(f"{field}.name", f"must be a name of letters, digits and _, got {name!r}")
        if name in {t.name for t in out}:
            _fail(f"{field}.name", f"{name!r} is used twice")
        position = _vector(e.get("position"), f"{field}.position", "m, body frame")
        d = np.asarray(_vector(e.get("direction"), f"{field}.direction", "body frame"))
        if not np.linalg.norm(d) > 0:
            _fail(f"{field}.direction", "must not be zero")
        out.append(thr.Thruster(name, position, tuple(float(x) for x in d / np.linalg.norm(d))))
        thrust, tilt, azimuth = thr.variables(name)
        values.update({thrust: _number(e.get("thrust"), f"{field}.thrust", "N"), tilt: 0.0, azimuth: 0.0})
    values.update(zip(thr.CG, _vector(spacecraft.get("cg") or [0.0, 0.0, 0.0], "spacecraft.cg", "m")))
    return tuple(out), values


def _torque(spacecraft, model):
    """``(spacecraft with its nominal Mx, My, Mz, thrusters, their inputs' nominals)``."""
    if model != "thrusters":
        for k in ("Mx", "My", "Mz"):
            if spacecraft.get(k) is None:
                _fail(f"spacecraft.{k}", f"missing (N m; torque_model={model})")
        return spacecraft, (), {}
    given = [k for k in ("Mx", "My", "Mz") if spacecraft.get(k) is not None]
    if given:
        _fail(f"spacecraft.{given[0]}", "torque_model=thrusters derives Mx, My, Mz from the thrusters; leave them out")
    thrusters, values = _thrusters(spacecraft)
    torque = dict(zip(("Mx", "My", "Mz"), (float(m) for m in thr.torque(values, thrusters))))
    return {**spacecraft, **torque}, thrusters, values


def _single_burn(spacecraft, maneuver, model, thruster_nominal, mass):
    """``(nominal, allowed, wz_final, phases, timer)`` of a one-burn maneuver (no ``phases``)."""
    nominal = nominal_inputs(spacecraft, maneuver, mass)
    nominal.update(thruster_nominal)
    _misalignment(nominal)
    cutoff = maneuver.get("cutoff", "timer")
    if cutoff == "rate":
        cutoff = "spin_rate"
    if cutoff not in ("timer", "spin_rate") or (cutoff == "spin_rate" and maneuver.get("kind") == "duration"):
        _fail("maneuver.cutoff", "must be 'timer', or 'spin_rate' (also 'rate') with kind 'final_spin'")
    # the torque's other parametrisations are derived, never dispersed
    unused = {
        "components": ("Mt", "theta"),
        "misalignment": ("Mx", "My"),
        "thrusters": ("Mx", "My", "Mz", "Mt", "theta"),
    }[model]
    if cutoff == "spin_rate":
        unused = unused + ("t_f",)
    allowed = [v for v in VARIABLES if v not in unused + _other_mass(mass)] + list(thruster_nominal)
    wz_final = float(maneuver["wz_final"]) if maneuver.get("kind", "final_spin") == "final_spin" else None
    return nominal, allowed, wz_final if cutoff == "spin_rate" else None, (), wz_final if cutoff == "timer" else None


def _misalignment(nominal):
    nominal["Mt"] = float(np.hypot(nominal["Mx"], nominal["My"]))
    nominal["theta"] = float(np.arctan2(nominal["My"], nominal["Mx"]))


_BODY = ("Ix", "Iy", "Iz", "wx0", "wy0", "wz0", "phi_x0", "phi_y0", "phi_z0")


def _other_mass(mass) -> tuple[str, ...]:
    """The mass-property variables of the form a plan does not take."""
    return TILTS if mass == PRODUCTS else PRODUCTS if mass == TILTS else PRODUCTS + TILTS


def _sequence(spacecraft, maneuver, model, thrusters, thruster_nominal, mass):
    """``(nominal, allowed, None, phases, None)`` of a maneuver with ``phases``."""
    nominal = {k: float(spacecraft.get(k) or 0.0) for k in _BODY + ("Mx", "My", "Mz") + mass}
    nominal.update(thruster_nominal)
    _misalignment(nominal)
    phases, values = parse_phases(maneuver, nominal, model, thrusters)
    nominal.update(values)
    allowed = list(_BODY + mass) + dispersible(phases, model, thrusters)
    check_names(phases, allowed)
    cols = sequence_inputs({k: np.array([v]) for k, v in nominal.items()}, phases, thrusters)
    sequence = sequence_of(phases, mass)
    try:
        check_physics({k: np.asarray(cols[k]) for k in sequence.inputs}, sequence)
    except ValueError as err:
        raise ValueError(f"spacecraft and maneuver (nominal): {err}") from None
    nominal.update({k: float(cols[k][0]) for k in sequence.inputs})  # the derived torques and t_f too
    return nominal, allowed, None, phases, None


def make_plan(spacecraft, maneuver, uncertainty, columns=()) -> Plan:
    """Validate the three config groups (plain dicts) and build the sampling plan (``columns``: a
    case file's, which may hold mass properties the spacecraft does not)."""
    model = spacecraft.get("torque_model", "components")
    if model not in TORQUE_MODELS:
        _fail("spacecraft.torque_model", f"must be one of {TORQUE_MODELS}, got {model!r}")
    spacecraft, thrusters, thruster_nominal = _torque(spacecraft, model)
    disp_specs = dict(uncertainty.get("dispersions") or {})
    group_specs = list(uncertainty.get("correlated") or [])
    dispersed = [k for k, v in disp_specs.items() if not (isinstance(v, dict) and v.get("dist") == "fixed")]
    grouped = [n for g in group_specs if isinstance(g, dict) for n in (g.get("names") or ())]
    mass = mass_inputs(spacecraft, dispersed + grouped + list(columns))
    if maneuver.get("phases"):
        nominal, allowed, wz_final, phases, timer = _sequence(
            spacecraft, maneuver, model, thrusters, thruster_nominal, mass
        )
    else:
        nominal, allowed, wz_final, phases, timer = _single_burn(spacecraft, maneuver, model, thruster_nominal, mass)
    seen = []
    for name in list(disp_specs) + [n for g in group_specs for n in g["names"]]:
        if name not in allowed:
            what = "is not an input of this maneuver" if phases else "cannot be dispersed here"
            _fail(f"uncertainty: {name}", f"{what}; allowed: {allowed}")
        if name in seen:
            _fail(f"uncertainty: {name}", "is dispersed twice")
        if disp_specs.get(name, {}).get("dist") != "fixed":
            seen.append(name)
    per_pulse = _noise_nominals(phases, disp_specs, group_specs, nominal)
    dispersions = tuple(_dispersion(k, v, nominal[k], k in per_pulse) for k, v in disp_specs.items())
    groups = tuple(_group(i, g, nominal) for i, g in enumerate(group_specs))
    phases = with_noise(phases, dispersions)
    _noise_scales(phases, dispersions, nominal)
    target = parse_target(maneuver, phases)
    return Plan(tuple(nominal.items()), dispersions, groups, model, wz_final, thrusters, phases, mass, timer, target)


def inverse_cdf(d: Dispersion, u, nominal):
    """The value of quantile ``u`` in (0, 1) of a dispersion (for samples drawn in the unit cube)."""
    if d.dist == "fixed":
        return nominal + 0.0 * u
    if d.dist == "uniform":
        return nominal + d.scale * (2.0 * u - 1.0)
    if d.dist == "truncnormal":
        lo, hi = ndtr(d.low), ndtr(d.high)
        return nominal + d.scale * ndtri(lo + (hi - lo) * u)
    z = ndtri(u)
    return nominal * jnp.exp(d.scale * z) if d.dist == "lognormal" else nominal + d.scale * z


def _truncnorm_variance(a: float, b: float) -> float:
    """The variance of N(0, 1) truncated to ``[a, b]``, either bound possibly infinite: scipy.stats'
    ``truncnorm.var`` by the same steps (the same bits for bounds across 0), without importing
    scipy.stats (a second)."""
    sp = scipy.special
    lo, hi = (-b, -a) if a > 0 else (a, b)  # an upper tail's mass from its mirror image: no cancellation
    if hi <= 0:  # in the lower tail: in logs
        log_mass = sp.log_ndtr(hi) + np.log1p(-np.exp(sp.log_ndtr(lo) - sp.log_ndtr(hi)))
    else:  # across 0: one minus both tails
        log_mass = sp.log1p(-sp.ndtr(lo) - sp.ndtr(-hi))
    ends = np.array([a, b])  # one array, as scipy has them: NumPy's exp of an array and of a scalar may differ
    pdf = np.exp(-(ends**2) / 2.0 - np.log(np.sqrt(2 * np.pi)) - log_mass)
    offsets = np.where(pdf != 0, ends - (pdf[0] - pdf[1]), 0.0)  # 0 at an infinite bound, not inf * 0
    return float(1.0 + np.sum(pdf * np.array([1.0, -1.0]) * offsets))


def variance(d: Dispersion, nominal) -> float:
    """The exact variance of a dispersion."""
    if d.dist == "fixed":
        return 0.0
    if d.dist == "uniform":
        return d.scale**2 / 3.0
    if d.dist == "truncnormal":
        return d.scale**2 * _truncnorm_variance(d.low, d.high)
    if d.dist == "lognormal":
        return nominal**2 * float(np.expm1(d.scale**2) * np.exp(d.scale**2))
    return d.scale**2


def _drawn(plan: Plan) -> list[Dispersion]:
    """The dispersions that draw (not ``fixed``), in ``plan.dispersions``' order: the first draws."""
    return [d for d in plan.dispersions if d.dist != "fixed"]


def _draws(plan: Plan) -> tuple[tuple[int, int], ...]:
    """``(stream, element)`` of each draw of a case: each of ``_drawn``'s first, then each correlated
    group's elements (one stream per group)."""
    first = tuple((_stream(d.name), 0) for d in _drawn(plan))
    return first + tuple((_GROUP_STREAM + i, j) for i, g in enumerate(plan.groups) for j in range(len(g.names)))


def _case_keys_of(seed, case_ids):
    """Each case's key, ``fold_in(key(seed), case_id)``: a program of its own, so that it is hashed once
    a case (in one fusion with the bits, XLA hashed it again for every draw: 30 hashes a case of 10
    draws where 21 are needed, and 111 against 87 ns a case)."""
    return threefry.fold_in(threefry.key(seed), case_ids)


def _bits_of(case, draws):
    """The 64 bits of each draw (rows) of each case (columns) of the ``case`` keys. A program of its
    own, so that XLA hashes each stream once (fused into the draws, it copies the hashes into every
    one of them), and one that depends on the streams only: plans that disperse the same variables
    share it."""
    streams = sorted({s for s, _ in draws})
    k1, k2 = threefry.fold_in(case, np.array(streams, np.uint32)[:, None])
    row = np.array([streams.index(s) for s, _ in draws], np.int64)
    return threefry.bits64((k1[row], k2[row]), np.array([j for _, j in draws], np.uint32)[:, None])


def _case_values(plan: Plan, bits):
    """A case's inputs from the bits of its draws (``_draws``): each ``jax.random``'s draw of its bits."""
    values = {k: jnp.asarray(v) for k, v in plan.nominal}
    drawn = _drawn(plan)
    for i, d in enumerate(drawn):
        if d.per_pulse:
            values[d.name] = noise.key_value(bits[i])
        else:
            u = threefry.from_bits(bits[i], *noise.unit_interval(d.dist))
            values[d.name] = noise.from_uniform(d, u, values[d.name])
    at = len(drawn)
    for g in plan.groups:
        z = threefry.normal_of(threefry.from_bits(bits[at : at + len(g.names)], threefry.NORMAL_LOW, 1.0))
        delta = jnp.asarray(g.factor) @ z  # z: jax.random.normal(key, (len(g.names),))
        at += len(g.names)
        for j, name in enumerate(g.names):
            values[name] = values[name] + delta[j]
    return to_kernel(plan, values)


def to_kernel(plan: Plan, values):
    """``kernel_inputs`` of ``plan``."""
    return kernel_inputs(values, plan.torque_model, plan.wz_final, plan.thrusters, plan.phases)


def nominal_columns(plan: Plan, n: int = 1) -> dict[str, np.ndarray]:
    """The plan's nominal as validated kernel-input columns of ``n`` equal rows."""
    cols = to_kernel(plan, {k: np.full(n, v) for k, v in plan.nominal})
    return as_columns({k: np.asarray(cols[k], dtype=np.float64) for k in plan.inputs}, plan.sequence)


def kernel_inputs(values, torque_model="components", wz_final=None, thrusters=(), phases=()):
    """The kernel's inputs from the sampled variables (shared by the sampler, the linearisation and
    the Sobol samples): the torque components of a misalignment or of the thrusters, and t_f when
    the burn ends at the target spin rate instead of at the nominal time; for a sequence of
    ``phases``, every phase's torque and duration (``phases.sequence_inputs``)."""
    values = dict(values)
    if torque_model == "misalignment":
        xp = array_module(values["theta"])
        values["Mx"] = values["Mt"] * xp.cos(values["theta"])
        values["My"] = values["Mt"] * xp.sin(values["theta"])
    if phases:
        return sequence_inputs(values, phases, thrusters)
    if torque_model == "thrusters":
        values["Mx"], values["My"], values["Mz"] = thr.torque(values, thrusters)
    if wz_final is not None:  # burn until the spin rate reaches wz_final
        values["t_f"] = (wz_final - values["wz0"]) * values["Iz"] / values["Mz"]
    return values


def _draw_of(bits, plan: Plan):
    return jax.vmap(lambda b: _case_values(plan, b), in_axes=1)(bits)


# traced once per machine (``propagation.programs``): a warm process loads them without tracing
_case_keys, _bits, _draw = Program(_case_keys_of), Program(_bits_of), Program(_draw_of)


def derived_inputs(plan: Plan) -> tuple[str, ...]:
    """The torques ``kernel_inputs`` computes from the physical inputs (never sampled or read)."""
    if plan.phases:
        derived = [c for p in plan.phases if p.fires for c in p.applied]
        total = ["t_f"] if "t_f" in plan.inputs else []  # (none with a train)
        return tuple(derived + [p.duration for p in plan.phases if p.wz_final is not None] + total)
    return {"components": (), "misalignment": ("Mx", "My"), "thrusters": ("Mx", "My", "Mz")}[plan.torque_model]


def physical_inputs(plan: Plan) -> tuple[str, ...]:
    """The sampled variables the kernel inputs are derived from (kept in the parts beside them)."""
    if plan.phases:
        drawn = set(plan.inputs + noise_inputs(plan.phases))  # (a noise's key is an input where dispersed)
        return tuple(v for v in dispersible(plan.phases, plan.torque_model, plan.thrusters) if v not in drawn)
    if plan.torque_model == "misalignment":
        return ("Mt", "theta")
    if plan.torque_model == "thrusters":
        return tuple(v for t in plan.thrusters for v in thr.variables(t.name)) + thr.CG
    return ()


PIECE = 16384  # the sampler's largest shape (a run's default chunk): larger batches go in pieces of it
SMALLEST = 1024  # and its smallest: pieces in between are padded to a power of two


def _piece_size(n: int) -> int:
    """The shape a piece of ``n`` cases is drawn at: the sampler's programs compile for five shapes, not
    for every chunk size and batch (a draw depends on its case id alone, never on the shape)."""
    return min(PIECE, max(SMALLEST, 1 << max(n - 1, 0).bit_length()))


def sample(plan: Plan, seed: int, case_ids) -> dict[str, np.ndarray]:
    """Inputs (``plan.inputs`` and the ``physical_inputs``) for the given case ids, as NumPy columns."""
    ids = np.asarray(case_ids, dtype=np.uint32)  # NumPy in: no op-by-op dispatch
    names = plan.inputs + physical_inputs(plan)
    pieces = []
    for start in range(0, max(len(ids), 1), PIECE):
        piece = ids[start : start + PIECE]
        out = _draw(piece_bits(plan, seed, piece), plan=plan)
        pieces.append({k: np.asarray(out[k])[: len(piece)] for k in names})
    return pieces[0] if len(pieces) == 1 else {k: np.concatenate([p[k] for p in pieces]) for k in names}


def piece_bits(plan: Plan, seed: int, ids: np.ndarray):
    """The bits of the draws of the case ``ids`` (at most ``PIECE``), padded to their piece's shape (the
    padding's draws are dropped): the sampler's first two programs, which depend on the plan's draws and
    not on its nominal, so a plan's timing leaves them as they are."""
    padded = np.zeros(_piece_size(len(ids)), np.uint32)
    padded[: len(ids)] = ids
    return _bits(_case_keys(np.uint32(seed), padded), draws=_draws(plan))

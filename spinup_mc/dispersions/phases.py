"""The phases of a maneuver sequence (``maneuver.phases``): their validated specs, the inputs each one
adds, and the map from the sampled variables to every phase's torque and duration.

A phase is ``{name, kind, ...}``: ``kind: final_spin`` (``wz_final``, ``cutoff: timer | spin_rate``,
``rate`` the same as ``spin_rate``) or ``kind: duration`` (``duration``, s) is a burn; ``kind: coast``
(``duration``) has no torque. A burn's torque is the spacecraft's: in the torques models its own
``torque: [Mx, My, Mz]`` or the spacecraft's (shared with every phase that uses it), with
``torque_model: thrusters`` the ``thrusters`` that fire (default all); ``thrust_scale`` (default 1)
scales it. Inputs a phase adds: ``duration_<phase>`` (unless the burn stops at its spin rate),
``thrust_scale_<phase>`` and, with its own torque, ``Mx_<phase>, My_<phase>, Mz_<phase>``; a
thruster's and the centre of mass's inputs are the same physical error in every phase.
"""

from dataclasses import dataclass

import numpy as np

from ..model import thrusters as thr
from ..model.sequence import BURN, COAST, SINGLE_BURN, Sequence
from .checks import check_mapping, fail

PHASE_KINDS = ("final_spin", "duration", "coast")
_KEYS = ("name", "kind", "wz_final", "duration", "cutoff", "thrusters", "torque", "thrust_scale")
_CUTOFFS = ("timer", "spin_rate", "rate")
SPACECRAFT, OWN, THRUSTERS = "spacecraft", "own", "thrusters"


@dataclass(frozen=True)
class PhaseSpec:
    name: str
    kind: str  # BURN or COAST
    torque: str | None = None  # SPACECRAFT, OWN or THRUSTERS (burns)
    thrusters: tuple[str, ...] = ()  # THRUSTERS: the ones that fire
    wz_final: float | None = None  # set where the burn stops at this spin rate (its duration derived)
    timer: float | None = None  # set where the burn is timed to end the nominal at this spin (``timers``)

    @property
    def duration(self) -> str:
        return f"duration_{self.name}"

    @property
    def scale(self) -> str:
        return f"thrust_scale_{self.name}"

    @property
    def own_torque(self) -> tuple[str, str, str]:
        return tuple(f"M{a}_{self.name}" for a in "xyz")

    @property
    def applied(self) -> tuple[str, str, str]:
        """The kernel's columns of its torque (N m, after ``thrust_scale``)."""
        return tuple(f"torque_{a}_{self.name}" for a in "xyz")


def sequence_of(specs) -> Sequence:
    """The model's sequence of the phases ``specs`` (``SINGLE_BURN`` for none)."""
    return Sequence.of(*((s.name, s.kind) for s in specs)) if specs else SINGLE_BURN


_fail = fail


def _number(value, field, rule_ok, rule):
    if value is None or isinstance(value, bool):
        _fail(field, f"missing ({rule})")
    try:
        out = float(value)
    except (TypeError, ValueError):
        _fail(field, f"must be a number ({rule}), got {value!r}")
    if not (np.isfinite(out) and rule_ok(out)):
        _fail(field, f"must be {rule}, got {out}")
    return out


def _check_keys(entry, field, kind):
    check_mapping(entry, field, _KEYS)
    given = {k for k, v in entry.items() if v is not None}
    banned = {"coast": ("wz_final", "thrusters", "torque"), "duration": ("wz_final",), "final_spin": ("duration",)}
    for key in banned[kind]:
        if key in given:
            _fail(f"{field}.{key}", f"not a key of kind {kind!r}")
    if kind == "coast" and entry.get("thrust_scale") not in (None, 1, 1.0):
        _fail(f"{field}.thrust_scale", "a coast has no thrust")


def _torque_source(entry, field, model, thruster_names):
    """``(source, thrusters, own torque or None)`` of a burn."""
    if model == "thrusters":
        if entry.get("torque") is not None:
            _fail(f"{field}.torque", "torque_model=thrusters derives the torque: name the `thrusters` that fire")
        names = entry.get("thrusters")
        names = list(thruster_names) if names is None else list(names)
        if not names:
            _fail(f"{field}.thrusters", "a burn needs at least one thruster")
        for name in names:
            if name not in thruster_names:
                _fail(
                    f"{field}.thrusters", f"{name!r} is not a thruster of the spacecraft; thrusters: {thruster_names}"
                )
        if len(set(names)) != len(names):
            _fail(f"{field}.thrusters", f"a thruster is named twice: {names}")
        return THRUSTERS, tuple(names), None
    if entry.get("thrusters") is not None:
        _fail(f"{field}.thrusters", f"needs torque_model=thrusters (the spacecraft's is {model})")
    torque = entry.get("torque")
    if torque is None:
        return SPACECRAFT, (), None
    if not isinstance(torque, (list, tuple)) or len(torque) != 3:
        _fail(f"{field}.torque", f"must be three numbers [Mx, My, Mz] (N m), got {torque!r}")
    return OWN, (), tuple(_number(v, f"{field}.torque[{i}]", lambda _: True, "N m") for i, v in enumerate(torque))


def parse_phases(maneuver, nominal, model, thrusters) -> tuple[tuple[PhaseSpec, ...], dict[str, float]]:
    """The validated phases of ``maneuver.phases`` and the nominal values of the inputs they add.
    ``nominal``: the spacecraft's nominal inputs (with its torque and thrusters' inputs)."""
    entries = maneuver.get("phases")
    if not isinstance(entries, (list, tuple)) or not entries:
        _fail("maneuver.phases", f"must be a non-empty list of phases, got {entries!r}")
    for key in ("wz_final", "duration"):
        if maneuver.get(key) is not None:
            _fail(f"maneuver.{key}", "a maneuver with phases gives it in each phase")
    by_name = {t.name: t for t in thrusters}
    specs, values, seen = [], {}, set()
    spin = nominal["wz0"]
    for i, entry in enumerate(entries):
        field = f"maneuver.phases[{i}]"
        kind = entry.get("kind") if isinstance(entry, dict) else None
        if kind not in PHASE_KINDS:
            _fail(f"{field}.kind", f"must be one of {PHASE_KINDS}, got {kind!r}")
        _check_keys(entry, field, kind)
        name = entry.get("name")
        if not isinstance(name, str) or not name.isidentifier():
            _fail(f"{field}.name", f"must be a name of letters, digits and _, got {name!r}")
        if name in seen:
            _fail(f"{field}.name", f"{name!r} is used twice")
        seen.add(name)
        if kind == "coast":
            spec = PhaseSpec(name, COAST)
            values[spec.duration] = _number(entry.get("duration"), f"{field}.duration", lambda v: v >= 0, ">= 0 (s)")
            specs.append(spec)
            continue
        source, names, own = _torque_source(entry, field, model, list(by_name))
        scale = _number(entry.get("thrust_scale", 1.0), f"{field}.thrust_scale", lambda v: v > 0, "> 0")
        if source == THRUSTERS:
            base = thr.torque(nominal, [by_name[n] for n in names])
        else:
            base = own if source == OWN else (nominal["Mx"], nominal["My"], nominal["Mz"])
        mz = scale * float(base[2])
        cutoff = entry.get("cutoff") or "timer"
        if cutoff not in _CUTOFFS or (cutoff != "timer" and kind == "duration"):
            _fail(f"{field}.cutoff", "must be 'timer', or 'spin_rate' (also 'rate') with kind 'final_spin'")
        spec = PhaseSpec(name, BURN, source, names)
        if kind == "duration":
            duration = _number(entry.get("duration"), f"{field}.duration", lambda v: v >= 0, ">= 0 (s)")
        else:
            wz_f = _number(entry.get("wz_final"), f"{field}.wz_final", lambda _: True, "rad/s")
            if mz == 0 or (wz_f - spin) * mz <= 0:
                _fail(
                    f"{field}.wz_final",
                    f"{wz_f} rad/s cannot be reached from the phase's start spin {spin:.6g} rad/s with its "
                    f"torque Mz = {mz:.6g} N m (sign of Mz)",
                )
            duration = (wz_f - spin) * nominal["Iz"] / mz  # eq. (4): ``timers`` refines it
            spec = PhaseSpec(name, BURN, source, names, *((None, wz_f) if cutoff == "timer" else (wz_f, None)))
        values[spec.duration] = duration
        values[spec.scale] = scale
        if source == OWN:
            values.update(zip(spec.own_torque, own))
        spin = spin + mz * duration / nominal["Iz"]
        specs.append(spec)
    return tuple(specs), values


def dispersible(specs, model, thrusters) -> list[str]:
    """The inputs of a sequence that may be dispersed, besides the body and its initial state."""
    out = []
    if any(s.torque == SPACECRAFT for s in specs):
        out += ["Mx", "My", "Mz"] if model == "components" else ["Mt", "theta", "Mz"]
    firing = {n for s in specs for n in s.thrusters}
    if firing:
        out += [v for t in thrusters if t.name in firing for v in thr.variables(t.name)] + list(thr.CG)
    for s in specs:
        out += list(s.own_torque) if s.torque == OWN else []
        out += [s.scale] if s.kind == BURN else []
        out += [s.duration] if s.wz_final is None else []
    return out


def check_names(specs, names) -> None:
    """No input name may mean two things (a thruster named ``scale_x`` and a phase ``x`` would both
    read ``thrust_scale_x``)."""
    counts = {}
    for n in list(names) + [c for s in specs for c in (s.applied if s.kind == BURN else ())]:
        counts[n] = counts.get(n, 0) + 1
    twice = sorted(n for n, k in counts.items() if k > 1)
    if twice:
        _fail("maneuver.phases", f"the input {twice[0]!r} would mean two things; rename a phase or a thruster")


def sequence_inputs(values, specs, thrusters):
    """Every phase's torque ``torque_<axis>_<phase>`` and duration, and ``t_f`` their total, from the
    sampled variables (arrays or scalars; jit/vmap/grad)."""
    values = dict(values)
    by_name = {t.name: t for t in thrusters}
    spin, total = values["wz0"], 0.0
    for s in specs:
        if s.kind == BURN:
            if s.torque == THRUSTERS:
                base = thr.torque(values, [by_name[n] for n in s.thrusters])
            else:
                base = [values[k] for k in (s.own_torque if s.torque == OWN else ("Mx", "My", "Mz"))]
            applied = [values[s.scale] * m for m in base]
            values.update(zip(s.applied, applied))
            if s.wz_final is not None:  # burn until the spin rate (first order, eq. 4) reaches wz_final
                values[s.duration] = (s.wz_final - spin) * values["Iz"] / applied[2]
            spin = spin + applied[2] * values[s.duration] / values["Iz"]
        total = total + values[s.duration]
    values["t_f"] = total
    return values

"""A maneuver as a sequence of phases: burns of constant body-fixed torque and torque-free coasts.

Each phase maps the state ``(z, psi, wz, phi_z)`` at its start to its end, in the inertial frame
of the start of the first phase; the closed form chains them as it chains its own segments. A
``Sequence`` is static (its names and kinds); each case gives every phase's torque and duration as
columns: a burn ``p`` reads ``torque_x_<p>, torque_y_<p>, torque_z_<p>`` (N m) and ``duration_<p>``
(s), a coast ``duration_<p>``. ``SINGLE_BURN``, today's one-burn maneuver, reads ``Mx, My, Mz`` and
``t_f``. The outputs are ``OUTPUTS`` at the end of the last phase and ``<output>_at_<p>`` at the end
of every other phase.
"""

from typing import NamedTuple

import numpy as np

from .columns import INPUTS, OPTIONAL_INPUTS, OUTPUTS, PRINCIPAL_TILT
from .longuski import case_layouts

BURN, COAST = "burn", "coast"
KINDS = (BURN, COAST)
BASE_INPUTS = ("Ix", "Iy", "Iz", "wx0", "wy0", "wz0")


class Phase(NamedTuple):
    name: str
    kind: str  # BURN or COAST
    torque: tuple[str, str, str] | None  # the columns of its torque (N m); None for a coast
    duration: str  # the column of its duration (s)


class Sequence(NamedTuple):
    phases: tuple[Phase, ...]
    mass: tuple[str, ...] = ()  # the mass-property columns (``inertia.PRODUCTS`` or ``TILTS``), () for none

    @classmethod
    def of(cls, *phases: tuple[str, str]) -> "Sequence":
        """A sequence of ``(name, kind)`` phases, its columns named after the phases."""
        out = []
        for name, kind in phases:
            if kind not in KINDS:
                raise ValueError(f"phase {name!r}: kind must be one of {KINDS}, got {kind!r}")
            torque = tuple(f"torque_{a}_{name}" for a in "xyz") if kind == BURN else None
            out.append(Phase(name, kind, torque, f"duration_{name}"))
        names = [p.name for p in out]
        if not names or len(set(names)) != len(names):
            raise ValueError(f"phases: need at least one, each named once, got {names}")
        return cls(tuple(out))

    @property
    def single(self) -> bool:
        return self.phases == SINGLE_BURN.phases

    @property
    def phase_inputs(self) -> tuple[str, ...]:
        """Every phase's columns, in phase order."""
        return tuple(c for p in self.phases for c in (p.torque or ()) + (p.duration,))

    @property
    def inputs(self) -> tuple[str, ...]:
        """The kernel's input columns: ``INPUTS`` for ``SINGLE_BURN``; otherwise ``t_f`` is the total
        of the durations (derived, kept beside them)."""
        if self.single:
            return INPUTS + self.mass
        return BASE_INPUTS + self.phase_inputs + ("t_f",) + OPTIONAL_INPUTS + self.mass

    @property
    def torques(self) -> tuple[tuple[str, str, str], ...]:
        """The torque columns of every burn."""
        return tuple(p.torque for p in self.phases if p.kind == BURN)

    @property
    def outputs(self) -> tuple[str, ...]:
        """The output columns; ``principal_tilt`` too where the mass properties tilt the principal axes."""
        tilt = (PRINCIPAL_TILT,) if self.mass else ()
        return OUTPUTS + tilt + tuple(at(o, p.name) for p in self.phases[:-1] for o in OUTPUTS)


def at(output: str, phase: str) -> str:
    """The column of ``output`` at the end of ``phase``."""
    return f"{output}_at_{phase}"


SINGLE_BURN = Sequence((Phase("burn", BURN, ("Mx", "My", "Mz"), "t_f"),))


def start_spins(c, sequence: Sequence) -> list[np.ndarray]:
    """Host-side: each phase's start spin to first order (eq. 4 chained): ``wz0 + sum Mz d / Iz``."""
    spin, out = np.asarray(c["wz0"], float), []
    for p in sequence.phases:
        out.append(spin)
        if p.kind == BURN:
            spin = spin + np.asarray(c[p.torque[2]], float) * np.asarray(c[p.duration], float) / c["Iz"]
    return out


def phase_layouts(c, sequence: Sequence):
    """Host-side: every case's own layout of each phase, as ``(codes, layouts)``: case ``i`` takes
    ``layouts[codes[i]]``, a tuple with a ``Layout`` per burn and None per coast."""
    per_phase = []
    for p, spin in zip(sequence.phases, start_spins(c, sequence)):
        if p.kind == COAST:
            per_phase.append((np.zeros(len(spin), dtype=np.int64), [None]))
            continue
        cols = {"Ix": c["Ix"], "Iy": c["Iy"], "Iz": c["Iz"], "Mz": c[p.torque[2]], "wz0": spin, "t_f": c[p.duration]}
        per_phase.append(case_layouts(cols))
    radix = [max(len(layouts), 1) for _, layouts in per_phase]  # one integer key per case (a row-wise unique is slow)
    key = np.zeros(len(per_phase[0][0]), dtype=np.int64)
    for (codes, _), r in zip(per_phase, radix):
        key = key * r + codes
    keys, codes = np.unique(key, return_inverse=True)
    layouts = []
    for k in keys:
        digits = []
        for r in reversed(radix):
            k, d = divmod(int(k), r)
            digits.append(d)
        layouts.append(tuple(layouts_p[d] for (_, layouts_p), d in zip(per_phase, reversed(digits))))
    return codes.reshape(-1), layouts


def merged_layouts(layouts) -> tuple:
    """One layout per phase exact for every case of ``layouts`` (see ``Layout.merge``)."""
    out = list(layouts[0])
    for other in layouts[1:]:
        out = [a if a is None else a.merge(b) for a, b in zip(out, other)]
    return tuple(out)


def outputs_among(names) -> tuple[str, ...]:
    """The output columns among ``names`` (``OUTPUTS`` and ``<output>_at_<phase>``), in their order."""
    return tuple(n for n in names if n in OUTPUTS + (PRINCIPAL_TILT,) or any(n.startswith(f"{o}_at_") for o in OUTPUTS))

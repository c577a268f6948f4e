"""A maneuver chained on the host from the programs of ``segments``.

Each case's state row goes phase by phase, and within a burn segment by segment (falling spin,
core, rising spin: its own ``Layout``), through the segment programs; the cases of a piece that
take the same program run together, in a few bucketed shapes. So the programs a run compiles are
fixed by the kinds of segment its cases meet, never by the number of phases or by how the layouts
combine across phases. The choice of each case's layout, phase by phase, depends on the case alone
(``case_layouts`` at the start spin of eq. 4), so its numbers are the same whatever its batch.
"""

from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import numpy as np

from ..model import frames, inertia
from ..model.columns import MOMENTUM, OPTIONAL_INPUTS, PRINCIPAL_TILT, PRODUCTS, STATE
from ..model.longuski import Layout, case_layouts, segment_times
from ..model.pointing import pointing_outputs
from ..model.sequence import BURN, COAST, PULSES, SINGLE_BURN, Sequence, at, start_spins
from ..model.truth import DEFAULT_RTOL
from ..model.validation import ValidityLimits, maneuver_validity
from . import segments
from .buckets import run

CHUNKS_IN_FLIGHT = 2
GATE_STEPS = 2  # a step at the spin rate, then a secant step: more move a gate by < 1.1e-8 s (3e-9 rad of spin)
START = ("wx0", "wy0", "wz0") + OPTIONAL_INPUTS  # the start row, as read by ``segments.outputs``


class _End(NamedTuple):
    """The rows at a phase's end, and the momentum outputs of those whose phase ended in a far
    segment (``known``), which computes them beside the row."""

    row: dict
    momentum: dict
    known: np.ndarray


class _Chain:
    """The state of every case of a batch through a maneuver (rows and the largest tilt so far)."""

    def __init__(self, cols, inertia, options, own_inertia=True, frame=None, body=None):
        self.inertia, self.o = inertia, options
        self.body = body  # the body axes in the model's (``inertia.Frames.c``), None: the same
        self.own_inertia = own_inertia  # False for Bodewadt's symmetric body: its H is not the case's
        self.start = {k: cols[k] for k in START}
        self.row = {name: cols[start].copy() for name, start in zip(STATE, START)}
        self.frame = frame  # ``frames``: the phase's frame from the maneuver's inertial frame (None: identity)
        n = len(cols["Ix"])
        self.tilt = np.zeros(n)
        self.momentum = {k: np.zeros(n) for k in MOMENTUM}
        self.known = np.zeros(n, dtype=bool)
        self.waits = {}  # a train's name -> the coast to each of its gates (s), per case
        self.restart()

    def restart(self):
        """A phase starts in its own frame (``frames.restart``): the rows' tilt goes into the frame.
        The truth of a body frame that is not principal measures the principal axes' tilt from their
        attitude at the phase start (``start_frame``)."""
        phi = [self.row[k] for k in ("phi_x", "phi_y", "phi_z")]
        if self.frame is not None or np.any(phi[0]) or np.any(phi[1]):
            self.frame = frames.restart(*phi, self.frame)
            self.row["phi_x"], self.row["phi_y"] = np.zeros_like(phi[0]), np.zeros_like(phi[1])
        if "start_frame" in self.inertia:
            c = self.inertia["frame"].reshape(-1, 3, 3)
            self.inertia["start_frame"] = (c @ frames.spin_frame(phi[2])).reshape(-1, 9)

    def segment(self, program, rows, torque, duration, offsets=None, inside=None, **static):
        """Advance the cases ``rows`` over a segment of ``duration`` s under ``torque`` (both of the rows)."""
        if rows.size == len(self.tilt):  # every case: views, not copies
            rows = slice(None)
        cols = {**{k: v[rows] for k, v in self.inertia.items()}, **{k: v[rows] for k, v in self.row.items()}}
        cols.update(dict(zip(("Mx", "My", "Mz"), torque)), duration=duration)
        if offsets is not None:
            cols.update(offsets=offsets, inside=inside)
        if program is segments.far:  # its end row's momentum outputs beside it read the start row
            cols.update({k: v[rows] for k, v in self.start.items()})
        out = run(program, cols, self.o.chunk_size, self.o.reuse, **static)
        for k in STATE:
            self.row[k][rows] = out[k]
        known = program is segments.far and self.own_inertia and self.frame is None
        for k in MOMENTUM if known else ():
            self.momentum[k][rows] = out[k]
        self.known[rows] = known
        self.tilt[rows] = np.maximum(self.tilt[rows], out["tilt"])

    def coast(self, duration):
        rows, zero = np.arange(len(duration)), np.zeros(len(duration))
        self.segment(segments.coast_program, rows, (zero,) * 3, duration, second_order=self.o.second_order)

    def burn(self, torque, duration, codes, layouts):
        """A burn: the cases of each layout through its segments; the tilt checkpoints are the
        interior ``checkpoints - 1`` even times of the burn, each in the segment it falls in."""
        fractions = np.arange(1, self.o.checkpoints) / self.o.checkpoints
        wz_dot = torque[2] / self.inertia["Iz"]
        for code, layout in enumerate(layouts):
            rows = np.flatnonzero(codes == code)
            if rows.size:
                self._layout(rows, layout, [t[rows] for t in torque], duration[rows], wz_dot[rows], fractions)

    def _layout(self, rows, layout, torque, d, wz_dot, fractions):
        ts = d[:, None] * fractions
        far = dict(second_order=self.o.second_order)
        if not layout.general:
            every = np.ones_like(ts, dtype=bool)
            return self.segment(segments.far, rows, torque, d, ts, every, series=layout.series, **far)
        t_a, t_b = segment_times(self.row["wz"][rows], wz_dot, d, np)
        t_a, t_b = (t_a if layout.fall else 0.0 * t_a), (t_b if layout.rise else d)
        if layout.fall:  # the cases whose spin falls to the core edge first
            go = t_a > 0
            tk, ta = ts[go], t_a[go, None]
            self._sub(rows, go, torque, t_a, np.minimum(tk, ta), tk <= ta, series=(layout.series[0], False), **far)
        inside = np.ones_like(ts, dtype=bool)
        if layout.fall:
            inside &= ts > t_a[:, None]
        if layout.rise:
            inside &= ts <= t_b[:, None]
        offsets = np.clip(ts - t_a[:, None], 0.0, (t_b - t_a)[:, None])
        core = dict(second_order=self.o.second_order, points=layout.points)
        self.segment(segments.core, rows, torque, t_b - t_a, offsets, inside, **core)
        if layout.rise:  # the cases that leave the core before the burn ends
            go = d > t_b
            tk, tb = ts[go], t_b[go, None]
            offsets = np.maximum(tk - tb, 0.0)
            self._sub(rows, go, torque, d - t_b, offsets, tk > tb, series=(False, layout.series[1]), **far)

    def _sub(self, rows, go, torque, duration, offsets, inside, **static):
        if np.any(go):
            self.segment(segments.far, rows[go], [t[go] for t in torque], duration[go], offsets, inside, **static)

    def truth(self, torque, duration):
        rows, o = np.arange(len(duration)), self.o
        self.segment(segments.truth_program, rows, torque, duration, checkpoints=o.checkpoints, rtol=o.rtol)

    def phase_end(self):
        """The phase's end: its tilt from its own frame counts toward ``phi_xy_max`` (the truth of a body
        frame that is not principal counts the principal axes' at its checkpoints, the end among them)."""
        if "frame" not in self.inertia:
            local = np.maximum(np.abs(self.row["phi_x"]), np.abs(self.row["phi_y"]))
            self.tilt = np.maximum(self.tilt, local)

    def train(self, phase, cols, spin, numerical):
        """A pulse train: each pulse waits for its gate (``gate``: the spin phase ``fire_at`` at its
        centre, ``every`` revolutions after the one before) and fires for its width; every coast and
        pulse in its own frame. ``spin``: the train's start spin by eq. (4), for the pulses' layouts."""
        torque, width = [cols[c] for c in phase.torque], cols[phase.duration]
        wz_dot, zero = torque[2] / cols["Iz"], np.zeros(len(width))
        self.waits[phase.name] = []
        for j in range(phase.train.count):
            skip = 0 if j == 0 else phase.train.every - 1
            ahead = 0.5 * width * self.row["wz"] + 0.125 * wz_dot * width**2  # the spin phase to the centre
            wait = self.gate(cols[phase.fire_at] - ahead, skip, phase.train.reference)
            self.waits[phase.name].append(wait)
            for step in ("coast", "pulse"):
                if j or step == "pulse":
                    self.phase_end()
                    self.restart()
                if numerical:
                    self.truth(torque if step == "pulse" else [zero] * 3, width if step == "pulse" else wait)
                elif step == "pulse":
                    c = {"Ix": cols["Ix"], "Iy": cols["Iy"], "Iz": cols["Iz"], "Mz": torque[2]}
                    layouts = case_layouts({**c, "wz0": spin + j * wz_dot * width, "t_f": width})
                    self.burn(torque, width, *layouts)
                else:
                    self.coast(wait)

    def gate(self, target, skip, reference):
        """The coast (s) from each case's own state until the sun phase (``frames.sun_phase``) reaches
        ``target`` (rad), ``skip`` gates later: from the spin, then ``GATE_STEPS`` secant steps on the
        coast's closed form (a nutating body's phase does not turn at the spin's rate: by up to the
        nutation, relative, so a step at the spin's rate alone gains only that factor)."""
        rate, sign = np.abs(self.row["wz"]), np.sign(self.row["wz"])
        wait = (np.mod((target - self.sun_phase(self.row, reference)) * sign, 2 * np.pi) + 2 * np.pi * skip) / rate
        slope, last = rate, None  # d(phase)/d(wait), sign-free; (wait, miss) of the step before
        for _ in range(GATE_STEPS):
            cols = {**self.inertia, **self.row, "Mx": 0 * wait, "My": 0 * wait, "Mz": 0 * wait, "duration": wait}
            cols = {k: v for k, v in cols.items() if k not in _BODY_TRUTH}
            end = run(segments.coast_program, cols, self.o.chunk_size, True, second_order=self.o.second_order)
            miss = (target - self.sun_phase(end, reference)) * sign
            miss = np.arctan2(np.sin(miss), np.cos(miss))
            if last is not None:
                moved = miss - last[1]
                slope = np.where(np.abs(moved) > 0, -moved / np.where(wait == last[0], 1.0, wait - last[0]), slope)
            last = (wait, miss)
            wait = np.maximum(wait + miss / slope, 0.0)
        return wait

    def sun_phase(self, row, reference):
        """``frames.sun_phase`` of the body at the rows ``row`` (angles in the phase's frame)."""
        c_bn = frames.matrices(row["phi_x"], row["phi_y"], row["phi_z"])
        if self.frame is not None:
            c_bn = c_bn @ self.frame
        if self.body is not None:
            c_bn = np.swapaxes(self.body, 1, 2) @ c_bn
        return frames.sun_phase(c_bn, reference)

    def end(self) -> _End:
        """The rows at the phase's end, their angles from the maneuver's inertial frame."""
        row = {k: v.copy() for k, v in self.row.items()}
        phi = frames.attitude(row["phi_x"], row["phi_y"], row["phi_z"], self.frame)
        row.update(zip(("phi_x", "phi_y", "phi_z"), phi))
        return _End(row, {k: v.copy() for k, v in self.momentum.items()}, self.known.copy())


def _layouts(cols, sequence, layout):
    """Per phase, ``(codes, layouts)`` of each burn (None for a coast), each case's own."""
    out = []
    for i, (phase, spin) in enumerate(zip(sequence.phases, start_spins(cols, sequence))):
        if phase.kind != BURN:
            out.append(None)
            continue
        if layout is not None:
            fixed = layout if isinstance(layout, Layout) else layout[i]
            out.append((np.zeros(len(spin), dtype=np.int64), [fixed]))
            continue
        c = {"Ix": cols["Ix"], "Iy": cols["Iy"], "Iz": cols["Iz"], "Mz": cols[phase.torque[2]], "wz0": spin}
        out.append(case_layouts({**c, "t_f": cols[phase.duration]}))
    return out


class Options(NamedTuple):
    """How a batch is propagated (see ``propagate_columns``)."""

    method: str = "analytic"
    layout: object = None
    chunk_size: int = 16384
    checkpoints: int = 8
    rtol: float = DEFAULT_RTOL
    second_order: bool = True
    reuse: bool = False


_BODY_TRUTH = PRODUCTS + ("frame", "start_frame")  # the truth of a body frame that is not principal


def _ends(cols, sequence, o, frame=None, body=None):
    """The state rows at the end of every phase (angles from the maneuver's inertial frame), and the
    chain (its largest tilt of any phase from its own start frame, ``frames``; a train's waits for its
    gates); ``frame``: the first phase's, ``body``: the body axes in the model's."""
    names = ("Ix", "Iy", "Iz") + tuple(k for k in _BODY_TRUTH if k in cols)
    inertia, symmetric = {k: cols[k] for k in names}, o.method == "bodewadt"
    if symmetric:  # the symmetric body with I_T = sqrt(Ix Iy) (eq. 15)
        inertia["Ix"] = inertia["Iy"] = np.sqrt(cols["Ix"] * cols["Iy"])
    chain = _Chain(cols, inertia, o, own_inertia=not symmetric, frame=frame, body=body)
    numerical = o.method == "numerical"
    layouts = None if numerical else _layouts(cols, sequence, o.layout)
    zero, ends = np.zeros(len(cols["Ix"])), []
    for i, (phase, spin) in enumerate(zip(sequence.phases, start_spins(cols, sequence))):
        torque = [cols[c] for c in phase.torque] if phase.kind == BURN else [zero] * 3
        if i:
            chain.restart()
        if phase.kind == PULSES:
            chain.train(phase, cols, spin, numerical)
        elif numerical:
            chain.truth(torque, cols[phase.duration])
        elif phase.kind == BURN:
            chain.burn(torque, cols[phase.duration], *layouts[i])
        else:
            chain.coast(cols[phase.duration])
        ends.append(chain.end())
        chain.phase_end()
    return ends, chain


def _state_outputs(cols, end: _End, o):
    """The state and momentum columns of every case at a phase's ``end``: the ``outputs`` program
    for the cases whose momentum is not known yet."""
    momentum, todo = end.momentum, np.flatnonzero(~end.known)
    if todo.size:
        rows = slice(None) if todo.size == len(end.known) else todo
        inputs = {**{k: cols[k][rows] for k in ("Ix", "Iy", "Iz") + START}, **{k: v[rows] for k, v in end.row.items()}}
        for k, v in run(segments.outputs, inputs, o.chunk_size, o.reuse).items():
            momentum[k][rows] = v
    return {**end.row, **momentum}


def _validity(cols, sequence, ends, tilt, limits):
    spins = [cols["wz0"]] + [e.row["wz"] for e in ends]
    return maneuver_validity(cols, sequence, spins, tilt, limits)


def _body_model(cols, sequence, o):
    """``(model, principal, start)`` of a body frame that is not principal (products of inertia,
    ``model.inertia``): the model's columns (the closed form's in each case's principal axes; the
    truth's in the body frame with the full matrix), the principal frames, and how its chain starts
    (``_ends``'s ``frame`` and ``body``)."""
    principal, n = inertia.principal_frames(cols), len(cols["Ix"])
    if o.method == "numerical":  # (``_Chain.restart`` sets the principal axes' ``start_frame``)
        model = inertia.matrix_columns(cols) | {"frame": principal.c.reshape(n, 9), "start_frame": np.zeros((n, 9))}
        return model, principal, {}
    model = inertia.to_principal(cols, sequence.torques, principal)
    return model, principal, {"frame": inertia.start_frame(cols, principal), "body": principal.c}


def _body_batch(cols, sequence, limits, o):
    """``_batch`` of a body frame that is not principal (``_body_model``): the closed form's rows rotated
    back. The outputs are the body frame's, from the inertial frame of the body at the start."""
    model, principal, start = _body_model(cols, sequence, o)
    ends, chain = _ends(model, sequence, o, **start)
    if o.method == "numerical":
        rows = [end.row | inertia.body_momentum(*_split(end.row), cols) for end in ends]
    else:
        rows = [inertia.to_body(end.row, cols, principal) for end in ends]
    rows = [_pointed(row, sequence) for row in rows]
    moments = dict(zip(("Ix", "Iy", "Iz"), principal.moments.T))
    out = rows[-1] | _validity(model | moments, sequence, ends, chain.tilt, limits)
    out[PRINCIPAL_TILT] = principal.tilt
    for phase, row in zip(sequence.phases[:-1], rows[:-1]):
        out.update({at(k, phase.name): v for k, v in row.items()})
    return out


def expanded(cols, sequence, **options) -> tuple[Sequence, dict[str, np.ndarray]]:
    """``(sequence, columns)`` with every pulse train written out as each case's own coasts to its
    gates and its pulses, burns (``<p>_gate_<j>``, ``<p>_pulse_<j>``): the same maneuver, for a
    trajectory (``sm.trajectory``, ``rerun.py``) to cut anywhere. ``options``: ``propagate_columns``'s."""
    o = Options(**options)
    model, start = cols, {}
    if inertia.mass_form(cols):  # (the gates of the body's sun sensor, from the model's frames)
        model, _, start = _body_model(cols, sequence, o)
    waits = _ends(model, sequence, o, **start)[1].waits
    phases, out = [], {k: v for k, v in cols.items() if k not in sequence.phase_inputs + ("t_f",)}
    for p in sequence.phases:
        if p.kind != PULSES:
            phases.append((p.name, p.kind))
            out.update({c: cols[c] for c in (p.torque or ()) + (p.duration,)})
            continue
        for j, wait in enumerate(waits[p.name]):
            phases += [(f"{p.name}_gate_{j}", COAST), (f"{p.name}_pulse_{j}", BURN)]
            out[f"duration_{p.name}_gate_{j}"], out[f"duration_{p.name}_pulse_{j}"] = wait, cols[p.duration]
            out.update({f"torque_{a}_{p.name}_pulse_{j}": cols[c] for a, c in zip("xyz", p.torque)})
    return Sequence.of(*phases), out


def _split(row):
    return [row[k] for k in ("wx", "wy", "wz")], [row[k] for k in ("phi_x", "phi_y", "phi_z")]


def _batch(cols, sequence, limits, o):
    if inertia.mass_form(cols):
        return _body_batch(cols, sequence, limits, o)
    ends, chain = _ends(cols, sequence, o)
    rows = [_pointed(_state_outputs(cols, end, o), sequence) for end in ends]
    out = rows[-1] | _validity(cols, sequence, ends, chain.tilt, limits)
    for phase, row in zip(sequence.phases[:-1], rows[:-1]):
        out.update({at(k, phase.name): v for k, v in row.items()})
    return out


def _pointed(row, sequence):
    """A phase end's row with its ``POINTING`` outputs where the sequence has a target (``model.pointing``)."""
    if sequence.pointing is None:
        return row
    return row | pointing_outputs([row[k] for k in ("hx", "hy", "hz")], sequence.pointing)


def propagate_columns(cols, *, sequence=SINGLE_BURN, limits=ValidityLimits(), **options) -> dict[str, np.ndarray]:
    """The outputs of validated columns through ``sequence``: ``sequence.outputs`` and ``VALIDITY``.

    ``options`` (``Options``): ``method``, ``"analytic"``, ``"bodewadt"`` or ``"numerical"`` (see
    ``final_state``). The cases go in batches of ``chunk_size`` (memory stays bounded), two at a
    time, each phase through the segment programs of each case's own layout (``case_layouts``:
    only the cases near zero spin pay for the core), in bucketed shapes (``buckets.run``), so a
    shape compiles once. ``layout``: one layout for every case instead (for a sequence, a tuple of
    one per phase, None for a coast). ``checkpoints``: even times in each phase (the last its end)
    at which the small-angle tilt is sampled for ``phi_xy_max``. ``second_order=False``: the closed
    form as eqs. (4)-(5), (68)-(70) stand. ``reuse``: a one-off call, run at any shape already built."""
    o = Options(**options)
    n, size = len(cols["Ix"]), o.chunk_size

    def one(start):
        return start, _batch({k: v[start : start + size] for k, v in cols.items()}, sequence, limits, o)

    out = {}
    with ThreadPoolExecutor(CHUNKS_IN_FLIGHT) as pool:  # one batch's host work beside another's kernels
        for start, result in pool.map(one, range(0, n, size)):
            for k, v in result.items():
                out.setdefault(k, np.empty(n, dtype=v.dtype))[start : start + len(v)] = v
    return out

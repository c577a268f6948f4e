"""A maneuver chained on the host from the programs of ``segments``.

Each case's state row goes phase by phase, and within a burn segment by segment (falling spin,
core, rising spin: its own ``Layout``), through the segment programs; the cases of a piece that
take the same program run together, in a few bucketed shapes. So the programs a run compiles are
fixed by the kinds of segment its cases meet, never by the number of phases or by how the layouts
combine across phases. The choice of each case's layout, phase by phase, depends on the case alone
(``case_layouts`` at the start spin of eq. 4), so its numbers are the same whatever its batch. A pulse
train is one program over all its pulses (``segments.train``), whatever their count.
"""

from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import numpy as np

from ..model import frames, inertia
from ..model.columns import MOMENTUM, OPTIONAL_INPUTS, PRINCIPAL_TILT, PRODUCTS, STATE
from ..model.longuski import Layout, case_layouts, pulse_points, segment_times
from ..model.noise import KINDS as NOISE_KINDS
from ..model.noise import NO_PROBE, scale_of, widest
from ..model.pointing import pointing_outputs
from ..model.sequence import BURN, COAST, PULSES, SINGLE_BURN, Phase, Sequence, at, pulse_arc, start_spins
from ..model.truth import DEFAULT_RTOL
from ..model.validation import ValidityLimits, maneuver_validity
from . import segments
from .buckets import run

CHUNKS_IN_FLIGHT = 2  # batches propagated at once: one's host work beside the other's kernels
START = ("wx0", "wy0", "wz0") + OPTIONAL_INPUTS  # the start row, as read by ``segments.outputs``


class _End(NamedTuple):
    """The rows at a phase's end, and the momentum outputs of those whose phase ended in a far
    segment (``known``), which computes them beside the row."""

    row: dict
    momentum: dict
    known: np.ndarray


class _Fired(NamedTuple):
    """How a train's pulse fired, per case: the coast to its gate (s, its jitter in), its width (s)
    and the factor on the train's torque (``model.noise``)."""

    wait: np.ndarray
    width: np.ndarray
    thrust: np.ndarray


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
        self.fired = {}  # a train's name -> how each of its pulses fired (``_Fired``), per case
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

    def train(self, phase, cols, numerical, record=False):
        """A pulse train (``segments.pulse``): each pulse waits for its gate (the spin phase ``fire_at`` at
        its centre, ``every`` revolutions after the one before) and fires for its width; every coast and
        pulse in its own frame, with its own errors (``model.noise``: the key columns, and the linear
        covariance's ``probe`` where given). The closed form runs the whole train in one program
        (``segments.train``, a loop on the device), or pulse by pulse where ``record`` keeps each gate's
        wait, width and thrust (``expanded``)."""
        torque, n = [cols[c] for c in phase.torque], len(cols["Ix"])
        given = {k: self.inertia[k] for k in ("Ix", "Iy", "Iz")} | {"duration": cols[phase.duration]}
        given |= dict(zip(("Mx", "My", "Mz"), torque)) | {"fire_at": cols[phase.fire_at]}
        given |= {} if self.body is None else {"body": self.body.reshape(n, 9)}
        noise, draws = phase.train.noise, {}  # ``draws``: the columns of the pulses' own errors
        if noise:
            draws |= {k.kind: cols[c] for k, c in zip(noise, phase.noises)}
            draws |= {scale_of(k.kind): cols[c] for k, c in zip(noise, phase.noise_scales)}
            draws |= {"probe": cols.get(phase.probe, np.full(n, NO_PROBE))}
        static = dict(reference=phase.train.reference, second_order=self.o.second_order)
        if numerical:
            return self._truth_train(phase, given, noise, draws, static)
        static |= dict(noise=noise)
        given |= draws
        points = self._points(phase, cols)
        if not record:
            shape = {"count": np.full(n, float(phase.train.count)), "every": np.full(n, float(phase.train.every))}
            self._take(self._by_points(segments.train, self._framed(given | shape), points, **static))
            return
        self.fired[phase.name] = []
        for j in range(phase.train.count):
            at_j = {"skip": np.full(n, 0.0 if j == 0 else phase.train.every - 1.0), "pulse": np.full(n, float(j))}
            out = self._by_points(segments.pulse, self._framed(given | at_j), points, **static)
            self._take(out)
            self.fired[phase.name].append(_Fired(out["wait"], out["width"], out["thrust"]))

    def _points(self, phase, cols):
        """Each case's Chebyshev points of its pulses (``longuski.pulse_points``): of its own widest pulse,
        the train's width and the widest draw of its width noise, at the faster end of its train."""
        widest_width = cols[phase.duration].copy()
        for kind, scale in zip(phase.train.noise, phase.noise_scales):
            if kind.kind == "width_noise":
                widest_width += widest(kind) * np.abs(cols[scale])
        return pulse_points(pulse_arc(cols | {"Iz": self.inertia["Iz"]}, phase, self.row["wz"], widest_width))

    def _by_points(self, program, cols, points, **static):
        """``run(program, ...)`` of the cases of each ``points`` (a case's own, never its batch's), merged."""
        groups = np.unique(points)
        if len(groups) == 1:
            return run(program, cols, self.o.chunk_size, self.o.reuse, points=int(groups[0]), **static)
        out = {}
        for p in groups:
            rows = np.flatnonzero(points == p)
            part = {k: v[rows] for k, v in cols.items()}
            got = run(program, part, self.o.chunk_size, self.o.reuse, points=int(p), **static)
            for k, v in got.items():
                out.setdefault(k, np.empty(len(points), dtype=v.dtype))[rows] = v
        return out

    def _framed(self, cols):
        """``cols`` with the rows and their frames (9 columns; the identity for none)."""
        n = len(self.tilt)
        frame = np.broadcast_to(np.eye(3), (n, 3, 3)) if self.frame is None else self.frame
        return cols | dict(self.row) | {"frame": frame.reshape(n, 9)}

    def _take(self, out):
        """The rows, frames and tilts a train's program ends in (``segments.FRAME``)."""
        self.row.update({k: out[k] for k in STATE})
        self.frame = np.stack([out[k] for k in segments.FRAME], axis=1).reshape(-1, 3, 3)
        self.tilt = np.maximum(self.tilt, out["tilt"])
        self.known[:] = False

    def _truth_train(self, phase, given, noise, draws, static):
        """The numerical truth's train: its gates from its own state (``segments.gate`` on the coast's
        closed form, as the closed form's), each pulse's errors the closed form's (``segments.errors`` of
        the ``draws`` columns), each coast and pulse by the truth, each in its own frame."""
        torque, width = [given[k] for k in ("Mx", "My", "Mz")], given["duration"]
        wz_dot, zero, n = torque[2] / given["Iz"], np.zeros(len(width)), len(width)
        given = {k: v for k, v in given.items() if k not in ("Mx", "My", "Mz")}
        self.fired[phase.name] = []
        for j in range(phase.train.count):
            if j:
                self.phase_end()
                self.restart()
            errors = {k: zero for k in NOISE_KINDS}
            if noise:
                at_j = draws | {"pulse": np.full(n, float(j))}
                errors = run(segments.errors, at_j, self.o.chunk_size, True, noise=noise)
            ahead = 0.5 * width * self.row["wz"] + 0.125 * wz_dot * width**2
            skip = np.full(n, 0.0 if j == 0 else phase.train.every - 1.0)
            gate = self._framed(given | {"target": given["fire_at"] - ahead, "skip": skip})
            wait = np.maximum(run(segments.gate, gate, self.o.chunk_size, True, **static)["wait"] + errors["jitter"], 0)
            fired = _Fired(wait, np.maximum(width + errors["width_noise"], 0.0), 1.0 + errors["thrust_noise"])
            self.fired[phase.name].append(fired)
            self.truth([zero] * 3, wait)
            self.phase_end()
            self.restart()
            self.truth([fired.thrust * m for m in torque], fired.width)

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


def _ends(cols, sequence, o, frame=None, body=None, record=False):
    """The state rows at the end of every phase (angles from the maneuver's inertial frame), and the
    chain (its largest tilt of any phase from its own start frame, ``frames``; how each train's pulses
    fired, with ``record``); ``frame``: the first phase's, ``body``: the body axes in the model's."""
    names = ("Ix", "Iy", "Iz") + tuple(k for k in _BODY_TRUTH if k in cols)
    inertia, symmetric = {k: cols[k] for k in names}, o.method == "bodewadt"
    if symmetric:  # the symmetric body with I_T = sqrt(Ix Iy) (eq. 15)
        inertia["Ix"] = inertia["Iy"] = np.sqrt(cols["Ix"] * cols["Iy"])
    chain = _Chain(cols, inertia, o, own_inertia=not symmetric, frame=frame, body=body)
    numerical = o.method == "numerical"
    layouts = None if numerical else _layouts(cols, sequence, o.layout)
    zero, ends = np.zeros(len(cols["Ix"])), []
    for i, phase in enumerate(sequence.phases):
        torque = [cols[c] for c in phase.torque] if phase.kind == BURN else [zero] * 3
        if i:
            chain.restart()
        if phase.kind == PULSES:
            chain.train(phase, cols, numerical, record)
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
    fired = _ends(model, sequence, o, **start, record=True)[1].fired
    phases, out = [], {k: v for k, v in cols.items() if k not in sequence.phase_inputs + ("t_f",)}
    for p in sequence.phases:
        if p.kind != PULSES:
            phases.append(p)
            out.update({c: cols[c] for c in (p.torque or ()) + (p.duration,)})
            continue
        for j, how in enumerate(fired[p.name]):
            gate, pulse = Phase.named(f"{p.name}_gate_{j}", COAST), Phase.named(f"{p.name}_pulse_{j}", BURN)
            phases += [gate, pulse]
            out[gate.duration], out[pulse.duration] = how.wait, how.width
            out.update({c: how.thrust * cols[given] for c, given in zip(pulse.torque, p.torque)})
    return Sequence.of(*((q.name, q.kind) for q in phases)), out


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

    starts = range(0, n, size)
    if len(starts) == 1:  # a Monte Carlo chunk: its columns as they come (no threads, no copies)
        return one(0)[1]
    out = {}
    with ThreadPoolExecutor(CHUNKS_IN_FLIGHT) as pool:  # one batch's host work beside another's kernels
        for start, result in pool.map(one, starts):
            for k, v in result.items():
                out.setdefault(k, np.empty(n, dtype=v.dtype))[start : start + len(v)] = v
    return out

"""The few programs that serve every maneuver: one per kind of segment, whatever the phase.

A maneuver is chained on the host (``chain``) from segments, each a program of the case's state
row ``(wx, wy, wz, phi_x, phi_y, phi_z)`` to the row at its end:

* ``far``: a burn's stretch on one side of zero spin, out of the core (``longuski._far_start``,
  ``_far_end``), one program for each of the four choices ``series = (at_start, at_end)``, with the
  momentum outputs of its end row (it reads the maneuver's start row too);
* ``core``: a burn's stretch through zero spin, integrated on Chebyshev points;
* ``coast``: a torque-free coast;
* ``truth``: one phase of the numerical truth (diffrax), a burn or a coast;
* ``outputs``: the momentum outputs of a row (of the cases whose phase ends in another segment).

Every program reads generic columns (``Ix, Iy, Iz``, the segment's torque ``Mx, My, Mz`` and its
``duration``), so a maneuver's phases and layouts share them: a 101-phase maneuver compiles what a
one-burn maneuver does. Each also returns ``tilt``, the largest ``max(|phi_x|, |phi_y|)`` at the tilt
checkpoints that fall inside it (``offsets``: times from its start, one row per case; ``inside``:
which of them are its own), 0 for none.
"""

from functools import partial

import jax.numpy as jnp

from ..model import truth
from ..model.attitude import momentum_outputs
from ..model.coast import coast, coast_tilt
from ..model.columns import MOMENTUM, STATE
from ..model.inertia import principal_tilts
from ..model.longuski import CORE_NODES, body_constants, core_piece, far_piece, start_state
from .batching import over_cases
from .programs import Program


def _body(c, torque=True):
    m = (c["Mx"], c["My"], c["Mz"]) if torque else (0.0, 0.0, 0.0)
    return body_constants(c["Ix"], c["Iy"], c["Iz"], *m)


def _state(c, k):
    """The closed form's state ``(z, psi, wz, phi_z)`` of a row (``z = wx + i k wy``)."""
    return start_state(c["wx"] + 1j * k * c["wy"], c["phi_x"] + 1j * c["phi_y"], c["wz"], c["phi_z"])


def _row(state, tilt, k):
    z, psi, wz, phi_z = state
    return dict(zip(STATE, (z.real, z.imag / k, wz, psi.real, psi.imag, phi_z))) | {"tilt": tilt}


def _far_case(c, series, second_order):
    """A far segment, and the momentum outputs of its end row: most cases end a phase in one, so
    they need no ``outputs`` program of their own."""
    body = _body(c)
    args = (_state(c, body.k), c["duration"], c["offsets"], c["inside"])
    row = _row(*far_piece(body, *args, series, second_order), body.k)
    return row | _outputs_case({**c, **row})


def _core_case(c, second_order, points=CORE_NODES):
    body = _body(c)
    args = (_state(c, body.k), c["duration"], c["offsets"], c["inside"])
    return _row(*core_piece(body, *args, second_order, points), body.k)


def _coast_case(c, second_order):
    body = _body(c, torque=False)
    state = _state(c, body.k)
    return _row(coast(body, state, c["duration"], second_order), coast_tilt(body, state, c["duration"]), body.k)


def _truth_case(c, checkpoints, rtol):
    """One phase by the truth, saved at ``checkpoints`` even times (the last its end). With products
    of inertia (``Ixy, Ixz, Iyz``) it integrates the body frame with the full matrix, and ``tilt`` is
    that of the principal axes ``frame`` from the model's inertial frame ``start_frame``."""
    inertia = truth.inertia_of(c)
    torque = jnp.stack([c["Mx"], c["My"], c["Mz"]])
    w, phi = jnp.stack([c["wx"], c["wy"], c["wz"]]), jnp.stack([c["phi_x"], c["phi_y"], c["phi_z"]])
    ts = c["duration"] * (jnp.arange(1, checkpoints + 1) / checkpoints)
    hist = truth.integrate(inertia, torque, w, phi, ts, rtol=rtol)
    if "frame" in c:
        tilts = principal_tilts(tuple(hist[:, 3:].T), c["frame"].reshape(3, 3), c["start_frame"].reshape(3, 3))
    else:
        tilts = jnp.maximum(jnp.abs(hist[:, 3]), jnp.abs(hist[:, 4]))
    return dict(zip(STATE, hist[-1])) | {"tilt": jnp.max(tilts)}


def _outputs_case(c):
    inertia = jnp.stack([c["Ix"], c["Iy"], c["Iz"]])
    w, phi = jnp.stack([c["wx"], c["wy"], c["wz"]]), jnp.stack([c["phi_x"], c["phi_y"], c["phi_z"]])
    w0, phi0 = jnp.stack([c["wx0"], c["wy0"], c["wz0"]]), jnp.stack([c["phi_x0"], c["phi_y0"], c["phi_z0"]])
    return momentum_outputs(inertia, w, phi, w0, phi0)


def _unpack(x, columns):
    """The named columns of the packed matrix ``x`` (see ``buckets.pack``)."""
    out, i = {}, 0
    for name, width, boolean in columns:
        v = x[:, i] if width is None else x[:, i : i + width]
        out[name] = v > 0.5 if boolean else v
        i += 1 if width is None else width
    return out


def _over_cases(case, names=STATE + ("tilt",), cheap=False):
    """``case`` over the cases of a packed matrix, as a ``Program``; its columns ``names`` back
    as one matrix (one copy from the devices). ``cheap``: any shape already built will do (its
    padding costs less than a compile, see ``buckets.run``)."""

    def program(x, columns, **static):
        out = over_cases(partial(case, **static), _unpack(x, columns))
        return jnp.stack([out[k] for k in names], axis=1)

    program.__qualname__ = program.__name__ = case.__name__.strip("_").removesuffix("_case")
    program.__module__ = __name__
    program = Program(program, over_cases=True)
    program.names, program.cheap = names, cheap
    return program


far = _over_cases(_far_case, STATE + ("tilt",) + MOMENTUM)  # far(x, columns, series=(bool, bool), second_order=bool)
core = _over_cases(_core_case)  # core(x, columns, second_order=bool, points=int)
coast_program = _over_cases(_coast_case, cheap=True)  # coast_program(x, columns, second_order=bool)
truth_program = _over_cases(_truth_case)  # truth_program(x, columns, checkpoints=int, rtol=float)
outputs = _over_cases(_outputs_case, MOMENTUM, cheap=True)  # outputs(x, columns)
PROGRAMS = (far, core, coast_program, truth_program, outputs)


def built() -> int:
    """Programs built in this process (one per static arguments and shapes), all segments together."""
    return sum(p.cache_size() for p in PROGRAMS)

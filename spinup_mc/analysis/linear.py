"""Linear covariance analysis: the outputs' covariance ``J Sigma J^T`` from the Jacobian of the
closed form (eqs. 5, 68-70) at the nominal, by central differences through the run's own programs,
and the input covariance of a sampling plan.

The map from the dispersed variables to the kernel inputs is ``sampling.kernel_inputs``, the one
the sampler uses, so a misalignment torque (``Mt``, ``theta``), the thrusters' torque and a burn
that ends at the target spin rate (``t_f`` following ``wz0``, ``Iz``, ``Mz``) are differentiated
exactly as they are drawn.
"""

from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pandas as pd

from ..dispersions.phases import sequence_of, train_of
from ..dispersions.sampling import Plan, kernel_inputs, variance
from ..model import inertia
from ..model.columns import OUTPUTS
from ..model.longuski import case_layouts
from ..model.noise import NO_PROBE, pulse_of, pulse_variables
from ..model.sequence import phase_layouts
from ..model.validation import as_columns
from ..propagation.chain import Options, propagate_columns


@dataclass(frozen=True)
class Source:
    """One independent error source: a dispersed variable, a correlated group, or a train's noise per
    pulse (its variables one per pulse, ``model.noise.pulse_variables``)."""

    name: str  # the variable, or the group's members joined with commas
    variables: tuple[str, ...]
    covariance: np.ndarray  # of ``variables``, absolute units


class LinearCovariance(NamedTuple):
    mean: pd.Series  # the outputs at the nominal (the linear mean)
    jacobian: pd.DataFrame  # outputs x inputs
    covariance: pd.DataFrame  # outputs x outputs

    @property
    def std(self) -> pd.Series:
        return pd.Series(np.sqrt(np.diag(self.covariance.to_numpy())), index=self.covariance.index)

    def record(self) -> dict:
        """As JSON (``from_record`` gives it back, bit for bit)."""
        return {
            "outputs": list(self.mean.index),
            "inputs": list(self.jacobian.columns),
            "mean": self.mean.tolist(),
            "jacobian": self.jacobian.to_numpy().tolist(),
            "covariance": self.covariance.to_numpy().tolist(),
        }

    @classmethod
    def from_record(cls, record: dict) -> "LinearCovariance":
        outputs, inputs = record["outputs"], record["inputs"]
        return cls(
            pd.Series(np.array(record["mean"], dtype=np.float64), index=outputs),
            pd.DataFrame(np.array(record["jacobian"], dtype=np.float64), index=outputs, columns=inputs),
            pd.DataFrame(np.array(record["covariance"], dtype=np.float64), index=outputs, columns=outputs),
        )


def sources(plan: Plan) -> list[Source]:
    """The plan's independent sources with their exact covariances (truncated normal, uniform and
    lognormal variances; a correlated group's covariance L L^T)."""
    nominal, out = plan.nominal_dict, []
    for d in plan.dispersions:
        if d.dist == "fixed":
            continue
        var = variance(d, nominal[d.name])
        if d.per_pulse:  # independent per pulse: a variable each, one source
            count = train_of(plan.phases, d.name).train.count
            out.append(Source(d.name, pulse_variables(d.name, count), var * np.eye(count)))
        else:
            out.append(Source(d.name, (d.name,), np.array([[var]])))
    for g in plan.groups:
        factor = np.asarray(g.factor)
        out.append(Source(",".join(g.names), g.names, factor @ factor.T))
    return out


def input_covariance(plan: Plan) -> tuple[list[str], np.ndarray]:
    """``(names, Sigma)`` of the plan's dispersed variables (block diagonal over the sources)."""
    blocks = sources(plan)
    names = [v for s in blocks for v in s.variables]
    cov = np.zeros((len(names), len(names)))
    i = 0
    for s in blocks:
        m = len(s.variables)
        cov[i : i + m, i : i + m] = s.covariance
        i += m
    return names, cov


STEP = 1e-4  # the difference step, in each variable's scale (its 1-sigma; see ``jacobian``)
RELATIVE_SCALE = 1e-2  # the scale of a variable without a sigma: 1 % of its nominal ...
UNIT_SCALE = 1e-3  # ... or, where that is 0, this (rad, rad/s, N m, ...)


def _nominal_inputs(nominal, torque_model, wz_final, thrusters, phases):
    values = {k: float(v) for k, v in nominal.items()}
    if torque_model == "misalignment":
        values.setdefault("Mt", float(np.hypot(values["Mx"], values["My"])))
        values.setdefault("theta", float(np.arctan2(values["My"], values["Mx"])))
    if wz_final is not None:
        values.setdefault("t_f", 0.0)  # replaced by kernel_inputs
    cols = kernel_inputs({k: np.array([v]) for k, v in values.items()}, torque_model, wz_final, thrusters, phases)
    sequence = sequence_of(phases, inertia.mass_form(values))
    return values, as_columns({k: np.asarray(cols[k]) for k in sequence.inputs if k in cols}, sequence)


def _layout(cols, sequence):
    """The nominal's own layout, kept at every difference point: the closed form is then one smooth
    function of the inputs there, as it is for ``jax.jacfwd`` (of its principal axes, with products of inertia)."""
    if sequence.mass:
        cols = inertia.to_principal(cols, sequence.torques, inertia.principal_frames(cols))
    codes, layouts = case_layouts(cols) if sequence.single else phase_layouts(cols, sequence)
    return layouts[codes[0]]


def jacobian(
    nominal,
    names,
    *,
    torque_model="components",
    wz_final=None,
    thrusters=(),
    outputs=OUTPUTS,
    phases=(),
    pointing=None,
    scales=None,
    checkpoints=8,
    chunk_size=None,
):
    """``(mean, J)``: the outputs at the nominal and their derivatives with respect to ``names``
    (through the sampler's map ``kernel_inputs`` and every phase of a sequence of ``phases``).
    ``nominal``: the variables' nominal values (the kernel inputs, plus ``Mt``, ``theta`` for a
    misalignment torque; the thrusters' inputs and the cg for ``thrusters``; each phase's inputs).

    Fourth-order central differences, ``f'(x) = (8 [f(x+h) - f(x-h)] - [f(x+2h) - f(x-2h)]) / 12h``,
    of the closed form (the run's own programs: nothing new compiles) at ``h = STEP * scale``,
    ``scales`` each variable's 1-sigma (default ``RELATIVE_SCALE * |nominal|``, ``UNIT_SCALE``
    where that is 0). The closed form holds ~1e-12 of its outputs, so the rounding term is
    ~1e-12 / (STEP * scale) of the derivative's scale; the truncation is ~(h / L)^4 / 30 over the
    input's scale of curvature ``L``, which for the phases is short (a 1 % inertia turns the
    nutation phase by a radian), hence the small step: both ~1e-8 on the plans of the tests, which
    check the covariance against ``jax.jacfwd`` within 1e-6 (``tests/test_analysis_linear.py``).
    ``checkpoints``, ``chunk_size``: the run's (the outputs do not depend on them; the programs'
    shapes do: the points are padded to a whole chunk)."""
    values, cols = _nominal_inputs(nominal, torque_model, wz_final, thrusters, phases)
    sequence = sequence_of(phases, inertia.mass_form(values), pointing)
    names = list(names)
    pulses = {n: p for n in names if (p := pulse_of(n)) and p[0] in sequence.inputs}
    unknown = [n for n in names if n not in values and n not in sequence.inputs and n not in pulses]
    if unknown:
        raise ValueError(f"names: {unknown} are not inputs of the model")
    base = {**{k: float(v[0]) for k, v in cols.items()}, **values, **dict.fromkeys(pulses, 0.0)}
    x0 = np.asarray([base[n] for n in names], dtype=np.float64)
    relative = np.where(x0 != 0, RELATIVE_SCALE * np.abs(x0), UNIT_SCALE)
    scale = relative if scales is None else np.asarray(scales, dtype=np.float64)
    h = STEP * np.where(scale > 0, scale, relative)
    offsets = np.array([1.0, -1.0, 2.0, -2.0])
    # padded with copies of the nominal to a whole chunk of the run: its programs' shape, which the
    # run built and a later process (aggregate.py) loads from the cache instead of compiling its own
    points = np.repeat(x0[None], max(1 + 4 * len(names), chunk_size or 0), axis=0)
    for i in range(len(names)):
        points[1 + 4 * i : 5 + 4 * i, i] += offsets * h[i]
    inputs = kernel_inputs(
        {**{k: np.full(len(points), v) for k, v in base.items()}, **dict(zip(names, points.T))},
        torque_model,
        wz_final,
        thrusters,
        phases,
    )
    cols = as_columns({k: np.asarray(inputs[k], dtype=np.float64) for k in sequence.inputs}, sequence)
    cols |= _probed(cols, points, names, pulses, sequence)
    options = dict(layout=_layout(cols, sequence), checkpoints=checkpoints, reuse=True)
    out = propagate_columns(cols, sequence=sequence, chunk_size=chunk_size or Options().chunk_size, **options)
    y = np.stack([out[k] for k in outputs], axis=1)
    f = y[1 : 1 + 4 * len(names)].reshape(len(names), 4, len(outputs))
    j = (8.0 * (f[:, 0] - f[:, 1]) - (f[:, 2] - f[:, 3])) / (12.0 * h[:, None])
    mean = pd.Series(y[0], index=list(outputs))
    return mean, pd.DataFrame(j.T, index=list(outputs), columns=names)


def _probed(cols, points, names, pulses, sequence) -> dict[str, np.ndarray]:
    """The columns of the trains' noise per pulse at the difference ``points`` (``model.noise``): a
    point that moves pulse ``j``'s noise sets the noise's column to its value and the train's probe to
    ``j``; every other point probes no pulse, its noise's column at the nominal's 0 (no noise)."""
    out = {}
    for phase in sequence.phases:
        if not phase.noises:
            continue
        probe = np.full(len(points), NO_PROBE)
        for i, name in enumerate(names):
            if name in pulses and pulses[name][0] in phase.noises:
                noise, j = pulses[name]
                moved = points[:, i] != 0
                out[noise] = np.where(moved, points[:, i], out.get(noise, cols[noise]))
                probe = np.where(moved, float(j), probe)
        out[phase.probe] = probe
    return out


def linear_covariance(
    nominal,
    input_cov,
    names,
    *,
    torque_model="components",
    wz_final=None,
    thrusters=(),
    outputs=OUTPUTS,
    phases=(),
    pointing=None,
    checkpoints=8,
    chunk_size=None,
) -> LinearCovariance:
    """Output covariance ``J Sigma J^T`` at the nominal. ``input_cov``: the covariance of the
    variables ``names`` (absolute units); ``nominal``: a mapping of the variables' nominal values."""
    if not isinstance(nominal, Mapping):
        raise ValueError(f"nominal: must be a mapping of nominal values, got {type(nominal).__name__}")
    sigma = np.atleast_2d(np.asarray(input_cov, dtype=np.float64))
    names = list(names)
    if sigma.shape != (len(names), len(names)):
        raise ValueError(f"input_cov: must be {len(names)}x{len(names)} for names {names}, got {sigma.shape}")
    if not np.allclose(sigma, sigma.T) or np.linalg.eigvalsh(sigma).min() < -1e-12 * max(np.abs(sigma).max(), 1):
        raise ValueError("input_cov: must be symmetric positive semi-definite")
    options = dict(torque_model=torque_model, wz_final=wz_final, thrusters=thrusters, outputs=outputs, phases=phases)
    options.update(pointing=pointing, checkpoints=checkpoints, chunk_size=chunk_size)
    mean, jac = jacobian(nominal, names, scales=np.sqrt(np.diag(sigma)), **options)
    j = jac.to_numpy()
    cov = pd.DataFrame(j @ sigma @ j.T, index=list(outputs), columns=list(outputs))
    return LinearCovariance(mean, jac, cov)


def plan_linear_covariance(plan: Plan, outputs=OUTPUTS, checkpoints=8, chunk_size=None) -> LinearCovariance:
    """``linear_covariance`` of a sampling plan's dispersions at its nominal (through its phases)."""
    names, sigma = input_covariance(plan)
    return linear_covariance(
        plan.nominal_dict,
        sigma,
        names,
        torque_model=plan.torque_model,
        wz_final=plan.wz_final,
        thrusters=plan.thrusters,
        outputs=outputs,
        phases=plan.phases,
        pointing=plan.pointing,
        checkpoints=checkpoints,
        chunk_size=chunk_size,
    )


def covariance_long(cov: pd.DataFrame) -> pd.DataFrame:
    """``linear_covariance.parquet``: ``variable_1, variable_2, covariance, correlation``, the long
    form of ``covariance.parquet``, so the two join on the variable pair."""
    c = cov.to_numpy()
    std = np.sqrt(np.diag(c))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = c / np.outer(std, std)
    names = list(cov.index)
    return pd.DataFrame(
        [
            {"variable_1": a, "variable_2": b, "covariance": c[i, j], "correlation": corr[i, j]}
            for i, a in enumerate(names)
            for j, b in enumerate(names)
        ]
    )

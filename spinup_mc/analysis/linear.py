"""Linear covariance analysis: the outputs' covariance ``J Sigma J^T`` from one ``jax.jacfwd`` of the
closed form (eqs. 5, 68-70) at the nominal, and the input covariance of a sampling plan.

The map from the dispersed variables to the kernel inputs is ``sampling.kernel_inputs``, the one
the sampler uses, so a misalignment torque (``Mt``, ``theta``), the thrusters' torque and a burn
that ends at the target spin rate (``t_f`` following ``wz0``, ``Iz``, ``Mz``) are differentiated
exactly as they are drawn.
"""

from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from ..dispersions.phases import sequence_of
from ..dispersions.sampling import Plan, kernel_inputs, variance
from ..model.columns import OUTPUTS
from ..model.longuski import case_layouts
from ..model.sequence import phase_layouts
from ..model.validation import as_columns
from ..propagation import kernels
from ..propagation.programs import Program


@dataclass(frozen=True)
class Source:
    """One independent error source: a dispersed variable, or a correlated group (one source)."""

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


def sources(plan: Plan) -> list[Source]:
    """The plan's independent sources with their exact covariances (truncated normal, uniform and
    lognormal variances; a correlated group's covariance L L^T)."""
    nominal = plan.nominal_dict
    out = [
        Source(d.name, (d.name,), np.array([[variance(d, nominal[d.name])]]))
        for d in plan.dispersions
        if d.dist != "fixed"
    ]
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


def _nominal_inputs(nominal, torque_model, wz_final, thrusters, phases):
    values = {k: float(v) for k, v in nominal.items()}
    if torque_model == "misalignment":
        values.setdefault("Mt", float(np.hypot(values["Mx"], values["My"])))
        values.setdefault("theta", float(np.arctan2(values["My"], values["Mx"])))
    if wz_final is not None:
        values.setdefault("t_f", 0.0)  # replaced by kernel_inputs
    cols = kernel_inputs({k: np.array([v]) for k, v in values.items()}, torque_model, wz_final, thrusters, phases)
    sequence = sequence_of(phases)
    return values, as_columns({k: np.asarray(cols[k]) for k in sequence.inputs if k in cols}, sequence)


def _kernel_jacobian(x, layout, sequence):
    """Outputs and their Jacobian with respect to the kernel inputs ``sequence.inputs`` (one case,
    stacked in ``x``), through the case's own layout: one program per layout, whatever is dispersed."""

    def f(v):
        p = dict(zip(sequence.inputs, v))
        out = kernels.final_case(p, method="analytic", checkpoints=1, layout=layout, sequence=sequence)
        return jnp.stack([out[k] for k in sequence.outputs])

    return f(x), jax.jacfwd(f)(x)


_JACOBIAN = Program(_kernel_jacobian)  # traced once per machine


def _sequence_jacobian(x, layout, sequence):
    """``_kernel_jacobian`` of a sequence, phase by phase (``kernels.phase_chain_outputs``)."""

    def f(v):
        out = kernels.phase_chain_outputs(dict(zip(sequence.inputs, v)), sequence, layout)
        return jnp.stack([out[k] for k in sequence.outputs])

    return f(x), jax.jacfwd(f)(x)


def jacobian(nominal, names, *, torque_model="components", wz_final=None, thrusters=(), outputs=OUTPUTS, phases=()):
    """``(mean, J)``: the outputs at the nominal and their derivatives with respect to ``names``
    (forward mode through the closed form, chained with the sampler's map ``kernel_inputs``; through
    every phase of a sequence of ``phases``). ``nominal``: the variables' nominal values (the kernel
    inputs, plus ``Mt``, ``theta`` for a misalignment torque; the thrusters' inputs and the cg for
    ``thrusters``; each phase's inputs)."""
    values, cols = _nominal_inputs(nominal, torque_model, wz_final, thrusters, phases)
    sequence = sequence_of(phases)
    names = list(names)
    unknown = [n for n in names if n not in values and n not in sequence.inputs]
    if unknown:
        raise ValueError(f"names: {unknown} are not inputs of the model")
    base = {**{k: float(v[0]) for k, v in cols.items()}, **values}

    def to_inputs(x):
        p = {**base, **{name: x[i] for i, name in enumerate(names)}}
        p = kernel_inputs(p, torque_model, wz_final, thrusters, phases)
        return jnp.stack([jnp.asarray(p[k], dtype=jnp.float64) for k in sequence.inputs])

    x0 = np.asarray([base[n] for n in names], dtype=np.float64)
    # the map and its Jacobian as one program: op by op, every operation is a dispatch of its own
    inputs, j_inputs = jax.jit(lambda x: (to_inputs(x), jax.jacfwd(to_inputs)(x)))(x0)
    codes, layouts = case_layouts(cols) if sequence.single else phase_layouts(cols, sequence)
    if sequence.single:
        y, j_kernel = _JACOBIAN(inputs, layout=layouts[codes[0]], sequence=sequence)
    else:
        y, j_kernel = _sequence_jacobian(inputs, layouts[codes[0]], sequence)
    j = np.asarray(j_kernel) @ np.asarray(j_inputs)
    rows = [sequence.outputs.index(k) for k in outputs]
    mean = pd.Series(np.asarray(y)[rows], index=list(outputs))
    return mean, pd.DataFrame(j[rows], index=list(outputs), columns=names)


def linear_covariance(
    nominal, input_cov, names, *, torque_model="components", wz_final=None, thrusters=(), outputs=OUTPUTS, phases=()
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
    mean, jac = jacobian(nominal, names, **options)
    j = jac.to_numpy()
    cov = pd.DataFrame(j @ sigma @ j.T, index=list(outputs), columns=list(outputs))
    return LinearCovariance(mean, jac, cov)


def plan_linear_covariance(plan: Plan, outputs=OUTPUTS) -> LinearCovariance:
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

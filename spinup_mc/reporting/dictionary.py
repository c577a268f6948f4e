"""The data dictionary: unit and one-line description of every output column, written into the
Parquet field metadata (keys ``unit`` and ``description``) of the parts, the summary and the reruns."""

import os
import uuid
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ..analysis.moments import PERCENTILES

# The codec of the parts, the statistics and ``write_table``'s tables: LZ4_RAW, which writes a 16,384-case part
# 16 % and reads it 17 % faster than snappy at the same size (float mantissas do not compress; docs/monte-carlo.md)
CODEC = "lz4"

# name: (unit, description); "-" is dimensionless
COLUMNS = {
    "case_id": ("-", "case number: the draw of case i depends only on (seed, i); or the file's case_id / row"),
    "Ix": ("kg m^2", "principal moment of inertia about body x"),
    "Iy": ("kg m^2", "principal moment of inertia about body y"),
    "Iz": ("kg m^2", "principal moment of inertia about the spin axis z"),
    "Ixy": ("kg m^2", "inertia matrix entry J_xy in the body frame (= -int x y dm; Ix, Iy, Iz are then J's diagonal)"),
    "Ixz": ("kg m^2", "inertia matrix entry J_xz in the body frame (= -int x z dm)"),
    "Iyz": ("kg m^2", "inertia matrix entry J_yz in the body frame (= -int y z dm)"),
    "principal_tilt_x": (
        "rad",
        "principal frame turned from the body frame about body x (first; Ix, Iy, Iz principal)",
    ),
    "principal_tilt_y": ("rad", "principal frame turned about body y (second; after principal_tilt_x)"),
    "principal_tilt": (
        "rad",
        "angle between the principal z axis and body z (nutation is then from body z, phi_xy_max and "
        "asymmetry of the principal axes)",
    ),
    "Mx": ("N m", "body-fixed torque about x (transverse, from thrust misalignment)"),
    "My": ("N m", "body-fixed torque about y (transverse)"),
    "Mz": ("N m", "body-fixed torque about the spin axis z (spin-up if of the sign of wz0)"),
    "Mt": ("N m", "transverse torque magnitude (torque_model=misalignment)"),
    "theta": ("rad", "transverse torque direction from body x towards y (torque_model=misalignment)"),
    "wx0": ("rad/s", "initial body rate about x"),
    "wy0": ("rad/s", "initial body rate about y"),
    "wz0": ("rad/s", "initial spin rate about z"),
    "t_f": ("s", "burn time (a sequence: the total of its phases' durations): the final state is at t = t_f"),
    "phi_x0": ("rad", "initial 3-1-2 angle phi_x (second rotation, about x)"),
    "phi_y0": ("rad", "initial 3-1-2 angle phi_y (third rotation, about y)"),
    "phi_z0": ("rad", "initial 3-1-2 angle phi_z (first rotation, about z)"),
    "wx": ("rad/s", "final body rate about x"),
    "wy": ("rad/s", "final body rate about y"),
    "wz": ("rad/s", "final spin rate"),
    "phi_x": ("rad", "final 3-1-2 angle phi_x; C_BN = R2(phi_y) R1(phi_x) R3(phi_z)"),
    "phi_y": ("rad", "final 3-1-2 angle phi_y"),
    "phi_z": ("rad", "final 3-1-2 angle phi_z (the spin phase, not wrapped)"),
    "hx": ("-", "final unit angular momentum H, inertial x (the inertial frame is the body frame at t = 0)"),
    "hy": ("-", "final unit angular momentum H, inertial y"),
    "hz": ("-", "final unit angular momentum H, inertial z"),
    "h_angle": ("rad", "angle of the final H from H(0)"),
    "nutation": ("rad", "final half-cone angle between the spin axis z and H"),
    "h_error": (
        "rad",
        "angle of the final H from the maneuver's target (maneuver.target; nominal: the nominal's end H)",
    ),
    "precession": ("rad", "angle of the final H from the nominal's start H (a maneuver with a target)"),
    "phi_xy_max": ("rad", "largest |phi_x|, |phi_y| at the tilt checkpoints (small-angle validity)"),
    "asymmetry": ("-", "|Ix - Iy| / (Ix + Iy) (near-symmetry validity)"),
    "spin_through_zero": ("-", "true if wz changes sign during the maneuver"),
    "valid": (
        "-",
        "true if inside sm.ValidityLimits (phi_xy_max <= 0.06 rad, asymmetry <= 0.1; in a sequence, the "
        "estimated spin-angle error at every later burn <= 0.02 rad)",
    ),
    "method_used": ("-", "method that produced the row: analytic, numerical (diffrax truth) or bodewadt"),
    "t": ("s", "time from the start of the maneuver"),
}
SUMMARY = {
    "variable": ("-", "the column summarised (its unit is in `unit`)"),
    "unit": ("-", "unit of the variable and of every statistic of the row except n"),
    "n": ("-", "number of accepted cases"),
    "mean": ("unit", "sample mean"),
    "std": ("unit", "sample standard deviation (n - 1)"),
    "var": ("unit^2", "sample variance (n - 1)"),
    "min": ("unit", "smallest value"),
    "max": ("unit", "largest value"),
    **{f"p{p:g}": ("unit", f"{p:g} % percentile") for p in PERCENTILES},
    "quantiles": ("-", "how the percentiles were found: exact (every row, retention.rows=all) or sketch"),
    "quantile_accuracy": ("-", "sketch: each percentile within this relative distance of the exact one; NaN: exact"),
    "three_sigma": ("unit", "mean + 3 std"),
    "se_mean": ("unit", "standard error of the mean, std / sqrt(n)"),
    "se_std": ("unit", "standard error of std for near-normal data, std / sqrt(2 (n - 1))"),
    "std_linear": ("unit", "standard deviation from the linear covariance at the nominal (analysis.linear)"),
}


_NOISES = (
    ("width_noise", "width error", "s"),
    ("thrust_noise", "thrust error (a fraction)", "-"),
    ("jitter", "trigger delay", "s"),
)
# the inputs of a maneuver's phases (maneuver.phases), one set per phase name, and of
# torque_model=thrusters, one set per thruster name (the longer prefix first: thrust_scale_ and
# thrust_noise_ before thrust_, width_noise_ before width_, <noise>_scale_ before <noise>_)
PATTERNS = {
    "thrust_scale_": ("-", "factor on the thrust, and so the torque, of phase {}"),
    **{
        f"{kind}_scale_": (unit, f"scale of each pulse's {what} of the pulse train {{}} (model.noise)")
        for kind, what, unit in _NOISES
    },
    **{
        f"{kind}_": ("-", f"key of each pulse's {what} of the pulse train {{}} (model.noise; 0: none)")
        for kind, what, _ in _NOISES
    },
    "duration_": ("s", "duration of phase {}"),
    "width_": ("s", "width of each pulse of the pulse train {}"),
    "fire_at_": (
        "rad",
        "spin phase at each pulse's centre of the train {}, from the plane of H and maneuver.reference",
    ),
    **{f"torque_{a}_": ("N m", f"torque about body {a} applied in phase {{}} (thrust_scale included)") for a in "xyz"},
    **{f"M{a}_": ("N m", f"phase {{}}'s own body-fixed torque about {a} (at thrust_scale 1)") for a in "xyz"},
    "thrust_": ("N", "thrust of thruster {}"),
    "tilt_": ("rad", "tilt of thruster {} from its nominal direction"),
    "azimuth_": ("rad", "direction of thruster {}'s tilt, from u = unit(e_z x d0) towards v = d0 x u"),
}
COLUMNS.update({f"cg_{k}": ("m", f"centre of mass, body {k} (torque_model=thrusters)") for k in "xyz"})


def unit(name: str) -> str:
    entry = _entry(name, COLUMNS)
    return entry[0] if entry else ""


def _entry(name: str, entries: dict):
    if name in entries:
        return entries[name]
    output, _, phase = name.partition("_at_")  # a phase's end: <output>_at_<phase>
    if entries is COLUMNS and phase and output in COLUMNS:
        u, text = COLUMNS[output]
        return u, f"{text.replace('final ', '')}, at the end of phase {phase}"
    for prefix, (u, text) in PATTERNS.items():
        if entries is COLUMNS and name.startswith(prefix) and len(name) > len(prefix):
            return u, text.format(name[len(prefix) :])
    base, _, method = name.rpartition("_")  # trajectory columns: <output>_<method>
    if base in COLUMNS and method in ("analytic", "numerical"):
        u, text = COLUMNS[base]
        return u, f"{text}; {method} at time t"
    return None


def describe(table: pa.Table, entries: dict = COLUMNS) -> pa.Table:
    """``table`` with ``unit`` and ``description`` in the field metadata of every known column."""
    fields = []
    for f in table.schema:
        entry = _entry(f.name, entries)
        meta = (
            {**(f.metadata or {}), b"unit": entry[0].encode(), b"description": entry[1].encode()}
            if entry
            else f.metadata
        )
        fields.append(f.with_metadata(meta))
    return table.cast(pa.schema(fields, metadata=table.schema.metadata))


def _arrow(data) -> pa.Table:
    """A DataFrame's table, or that of a mapping of NumPy columns (a chunk's rows) without a DataFrame:
    text as pandas gives it (``large_string``), and no pandas metadata (its conversion was a third of
    a part's write)."""
    if isinstance(data, pd.DataFrame):
        return pa.Table.from_pandas(data, preserve_index=False)
    return pa.table({k: _text(v) if v.dtype == object else v for k, v in data.items()})


def _text(column: np.ndarray) -> pa.Array:
    """An object column as Arrow text (``large_string``, None as null) from its distinct values (pandas'
    hash table): converting each of a part's 16,384 ``method_used`` strings took 3 ms, with the GIL
    held, against 0.5 ms so."""
    codes, distinct = pd.factorize(column)
    return pa.array(distinct.astype(object), pa.large_string()).take(pa.array(codes, mask=codes < 0))


def write_table(data, path: Path, meta: dict | None = None, entries: dict = COLUMNS) -> None:
    """Write ``data`` (a DataFrame, or a mapping of NumPy columns) as Parquet with the dictionary's
    field metadata and ``meta`` as key-value metadata, to a temporary name then renamed (a crash
    leaves no half-written file)."""
    table = _arrow(data)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), **(meta or {})})
    path = Path(path)
    # A hidden name of its own: two jobs given the same chunk never write one file (the last rename
    # wins), and readers of cases/ (pyarrow, pandas) skip what a killed job leaves.
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    try:
        # dictionary-encode the text columns only: for float columns it is most of the write time, for nothing
        text = [f.name for f in table.schema if pa.types.is_string(f.type) or pa.types.is_large_string(f.type)]
        pq.write_table(describe(table, entries), tmp, use_dictionary=text, write_page_checksum=True, compression=CODEC)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def markdown() -> str:
    """The data dictionary as two Markdown tables (the block ``data-dictionary`` of docs/data-dictionary.md)."""

    def rows(entries):
        return [f"| `{name}` | {u} | {text.replace('|', chr(92) + '|')} |" for name, (u, text) in entries.items()]

    return "\n".join(
        [
            "| column | unit | description |",
            "|---|---|---|",
            *rows(COLUMNS),
            *rows({f"{prefix}<name>": (u, text.format("<name>")) for prefix, (u, text) in PATTERNS.items()}),
            "| `<output>_at_<phase>` | the output's | the output at the end of phase `<phase>` (all but the last) |",
            "",
            "| summary column | unit | description |",
            "|---|---|---|",
            *rows(SUMMARY),
        ]
    )

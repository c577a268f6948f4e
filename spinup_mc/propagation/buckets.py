"""``kernels.propagate`` over columns of any length: the cases grouped by their own layout and
propagated in pieces of a few bucketed shapes, so each kernel compiles once per process."""

import numpy as np

from ..model.longuski import Layout, case_layouts
from ..model.sequence import SINGLE_BURN, phase_layouts
from . import kernels
from .batching import BLOCK

MIN_BUCKET = 2 * BLOCK  # a kernel runs at least two steps of BLOCK cases (batching._blocks)


def bucket_size(n: int, chunk_size: int) -> int:
    """The shape a piece of ``n`` cases is padded to: the next power of two (at least
    ``MIN_BUCKET``), at most ``chunk_size`` rounded up to a multiple of ``MIN_BUCKET``. Batches of
    many sizes, and runs of many chunk sizes, share a few compiled kernels."""
    cap = -(-chunk_size // MIN_BUCKET) * MIN_BUCKET
    return min(cap, max(MIN_BUCKET, 1 << max(n - 1, 0).bit_length()))


def _pieces(codes, layouts, chunk_size):
    """``(rows, layout)`` pieces of at most ``chunk_size`` cases of one layout."""
    for code, layout in enumerate(layouts):
        rows = np.flatnonzero(codes == code) if len(layouts) > 1 else np.arange(len(codes))
        for start in range(0, len(rows), chunk_size):
            yield rows[start : start + chunk_size], layout


def _layouts(cols, layout, sequence, method):
    """``(codes, layouts)``: each case's layout code and, per code, the kernel's layout arguments."""
    n = len(cols["Ix"])
    if sequence.single:
        if layout is not None or method == "numerical":
            codes, layouts = np.zeros(n, dtype=np.int64), [layout or Layout()]
        else:
            codes, layouts = case_layouts(cols)
        return codes, [piece._asdict() for piece in layouts]
    if method == "numerical":  # the truth needs none
        return np.zeros(n, dtype=np.int64), [{"layouts": tuple(None for _ in sequence.phases)}]
    codes, layouts = phase_layouts(cols, sequence) if layout is None else (np.zeros(n, dtype=np.int64), [layout])
    return codes, [{"layouts": piece} for piece in layouts]


def propagate_columns(cols, *, chunk_size=16384, layout=None, sequence=SINGLE_BURN, **options) -> dict[str, np.ndarray]:
    """``kernels.propagate`` over validated columns: the cases are grouped by their own layout
    (``case_layouts``: only those near zero spin pay for the core), each group is propagated in
    pieces of bucketed shapes (``bucket_size``; padded with the piece's last case), and the rows are
    put back in order. Memory stays bounded, a shape compiles once, and every device is used; the
    next piece is dispatched before the last one is fetched, so the host and devices overlap.
    ``layout``: one layout for every case instead (the numerical truth needs none); for a
    ``sequence`` of phases, a tuple of one per phase (``model.sequence.phase_layouts``)."""
    n = len(cols["Ix"])
    codes, layouts = _layouts(cols, layout, sequence, options.get("method"))
    if not sequence.single:
        options["sequence"] = sequence
    if options.get("method") == "numerical":  # the truth has no second order: one program, whoever asks
        options.pop("second_order", None)
    out, pending = {}, None
    for rows, piece_layout in _pieces(codes, layouts, chunk_size):
        size = bucket_size(len(rows), chunk_size)
        take = np.concatenate([rows, np.repeat(rows[-1:], size - len(rows))])
        part = {k: v[take] for k, v in cols.items()}
        result = kernels.propagate_program(part, **options, **piece_layout)
        if pending is not None:
            _store(out, *pending, n)
        pending = rows, result
    _store(out, *pending, n)
    return out


def _store(out, rows, result, n):
    for k, v in result.items():
        v = np.asarray(v)
        if k not in out:
            out[k] = np.empty(n, dtype=v.dtype)
        out[k][rows] = v[: len(rows)]

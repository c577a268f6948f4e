"""A program over columns of any length, in pieces of a few bucketed shapes, so that each
program compiles once per process whatever the batch and the chunk size."""

import threading

import numpy as np

from .batching import BLOCK, case_mesh

MIN_BUCKET = 2 * BLOCK  # a kernel runs at least two steps of BLOCK cases (batching._blocks)


def bucket_size(n: int, chunk_size: int) -> int:
    """The shape a piece of ``n`` cases is padded to: the next power of two (at least
    ``MIN_BUCKET``), at most ``chunk_size`` rounded up to a multiple of ``MIN_BUCKET``. Batches of
    many sizes, and runs of many chunk sizes, share a few compiled kernels."""
    cap = -(-chunk_size // MIN_BUCKET) * MIN_BUCKET
    return min(cap, max(MIN_BUCKET, 1 << max(n - 1, 0).bit_length()))


_BUILT: dict[tuple, set[int]] = {}  # (program, static arguments, columns) -> the shapes it ran at
_LOCK = threading.Lock()  # two batches run at once (``chain.propagate_columns``): one reads, one adds


def _shape(key, n, chunk_size, reuse):
    """The shape ``n`` cases are padded to, recorded as built: ``bucket_size``, or a larger one this
    process already built for ``key`` when it costs at most twice the work (any, with ``reuse``: a
    one-off call, where a compile costs more than the padding)."""
    natural = bucket_size(n, chunk_size)
    with _LOCK:
        built = _BUILT.setdefault(key, set())
        size = min((s for s in built if s >= n and (reuse or s <= 2 * natural)), default=natural)
        built.add(size)
    return size


def pack(cols):
    """``(x, columns)``: the columns as one float64 matrix (one copy to the devices, where each
    column would be a copy of its own) and ``(name, width, boolean)`` of each (width None: 1-D)."""
    columns = tuple((k, v.shape[1] if v.ndim == 2 else None, v.dtype == bool) for k, v in cols.items())
    n = len(next(iter(cols.values())))
    return np.concatenate([np.asarray(v, dtype=np.float64).reshape(n, -1) for v in cols.values()], axis=1), columns


def _spread(m, size, shards):
    """Where the ``m`` cases of a piece of ``size`` rows sit: in ``shards`` equal runs, one per device
    (``batching.over_cases`` gives each device a contiguous share), each run's padding after its cases,
    so that every device holds its share of the cases and of the padding (a train's padding is idle:
    at the end of the piece, it would idle one device while the other ran every case)."""
    share, extra = divmod(m, shards)
    return np.concatenate([k * (size // shards) + np.arange(share + (k < extra)) for k in range(shards)])


def run(program, cols, chunk_size, reuse=False, **static):
    """``program(x, columns, **static)`` of the packed columns (``pack``) in pieces of at most
    ``chunk_size`` cases, each padded with its last case (to ``_shape``, spread over the devices:
    ``_spread``); NumPy columns of the cases back, named ``program.names``. Every piece is dispatched
    before the first is fetched, so the host's copies overlap the devices' work. The padding takes the
    values ``program.idle`` gives some 1-D columns, which make its steps cost nothing (a train of no
    pulses: a step of ``BLOCK`` padded cases then loops no pulse), where it would cost as much as the cases."""
    x, columns = pack(cols)
    at = {name: i for i, (name, _, _) in enumerate(columns)}
    key, pending = (program.__qualname__, repr(sorted(static.items())), columns), []
    for start in range(0, len(x), chunk_size):
        rows = np.arange(start, min(start + chunk_size, len(x)))
        size = _shape(key, len(rows), chunk_size, reuse or program.cheap)
        if size == len(rows):  # a whole piece: a view
            piece, cases = x[start : start + size], slice(None)
        else:
            mesh = case_mesh(size) if program.over_cases else None
            cases = _spread(len(rows), size, 1 if mesh is None else mesh.devices.size)
            piece = np.repeat(x[rows[-1:]], size, axis=0)
            piece[cases] = x[rows]
            padding = np.ones(size, dtype=bool)
            padding[cases] = False
            for name, value in program.idle.items():
                piece[padding, at[name]] = value
        pending.append((cases, program(piece, columns=columns, **static)))
    out = np.concatenate([np.asarray(result)[cases] for cases, result in pending])
    return dict(zip(program.names, out.T))

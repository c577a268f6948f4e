"""Sobol sampling and first/total-order estimators, vectorised over sources, outputs and bootstrap
resamples.

``sample`` is SALib 1.6's ``sample.sobol.sample(..., calc_second_order=False, scramble=True)``: a
scrambled scipy Sobol base of ``2 D`` columns split into A and B, and per base point the rows A,
A with one source's columns taken from B (one row per source, a source being a group of columns),
B. ``first_total`` is SALib's ``analyze.sobol.analyze(..., calc_second_order=False)``: each output
standardised, first order by Saltelli 2010 ``mean(B (AB_j - A))`` and total by Jansen
``mean((A - AB_j)^2) / 2``, both over ``var(r_[A, B])``, and normal bootstrap intervals ``z *
std`` over ``num_resamples`` resamples drawn as ``default_rng(seed).integers(N, size=(N, R))``.
The arrays are laid out so that every sum runs in SALib's order, which makes the results equal
to SALib's bit for bit (the tests hold them to it) at a fraction of its cost: SALib's sampler
fills the matrix element by element and its bootstrap gathers A and B again for every source.
One difference, on purpose: SALib's sampler ignores a problem's only group (crossing its columns
one by one, which its estimator then misreads); here a lone group stays one source.
"""

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from scipy.special import ndtri

_EPS = np.finfo(float).eps  # SALib's threshold for a constant output or a zero variance
ROWS = 64  # bootstrap draws gathered at once (``_resampled_sum``)


def sources(groups) -> list:
    """The sources (unique group labels) in order of first appearance."""
    return list(dict.fromkeys(groups))


def cross_sample(base: np.ndarray, groups) -> np.ndarray:
    """The ``(N * (sources + 2), D)`` matrix of ``base = [A | B]`` (``N x 2D``), ``groups`` naming
    each of the D columns' source."""
    d = len(groups)
    a, b = base[:, :d], base[:, d:]
    takes_b = np.array([[g == s for g in groups] for s in sources(groups)], dtype=bool).reshape(-1, d)
    ab = np.where(takes_b, b[:, None, :], a[:, None, :])
    return np.concatenate([a[:, None], ab, b[:, None]], axis=1).reshape(-1, d)


def base(n_columns: int, n_base: int, seed) -> np.ndarray:
    """The ``n_base x n_columns`` scrambled Sobol points ``[A | B]`` SALib draws for ``n_columns / 2`` columns."""
    from scipy.stats import qmc  # scipy.stats is slow to import; only the Sobol stage needs it

    return qmc.Sobol(d=n_columns, scramble=True, seed=seed).random(n_base)  # seed= as SALib passes it


def sample(groups, n_base: int, seed, points=base) -> np.ndarray:
    """SALib's Saltelli matrix in the unit cube for columns of sources ``groups``; ``points`` draws the
    base as ``base`` does (or recalls what it drew)."""
    return cross_sample(points(2 * len(groups), n_base, seed), groups)


def _blocks(y: np.ndarray, n_sources: int):
    """``y`` (cases x outputs) standardised per output (as SALib does), split into A and B
    (``N x outputs``) and AB (``sources x N x outputs``, one contiguous block per source)."""
    if len(y) % (n_sources + 2):
        raise ValueError(f"sobol: {len(y)} cases are not a multiple of sources + 2 = {n_sources + 2}")
    cols = [(c - c.mean()) / c.std() for c in y.T]  # 1-D, so the sums are SALib's pairwise ones
    rows = np.stack(cols, axis=1).reshape(len(y) // (n_sources + 2), n_sources + 2, -1)
    return rows[:, 0], np.ascontiguousarray(rows[:, 1:-1].transpose(1, 0, 2)), rows[:, -1]


def _ratio(num, var):
    """``num / var``, 0 where the variance is none (SALib's convention)."""
    num, var = np.broadcast_arrays(num, var)
    return np.divide(num, var, out=np.zeros_like(num), where=var > _EPS)


def _point(a, ab, b):
    """First and total indices (``sources x outputs``) of the whole sample. Laid out outputs x
    sources x N, so each sum runs along a contiguous row as SALib's 1-D ones do."""
    a, b, ab = a.T.copy(), b.T.copy(), ab.transpose(2, 0, 1).copy()
    y = np.concatenate([a, b], axis=1)
    var = np.var(y, axis=-1)[:, None]
    d = ab - a[:, None]
    s1 = _ratio(np.mean(b[:, None] * d, axis=-1), var)
    st = _ratio(0.5 * np.mean(d**2, axis=-1), var)
    const = np.ptp(y, axis=-1) <= _EPS  # SALib gives zeros for a constant r_[A, B]
    s1[const], st[const] = 0.0, 0.0
    return s1.T, st.T


def _gather(rows, r, out=None):
    """``rows[r]``; ``take`` into a reused buffer without bounds checks (``r`` is in range) is
    several times faster than fancy indexing, which allocates and checks every time."""
    return np.take(rows, r, axis=0, out=out, mode="clip")


def _resampled_sum(t, r, buf, acc, then=None):
    """``np.add.reduce(then(t[r]), axis=0)`` into ``acc``, with the same bits at 2.4x its speed: NumPy sums
    down axis 0 one row after another, so gathering ``ROWS`` draws at a time (a block that stays in the
    cache, where SALib's gathers of every draw do not) and starting each block's sum from the sum so far
    (the block's first row) adds in the same order. ``then``: applied in place to each gathered block;
    ``buf``: ``ROWS + 1`` rows of ``r.shape[1:] + t.shape[1:]``; ``acc``: one such row."""
    for lo in range(0, len(r), ROWS):
        block, first = r[lo : lo + ROWS], int(lo > 0)
        rows = _gather(t, block, buf[first : first + len(block)])
        if then is not None:
            then(rows)
        if first:
            buf[0] = acc
        np.add.reduce(buf[: first + len(block)], axis=0, out=acc)
    return acc


def _resampled_var(t, r, buf, acc):
    """``np.var(t[r], axis=0)`` with the same bits (its two passes, each as ``_resampled_sum``)."""
    mean = _resampled_sum(t, r, buf, acc) / len(r)
    return _resampled_sum(t, r, buf, acc, lambda x: np.square(np.subtract(x, mean, out=x), out=x)) / len(r)


def _bootstrap(a, ab, b, r):
    """The first and total indices of each resample (``sources x R x outputs``). Gathering
    ``B (AB_j - A)`` and ``(AB_j - A)^2`` equals SALib's products of its gathers value for value,
    and the ``N x R x outputs`` gathers are summed over their first axis as SALib sums its ``N x R``
    ones, so the results are SALib's bit for bit at a third of the passes."""
    n = len(a)
    row = r.shape[1:] + a.shape[1:]
    buf, acc = np.empty((ROWS + 1,) + row), np.empty(row)
    var = _resampled_var(np.concatenate([a, b]), np.concatenate([r, r + n]), buf, acc)[..., None]  # of r_[A[r], B[r]]
    d = ab - a
    terms = np.ascontiguousarray(np.stack([b * d, d**2], axis=-1))  # sources x N x outputs x 2
    s1, st = np.empty((2, len(ab)) + var.shape[:-1])

    def source(j):  # one gather of all resamples and outputs, in a buffer of its own
        sums = _resampled_sum(terms[j], r, np.empty((ROWS + 1,) + row + (2,)), np.empty(row + (2,))) / n
        s1[j], st[j] = _ratio(sums[..., :1], var)[..., 0], _ratio(0.5 * sums[..., 1:], var)[..., 0]

    with ThreadPoolExecutor(max(1, min(len(ab), len(os.sched_getaffinity(0))))) as pool:
        list(pool.map(source, range(len(ab))))  # the sources a core each: NumPy's gathers and sums release the GIL
    drawn = np.zeros(n, dtype=bool)
    drawn[r.ravel()] = True
    const = np.ptp(np.concatenate([a[drawn], b[drawn]]), axis=0) <= _EPS  # SALib's check, on the drawn rows
    s1[..., const], st[..., const] = 0.0, 0.0
    return s1, st


def _conf(resampled, z):
    """``z`` times the resamples' standard deviation, along a contiguous axis (SALib's order)."""
    return z * np.ascontiguousarray(resampled.transpose(0, 2, 1)).std(axis=-1, ddof=1)


def first_total(y, n_sources: int, *, num_resamples=100, conf_level=0.95, seed=1) -> dict[str, np.ndarray]:
    """``{"S1", "S1_conf", "ST", "ST_conf"}``, each ``sources x outputs``, of outputs ``y`` (cases
    x outputs, or one output's cases) at the rows of ``sample``; ``seed`` seeds the resamples."""
    if not 0 < conf_level < 1:
        raise ValueError(f"sobol: conf_level must be within (0, 1), not {conf_level}")
    y = np.asarray(y, dtype=np.float64)
    a, ab, b = _blocks(y.reshape(len(y), -1), n_sources)
    r = np.random.default_rng(seed).integers(len(a), size=(len(a), num_resamples))
    z = ndtri(0.5 + conf_level / 2)  # what SALib's norm.ppf evaluates
    s1, st = _point(a, ab, b)
    s1_r, st_r = _bootstrap(a, ab, b, r)
    out = {"S1": s1, "S1_conf": _conf(s1_r, z), "ST": st, "ST_conf": _conf(st_r, z)}
    return {k: v.reshape(n_sources, *y.shape[1:]) for k, v in out.items()}

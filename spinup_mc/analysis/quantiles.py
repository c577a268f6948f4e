"""A mergeable quantile summary of stated relative accuracy: a logarithmic histogram (as DDSketch).

A finite value ``x != 0`` falls in the bin of ``|x|`` among ``2**e * [1/2 + j/(2N), 1/2 + (j+1)/(2N))``
(``e`` from ``frexp``, ``j < N``, ``N`` a power of two), kept apart by sign; zeros, +-inf and NaN have
bins of their own. The key is computed with exact float operations only (``frexp``, a power-of-two
product, ``floor``), so the same values give the same counts on every machine, and counts merge by
integer addition: in any order, chunk by chunk or shard by shard, the summary is the same. Every
value of a bin is within ``accuracy = 1/(2N + 1)`` relative of the bin's representative
``2ab/(a + b)`` (``a``, ``b`` its edges), so a quantile read from the summary is within that relative
distance of the exact order statistic at the same rank (of the same sign).
"""

import numpy as np

_EXPONENT_OFFSET = 1100  # frexp exponents are in [-1073, 1024]
_NAN = np.iinfo(np.int64).max  # key of NaN: above +inf (NaN breaks a 'max' requirement)
_MAGNITUDE = np.uint64(0x7FFF_FFFF_FFFF_FFFF)  # a float64's bits without the sign
_SMALLEST_NORMAL, _INF_BITS = np.uint64(1 << 52), np.uint64(0x7FF << 52)  # the normal numbers' magnitudes


def bins_per_octave(accuracy: float) -> int:
    """The smallest power of two ``N`` with ``1 / (2N + 1) <= accuracy``."""
    if not 0 < accuracy < 0.5:
        raise ValueError(f"retention.quantile_accuracy: must be in (0, 0.5), got {accuracy}")
    n = 1
    while 1.0 / (2 * n + 1) > accuracy:
        n *= 2
    return n


def _inf_key(n: int) -> int:
    return (2 * _EXPONENT_OFFSET + 1) * n


def _frexp_keys(x: np.ndarray, n: int) -> np.ndarray:
    """The keys by their definition (``frexp``): every value, zeros, subnormals, infinities and NaN."""
    m, e = np.frexp(x)  # x = m 2**e, |m| in [1/2, 1)
    with np.errstate(invalid="ignore"):  # inf and NaN get their keys below
        j = np.floor((np.abs(m) - 0.5) * (2 * n)).astype(np.int64)  # exact: 2n is a power of two
    k = e.astype(np.int64) * n + (_EXPONENT_OFFSET * n + 1) + j
    k = np.where(m < 0, -k, k)
    k[x == 0] = 0
    k[np.isinf(x)] = np.sign(x[np.isinf(x)]).astype(np.int64) * _inf_key(n)
    k[np.isnan(x)] = _NAN
    return k


def _top_shift(n: int) -> np.uint64:
    """How far the magnitude's bits shift right to leave ``top`` (``_normal_parts``): ``j`` keeps the
    ``log2 n`` mantissa bits below them."""
    return np.uint64(53 - n.bit_length())


def _normal_parts(x: np.ndarray, n: int):
    """``(top, negative, odd)``: for a normal number (biased exponent ``E``, mantissa bits ``f``),
    ``frexp`` gives ``e = E - 1022`` and ``j = f >> (52 - log2 n)``, so its key's magnitude ``e n + j +
    OFFSET n + 1`` is ``top + _TOP_TO_KEY n + 1``, ``top`` the bits of ``|x|`` above ``j``'s: two integer
    operations a value. ``odd``: the values that are not normal numbers (zeros, subnormals, inf, NaN)."""
    bits = np.ascontiguousarray(x, dtype=np.float64).view(np.uint64)
    magnitude = bits & _MAGNITUDE
    top = (magnitude >> _top_shift(n)).view(np.int64)
    odd = (magnitude < _SMALLEST_NORMAL) | (magnitude >= _INF_BITS)
    return top, (bits >> np.uint64(63)).view(np.int64), odd


_TOP_TO_KEY = _EXPONENT_OFFSET - 1022


def keys(x: np.ndarray, n: int) -> np.ndarray:
    """int64 keys, monotonic in ``x`` (NaN last), of the values ``x`` for ``N = n`` bins per octave."""
    top, negative, odd = _normal_parts(x, n)
    k = top + (_TOP_TO_KEY * n + 1)
    k = np.where(negative != 0, -k, k)
    if odd.any():  # rare
        k[odd] = _frexp_keys(np.asarray(x, np.float64)[odd], n)
    return k


def edges(key: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The values ``(low, high)`` that bound the bin ``key``: ``low <= x <= high`` for its values."""
    key = np.asarray(key, dtype=np.int64)
    k = np.abs(key) - 1
    e, j = np.divmod(k, n)
    e = e - _EXPONENT_OFFSET
    with np.errstate(over="ignore"):  # the top bin ends at inf
        a = np.ldexp(0.5 + j / (2.0 * n), e)  # exact: j < n and 2n a power of two
        b = np.ldexp(0.5 + (j + 1) / (2.0 * n), e)
    big = np.abs(key) >= _inf_key(n)
    a, b = np.where(big, np.inf, a), np.where(big, np.inf, b)
    low, high = np.where(key < 0, -b, a), np.where(key < 0, -a, b)
    zero, nan = key == 0, key == _NAN
    return np.where(zero, 0.0, np.where(nan, np.nan, low)), np.where(zero, 0.0, np.where(nan, np.nan, high))


def representative(key: np.ndarray, n: int) -> np.ndarray:
    """The value reported for a bin: within ``1 / (2n + 1)`` relative of each of its values."""
    low, high = edges(key, n)
    with np.errstate(invalid="ignore", divide="ignore"):
        mid = low * (2.0 / (1.0 + low / high))  # 2 low high / (low + high), without overflow
    return np.where(low == high, low, mid)  # zero and infinite bins are exact


class _Window:
    """Dense counts of the keys ``offset, offset + 1, ...`` (one sign's finite keys, as |key|)."""

    def __init__(self):
        self.offset, self.counts = 0, np.zeros(0, np.int64)

    def add(self, first: int, counts: np.ndarray) -> None:
        if not counts.any():
            return
        if len(self.counts) == 0:
            self.offset, self.counts = first, counts.astype(np.int64)
            return
        lo, hi = min(self.offset, first), max(self.offset + len(self.counts), first + len(counts))
        if (lo, hi) != (self.offset, self.offset + len(self.counts)):
            grown = np.zeros(hi - lo, np.int64)
            grown[self.offset - lo : self.offset - lo + len(self.counts)] = self.counts
            self.offset, self.counts = lo, grown
        self.counts[first - lo : first - lo + len(counts)] += counts

    def add_keys(self, k: np.ndarray) -> None:
        if len(k):
            first = int(k.min())
            self.add(first, np.bincount(k - first))

    def sparse(self) -> tuple[np.ndarray, np.ndarray]:
        hit = np.flatnonzero(self.counts)
        return hit + self.offset, self.counts[hit]


class QuantileSketch:
    """Counts per key of one variable; ``add`` takes values in bulk, ``merge`` adds counts exactly.
    Finite keys are counted in two dense windows (one per sign), the rest in a dict."""

    def __init__(self, n_per_octave: int):
        self.n_per_octave = n_per_octave
        self._pos, self._neg, self._special = _Window(), _Window(), {}

    @classmethod
    def of(cls, values, accuracy: float) -> "QuantileSketch":
        sketch = cls(bins_per_octave(accuracy))
        sketch.add(values)
        return sketch

    @classmethod
    def from_counts(cls, n_per_octave: int, keys, counts) -> "QuantileSketch":
        sketch = cls(n_per_octave)
        sketch._add_counts(np.asarray(keys, np.int64), np.asarray(counts, np.int64))
        return sketch

    @property
    def accuracy(self) -> float:
        return 1.0 / (2 * self.n_per_octave + 1)

    @property
    def n(self) -> int:
        return int(self._pos.counts.sum() + self._neg.counts.sum() + sum(self._special.values()))

    def add(self, values) -> None:
        """Count ``values``: for normal numbers, ``_normal_parts``'s ``top`` (the magnitude's bits above
        ``j``'s) and sign interleaved, computed in place in one array (the statistics' largest part)."""
        bits = np.ascontiguousarray(values, dtype=np.float64).view(np.uint64)
        if len(bits) == 0:
            return
        index = bits & _MAGNITUDE
        lo, hi = index.min(), index.max()  # the magnitudes are monotonic in |x|: one check for every value
        if lo < _SMALLEST_NORMAL or hi >= _INF_BITS:  # zeros, subnormals, inf or NaN (rare): the general path
            return self._add_keys(keys(values, self.n_per_octave))
        shift = _top_shift(self.n_per_octave)
        first, last = int(lo >> shift), int(hi >> shift)
        index >>= shift
        index -= np.uint64(first)
        index <<= np.uint64(1)
        index |= bits >> np.uint64(63)
        self._add_interleaved(index.view(np.int64), last - first, first + _TOP_TO_KEY * self.n_per_octave + 1)

    def _add_keys(self, k) -> None:
        inf = _inf_key(self.n_per_octave)
        odd = (k == 0) | (np.abs(k) >= inf)
        if odd.any():
            self._add_special(*np.unique(k[odd], return_counts=True))
            k = k[~odd]
        self._count(np.abs(k), (k < 0).astype(np.int64), 0)

    def _count(self, magnitude, negative, offset: int) -> None:
        """Count finite nonzero keys ``offset + magnitude`` (``negative``: 1 for a negative key, else 0)."""
        if len(magnitude) == 0:
            return
        first = int(magnitude.min())
        self._add_interleaved(((magnitude - first) << 1) | negative, int(magnitude.max()) - first, first + offset)

    def _add_interleaved(self, index, span: int, first: int) -> None:
        """Count the finite keys ``+-(first + i)``, ``0 <= i <= span``, given as ``index = 2 i + negative``:
        both signs in one bincount."""
        both = np.bincount(index, minlength=2 * (span + 1))
        self._pos.add(first, both[0::2])
        self._neg.add(first, both[1::2])

    def _add_special(self, k, c) -> None:
        for key, count in zip(k.tolist(), c.tolist()):
            self._special[key] = self._special.get(key, 0) + count

    def _add_counts(self, k, c) -> None:
        inf = _inf_key(self.n_per_octave)
        for window, mask, sign in ((self._pos, (k > 0) & (k < inf), 1), (self._neg, (k < 0) & (k > -inf), -1)):
            if mask.any():
                a = sign * k[mask]
                first = int(a.min())
                window.add(first, np.bincount(a - first, c[mask], int(a.max()) - first + 1).astype(np.int64))
        odd = (k == 0) | (np.abs(k) >= inf)
        self._add_special(k[odd], c[odd])

    def merge(self, other: "QuantileSketch") -> None:
        if other.n_per_octave != self.n_per_octave:
            raise ValueError(f"cannot merge sketches of {self.n_per_octave} and {other.n_per_octave} bins per octave")
        for mine, theirs in ((self._pos, other._pos), (self._neg, other._neg)):
            if len(theirs.counts):
                mine.add(theirs.offset, theirs.counts)
        self._add_special(np.array(list(other._special)), np.array(list(other._special.values())))

    def counts(self) -> tuple[np.ndarray, np.ndarray]:
        """``(keys, counts)`` of the bins hit, keys ascending (so values ascending, NaN last)."""
        pk, pc = self._pos.sparse()
        nk, nc = self._neg.sparse()
        k = np.concatenate([-nk[::-1], pk, np.array(list(self._special), np.int64)])
        c = np.concatenate([nc[::-1], pc, np.array(list(self._special.values()), np.int64)])
        order = np.argsort(k, kind="stable")
        return k[order], c[order]

    def order_statistic_keys(self, ranks) -> np.ndarray:
        """The key of the bin holding the order statistic of each 0-based rank."""
        k, c = self.counts()
        return k[np.searchsorted(np.cumsum(c), np.asarray(ranks, np.int64), side="right")]

    def percentiles(self, q) -> np.ndarray:
        """``np.percentile``'s linear interpolation between the order statistics at ranks
        ``floor(r)`` and ``ceil(r)``, ``r = q/100 (n - 1)``, each read as its bin's representative."""
        r = np.asarray(q, np.float64) / 100.0 * (self.n - 1)
        lo, hi = np.floor(r).astype(np.int64), np.ceil(r).astype(np.int64)
        a = representative(self.order_statistic_keys(lo), self.n_per_octave)
        b = representative(self.order_statistic_keys(hi), self.n_per_octave)
        with np.errstate(invalid="ignore"):
            return np.where(lo == hi, a, a + (b - a) * (r - lo))

    @property
    def n_nan(self) -> int:
        return int(self._special.get(_NAN, 0))

    def bound(self, rank: int, side: str) -> float:
        """The conservative end of the bin of the order statistic at 0-based ``rank``: never below
        it (``side='max'``), never above it (``'min'``)."""
        low, high = edges(self.order_statistic_keys([rank]), self.n_per_octave)
        return float(high[0] if side == "max" else low[0])

    def histogram(self) -> tuple[np.ndarray, np.ndarray]:
        """``(representative values, counts)`` of the finite bins, for a plot."""
        k, c = self.counts()
        finite = (k != _NAN) & (np.abs(k) < _inf_key(self.n_per_octave))
        return representative(k[finite], self.n_per_octave), c[finite]

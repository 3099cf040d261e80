"""Min/max envelopes: a series decimated for display without losing a peak.

Time is cut into buckets of ``bucket`` seconds from ``t0`` (bucket ``b`` holds the samples
with ``floor((t - t0) / bucket) == b``). Each bucket of two or more samples becomes two
points, at the times of its first and its last sample; per series, the first point carries
whichever of the bucket's minimum and maximum comes first and the second point the other.
A bucket of one sample is that sample.

So every plotted value is a value the series takes, every bucket's minimum and maximum is
plotted (no peak is lost at any zoom), a monotonic run inside a bucket is exact at both
ends, and an extreme is shown at most one bucket from where it happens: the display
tolerance is the time shift (< ``bucket``), the values are the series' own float64 values.

The envelope streams: :meth:`Envelope.add` takes the series chunk by chunk (times and
``(k, m)`` values) and returns the points of the buckets completed so far; the bucket still
open at the end of a chunk waits for the next (or :meth:`Envelope.finish`).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _fold(t, values, columns, pairs, roots, series, t0, bucket, state_bucket, state_first, state_last, lo, hi, lo_at,
          hi_at, count, row, root, out_t, out_v):
    """Fold a chunk into the open bucket; write the points of closed buckets; return how many.

    Each sample's row of series is ``values[:, columns]``, then with ``pairs`` ``(m, 3)``
    (element ij of a flattened matrix, and i, j) the couplings ``v_ij / (sqrt(v_ii) * sqrt(v_jj))``,
    the square roots of the diagonal elements ``roots`` taken once per sample, as
    :func:`inertia_study.analysis.elements.coupling` does (the same numbers), then the columns
    of every array of the tuple ``series``, one after the other: many series, one pass.
    """
    m = lo.shape[0]
    mc = columns.shape[0]
    mp = pairs.shape[0]
    points = 0
    for s in range(t.shape[0]):
        for j in range(mc):
            row[j] = values[s, columns[j]]
        if mp:
            for d in range(roots.shape[0]):
                root[d] = np.sqrt(values[s, roots[d]])
            for j in range(mp):
                row[mc + j] = values[s, pairs[j, 0]] / (root[pairs[j, 1]] * root[pairs[j, 2]])
        at = mc + mp
        for k in range(len(series)):
            block = series[k]
            for j in range(block.shape[1]):
                row[at + j] = block[s, j]
            at += block.shape[1]
        b = np.floor((t[s] - t0) / bucket)
        if count[0] > 0 and b != state_bucket[0]:
            points = _emit(state_first[0], state_last[0], lo, hi, lo_at, hi_at, count[0], out_t, out_v, points)
            count[0] = 0
        if count[0] == 0:
            state_bucket[0] = b
            state_first[0] = t[s]
            for j in range(m):
                lo[j] = row[j]
                hi[j] = row[j]
                lo_at[j] = 0
                hi_at[j] = 0
        else:
            _update(row, lo, hi, lo_at, hi_at, count[0])
        state_last[0] = t[s]
        count[0] += 1
    return points


@njit(cache=True, nogil=True, inline="always")
def _update(row, lo, hi, lo_at, hi_at, c):
    """The running extremes of the open bucket with one more sample ``row`` (its place ``c`` in the bucket).

    Written as selects, not branches, so that the loop over the series is vectorised: the
    same strict comparisons (a tie keeps the earlier sample).
    """
    for j in range(row.shape[0]):
        v = row[j]
        below = v < lo[j]
        above = v > hi[j]
        lo[j] = v if below else lo[j]
        lo_at[j] = c if below else lo_at[j]
        hi[j] = v if above else hi[j]
        hi_at[j] = c if above else hi_at[j]


@njit(cache=True, nogil=True)
def _emit(first, last, lo, hi, lo_at, hi_at, count, out_t, out_v, points):
    m = lo.shape[0]
    if count == 1:
        out_t[points] = first
        for j in range(m):
            out_v[points, j] = lo[j]
        return points + 1
    out_t[points] = first
    out_t[points + 1] = last
    for j in range(m):
        if lo_at[j] <= hi_at[j]:
            out_v[points, j] = lo[j]
            out_v[points + 1, j] = hi[j]
        else:
            out_v[points, j] = hi[j]
            out_v[points + 1, j] = lo[j]
    return points + 2


@njit(cache=True, nogil=True)
def abs_argmax(x: np.ndarray) -> np.ndarray:
    """Per column of ``x`` ``(k, n)``, the first row where ``|x|`` is largest ``(n,)`` (no temporaries)."""
    k, n = x.shape
    at = np.zeros(n, dtype=np.int64)
    for j in range(n):
        best = -1.0
        for s in range(k):
            v = abs(x[s, j])
            if v > best:
                best = v
                at[j] = s
    return at


class Envelope:
    """The streaming min/max envelope of ``m`` series sharing one time axis.

    Args:
        m: number of series.
        bucket: bucket width [s].
        t0: start of the first bucket [s] (the trajectory's first time).
        columns: the columns of the values that are series (default: the first ``m``; none
            when only ``pairs`` are given).
        pairs: ``(p, 3)`` indices ``(ij, i, j)``: series that are the couplings
            ``h_ij / (sqrt(h_ii) sqrt(h_jj))`` of the values as flattened symmetric matrices,
            column ``ij``, diagonal columns ``roots[i]`` and ``roots[j]``; after the ``columns``.
        roots: the diagonal columns of those matrices.
        series: the column count of each further array given to :meth:`add` (its ``series``),
            whose columns follow, in order: many blocks of series in one pass, on one time axis.

    """

    def __init__(self, m: int, bucket: float, t0: float, *, columns: np.ndarray | None = None,
                 pairs: np.ndarray | None = None, roots: np.ndarray | None = None, series: tuple[int, ...] = ()) -> None:
        self.m = m
        self._roots = np.zeros(0, dtype=np.int64) if roots is None else np.asarray(roots, dtype=np.int64)
        self._root = np.zeros(len(self._roots))
        self._pairs = np.zeros((0, 3), dtype=np.int64) if pairs is None else np.asarray(pairs, dtype=np.int64)
        if columns is None:
            columns = np.arange(0 if pairs is not None else m - sum(series))
        self._columns = np.asarray(columns, dtype=np.int64)
        self._series = tuple(series)
        if len(self._columns) + len(self._pairs) + sum(self._series) != m:
            raise ValueError(f"{m} series expected, the columns, pairs and series give "
                             f"{len(self._columns) + len(self._pairs) + sum(self._series)}")
        self._row = np.zeros(m)
        self.bucket = float(bucket)
        self.t0 = float(t0)
        self._bucket = np.zeros(1)
        self._first = np.zeros(1)
        self._last = np.zeros(1)
        self._lo = np.zeros(m)
        self._hi = np.zeros(m)
        self._lo_at = np.zeros(m, dtype=np.int64)
        self._hi_at = np.zeros(m, dtype=np.int64)
        self._count = np.zeros(1, dtype=np.int64)

    def add(self, t: np.ndarray, values: np.ndarray, series: tuple[np.ndarray, ...] = ()) -> tuple[np.ndarray, np.ndarray]:
        """Fold in samples at times ``t`` ``(k,)`` [s] with ``values`` ``(k, *)``; the points of closed buckets.

        ``series``: the further arrays ``(k, m_i)`` the envelope was built for (its ``series``).

        Returns:
            ``(times (p,), values (p, m))``, in time order.

        """
        k = len(t)
        if tuple(block.shape[1] for block in series) != self._series:
            raise ValueError(f"series of {self._series} columns expected, found {[block.shape for block in series]}")
        blocks = tuple(np.ascontiguousarray(block, dtype=np.float64) for block in series) or (np.zeros((k, 0)),)
        out_t = np.empty(k + 2)
        out_v = np.empty((k + 2, self.m))
        points = _fold(np.ascontiguousarray(t, dtype=np.float64), np.ascontiguousarray(values, dtype=np.float64),
                       self._columns, self._pairs, self._roots, blocks, self.t0, self.bucket, self._bucket, self._first,
                       self._last, self._lo, self._hi, self._lo_at, self._hi_at, self._count, self._row, self._root,
                       out_t, out_v)
        return out_t[:points], out_v[:points]

    def finish(self) -> tuple[np.ndarray, np.ndarray]:
        """The points of the bucket still open (none if it is empty)."""
        out_t = np.empty(2)
        out_v = np.empty((2, self.m))
        if self._count[0] == 0:
            return out_t[:0], out_v[:0]
        points = _emit(self._first[0], self._last[0], self._lo, self._hi, self._lo_at, self._hi_at,
                       self._count[0], out_t, out_v, 0)
        self._count[0] = 0
        return out_t[:points], out_v[:points]


def envelope(t: np.ndarray, values: np.ndarray, bucket: float) -> tuple[np.ndarray, np.ndarray]:
    """The whole envelope of ``values`` ``(T, m)`` at times ``t`` ``(T,)`` [s] in one call."""
    env = Envelope(values.shape[1], bucket, float(t[0]))
    head = env.add(t, values)
    tail = env.finish()
    return np.concatenate([head[0], tail[0]]), np.concatenate([head[1], tail[1]])

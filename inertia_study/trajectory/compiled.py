"""Compiled loops that build a trajectory: the derivative fit, the velocity check, value checks.

Each loop is the numpy route of :mod:`.trajectory` and :mod:`.recorded` written out per
sample, with the same floating-point operations in the same order (no fused multiply-adds,
no reassociation), so that it gives the same numbers bit for bit while reading each array
once and allocating no ``(T, window)`` or ``(T, n)`` temporaries. Sums that numpy computes
pairwise (``np.mean``) are summed with numpy's pairwise scheme (:func:`_pairwise`).
``tests/test_trajectory_compiled.py`` compares each with the numpy route on random
non-uniform times.

The loops release the GIL and are cached on disk by numba; the module imports numba, so the
callers import it only when they build a trajectory.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# every loop: cached on disk, the GIL released, and numpy's inf and nan for a division by zero (no ZeroDivisionError)


_SAMPLES = 8  # samples fitted side by side: each step loops over them (independent chains that overlap in the CPU)


@njit(cache=True, nogil=True, error_model="numpy")
def fit_stretch(t, y, lo, hi, a, b, half_width, degree, scale, scale2, d1, d2, second):  # pragma: no cover - compiled
    """Local least-squares polynomial derivatives of ``y[a:b]`` into ``d1[a:b]``, ``d2[a:b]``.

    The samples ``lo <= a <= b <= hi`` are of the stretch ``t[lo:hi]``, which has no gap
    (so two threads may fit two parts of one stretch). At each sample the polynomial of
    ``degree`` (at most the window's samples less one) is fitted to the ``min(2 half_width + 1, hi - lo)``
    nearest samples, the window sliding inwards at the stretch's ends, in the offsets
    ``(t_j - t_i) / scale``; the normal equations (a Hankel matrix of moments) are solved by
    Cholesky for the first and second coefficients. ``d1 = c_1 / scale`` and
    ``d2 = 2 c_2 / scale2`` (zero for a degree below 2). ``y`` and the outputs are
    ``(T, n)``; without ``second`` only ``d1`` is computed (``d2`` is left as it is).
    :data:`_SAMPLES` samples go through each step together (the last block repeats its
    last sample, not stored).
    """
    count = hi - lo
    width = min(2 * half_width + 1, count)
    degree = min(degree, width - 1)
    half = width // 2
    size = degree + 1
    rows = 2 if degree >= 2 and second else 1
    n = y.shape[1]
    B = _SAMPLES
    start = np.empty(B, np.int64)
    centre = np.empty(B)
    xs = np.empty((width, B))
    moments = np.empty((2 * degree + 1, B))
    power = np.empty(B)
    s = np.empty(B)
    chol = np.zeros((size, size, B))
    forward = np.empty((size, B))
    z = np.empty((rows, size, B))
    weights = np.empty((rows, width, B))
    acc = np.empty(B)
    end = b - lo
    for first in range(a - lo, end, B):
        for v in range(B):
            i = min(first + v, end - 1)
            start[v] = lo + min(max(i - half, 0), count - width)
            centre[v] = t[lo + i]
        for j in range(width):
            for v in range(B):
                xs[j, v] = (t[start[v] + j] - centre[v]) / scale
        for p in range(2 * degree + 1):
            for v in range(B):
                moments[p, v] = 0.0
        for j in range(width):
            for v in range(B):
                power[v] = 1.0
                moments[0, v] += power[v]
            for p in range(1, 2 * degree + 1):
                for v in range(B):
                    power[v] = power[v] * xs[j, v]
                    moments[p, v] += power[v]
        for e in range(size):
            for f in range(e + 1):
                for v in range(B):
                    s[v] = moments[e + f, v]
                for p in range(f):
                    for v in range(B):
                        s[v] = s[v] - chol[e, p, v] * chol[f, p, v]
                if e == f:
                    for v in range(B):
                        chol[e, f, v] = np.sqrt(s[v])
                else:
                    for v in range(B):
                        chol[e, f, v] = s[v] / chol[f, f, v]
        for r in range(rows):
            for e in range(size):
                unit = 1.0 if e == r + 1 else 0.0
                for v in range(B):
                    acc[v] = 0.0
                for p in range(e):
                    for v in range(B):
                        acc[v] = acc[v] + chol[e, p, v] * forward[p, v]
                for v in range(B):
                    forward[e, v] = (unit - acc[v]) / chol[e, e, v]
            for e in range(size - 1, -1, -1):
                for v in range(B):
                    acc[v] = 0.0
                for p in range(e + 1, size):
                    for v in range(B):
                        acc[v] = acc[v] + chol[p, e, v] * z[r, p, v]
                for v in range(B):
                    z[r, e, v] = (forward[e, v] - acc[v]) / chol[e, e, v]
            for j in range(width):
                for v in range(B):
                    weights[r, j, v] = z[r, degree, v]
                for e in range(degree - 1, -1, -1):
                    for v in range(B):
                        weights[r, j, v] = weights[r, j, v] * xs[j, v] + z[r, e, v]
        stored = min(B, end - first)
        for c in range(n):
            for r in range(rows):
                for v in range(B):
                    acc[v] = 0.0
                for j in range(width):
                    for v in range(B):
                        acc[v] = acc[v] + weights[r, j, v] * y[start[v] + j, c]
                for v in range(stored):
                    if r == 0:
                        d1[lo + first + v, c] = acc[v] / scale
                    else:
                        d2[lo + first + v, c] = 2.0 * acc[v] / scale2
            if second and rows == 1:
                for v in range(stored):
                    d2[lo + first + v, c] = 0.0


_BLOCK = 128  # numpy's pairwise summation: blocks of at most this many values summed with 8 accumulators
_LANES = 8
_SECOND_DIFFERENCE, _POSITION_CHANGE, _DRIFT_CHANGE = 0, 1, 2


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _terms(kind, k, t, q, qd, m, state, ring, out):  # pragma: no cover - compiled
    """Term ``k`` of a residual series for every joint into ``out`` ``(n,)``.

    ``kind``: the second difference ``q[k + 2] - 2 q[k + 1] + q[k]``; the change
    ``q[k + m] - q[k]``; the change of the drift ``d[k + m] - d[k]``, ``d = (q - q[0]) - integral
    qd dt`` (trapezoids, summed in order as ``np.cumsum`` does), computed as the terms are
    asked for in order: ``state`` holds the running integral and how many rows are done,
    ``ring`` the last rows of the drift (at least ``m + 1``, a power of two).
    """
    n = q.shape[1]
    if kind == _SECOND_DIFFERENCE:
        for i in range(n):
            out[i] = q[k + 2, i] - 2 * q[k + 1, i] + q[k, i]
    elif kind == _POSITION_CHANGE:
        for i in range(n):
            out[i] = q[k + m, i] - q[k, i]
    else:
        mask = ring.shape[0] - 1  # a power of two: rows wrap around by a mask, not a division
        while state[n] <= k + m:
            row = int(state[n])
            if row:
                for i in range(n):
                    state[i] = state[i] + 0.5 * (qd[row, i] + qd[row - 1, i]) * (t[row] - t[row - 1])
            for i in range(n):
                ring[row & mask, i] = (q[row, i] - q[0, i]) - state[i]
            state[n] += 1
        for i in range(n):
            out[i] = ring[(k + m) & mask, i] - ring[k & mask, i]


@njit(cache=True, nogil=True, error_model="numpy")
def _leaf(kind, lo, count, t, q, qd, m, state, ring, term, total):  # pragma: no cover - compiled
    """Per joint into ``total``: numpy's sum of at most :data:`_BLOCK` squared terms ``lo .. lo + count``.

    Fewer than 8 values one after the other; else 8 interleaved partial sums, added as a
    tree, then the rest one after the other.
    """
    n = q.shape[1]
    if count < _LANES:
        for i in range(n):
            total[i] = 0.0
        for k in range(count):
            _terms(kind, lo + k, t, q, qd, m, state, ring, term)
            for i in range(n):
                total[i] += term[i] * term[i]
        return
    r = np.empty((_LANES, n))
    for lane in range(_LANES):
        _terms(kind, lo + lane, t, q, qd, m, state, ring, term)
        for i in range(n):
            r[lane, i] = term[i] * term[i]
    k = _LANES
    while k < count - count % _LANES:
        for lane in range(_LANES):
            _terms(kind, lo + k + lane, t, q, qd, m, state, ring, term)
            for i in range(n):
                r[lane, i] += term[i] * term[i]
        k += _LANES
    for i in range(n):
        total[i] = ((r[0, i] + r[1, i]) + (r[2, i] + r[3, i])) + ((r[4, i] + r[5, i]) + (r[6, i] + r[7, i]))
    while k < count:
        _terms(kind, lo + k, t, q, qd, m, state, ring, term)
        for i in range(n):
            total[i] += term[i] * term[i]
        k += 1


@njit(cache=True, nogil=True, error_model="numpy")
def _pairwise(kind, count, t, q, qd, m, state, ring, term):  # pragma: no cover - compiled
    """Per joint, numpy's pairwise sum of the squared terms ``0 .. count`` (:func:`_terms`), taken in order.

    numpy sums a contiguous float64 array (``np.add.reduce``, so ``np.mean``) pairwise:
    up to :data:`_BLOCK` values as in :func:`_leaf`, more split in two halves (the first a
    multiple of 8) summed apart and added. The halving is walked with an explicit stack
    (numba's on-disk cache cannot hold a recursive function), the leaves from left to right.
    """
    n = q.shape[1]
    counts = np.empty(64, np.int64)  # the node at each depth: its number of terms
    second = np.zeros(64, np.bool_)  # whether its first half is summed (in sums[depth])
    sums = np.empty((64, n))
    depth, cursor = 0, 0
    counts[0] = count
    while True:
        c = counts[depth]
        if c > _BLOCK:  # descend into the first half
            half = c // 2
            half -= half % _LANES
            second[depth] = False
            depth += 1
            counts[depth] = half
            continue
        _leaf(kind, cursor, c, t, q, qd, m, state, ring, term, sums[depth])
        cursor += c
        while depth > 0:  # hand the finished node to its parent
            parent = depth - 1
            if not second[parent]:
                sums[parent, :] = sums[depth]
                second[parent] = True
                whole = counts[parent]
                half = whole // 2
                half -= half % _LANES
                counts[depth] = whole - half  # now the second half, at the same depth
                break
            for i in range(n):
                sums[parent, i] = sums[parent, i] + sums[depth, i]
            depth = parent
        if depth == 0 and (counts[0] <= _BLOCK or second[0] and cursor == count):
            return sums[0].copy()


@njit(cache=True, nogil=True, error_model="numpy")
def _mean_square(kind, count, t, q, qd, m):  # pragma: no cover - compiled
    """``np.mean(r * r)`` per joint of the residual series ``kind`` with ``count`` terms."""
    n = q.shape[1]
    state = np.zeros(n + 1)  # the running integral per joint, then the drift rows done
    size = 1
    while size < m + 1:
        size *= 2
    ring = np.empty((size, n))
    total = _pairwise(kind, count, t, q, qd, m, state, ring, np.empty(n))
    for i in range(n):
        total[i] = total[i] / count
    return total


@njit(cache=True, nogil=True, error_model="numpy")
def _second_differences(t, q, qd, baseline):  # pragma: no cover - compiled
    return _mean_square(_SECOND_DIFFERENCE, q.shape[0] - 2, t, q, qd, min(baseline, q.shape[0] - 1))


@njit(cache=True, nogil=True, error_model="numpy")
def _position_changes(t, q, qd, baseline):  # pragma: no cover - compiled
    m = min(baseline, q.shape[0] - 1)
    return _mean_square(_POSITION_CHANGE, q.shape[0] - m, t, q, qd, m)


@njit(cache=True, nogil=True, error_model="numpy")
def _drift_changes(t, q, qd, baseline):  # pragma: no cover - compiled
    m = min(baseline, q.shape[0] - 1)
    return _mean_square(_DRIFT_CHANGE, q.shape[0] - m, t, q, qd, m)


# ``np.mean(r * r)`` per joint of the residual series of :func:`velocity_spread`, one loop each
# (a kind known when compiled: its branch is not taken per sample)
RESIDUALS = (_second_differences, _position_changes, _drift_changes)


def velocity_spread(t, q, qd, baseline, tolerance, *, run=None) -> np.ndarray:
    """Per joint, the residual of integrated velocities over what is allowed ``(n,)``.

    :func:`inertia_study.trajectory.recorded.velocity_consistency` (its docstring has the
    formula), every joint at once, row after row, with no ``(T,)`` temporary. The three
    mean squares are independent passes: ``run(function, kinds)`` (a list of results, in
    order) may take them on threads (the loops release the GIL).
    """
    kinds = list(RESIDUALS if len(t) > 2 else RESIDUALS[1:])
    squares = (run or (lambda f, parts: [f(p) for p in parts]))(lambda loop: loop(t, q, qd, baseline), kinds)
    sigma = np.sqrt(squares[0]) / np.sqrt(6.0) if len(t) > 2 else np.zeros(q.shape[1])
    moved, drift = np.sqrt(squares[-2]), np.sqrt(squares[-1])
    return drift / (tolerance * moved + 3.0 * np.sqrt(2.0) * sigma + 1e-12)


_RUN = 4096  # values checked as a block without a branch per value, then searched if one is bad


@njit(cache=True, nogil=True, error_model="numpy")
def first_beyond(values, limit):  # pragma: no cover - compiled
    """The first index of ``values`` (1-D) where ``not |value| <= limit`` (NaN too), else -1."""
    count = values.shape[0]
    for lo in range(0, count, _RUN):
        hi = min(count, lo + _RUN)
        good = 0
        for k in range(lo, hi):
            good += abs(values[k]) <= limit  # a count: a reduction the compiler vectorises
        if good != hi - lo:
            for k in range(lo, hi):
                if not abs(values[k]) <= limit:
                    return k
    return -1


@njit(cache=True, nogil=True, error_model="numpy")
def time_faults(t, least):  # pragma: no cover - compiled
    """``(first non-finite sample, first sample not after the one before, first step below least)``, -1 when none."""
    bad = steps = small = -1
    for k in range(t.shape[0]):
        if bad < 0 and not np.isfinite(t[k]):
            bad = k
        if k and steps < 0 and t[k] - t[k - 1] <= 0:
            steps = k
        if k and small < 0 and t[k] - t[k - 1] < least:
            small = k
    return bad, steps, small


@njit(cache=True, nogil=True, error_model="numpy")
def seconds_since_first(t_ns):  # pragma: no cover - compiled
    """``(t_ns - t_ns[0]) * 1e-9`` [s] from integer nanoseconds, in one pass."""
    out = np.empty(t_ns.shape[0])
    first = t_ns[0]
    for k in range(t_ns.shape[0]):
        out[k] = np.float64(t_ns[k] - first) * 1e-9
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def step_counts(t_ns):  # pragma: no cover - compiled
    """``(steps < 0, steps == 0)`` counted over ``np.diff(t_ns)``."""
    backwards = repeats = 0
    for k in range(1, t_ns.shape[0]):
        if t_ns[k] < t_ns[k - 1]:
            backwards += 1
        elif t_ns[k] == t_ns[k - 1]:
            repeats += 1
    return backwards, repeats


@njit(cache=True, nogil=True, error_model="numpy")
def copy_columns(source, columns, out, row):  # pragma: no cover - compiled
    """``out[row + k, i] = source[k, columns[i]]`` for every ``k`` and every ``i`` with ``columns[i] >= 0``."""
    for k in range(source.shape[0]):
        for i in range(columns.shape[0]):
            if columns[i] >= 0:
                out[row + k, i] = source[k, columns[i]]

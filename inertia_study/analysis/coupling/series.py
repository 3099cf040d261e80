"""Time series of a few elements of H for plots, reduced to a bounded number of points.

A long trajectory is cut into at most ``points`` buckets of consecutive samples; each bucket
keeps the minimum and maximum of every recorded element, so a plot of the envelope shows
every peak however long the trajectory (with one sample per bucket it is the series itself).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass(frozen=True)
class Envelope:
    """Per-bucket range of some elements of H (link side) over time.

    Attributes:
        elements: the ``(i, j)`` pairs recorded (0-based).
        t: bucket mid times ``(B,)`` [s].
        low, high: per bucket minimum and maximum, ``(B, len(elements))``.
        bucket: samples per bucket.

    """

    elements: tuple[tuple[int, int], ...]
    t: np.ndarray
    low: np.ndarray
    high: np.ndarray
    bucket: int


@njit(cache=True, nogil=True)
def _add_envelope(H, start, bucket, rows, cols, low, high):  # pragma: no cover - compiled
    """Fold ``H[t, rows[e], cols[e]]`` of a chunk (samples from ``start``) into ``low`` and ``high`` ``(B, m)`` of its buckets.

    ``np.minimum``'s and ``np.maximum``'s rule: a NaN, once met, stays.
    """
    for t in range(H.shape[0]):
        b = (start + t) // bucket
        for e in range(rows.shape[0]):
            v = H[t, rows[e], cols[e]]
            lo, hi = low[b, e], high[b, e]
            low[b, e] = v if (v < lo or v != v) else lo
            high[b, e] = v if (v > hi or v != v) else hi


class EnvelopeRecorder:
    """Sink ``add(samples, H)`` recording the envelope of ``elements`` over ``t`` ``(T,)``."""

    def __init__(self, elements: Sequence[tuple[int, int]], t: np.ndarray, *, points: int = 2000) -> None:
        self.elements = tuple((int(i), int(j)) for i, j in elements)
        self.t = t
        self.bucket = max(1, -(-len(t) // max(points, 1)))
        buckets = -(-len(t) // self.bucket)
        self.low = np.full((buckets, len(self.elements)), np.inf)
        self.high = np.full((buckets, len(self.elements)), -np.inf)
        self.rows = np.array([e[0] for e in self.elements], dtype=np.int64)
        self.cols = np.array([e[1] for e in self.elements], dtype=np.int64)

    def add(self, samples: slice, H: np.ndarray) -> None:
        """Fold one chunk ``H`` ``(k, n, n)`` into the buckets it touches.

        One compiled pass (:func:`_add_envelope`): the extremes that ``np.minimum.reduceat``
        and ``np.maximum.reduceat`` of the chunk's values per bucket gave (NaN kept), in
        0.6 of their time (10 elements of RL15's H), with no ``(k, m)`` gather.
        """
        if len(H):
            _add_envelope(np.ascontiguousarray(H, dtype=np.float64), samples.start, self.bucket, self.rows, self.cols,
                          self.low, self.high)

    def merge(self, other: EnvelopeRecorder) -> None:
        """Fold in ``other``, a recorder of the same elements and times fed other samples."""
        np.minimum(self.low, other.low, out=self.low)
        np.maximum(self.high, other.high, out=self.high)

    def __getstate__(self) -> dict:
        return {**self.__dict__, "t": None}  # shipped between processes without the time axis

    def result(self) -> Envelope:
        """The envelope; bucket times are the mean of their sample times."""
        ids = np.arange(len(self.t)) // self.bucket
        counts = np.bincount(ids)
        t = np.bincount(ids, weights=self.t) / counts
        return Envelope(self.elements, t, self.low.copy(), self.high.copy(), self.bucket)

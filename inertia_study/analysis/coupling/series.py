"""Time series of a few elements of H for plots, reduced to a bounded number of points.

A long trajectory is cut into at most ``points`` buckets of consecutive samples; each bucket
keeps the minimum and maximum of every recorded element, so a plot of the envelope shows
every peak however long the trajectory (with one sample per bucket it is the series itself).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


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
        """Fold one chunk ``H`` ``(k, n, n)`` into the buckets it touches."""
        values = H[:, self.rows, self.cols]  # (k, m)
        ids = np.arange(samples.start, samples.start + len(H)) // self.bucket
        starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
        touched = ids[starts]
        self.low[touched] = np.minimum(self.low[touched], np.minimum.reduceat(values, starts, axis=0))
        self.high[touched] = np.maximum(self.high[touched], np.maximum.reduceat(values, starts, axis=0))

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

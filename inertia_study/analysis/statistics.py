"""The RL15 study: statistics of every inertia-matrix element along a trajectory.

Statistics accumulate chunk by chunk in the link frame; because every frame is a constant
elementwise scaling of H (:meth:`inertia_study.model.drives.Drives.scale`), they map exactly onto
the ``paper`` and ``motor`` frames afterwards.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from inertia_study.dynamics.backends import DEFAULT_METHOD
from inertia_study.dynamics.inertia import CHUNK_SIZE, iter_inertia
from inertia_study.model.drives import Drives
from inertia_study.model.robot import Robot
from inertia_study.stages import stage
from inertia_study.trajectory.trajectory import Trajectory

ChunkSink = Callable[[slice, np.ndarray], None]


@dataclass(frozen=True)
class ElementStats:
    """Statistics over time of every element, each an ``(n, n)`` array in one frame.

    Attributes:
        frame: the frame the values are in.
        samples: number of samples T.
        max_abs: ``max_t |h_ij(t)|``.
        min, max, mean, std: over time.
        argmax_abs: sample index where ``|h_ij|`` peaks.

    """

    frame: str
    samples: int
    max_abs: np.ndarray
    min: np.ndarray
    max: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    argmax_abs: np.ndarray

    def diagonal(self) -> dict[str, np.ndarray]:
        """Per axis: ``min``, ``max`` and ``ratio = max / min`` of the diagonal element."""
        lo, hi = np.diag(self.min).copy(), np.diag(self.max).copy()
        return {"min": lo, "max": hi, "ratio": hi / lo}

    def referred(self, drives: Drives, frame: str) -> ElementStats:
        """These link-frame statistics in another ``frame`` (exact: a constant scaling)."""
        scale = drives.scale(frame)
        lo, hi = self.min * scale, self.max * scale
        return ElementStats(
            frame=frame,
            samples=self.samples,
            max_abs=self.max_abs * np.abs(scale),
            min=np.minimum(lo, hi),
            max=np.maximum(lo, hi),
            mean=self.mean * scale,
            std=self.std * np.abs(scale),
            argmax_abs=self.argmax_abs,
        )


def update_extreme(best: np.ndarray, where: np.ndarray, values: np.ndarray, start: int, *, lowest: bool = False) -> None:
    """Fold a chunk into a running maximum over time (minimum with ``lowest``) and its sample index.

    The one running argmax of the package. Only values strictly beyond ``best`` replace it,
    so the first sample of a tie is kept.

    Args:
        best: the extreme so far, ``shape``; updated in place.
        where: the sample index of each extreme, ``shape``; updated in place.
        values: the chunk ``(k, *shape)``, samples ``start`` to ``start + k - 1``.
        start: the index of the chunk's first sample.
        lowest: track the minimum instead.

    """
    k = values.argmin(axis=0) if lowest else values.argmax(axis=0)
    extreme = np.take_along_axis(values, k[None], axis=0)[0]
    better = extreme < best if lowest else extreme > best
    best[better] = extreme[better]
    where[better] = k[better] + start


@njit(cache=True, nogil=True)
def _accumulate(H, start, shift, lo, hi, peak, peak_at, total, squares, symmetric):
    """Fold a chunk ``(k, n, n)`` into the running min, max, max |h| (first index of a tie) and shifted sums.

    With ``symmetric`` (every matrix equal to its transpose, bit for bit) only the upper
    triangle is folded and then copied to the lower one: the same numbers, 21 elements of 36
    for six axes.
    """
    k, n, m = H.shape
    for t in range(k):
        for i in range(n):
            for j in range(i if symmetric else 0, m):
                v = H[t, i, j]
                if v < lo[i, j]:
                    lo[i, j] = v
                if v > hi[i, j]:
                    hi[i, j] = v
                a = abs(v)
                if a > peak[i, j]:
                    peak[i, j] = a
                    peak_at[i, j] = start + t
                d = v - shift[i, j]
                total[i, j] += d
                squares[i, j] += d * d
    if symmetric:
        for i in range(n):
            for j in range(i):
                lo[i, j] = lo[j, i]
                hi[i, j] = hi[j, i]
                peak[i, j] = peak[j, i]
                peak_at[i, j] = peak_at[j, i]
                total[i, j] = total[j, i]
                squares[i, j] = squares[j, i]


class ElementAccumulator:
    """Running statistics of every element of a matrix series, fed chunk by chunk.

    Keeps min, max, max |h| (with its sample) and shifted sums for mean and std of each
    element, so memory is ``(n, n)`` whatever the series length; any ``(k, n, n)`` series
    streams in (H, couplings, torque contributions).
    """

    def __init__(self, n: int, *, symmetric: bool = False) -> None:
        self.count = 0
        self.symmetric = symmetric  # every matrix added equals its transpose bit for bit: fold the upper triangle
        self.min = np.full((n, n), np.inf)
        self.max = np.full((n, n), -np.inf)
        self.max_abs = np.full((n, n), -1.0)
        self.argmax_abs = np.zeros((n, n), dtype=np.int64)
        self.shift: np.ndarray | None = None
        self.sum = np.zeros((n, n))
        self.sumsq = np.zeros((n, n))

    def add(self, samples: slice, H: np.ndarray) -> None:
        """Accumulate one chunk ``H`` ``(k, n, n)``, the samples ``samples`` of the series.

        One compiled pass over the chunk (:func:`_accumulate`): the same extremes, first
        index of a tie and sums (in sample order) as numpy's reductions, at a tenth of the time.
        """
        if self.shift is None:
            self.shift = H[0].copy()  # shifting by a typical value keeps sumsq accurate
        _accumulate(np.ascontiguousarray(H, dtype=np.float64), samples.start, self.shift, self.min, self.max,
                    self.max_abs, self.argmax_abs, self.sum, self.sumsq, self.symmetric)
        self.count += len(H)

    def merge(self, other: ElementAccumulator) -> None:
        """Fold in ``other``, the accumulator of the samples that follow these (another range).

        Exact for min, max and max |h| (a tie keeps the earlier sample, as :meth:`add` does);
        the shifted sums are moved to this accumulator's shift, so mean and std agree with a
        single pass up to rounding.
        """
        if other.shift is None:
            return
        if self.shift is None:
            for name in ("min", "max", "max_abs", "argmax_abs", "shift", "sum", "sumsq"):
                setattr(self, name, np.copy(getattr(other, name)))
            self.count = other.count
            return
        np.minimum(self.min, other.min, out=self.min)
        np.maximum(self.max, other.max, out=self.max)
        better = other.max_abs > self.max_abs
        self.max_abs[better] = other.max_abs[better]
        self.argmax_abs[better] = other.argmax_abs[better]
        delta = other.shift - self.shift  # other's d = H - other.shift = (H - self.shift) - delta
        self.sum += other.sum + other.count * delta
        self.sumsq += other.sumsq + 2 * delta * other.sum + other.count * delta**2
        self.count += other.count

    def result(self) -> ElementStats:
        """The statistics of every sample added so far (labelled frame ``link``)."""
        assert self.shift is not None, "no samples added"
        mean_d = self.sum / self.count
        var = np.maximum(self.sumsq / self.count - mean_d**2, 0.0)
        return ElementStats(
            frame="link",
            samples=self.count,
            max_abs=self.max_abs,
            min=self.min,
            max=self.max,
            mean=mean_d + self.shift,
            std=np.sqrt(var),
            argmax_abs=self.argmax_abs,
        )


def inertia_chunks(robot: Robot, trajectory: Trajectory, sinks: Sequence[ChunkSink], *, method: str = DEFAULT_METHOD,
                   chunk_size: int = CHUNK_SIZE, samples: slice | None = None) -> Iterator[tuple[slice, np.ndarray]]:
    """``(samples, H)`` chunk by chunk over ``samples`` (default: all) of ``trajectory``, indices into the whole.

    H comes from the first sink that computes it together with its own work
    (``sink.inertia_chunks(samples, method=..., chunk_size=...)`` returning an iterator, as
    :class:`~inertia_study.analysis.torques.TorqueSink` does: H and the torques in one compiled
    pass), else from :func:`~inertia_study.dynamics.inertia.iter_inertia`. The same numbers either way.
    """
    samples = samples or slice(0, trajectory.samples)
    for sink in sinks:
        offer = getattr(sink, "inertia_chunks", None)
        chunks = offer(samples, method=method, chunk_size=chunk_size) if offer is not None else None
        if chunks is not None:
            yield from chunks
            return
    start = samples.start or 0
    for chunk, H in iter_inertia(robot, trajectory.q[samples], method=method, chunk_size=chunk_size):
        yield slice(chunk.start + start, chunk.stop + start), H


def study_inertia(
    robot: Robot,
    trajectory: Trajectory,
    *,
    method: str = DEFAULT_METHOD,
    chunk_size: int = CHUNK_SIZE,
    sinks: Sequence[ChunkSink] = (),
) -> ElementStats:
    """Link-frame statistics of H (rotors included) along ``trajectory``.

    Each sink is called with ``(samples, H)`` for every chunk, in order, so writers can
    stream the matrices to files while memory stays at one chunk.
    """
    # the batched CRBA writes H_ij and H_ji from one number (a floating base's A11 is summed apart)
    accumulator = ElementAccumulator(robot.n, symmetric=method == DEFAULT_METHOD and not robot.base_dofs)
    for samples, H in inertia_chunks(robot, trajectory, sinks, method=method, chunk_size=chunk_size):
        with stage("statistics"):
            accumulator.add(samples, H)
        for sink in sinks:
            sink(samples, H)
    return accumulator.result()

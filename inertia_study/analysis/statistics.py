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
def _accumulate(H, start, shift, lo, hi, peak, peak_at, total, squares):
    """Fold a chunk of flattened matrices ``(k, n * m)`` into the running min, max, max |h| (first index of a tie) and shifted sums.

    The state arrays are the flattened ``(n * m,)`` views of the accumulator's; selects, not
    branches, so the loop over the elements vectorises (five times the speed of a branching
    loop over ``(i, j)`` here), each element's numbers as before.
    """
    k, m = H.shape
    for t in range(k):
        at = start + t
        for j in range(m):
            v = H[t, j]
            lo[j] = v if v < lo[j] else lo[j]
            hi[j] = v if v > hi[j] else hi[j]
            a = abs(v)
            better = a > peak[j]
            peak[j] = a if better else peak[j]
            peak_at[j] = at if better else peak_at[j]
            d = v - shift[j]
            total[j] += d
            squares[j] += d * d


class ElementAccumulator:
    """Running statistics of every element of a matrix series, fed chunk by chunk.

    Keeps min, max, max |h| (with its sample) and shifted sums for mean and std of each
    element, so memory is ``(n, n)`` whatever the series length; any ``(k, n, n)`` series
    streams in (H, couplings, torque contributions).
    """

    def __init__(self, n: int) -> None:
        self.count = 0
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
        for name in ("min", "max", "max_abs", "argmax_abs", "shift", "sum", "sumsq"):  # flattened as views
            if not getattr(self, name).flags.c_contiguous:
                setattr(self, name, np.ascontiguousarray(getattr(self, name)))
        assert self.shift is not None
        flat = np.ascontiguousarray(H, dtype=np.float64).reshape(len(H), -1)
        _accumulate(flat, samples.start, self.shift.reshape(-1), self.min.reshape(-1), self.max.reshape(-1),
                    self.max_abs.reshape(-1), self.argmax_abs.reshape(-1), self.sum.reshape(-1), self.sumsq.reshape(-1))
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
    accumulator = ElementAccumulator(robot.n)
    for samples, H in inertia_chunks(robot, trajectory, sinks, method=method, chunk_size=chunk_size):
        with stage("statistics"):
            accumulator.add(samples, H)
        for sink in sinks:
            sink(samples, H)
    return accumulator.result()

"""Torque statistics along a trajectory: peak and RMS per axis, link and motor side, per part.

Streams :class:`~inertia_study.dynamics.torque.TorqueChunk` chunk by chunk, so memory is one
chunk whatever the trajectory length. ``peak`` is ``max_t |x_i(t)|`` (with the sample where
it is reached), ``rms`` is ``sqrt(mean_t x_i(t)^2)``. Motor power is ``tau_m w_m`` [W], the
mechanical power at the motor shaft (positive while the motor drives).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from inertia_study.analysis.statistics import update_extreme
from inertia_study.dynamics.backends import DEFAULT_METHOD
from inertia_study.dynamics.inertia import CHUNK_SIZE, iter_inertia
from inertia_study.dynamics.torque import PART_MEANING, PARTS, Loads, TorqueChunk, TorqueModel
from inertia_study.model.drives import RPM
from inertia_study.model.robot import Robot
from inertia_study.stages import stage
from inertia_study.trajectory.trajectory import Trajectory

ChunkConsumer = Callable[[slice, TorqueChunk], None]


@dataclass(frozen=True)
class SeriesStats:
    """Per axis, over time, of one ``(T, n)`` series.

    Attributes:
        peak: ``max_t |x_i|`` ``(n,)``.
        argmax: the sample where the peak is reached ``(n,)``.
        rms: ``sqrt(mean_t x_i^2)`` ``(n,)``.

    """

    peak: np.ndarray
    argmax: np.ndarray
    rms: np.ndarray


class SeriesAccumulator:
    """Running peak of ``|x|`` (with its sample) and sum of squares per axis."""

    def __init__(self, n: int) -> None:
        self.count = 0
        self.peak = np.full(n, -1.0)
        self.argmax = np.zeros(n, dtype=np.int64)
        self.sumsq = np.zeros(n)

    def add(self, samples: slice, x: np.ndarray) -> None:
        """Fold in the chunk ``x`` ``(k, n)``, samples ``samples`` of the series.

        Compiled (:func:`_add_series`): the first sample of the largest ``|x_i|`` as
        :func:`~inertia_study.analysis.statistics.update_extreme` keeps it, and the chunk's
        squares summed in sample order as ``einsum("ki,ki->i")`` sums them.
        """
        if len(x) and x.ndim == 2 and x.shape[1] > 1:
            _add_series(np.ascontiguousarray(x, dtype=np.float64), samples.start, self.peak, self.argmax, self.sumsq)
        else:  # a single axis: einsum's vector kernel sums in another order
            update_extreme(self.peak, self.argmax, np.abs(x), samples.start)
            self.sumsq += np.einsum("ki,ki->i", x, x)
        self.count += len(x)

    def merge(self, other: SeriesAccumulator) -> None:
        """Fold in ``other``, the accumulator of the samples that follow these (another range).

        Exact for the peak and its sample (a tie keeps the earlier one, as :meth:`add` does);
        the RMS agrees with a single pass up to the rounding of the sum of squares.
        """
        better = other.peak > self.peak
        self.peak = np.where(better, other.peak, self.peak)
        self.argmax = np.where(better, other.argmax, self.argmax)
        self.sumsq = self.sumsq + other.sumsq
        self.count += other.count

    def result(self) -> SeriesStats:
        """The statistics of every sample added so far."""
        return SeriesStats(peak=self.peak.copy(), argmax=self.argmax.copy(), rms=np.sqrt(self.sumsq / self.count))


@njit(cache=True, nogil=True)
def _add_series(x, start, peak, argmax, sumsq):  # pragma: no cover - compiled
    """:meth:`SeriesAccumulator.add` on a chunk ``x`` ``(k, n)`` (selects, not branches: the loop over axes vectorises)."""
    k, n = x.shape
    squares = np.zeros(n)
    for t in range(k):
        at = start + t
        for i in range(n):
            v = x[t, i]
            squares[i] += v * v
            a = abs(v)
            better = a > peak[i]
            peak[i] = a if better else peak[i]
            argmax[i] = at if better else argmax[i]
    for i in range(n):
        sumsq[i] += squares[i]


@njit(cache=True, nogil=True)
def _add_many(xs, start, peaks, argmaxes, sumsqs):  # pragma: no cover - compiled
    """:func:`_add_series` for every chunk of the tuple ``xs`` (each ``(k, n)``) in one pass over the samples.

    The same operations in the same order per series (so the same numbers); the series side
    by side give the loop independent sums to overlap instead of one chain per axis.
    """
    m = len(xs)
    k, n = xs[0].shape
    squares = np.zeros((m, n))
    for t in range(k):
        at = start + t
        for b in range(m):
            x = xs[b]
            peak = peaks[b]
            argmax = argmaxes[b]
            for i in range(n):
                v = x[t, i]
                squares[b, i] += v * v
                a = abs(v)
                better = a > peak[i]
                peak[i] = a if better else peak[i]
                argmax[i] = at if better else argmax[i]
    for b in range(m):
        sumsq = sumsqs[b]
        for i in range(n):
            sumsq[i] += squares[b, i]


@dataclass(frozen=True)
class TorqueStats:
    """Torques along a trajectory, per axis.

    Attributes:
        samples: number of samples T.
        link: the total link-side torque [N m or N].
        motor: the motor torque [N m] (gearbox efficiency applied).
        parts: each part of :data:`~inertia_study.dynamics.torque.PARTS`, link side.
        motor_speed: the motor speed [rad/s].
        power: the motor's mechanical power ``tau_m w_m`` [W].
        gravity: ``(3,)`` the gravity used [m/s^2].
        wrench: ``(6,)`` the tool's wrench on its environment [N, N m], world axes, or None.
        wrench_frame: the frame at whose origin it acts, or None.
        coulomb_speed: ``v_eps`` of the Coulomb friction's smooth sign.

    """

    samples: int
    link: SeriesStats
    motor: SeriesStats
    parts: dict[str, SeriesStats]
    motor_speed: SeriesStats
    power: SeriesStats
    gravity: np.ndarray
    wrench: np.ndarray | None
    wrench_frame: str | None
    coulomb_speed: float

    def share_of_required(self, torque_max: np.ndarray, torque_rms: np.ndarray) -> dict[str, np.ndarray]:
        """Coupling torques ``(n, n)`` [N m, link side] relative to the total torque of their row axis.

        ``max``: ``max_t |c_ij| / max_t |tau_i|``; ``rms``: ``RMS(c_ij) / RMS(tau_i)`` (0 where
        axis i needs no torque at all).
        """
        with np.errstate(divide="ignore", invalid="ignore"):
            peak = np.where(self.link.peak[:, None] > 0, torque_max / self.link.peak[:, None], 0.0)
            rms = np.where(self.link.rms[:, None] > 0, torque_rms / self.link.rms[:, None], 0.0)
        return {"max": peak, "rms": rms}


class TorqueAccumulator:
    """Streams :class:`TorqueChunk` into :class:`TorqueStats`."""

    def __init__(self, model: TorqueModel) -> None:
        n = model.robot.n
        self.model = model
        self.link = SeriesAccumulator(n)
        self.motor = SeriesAccumulator(n)
        self.parts = {name: SeriesAccumulator(n) for name in PARTS}
        self.speed = SeriesAccumulator(n)
        self.power = SeriesAccumulator(n)

    def add(self, samples: slice, chunk: TorqueChunk) -> None:
        """Fold in one chunk: every series in one compiled pass (:func:`_add_many`) when it has two axes or more."""
        power = chunk.motor * chunk.motor_speed if chunk.power is None else chunk.power
        pairs = [(self.link, chunk.link), (self.motor, chunk.motor),
                 *((self.parts[name], chunk.parts[name]) for name in PARTS),
                 (self.speed, chunk.motor_speed), (self.power, power)]
        k = len(chunk.link)
        if k == 0 or chunk.link.ndim != 2 or chunk.link.shape[1] < 2:
            for accumulator, x in pairs:
                accumulator.add(samples, x)
            return
        xs = tuple(np.ascontiguousarray(x, dtype=np.float64) for _, x in pairs)
        _add_many(xs, samples.start, tuple(a.peak for a, _ in pairs), tuple(a.argmax for a, _ in pairs),
                  tuple(a.sumsq for a, _ in pairs))
        for accumulator, _ in pairs:
            accumulator.count += k

    def series(self) -> dict[str, SeriesAccumulator]:
        """Every series' accumulator by name: small, and without the model, so they travel between processes."""
        return {"link": self.link, "motor": self.motor, "speed": self.speed, "power": self.power,
                **{f"part:{name}": acc for name, acc in self.parts.items()}}

    def merge(self, series: dict[str, SeriesAccumulator]) -> None:
        """Fold in the :meth:`series` of the samples that follow these (another range, same loads)."""
        for name, acc in self.series().items():
            acc.merge(series[name])

    def result(self) -> TorqueStats:
        """The statistics so far."""
        model = self.model
        return TorqueStats(
            samples=self.link.count,
            link=self.link.result(),
            motor=self.motor.result(),
            parts={name: acc.result() for name, acc in self.parts.items()},
            motor_speed=self.speed.result(),
            power=self.power.result(),
            gravity=model.gravity.copy(),
            wrench=None if model.loads.wrench is None else model.loads.wrench.copy(),
            wrench_frame=model.wrench_frame,
            coulomb_speed=model.loads.coulomb_speed,
        )


class TorqueSink:
    """A sink of :func:`~inertia_study.analysis.statistics.study_inertia`: torques from each chunk of H.

    ``sink(samples, H)`` computes the chunk's torques (H is computed once for both), folds
    them into the statistics and hands them to ``consumers`` (writers of torque series).
    """

    def __init__(self, robot: Robot, trajectory: Trajectory, loads: Loads | None = None,
                 consumers: Sequence[ChunkConsumer] = ()) -> None:
        self.model = TorqueModel(robot, loads)
        self.trajectory = trajectory
        self.accumulator = TorqueAccumulator(self.model)
        self.consumers = tuple(consumers)
        self._ready: tuple[int, TorqueChunk] | None = None  # the chunk computed with its H
        self._into: Callable[[slice], tuple[np.ndarray, TorqueChunk]] | None = None

    def subscribe(self, consumer: ChunkConsumer) -> None:
        """Also hand each chunk's torques to ``consumer`` (``consumer(samples, chunk)``; the arrays are reused)."""
        self.consumers = (*self.consumers, consumer)

    def write_into(self, buffers: Callable[[slice], tuple[np.ndarray, TorqueChunk]]) -> None:
        """Compute each chunk's H and torques into ``buffers(samples)``'s arrays, on the one-pass route.

        ``buffers(samples)`` gives ``(H, torques)`` arrays of at least the chunk's rows (a
        writer's, which then need no copy), and may wait until one is free.
        """
        self._into = buffers

    def inertia_chunks(self, samples: slice, *, method: str, chunk_size: int) -> Iterator[tuple[slice, np.ndarray]] | None:
        """``(samples, H)`` of the range ``samples`` with this sink's torques computed in the same pass, or None.

        With the default method (``crba-batched``) H and the RNEA torques come from one compiled
        kernel (:meth:`~inertia_study.dynamics.torque.TorqueModel.compute_with_inertia`: the same
        numbers as ``iter_inertia`` and :meth:`__call__`, sooner); the sink, called next with
        each chunk, then finishes that chunk's torques instead of computing them again.
        :func:`~inertia_study.analysis.statistics.inertia_chunks` takes this source when a sink offers one.
        """
        if method != DEFAULT_METHOD:
            return None
        return self._fused(samples, chunk_size)

    def _fused(self, samples: slice, chunk_size: int) -> Iterator[tuple[slice, np.ndarray]]:
        n = self.model.robot.n
        start, stop = samples.start or 0, samples.stop
        into = self._into
        buffer = np.empty((min(chunk_size, max(stop - start, 1)), n, n)) if into is None else None
        for a in range(start, stop, chunk_size):
            chunk_samples = slice(a, min(a + chunk_size, stop))
            k = chunk_samples.stop - a
            out = None
            if into is not None:
                matrices, out = into(chunk_samples)
                H = matrices[:k]
            else:
                assert buffer is not None
                H = buffer[:k]
            self._ready = (a, self.model.compute_with_inertia(chunk_samples, H, self.trajectory, out=out))
            yield chunk_samples, H
        self._ready = None

    def __call__(self, samples: slice, H: np.ndarray) -> None:
        """Take the chunk of H ``(k, n, n)`` of ``samples``."""
        with stage("torques"):
            ready = self._ready
            if ready is not None and ready[0] == samples.start:  # computed with H (inertia_chunks)
                chunk = ready[1]
            else:
                chunk = self.model.compute(samples, H, self.trajectory)
            self.accumulator.add(samples, chunk)
        for consumer in self.consumers:
            consumer(samples, chunk)

    def result(self) -> TorqueStats:
        """The torque statistics of the chunks seen."""
        return self.accumulator.result()


def study_torques(robot: Robot, trajectory: Trajectory, *, loads: Loads | None = None, method: str = DEFAULT_METHOD,
                  chunk_size: int = CHUNK_SIZE) -> TorqueStats:
    """Torque statistics along ``trajectory``; H computed with them in one pass where the method allows.

    See :class:`TorqueSink` to share H with other sinks.
    """
    sink = TorqueSink(robot, trajectory, loads)
    chunks = sink.inertia_chunks(slice(0, trajectory.samples), method=method, chunk_size=chunk_size)
    for samples, H in chunks or iter_inertia(robot, trajectory.q, method=method, chunk_size=chunk_size):
        sink(samples, H)
    return sink.result()


def plain(values) -> list | float | None:
    """Plain floats (nested lists for arrays), ``None`` for NaN and infinities (JSON-ready)."""
    array = np.asarray(values, dtype=float)
    if array.ndim == 0:
        x = float(array)
        return x if np.isfinite(x) else None
    return [plain(v) for v in array]


def torque_summary(stats: TorqueStats) -> dict:
    """The ``torque`` object of ``analyze --json`` and the report (docs/torques.md lists the keys).

    Per axis, N m (N for a prismatic axis): ``link`` and ``motor`` {``peak``, ``rms``,
    ``argmax``}, ``parts`` (link side) by name, ``motor_speed`` {``peak_rpm``, ``rms_rpm``},
    ``power`` {``peak``, ``rms``} [W], and the loads used.
    """
    def series(s: SeriesStats) -> dict:
        return {"peak": plain(s.peak), "rms": plain(s.rms), "argmax": [int(k) for k in s.argmax]}

    return {
        "link": series(stats.link),
        "motor": series(stats.motor),
        "parts": {name: series(part) for name, part in stats.parts.items()},
        "part_meaning": dict(PART_MEANING),
        "motor_speed": {"peak_rpm": plain(stats.motor_speed.peak / RPM), "rms_rpm": plain(stats.motor_speed.rms / RPM)},
        "power": {"peak": plain(stats.power.peak), "rms": plain(stats.power.rms)},
        "gravity": plain(stats.gravity),
        "wrench": None if stats.wrench is None else {"force": plain(stats.wrench[:3]), "moment": plain(stats.wrench[3:]),
                                                       "frame": stats.wrench_frame, "axes": "world"},
        "coulomb_speed": stats.coulomb_speed,
        "sides": {"link": "torque the drive applies to its link", "motor": "torque at the motor shaft (efficiency applied)",
                  "parts": "link"},
    }

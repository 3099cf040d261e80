"""What the recordings store at which rate, computed once per study chunk for both writers.

Two layouts (docs/recordings.md):

* ``display`` (the default): the link-frame matrix H at full rate in float64, which is
  lossless for every frame (each frame is H times a constant matrix, ``frame_scale`` in the
  metadata, and ``H * scale`` is what the tool computes); every other series (q, qd, qdd,
  the paper and motor frames, the effective inertia, the couplings) as its min/max envelope
  over :data:`DISPLAY_BUCKET` buckets (:mod:`inertia_study.analysis.envelope`): every value
  plotted is one the series takes, every bucket's extremes are there, times shift by less
  than a bucket. About 20x smaller than ``lossless`` for 1 kHz data.
* ``lossless``: every series at every sample, float64.

With torques (:meth:`RecordedSeries.add_torques`, fed through the recordings' writer thread by
:class:`~inertia_study.analysis.torques.TorqueSink`), the series :data:`TORQUE_SERIES` (motor
and link torque, its parts, motor speed and power) are recorded like the joints: envelopes
in ``display``, every sample in ``lossless``. The torque-speed plot needs true pairs, not
envelopes (the minimum torque and the minimum speed of a bucket need not be one sample), so
:meth:`RecordedSeries.operating_points` keeps whole samples: one per
``1 / OPERATING_RATE`` s, and in every chunk the samples where each axis' ``|tau_m|``,
``|w_m|`` and ``|tau_m w_m|`` peak, so every peak of the drive check is among the points.

:class:`RecordedSeries` computes the envelope points of a chunk once (the link-frame
matrix, the couplings and the joints); the other frames and the effective inertia are those
points times their constant scale, exactly the values the full-rate series would have at
those samples (a positive scale keeps the order of values, a negative one swaps minimum and
maximum, which the envelope keeps in the order they occur).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inertia_study.analysis.elements import coupling_pairs, frame_elements
from inertia_study.analysis.envelope import Envelope, abs_argmax
from inertia_study.dynamics.torque import PARTS, TorqueChunk
from inertia_study.model.drives import Frame
from inertia_study.model.robot import Robot
from inertia_study.stages import stage
from inertia_study.trajectory.trajectory import Trajectory

LAYOUTS = ("display", "lossless")
DISPLAY_BUCKET = 0.1  # [s] envelope buckets: 20 points per second of trajectory, whatever its rate (finer than a pixel of a 10 min plot)
DISPLAY_RATE = 10.0  # [Hz] the heatmaps and the 3D robot (shown at the time cursor only), at most
OPERATING_RATE = 20.0  # [Hz] whole samples kept for the torque-speed plot (besides each chunk's peaks)
# the torque series, each (k, n): motor torque [N m], link torque and its parts [N m or N],
# motor speed [rad/s], motor power tau_m w_m [W]
TORQUE_SERIES = ("motor", "link", *PARTS, "motor_speed", "power")


def check_layout(layout: str) -> str:
    """``layout`` if it is one of :data:`LAYOUTS`."""
    if layout not in LAYOUTS:
        from inertia_study.errors import OutputError

        raise OutputError(f"{{layout}} must be one of {', '.join(LAYOUTS)}, found {layout!r}", parameters=("layout",))
    return layout


@dataclass(frozen=True)
class DisplayPoints:
    """Envelope points completed by one chunk (``p`` points, time order).

    Attributes:
        t: times [s] ``(p,)``, each the time of a trajectory sample.
        link: the link frame's unique elements (upper triangle, row by row) ``(p, n (n + 1) / 2)``.
        coupling: ``k_ij``, i < j, ``(p, n (n - 1) / 2)``.
        q, qd, qdd: the joints ``(p, n)``.
        torques: :data:`TORQUE_SERIES` side by side ``(p, n * len(TORQUE_SERIES))``, or
            ``None`` without torques (:meth:`RecordedSeries.torque` picks one).

    """

    t: np.ndarray
    link: np.ndarray
    coupling: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    torques: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.t)

    @classmethod
    def concatenate(cls, parts: list[DisplayPoints]) -> DisplayPoints:
        """The points of ``parts`` one after the other."""
        if len(parts) == 1:
            return parts[0]
        torques = None if parts[0].torques is None else np.concatenate([p.torques for p in parts])
        t, link, coupling, q, qd, qdd = (np.concatenate([getattr(p, name) for p in parts])
                                         for name in ("t", "link", "coupling", "q", "qd", "qdd"))
        return cls(t, link, coupling, q, qd, qdd, torques=torques)


class RecordedSeries:
    """The display envelopes of a study, chunk by chunk, shared by the MCAP and rerun writers.

    Call :meth:`points` with each study chunk (in order; a second call for the same chunk
    returns the same points), then :meth:`finish` once for the last open bucket. Every series
    (H, the couplings, q, qd, qdd, the torques) is in one envelope, folded in one compiled pass
    per chunk straight from the chunk's arrays (none is copied into a wide array first); the
    points' blocks are column views of its output. With ``torques``,
    :meth:`add_torques` must be given each chunk's torques before :meth:`points`.
    """

    def __init__(self, robot: Robot, trajectory: Trajectory, *, bucket: float = DISPLAY_BUCKET,
                 torques: bool = False) -> None:
        n = robot.n
        self.robot = robot
        self.trajectory = trajectory
        self.bucket = bucket
        t0 = float(trajectory.t[0])
        rows, cols = frame_elements(n, "link")
        self._unique = rows * n + cols  # the link frame's unique elements, into a flattened H
        where = {(int(i), int(j)): k for k, (i, j) in enumerate(zip(rows, cols, strict=True))}
        self._position = np.array([[where[min(i, j), max(i, j)] for j in range(n)] for i in range(n)])
        i, j = coupling_pairs(n)
        pairs = np.column_stack([i * n + j, i, j])
        self.torques = torques
        # one envelope, one pass per chunk over every series: the link frame's unique elements and the
        # couplings from H, then q, qd, qdd and the torque series (the chunk's arrays as they are, not copied)
        blocks = (n,) * (3 + (len(TORQUE_SERIES) if torques else 0))
        self._widths = (len(rows), len(pairs), *blocks)
        self._envelope = Envelope(sum(self._widths), bucket, t0, columns=self._unique, pairs=pairs,
                                  roots=np.arange(n) * (n + 1), series=blocks)
        self._power: np.ndarray | None = None
        self._torques: tuple[int, dict[str, np.ndarray]] | None = None  # the chunk's start and its series
        self._operating: tuple[int, np.ndarray] | None = None  # the chunk's start and its operating samples
        self._operating_slot = -np.inf
        self._last: tuple[int, DisplayPoints] | None = None
        self.finished: DisplayPoints | None = None

    def add_torques(self, samples: slice, chunk: TorqueChunk) -> None:
        """Take the torques of the chunk ``samples`` (a consumer of :class:`~inertia_study.analysis.torques.TorqueSink`).

        The chunk's arrays are kept as they are (not copied) until the next chunk's torques.
        """
        n, k = self.robot.n, len(chunk.link)
        power = chunk.power
        if power is None:
            if self._power is None or len(self._power) < k:
                self._power = np.empty((k, n))
            power = np.multiply(chunk.motor, chunk.motor_speed, out=self._power[:k])
        values = {"motor": chunk.motor, "link": chunk.link, **chunk.parts, "motor_speed": chunk.motor_speed, "power": power}
        self._torques = (samples.start, values)
        t = self.trajectory.t[samples]
        slot = np.floor((t - float(self.trajectory.t[0])) * OPERATING_RATE)
        keep = np.r_[slot[0] > self._operating_slot, slot[1:] > slot[:-1]]
        self._operating_slot = float(slot[-1])
        for name in ("motor", "motor_speed", "power"):
            keep[abs_argmax(values[name])] = True
        self._operating = (samples.start, np.flatnonzero(keep))

    def _torque_series(self, samples: slice) -> dict[str, np.ndarray]:
        if self._torques is None or self._torques[0] != samples.start:
            raise RuntimeError(f"the torques of samples {samples.start}.. were not given to the recorded series")
        return self._torques[1]

    def torque_values(self, samples: slice, name: str) -> np.ndarray:
        """The series ``name`` of :data:`TORQUE_SERIES` at every sample of the chunk ``samples`` ``(k, n)``."""
        return self._torque_series(samples)[name]

    def operating_points(self, samples: slice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Whole samples of the chunk for the torque-speed plot: times [s] ``(p,)``, ``w_m`` and ``tau_m`` ``(p, n)``."""
        self._torque_series(samples)  # the chunk's torques were given
        assert self._operating is not None
        keep = self._operating[1]
        return (self.trajectory.t[samples][keep], self.torque_values(samples, "motor_speed")[keep],
                self.torque_values(samples, "motor")[keep])

    def torque(self, points: DisplayPoints, name: str) -> np.ndarray:
        """The series ``name`` of :data:`TORQUE_SERIES` at the envelope points ``(p, n)``."""
        if points.torques is None:
            raise RuntimeError("the recorded series has no torques")
        number, n = TORQUE_SERIES.index(name), self.robot.n
        return points.torques[:, number * n:(number + 1) * n]

    def points(self, samples: slice, H: np.ndarray) -> DisplayPoints:
        """The envelope points of the buckets completed by the chunk ``samples`` with link-frame ``H``."""
        if self._last is not None and self._last[0] == samples.start:
            return self._last[1]
        traj = self.trajectory
        t = traj.t[samples]
        with stage("envelopes"):
            blocks = [traj.q[samples], traj.qd[samples], traj.qdd[samples]]
            if self.torques:
                series = self._torque_series(samples)
                blocks += [series[name] for name in TORQUE_SERIES]
            found = self._envelope.add(t, H.reshape(len(H), -1), tuple(blocks))
        points = self._points(found)
        self._last = (samples.start, points)
        return points

    def finish(self) -> DisplayPoints:
        """The points of the last bucket (computed once)."""
        if self.finished is None:
            self.finished = self._points(self._envelope.finish())
        return self.finished

    def _points(self, found: tuple[np.ndarray, np.ndarray]) -> DisplayPoints:
        """The points from the envelope's ``(times, values)``: each block its columns (views), the torque series side by side."""
        t, values = found
        edges = np.cumsum((0, *self._widths))
        link, coupling, q, qd, qdd = (values[:, a:b] for a, b in zip(edges[:5], edges[1:6], strict=True))
        torques = values[:, edges[5]:] if self.torques else None
        return DisplayPoints(t, link, coupling, q, qd, qdd, torques=torques)

    def frame(self, points: DisplayPoints, frame: str, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Elements ``(rows, cols)`` of ``frame`` at the points ``(p, len(rows))``: link elements times the scale."""
        values = points.link[:, self._position[rows, cols]]
        if Frame.parse(frame) is Frame.LINK:
            return values
        return values * self.robot.drives.scale(frame)[rows, cols]

    def effective(self, points: DisplayPoints) -> np.ndarray:
        """Motor-side effective inertia per axis at the points ``(p, n)``."""
        diagonal = np.arange(self.robot.n)
        return self.frame(points, "motor", diagonal, diagonal)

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

:class:`RecordedSeries` computes the envelope points of a chunk once (the link frame's
unique elements, the couplings and the joints); the frames and the effective inertia are
those points times their constant scale, exactly the values the full-rate series would have
at those samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inertia_study.analysis.elements import coupling, frame_elements
from inertia_study.analysis.envelope import Envelope
from inertia_study.model.drives import Frame
from inertia_study.model.robot import Robot
from inertia_study.trajectory.trajectory import Trajectory

LAYOUTS = ("display", "lossless")
DISPLAY_RATE = 25.0  # [Hz] envelope buckets per second of trajectory, and heatmaps and 3D robot at most
DISPLAY_BUCKET = 1.0 / DISPLAY_RATE  # [s]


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
        link: the link frame's unique elements (:func:`frame_elements`, ``link``) ``(p, u)``.
        coupling: ``k_ij``, i < j, ``(p, n (n - 1) / 2)``.
        joints: ``q``, ``qd``, ``qdd`` side by side ``(p, 3 n)``.

    """

    t: np.ndarray
    link: np.ndarray
    coupling: np.ndarray
    joints: np.ndarray

    def __len__(self) -> int:
        return len(self.t)


class RecordedSeries:
    """The display envelopes of a study, chunk by chunk, shared by the MCAP and rerun writers.

    Call :meth:`points` with each study chunk (in order; a second call for the same chunk
    returns the same points), then :meth:`finish` once for the last open bucket.
    """

    def __init__(self, robot: Robot, trajectory: Trajectory, *, bucket: float = DISPLAY_BUCKET) -> None:
        n = robot.n
        self.robot = robot
        self.trajectory = trajectory
        self.bucket = bucket
        rows, cols = frame_elements(n, "link")
        self.unique = rows * n + cols  # into a flattened H
        where = {(int(i), int(j)): k for k, (i, j) in enumerate(zip(rows, cols, strict=True))}
        self.position = np.array([[where[min(i, j), max(i, j)] for j in range(n)] for i in range(n)])  # (n, n) -> unique
        t0 = float(trajectory.t[0])
        pairs = n * (n - 1) // 2
        self._envelope = Envelope(len(rows) + pairs + 3 * n, bucket, t0)
        self._split = np.cumsum([len(rows), pairs])
        self._last: tuple[int, DisplayPoints] | None = None
        self.finished: DisplayPoints | None = None

    def points(self, samples: slice, H: np.ndarray) -> DisplayPoints:
        """The envelope points of the buckets completed by the chunk ``samples`` with link-frame ``H``."""
        if self._last is not None and self._last[0] == samples.start:
            return self._last[1]
        traj = self.trajectory
        flat = H.reshape(len(H), -1)
        values = np.concatenate([flat[:, self.unique], coupling(H), traj.q[samples], traj.qd[samples],
                                 traj.qdd[samples]], axis=1)
        found = self._wrap(*self._envelope.add(traj.t[samples], values))
        self._last = (samples.start, found)
        return found

    def finish(self) -> DisplayPoints:
        """The points of the last bucket (computed once)."""
        if self.finished is None:
            self.finished = self._wrap(*self._envelope.finish())
        return self.finished

    def _wrap(self, t: np.ndarray, values: np.ndarray) -> DisplayPoints:
        link, pairs, joints = np.split(values, self._split, axis=1)
        return DisplayPoints(t=t, link=link, coupling=pairs, joints=joints)

    def frame(self, points: DisplayPoints, frame: str, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Elements ``(rows, cols)`` of ``frame`` at the points ``(p, len(rows))``: unique link elements times the scale."""
        values = points.link[:, self.position[rows, cols]]
        if Frame.parse(frame) is Frame.LINK:
            return values
        return values * self.robot.drives.scale(frame)[rows, cols]

    def effective(self, points: DisplayPoints) -> np.ndarray:
        """Motor-side effective inertia per axis at the points ``(p, n)``."""
        diagonal = np.arange(self.robot.n)
        return self.frame(points, "motor", diagonal, diagonal)

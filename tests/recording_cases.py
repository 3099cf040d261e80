"""Short trajectories and recordings shared by the recording tests."""

from __future__ import annotations

import errno
from pathlib import Path

import numpy as np

from inertia_study.analysis.statistics import study_inertia
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.writers.recordings import open_recordings
from inertia_study.trajectory.trajectory import Trajectory

RATE = 200.0  # [Hz]
DURATION = 2.6  # [s]: three MCAP chunks (< 1 s each), several study chunks
CHUNK = 128  # study chunk: smaller than a second, so chunks split at second boundaries too


def sinusoids(robot, *, rate: float = RATE, duration: float = DURATION, t0: float = 0.0) -> Trajectory:
    """Smooth motion inside the joint limits with exact ``qd`` and ``qdd``."""
    t = t0 + np.arange(int(round(duration * rate))) / rate
    lower = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    middle, amplitude = (lower + upper) / 2, 0.3 * (upper - lower) / 2
    w = 2 * np.pi * (0.4 + 0.15 * np.arange(robot.n))
    q = middle + amplitude * np.sin(t[:, None] * w + np.arange(robot.n))
    qd = amplitude * w * np.cos(t[:, None] * w + np.arange(robot.n))
    qdd = -(w**2) * (q - middle)
    return Trajectory(t=t, q=q, qd=qd, qdd=qdd, joint_names=robot.joint_names, source="test sinusoids")


def record(tmp_path: Path, name: str, *, mcap: bool = True, rrd: bool = False, frame: str = "motor",
           metadata: dict | None = None, attachments=(), trajectory_of=sinusoids, layout: str = "lossless"):
    """Record ``name`` along its sinusoids; returns ``(robot, trajectory, mcap path, rrd path)``.

    ``layout`` is ``lossless`` (every series at every sample, the layout these tests pin) unless given.
    """
    robot = load_robot(name)
    motion = trajectory_of(robot)
    paths = {"mcap": tmp_path / f"{name}.mcap" if mcap else None, "rrd": tmp_path / f"{name}.rrd" if rrd else None}
    with open_recordings(robot, motion, frame=frame, metadata=metadata or {"case": name},
                         attachments=attachments, chunk_size=CHUNK, layout=layout, **paths) as sinks:
        study_inertia(robot, motion, sinks=sinks, chunk_size=CHUNK)
    return robot, motion, paths["mcap"], paths["rrd"]


class FullDisk:
    """A file whose writes fail with ENOSPC once ``budget`` bytes are written."""

    def __init__(self, stream, budget: int) -> None:
        self.stream = stream
        self.budget = budget

    def write(self, data) -> int:
        if len(memoryview(data).cast("B")) > self.budget:
            raise OSError(errno.ENOSPC, "No space left on device")
        self.budget -= len(memoryview(data).cast("B"))
        return self.stream.write(data)

    def __getattr__(self, name):
        return getattr(self.stream, name)


def fill_disk_after(monkeypatch, budget: int) -> None:
    """Make every :class:`~inertia_study.io.writers.outputs.AtomicOutput` run out of space after ``budget`` bytes."""
    from inertia_study.io.writers import outputs

    original = outputs.AtomicOutput.__init__

    def init(self, path):
        original(self, path)
        self.stream = FullDisk(self.stream, budget)

    monkeypatch.setattr(outputs.AtomicOutput, "__init__", init)


def partial_files(folder: Path) -> list[Path]:
    """Partial (temporary) outputs left in ``folder``."""
    return sorted(folder.glob(".*.partial"))

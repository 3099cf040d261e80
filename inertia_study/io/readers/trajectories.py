"""Reading a trajectory from any supported file, chosen by its suffix.

* ``.csv``: a table of times and joint positions (:mod:`.trajectory_csv`);
* ``.yaml``/``.yml``: a motion program, generated on the fly (:mod:`.program_yaml`);
* ``.mcap``: a rosbag2 recording of ``sensor_msgs/msg/JointState`` (:mod:`.jointstate_mcap`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from inertia_study.errors import TrajectoryError
from inertia_study.io.readers.trajectory_csv import read_csv_trajectory
from inertia_study.model.robot import Robot
from inertia_study.trajectory.trajectory import (
    Trajectory,
    limit_excursions,
    looks_like_degrees,
    window_trajectory,
)

READERS = {".csv": "CSV trajectory", ".yaml": "motion program", ".yml": "motion program", ".mcap": "rosbag2 MCAP recording"}


@dataclass(frozen=True)
class TrajectoryOptions:
    """How to read a trajectory file; all but ``start``/``end`` apply to recordings only.

    Attributes:
        topic: JointState topic (default: the only one).
        fix: joint name -> value [rad or m] for joints the recording lacks.
        time: ``auto`` (header stamp unless zero), ``header`` or ``log``.
        resample: uniform period [s] to interpolate a recording onto.
        start, end: time window [s] (for recordings, t = 0 at the first message).

    """

    topic: str | None = None
    fix: dict[str, float] = field(default_factory=dict)
    time: str = "auto"
    resample: float | None = None
    start: float | None = None
    end: float | None = None

    def recording_only(self) -> list[str]:
        """The names of the recording-only options that are set."""
        used = [("topic", self.topic is not None), ("fix", bool(self.fix)),
                ("time", self.time != "auto"), ("resample", self.resample is not None)]
        return [name for name, on in used if on]


def check_radians(trajectory: Trajectory, robot: Robot) -> None:
    """Raise when a recorded revolute position looks like degrees (far beyond a full turn and its limits)."""
    found = looks_like_degrees(trajectory.q, robot.lower, robot.upper, np.array(robot.joint_types) == "revolute")
    if found is not None:
        k, axis = found
        raise TrajectoryError(
            f"{trajectory.source}: joint {robot.joint_names[axis]!r} is at {trajectory.q[k, axis]:.6g} at t = "
            f"{trajectory.t[k]:.6g} s, far beyond a full turn and its limits {robot.lower[axis]:.4g} .. "
            f"{robot.upper[axis]:.4g} rad: positions are radians (this looks like degrees)"
        )


def load_trajectory(path: Path, robot: Robot, options: TrajectoryOptions | None = None) -> Trajectory:
    """The trajectory in ``path`` for ``robot`` (its joints, in its order)."""
    options = options or TrajectoryOptions()
    suffix = path.suffix.lower()
    if not path.exists():
        raise TrajectoryError(f"{path}: no such file")
    if suffix not in READERS:
        raise TrajectoryError(f"{path}: unsupported trajectory format {suffix!r} (supported: {', '.join(READERS)})")
    if suffix == ".mcap":
        from inertia_study.io.readers.jointstate_mcap import read_recording
        from inertia_study.trajectory.recorded import recording_trajectory

        trajectory = recording_trajectory(
            read_recording(path, options.topic), robot.joint_names, fix=options.fix, time=options.time,
            resample_period=options.resample, start=options.start, end=options.end,
        )
        check_radians(trajectory, robot)
        return trajectory
    if options.recording_only():
        used = options.recording_only()
        named = ", ".join(f"{{{name}}}" for name in used)
        raise TrajectoryError(f"{path}: {named} apply to .mcap recordings only", parameters=used)
    if suffix == ".csv":
        revolute = {name: (float(lower), float(upper)) for name, kind, lower, upper
                    in zip(robot.joint_names, robot.joint_types, robot.lower, robot.upper) if kind == "revolute"}
        trajectory = read_csv_trajectory(path, robot.joint_names, revolute=revolute)
    else:
        from inertia_study.io.readers.program_yaml import read_program
        from inertia_study.trajectory.programs import generate_program

        trajectory = generate_program(read_program(path, robot), robot).trajectory
    if options.start is None and options.end is None:
        return trajectory
    return window_trajectory(trajectory, options.start, options.end)


def limit_messages(path: Path, robot: Robot, trajectory: Trajectory) -> list[str]:
    """One line per axis that leaves its limits: where first, in how many samples, by how much at most.

    A warning, or an error when limits are strict.
    """
    t, lines = trajectory.t, []
    for e in limit_excursions(trajectory.q, robot.lower, robot.upper):
        revolute = robot.joint_types[e.axis] == "revolute"
        unit = "rad" if revolute else "m"
        degrees = f" = {math.degrees(e.excess):.3g} deg" if revolute else ""
        lines.append(f"{path}: joint {robot.joint_names[e.axis]!r} leaves its limits at sample {e.first} "
                     f"(t = {t[e.first]:.6g} s); {e.samples} of {trajectory.samples} samples outside, by at most "
                     f"{e.excess:.3g} {unit}{degrees} (t = {t[e.worst]:.6g} s: {e.value:.6g} beyond {e.bound:.6g} {unit})")
    return lines

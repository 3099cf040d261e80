"""Reading a trajectory from any supported file, chosen by its suffix.

* ``.csv``: a table of times and joint positions (:mod:`.trajectory_csv`);
* ``.yaml``/``.yml``: a motion program, generated on the fly (:mod:`.program_yaml`);
* ``.mcap``: a rosbag2 recording of ``sensor_msgs/msg/JointState`` (:mod:`.jointstate_mcap`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from inertia_study.errors import TrajectoryError
from inertia_study.io.readers.trajectory_csv import read_csv_trajectory
from inertia_study.model.robot import Robot
from inertia_study.trajectory.trajectory import Trajectory, limit_violations, window_trajectory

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

        return recording_trajectory(
            read_recording(path, options.topic), robot.joint_names, fix=options.fix, time=options.time,
            resample_period=options.resample, start=options.start, end=options.end,
        )
    if options.recording_only():
        used = options.recording_only()
        named = ", ".join(f"{{{name}}}" for name in used)
        raise TrajectoryError(f"{path}: {named} apply to .mcap recordings only", parameters=used)
    if suffix == ".csv":
        trajectory = read_csv_trajectory(path, robot.joint_names)
    else:
        from inertia_study.io.readers.program_yaml import read_program
        from inertia_study.trajectory.programs import generate_program

        trajectory = generate_program(read_program(path, robot), robot).trajectory
    if options.start is None and options.end is None:
        return trajectory
    return window_trajectory(trajectory, options.start, options.end)


def limit_messages(path: Path, robot: Robot, trajectory: Trajectory) -> list[str]:
    """One line per joint-limit violation of ``trajectory`` (a warning, or an error when strict)."""
    return [
        f"{path}: joint {robot.joint_names[axis]!r} leaves its limits at sample {k} "
        f"(t = {trajectory.t[k]:.6g} s): {value:.6g} beyond {bound:.6g}"
        for axis, k, value, bound in limit_violations(trajectory.q, robot.lower, robot.upper)
    ]

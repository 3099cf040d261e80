"""Writing a trajectory in the format its file name says (the reverse of :mod:`inertia_study.io.readers.trajectories`).

* ``.mcap``: a rosbag2 recording of ``sensor_msgs/msg/JointState`` (:mod:`.jointstate_mcap`);
* anything else: CSV (:mod:`.trajectory_csv`).

Both are written atomically: a failure leaves no file under the final name.
"""

from __future__ import annotations

from pathlib import Path

from inertia_study.trajectory.trajectory import Trajectory


def write_trajectory(path: Path, trajectory: Trajectory, *, topic: str, robot: str) -> None:
    """Write ``trajectory`` to ``path``, naming ``robot`` (MCAP: in its metadata, on ``topic``; CSV: a comment).

    Raises:
        OutputError: the file cannot be written.

    """
    if Path(path).suffix.lower() == ".mcap":
        from inertia_study.io.writers.jointstate_mcap import write_jointstate_mcap

        write_jointstate_mcap(path, trajectory, topic=topic, robot=robot)
    else:
        from inertia_study.io.writers.trajectory_csv import write_csv_trajectory

        write_csv_trajectory(path, trajectory, robot=robot)

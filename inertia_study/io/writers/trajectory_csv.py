"""Trajectories as CSV: ``t`` [s], the positions, then ``<joint>.qd`` and ``<joint>.qdd`` columns.

The format is :mod:`inertia_study.io.readers.trajectory_csv`'s; every value is written with
17 significant digits, so reading the file back gives the same numbers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from inertia_study.io.readers.trajectory_robot import CSV_ROBOT_COMMENT
from inertia_study.io.writers.outputs import atomic_stream
from inertia_study.trajectory.trajectory import Trajectory


def write_csv_trajectory(path: Path, trajectory: Trajectory, *, robot: str | None = None) -> None:
    """Write ``t``, positions, ``.qd`` and ``.qdd`` columns with full precision, atomically.

    With ``robot``, a first line ``# robot: NAME`` names it, so that reading the file back needs
    no ``--robot`` (:func:`inertia_study.io.readers.trajectory_robot.csv_robot`).

    Raises:
        OutputError: the file cannot be written (no partial file is left).

    """
    names = trajectory.joint_names
    header = ["t", *names, *(f"{j}.qd" for j in names), *(f"{j}.qdd" for j in names)]
    table = np.column_stack([trajectory.t, trajectory.q, trajectory.qd, trajectory.qdd])
    comment = f"{CSV_ROBOT_COMMENT} {robot}\n" if robot else ""
    with atomic_stream(path, text=True) as handle:
        handle.write(comment)
        np.savetxt(handle, table, delimiter=",", header=",".join(header), comments="", fmt="%.17g")

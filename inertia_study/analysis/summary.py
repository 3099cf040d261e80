"""The JSON object of ``analyze --json``: one study of H along one trajectory, as plain numbers.

Pure: takes the robot, the trajectory and element statistics already in their frame
(:meth:`~inertia_study.analysis.statistics.ElementStats.referred`) and returns nested dicts and
lists of floats, so that ``analyze --json`` and each row of ``batch`` are the same object.
"""

from __future__ import annotations

import numpy as np

from inertia_study.analysis.statistics import ElementStats
from inertia_study.model.robot import Robot
from inertia_study.model.units import element_units
from inertia_study.trajectory.trajectory import Trajectory

FRAME_MEANING = {
    "link": "link torque per link acceleration, H",
    "paper": "motor torque per link acceleration, h_aij = h_ij / r_i (the RL15 paper's Eq. 3)",
    "motor": "motor torque per motor acceleration, R^-1 H R^-1 (diagonal: effective motor inertia)",
}


def matrix_list(values: np.ndarray) -> list[list[float]]:
    """Row-major nested lists of plain floats."""
    return [[float(x) for x in row] for row in values]


def inertia_summary(robot: Robot, trajectory: Trajectory, stats: ElementStats, method: str) -> dict:
    """The JSON object of ``analyze --json`` for ``stats`` (in the frame ``stats.frame``)."""
    diagonal = stats.diagonal()
    out = {
        "robot": robot.name,
        "robot_source": str(robot.source) if robot.source else None,
        "joint_names": list(robot.joint_names),
        "frame": stats.frame,
        "frame_meaning": FRAME_MEANING[stats.frame],
        "units": element_units(robot, stats.frame),
        "drives_known": [bool(k) for k in robot.drives.known],
        "drives_source": robot.drives.source,
        "method": method,
        "trajectory": trajectory.source,
        "derivatives": trajectory.derivatives,
        "trajectory_notes": list(trajectory.notes),
        "samples": trajectory.samples,
        "duration_s": trajectory.duration,
        "max_abs": matrix_list(stats.max_abs),
        "min": matrix_list(stats.min),
        "max": matrix_list(stats.max),
        "mean": matrix_list(stats.mean),
        "std": matrix_list(stats.std),
        "diagonal": {key: [float(x) for x in value] for key, value in diagonal.items()},
    }
    if robot.base_dofs:  # floating base: Khalil's partitions A11, A12, A22
        from inertia_study.analysis.floating import block_summary

        out["base_dofs"] = robot.base_dofs
        out["partitions"] = block_summary(stats, robot.base_dofs, robot.joint_names)
    return out

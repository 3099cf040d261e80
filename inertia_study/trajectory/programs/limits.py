"""Per-axis velocity, acceleration and jerk limits of PTP moves, and where each comes from.

Velocity ``v_i`` [rad/s or m/s]: the program's ``limits:`` entry, else the tighter of the
model's joint speed limit (``Robot.max_velocity``) and the motor's maximum speed seen
through the gearbox (``max_speed / |r_i|``). Acceleration ``a_i``: the program's entry, else
``v_i / ramp_time`` (the axis reaches full speed in ``ramp_time`` at full acceleration).
Jerk ``j_i``: the program's entry, else ``a_i / jerk_time``.
"""

from __future__ import annotations

import numpy as np

from inertia_study.errors import ProgramError
from inertia_study.model.robot import Robot
from inertia_study.trajectory.programs.program import AxisLimits


def model_velocity_limits(robot: Robot) -> tuple[np.ndarray, list[str]]:
    """The robot's own speed limits ``(n,)`` (NaN when unknown) and their sources."""
    joint = np.where(np.isfinite(robot.max_velocity), robot.max_velocity, np.inf)
    motor = np.abs(robot.drives.joint_speed(robot.drives.max_speed))
    motor = np.where(np.isfinite(motor), motor, np.inf)
    velocity = np.minimum(joint, motor)
    sources = ["motor max speed / gear ratio" if m < j else "model joint limit" for j, m in zip(joint, motor)]
    return np.where(np.isfinite(velocity), velocity, np.nan), sources


def axis_limits(
    robot: Robot,
    overrides: dict[str, dict[str, float]],
    *,
    ramp_time: float,
    jerk_time: float,
    where: str = "",
) -> AxisLimits:
    """Resolve the limits of every axis; ``overrides`` maps joint names to given values (SI).

    Raises:
        ProgramError: an axis has no velocity limit from any source.

    """
    velocity, sources = model_velocity_limits(robot)
    acceleration = np.full(robot.n, np.nan)
    jerk = np.full(robot.n, np.nan)
    for i, name in enumerate(robot.joint_names):
        given = overrides.get(name, {})
        if "velocity" in given:
            velocity[i], sources[i] = given["velocity"], "program"
        acceleration[i] = given.get("acceleration", velocity[i] / ramp_time)
        jerk[i] = given.get("jerk", acceleration[i] / jerk_time)
    missing = [name for name, v in zip(robot.joint_names, velocity) if not np.isfinite(v)]
    if missing:
        raise ProgramError(
            f"{where}no velocity limit for joint(s) {', '.join(missing)} (the robot gives none): "
            f"add them under 'limits:', e.g. limits: {{{missing[0]}: {{velocity: 90}}}}"
        )
    return AxisLimits(velocity=velocity, acceleration=acceleration, jerk=jerk, sources=tuple(sources))

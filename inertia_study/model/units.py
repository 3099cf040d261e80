"""Units of the inertia-matrix elements in each frame.

Element (i, j) is a generalized force of axis i per acceleration of axis j. With drive data,
every motor is rotary (a prismatic axis' gear ratio is motor radians per metre), so the
motor side is always torque [N m] and angle [rad].
"""

from __future__ import annotations

from inertia_study.model.robot import Robot

_UNIT = {  # (row is prismatic, column is prismatic) -> unit of force per acceleration
    (False, False): "kg m^2",
    (False, True): "kg m",
    (True, False): "kg m",
    (True, True): "kg",
}


def element_units(robot: Robot, frame: str) -> list[list[str]]:
    """``(n, n)`` unit strings of H in ``frame``."""
    prismatic = [kind == "prismatic" for kind in robot.joint_types]
    known = robot.drives.known
    rows = []
    for i in range(robot.n):
        row = []
        for j in range(robot.n):
            # on the motor side an axis with drive data is rotary
            pi = prismatic[i] and not (frame in ("paper", "motor") and known[i])
            pj = prismatic[j] and not (frame == "motor" and known[j])
            row.append(_UNIT[(pi, pj)])
        rows.append(row)
    return rows


def torque_units(robot: Robot, side: str) -> list[str]:
    """Unit of each axis' torque on the ``link`` or ``motor`` side (a motor is rotary where drive data is given)."""
    return ["N" if kind == "prismatic" and not (side == "motor" and known) else "N m"
            for kind, known in zip(robot.joint_types, robot.drives.known, strict=True)]


def motor_speed_units(robot: Robot) -> list[str]:
    """Unit of each axis' motor speed (the joint's where no drive data is given)."""
    return ["m/s" if unit == "N" else "rad/s" for unit in torque_units(robot, "motor")]

"""A motion program as data: moves of an industrial robot language, in SI units.

The YAML form is read by :mod:`inertia_study.io.readers.program_yaml` (docs/programs.md); this
module holds the parsed, validated program. Joint values are in [rad] (revolute) or [m]
(prismatic), positions in [m], times in [s]; every move keeps the location it was written at
(``where``, e.g. ``"prog.yaml:12: "``) so that a failure while generating names the line.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

DEFAULT_PERIOD = 0.005  # [s], the RL15 controller's interpolation period (paper 002)
DEFAULT_RAMP_TIME = 0.5  # [s], default acceleration limit = velocity limit / ramp time
DEFAULT_JERK_TIME = 0.1  # [s], default jerk limit = acceleration limit / jerk time
DEFAULT_SINGULARITY = 1e-3  # smallest singular value of the frame Jacobian a LIN accepts


@dataclass(frozen=True)
class Pose:
    """A Cartesian target of a frame in the world (model base) frame.

    Attributes:
        position: ``(3,)`` [m], or ``None`` to keep the position at the start of the move.
        rotation: ``(3, 3)`` rotation matrix, or ``None`` to keep the orientation.
        translate: ``(3,)`` [m] offset added to the start position (world axes), for
            relative moves; ``None`` for an absolute ``position``.

    """

    position: np.ndarray | None = None
    rotation: np.ndarray | None = None
    translate: np.ndarray | None = None


@dataclass(frozen=True)
class CartesianLimits:
    """Limits of LIN moves.

    Speed [m/s], acceleration [m/s^2], and for the orientation [rad/s], [rad/s^2];
    jerk-limited profiles use ``acceleration / jerk_time``.
    """

    velocity: float = 0.5
    acceleration: float = 2.0
    angular_velocity: float = np.pi
    angular_acceleration: float = 4.0 * np.pi


@dataclass(frozen=True)
class Ptp:
    """Synchronised point-to-point move to a joint target or a Cartesian pose.

    Attributes:
        joints: ``(n,)`` target, NaN where the axis keeps its position; ``None`` for a pose.
        pose: Cartesian target of ``frame`` (solved by inverse kinematics).
        frame: the frame ``pose`` is for.
        speed, accel: fractions in (0, 1] of each axis' velocity and acceleration limits.
        profile: ``"trapezoid"`` or ``"scurve"``.
        config: ``"keep"`` (the IK solution must stay in the start configuration) or ``"any"``.
        seed: ``(n,)`` IK start for a pose target, default the configuration at move start.

    """

    joints: np.ndarray | None = None
    pose: Pose | None = None
    frame: str = "tool"
    speed: float = 1.0
    accel: float = 1.0
    profile: str = "trapezoid"
    config: str = "keep"
    seed: np.ndarray | None = None
    where: str = ""
    index: int = 0
    kind: str = field(default="ptp", init=False)


@dataclass(frozen=True)
class Lin:
    """Straight-line Cartesian move of ``frame`` with slerp orientation.

    Attributes:
        pose: target pose of ``frame``.
        velocity, acceleration: path limits [m/s], [m/s^2].
        angular_velocity, angular_acceleration: orientation limits [rad/s], [rad/s^2].
        jerk_time: for ``scurve``: jerk = acceleration / jerk_time [s].

    """

    pose: Pose
    frame: str = "tool"
    velocity: float = 0.5
    acceleration: float = 2.0
    angular_velocity: float = np.pi
    angular_acceleration: float = 4.0 * np.pi
    profile: str = "trapezoid"
    jerk_time: float = DEFAULT_JERK_TIME
    where: str = ""
    index: int = 0
    kind: str = field(default="lin", init=False)


@dataclass(frozen=True)
class Wait:
    """Dwell at rest for ``duration`` [s]."""

    duration: float
    where: str = ""
    index: int = 0
    kind: str = field(default="wait", init=False)


Move = Ptp | Lin | Wait


@dataclass(frozen=True)
class AxisLimits:
    """Per-axis limits used by PTP moves.

    Each ``(n,)``: velocity [rad/s or m/s], acceleration [rad/s^2 or m/s^2], jerk [rad/s^3
    or m/s^3]; ``sources`` says where each velocity limit came from.
    """

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    sources: tuple[str, ...] = ()


@dataclass(frozen=True)
class Program:
    """A parsed motion program.

    Attributes:
        start: ``(n,)`` joint configuration at t = 0.
        moves: the moves in order.
        period: interpolation (sample) period [s].
        limits: per-axis PTP limits (resolved against the robot by the parser).
        singularity_threshold: smallest singular value of the LIN frame Jacobian accepted.
        robot: the robot named in the program (name or resolved path), if any.
        source: the program file.

    """

    start: np.ndarray
    moves: tuple[Move, ...]
    period: float
    limits: AxisLimits
    singularity_threshold: float = DEFAULT_SINGULARITY
    robot: str | None = None
    source: str = ""

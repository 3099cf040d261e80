"""Motion programs in YAML (docs/programs.md): ``ptp``, ``lin`` and ``wait`` moves.

Joint values are in the program's ``angle_unit`` (``deg``, the default, or ``rad``) for
revolute joints and in [m] for prismatic ones; positions in [m]; orientations as ``rpy``
(roll, pitch, yaw about the fixed x, y, z axes: ``R = Rz(yaw) Ry(pitch) Rx(roll)``, in the
angle unit) or a unit ``quaternion`` ``[x, y, z, w]``; times in [s]. Every error names the
file and line.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from inertia_study.errors import DescriptionError, InertiaStudyError, JointNotFound, ProgramError
from inertia_study.io.readers.yaml_loader import Mapping, load_yaml
from inertia_study.model.robot import Robot
from inertia_study.trajectory.programs.limits import axis_limits
from inertia_study.trajectory.programs.profiles import PROFILES
from inertia_study.trajectory.programs.program import (
    DEFAULT_JERK_TIME,
    DEFAULT_PERIOD,
    DEFAULT_RAMP_TIME,
    DEFAULT_SINGULARITY,
    CartesianLimits,
    Lin,
    Pose,
    Program,
    Ptp,
    Wait,
)

PROGRAM_FIELDS = {"robot", "description", "note", "angle_unit", "period", "frame", "start", "limits",
                  "ramp_time", "jerk_time", "cartesian", "profile", "singularity_threshold", "moves"}
MOVE_TYPES = ("ptp", "lin", "wait")
COMMON_FIELDS = {"name", "note"}
MOVE_FIELDS = {
    "ptp": {"ptp", "frame", "speed", "accel", "profile", "config", "seed"} | COMMON_FIELDS,
    "lin": {"lin", "frame", "speed", "accel", "velocity", "acceleration", "angular_velocity",
            "angular_acceleration", "profile"} | COMMON_FIELDS,
    "wait": {"wait"} | COMMON_FIELDS,
}
POSE_FIELDS = {"position", "translate", "rpy", "quaternion"}
CARTESIAN_FIELDS = {"velocity", "acceleration", "angular_velocity", "angular_acceleration"}
LIMIT_FIELDS = {"velocity", "acceleration", "jerk"}
ROBOT_SUFFIXES = (".yaml", ".yml", ".urdf", ".xml", ".mjcf")


def is_program(path: Path) -> bool:
    """Whether ``path`` names a motion program (a ``.yaml``/``.yml`` file)."""
    return path.suffix.lower() in (".yaml", ".yml")


def program_robot(path: Path) -> str | None:
    """The robot a program names (a file path is made relative to the program), if any."""
    data = _load(path)
    robot = data.get("robot")
    if robot is None:
        return None
    robot = str(robot)
    if Path(robot).suffix.lower() in ROBOT_SUFFIXES and not Path(robot).is_absolute():
        return str(path.parent / robot)
    return robot


def _load(path: Path) -> Mapping:
    try:
        return load_yaml(path)
    except DescriptionError as err:
        raise ProgramError(str(err)) from err


def read_program(path: Path, robot: Robot) -> Program:
    """Parse and validate the program in ``path`` for ``robot`` (its joints and limits)."""
    data = _load(path)
    try:
        return _Parser(data, robot).program()
    except (ProgramError, JointNotFound):
        raise
    except (DescriptionError, InertiaStudyError) as err:
        raise ProgramError(str(err)) from err


def fraction(value: Any, mapping: Mapping, key: str) -> float:
    """A speed or acceleration fraction in (0, 1]."""
    number = _number(value, mapping, key)
    if not 0.0 < number <= 1.0:
        raise ProgramError(f"{mapping.at(key)}{key} must be a fraction in (0, 1], found {value!r}")
    return number


def positive(mapping: Mapping, key: str, default: float, scale: float = 1.0) -> float:
    """A number > 0 at ``key`` times ``scale`` (``default``, already scaled, when absent)."""
    if key not in mapping:
        return default
    number = _number(mapping[key], mapping, key)
    if number <= 0.0:
        raise ProgramError(f"{mapping.at(key)}{key} must be > 0, found {mapping[key]!r}")
    return number * scale


def _number(value: Any, mapping: Mapping, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ProgramError(f"{mapping.at(key)}{key!r} must be a finite number, found {value!r}")
    return float(value)


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` for angles in [rad]."""
    return pin.rpy.rpyToMatrix(roll, pitch, yaw)


class _Parser:
    """Parses one program mapping for one robot."""

    def __init__(self, data: Mapping, robot: Robot) -> None:
        self.data, self.robot = data, robot
        data.check_keys(PROGRAM_FIELDS, "a motion program", anchors=True)
        unit = data.get("angle_unit", "deg")
        if unit not in ("deg", "rad"):
            raise ProgramError(f"{data.at('angle_unit')}angle_unit must be 'deg' or 'rad', found {unit!r}")
        self.to_rad = math.pi / 180.0 if unit == "deg" else 1.0
        self.scale = np.array([self.to_rad if k == "revolute" else 1.0 for k in robot.joint_types])
        self.unit = unit

    def program(self) -> Program:
        data = self.data
        period = positive(data, "period", DEFAULT_PERIOD)
        limits = axis_limits(
            self.robot,
            self.limit_overrides(),
            ramp_time=positive(data, "ramp_time", DEFAULT_RAMP_TIME),
            jerk_time=positive(data, "jerk_time", DEFAULT_JERK_TIME),
            where=data.at("limits" if "limits" in data else None),
        )
        start = self.joints(data.require("start", "a motion program"), data, "start", partial=False)
        moves = data.require("moves", "a motion program")
        if not isinstance(moves, list) or not moves:
            raise ProgramError(f"{data.at('moves')}'moves' must be a non-empty list of moves")
        self.cartesian = self.cartesian_limits()
        self.jerk_time = positive(data, "jerk_time", DEFAULT_JERK_TIME)
        threshold = data.get("singularity_threshold", DEFAULT_SINGULARITY)
        threshold = _number(threshold, data, "singularity_threshold")
        return Program(
            start=start,
            moves=tuple(self.move(m, i) for i, m in enumerate(moves, start=1)),
            period=period,
            limits=limits,
            singularity_threshold=threshold,
            robot=str(data["robot"]) if "robot" in data else None,
            source=str(data.path),
        )

    def limit_overrides(self) -> dict[str, dict[str, float]]:
        if "limits" not in self.data:
            return {}
        block = self.data["limits"]
        if not isinstance(block, Mapping):
            raise ProgramError(f"{self.data.at('limits')}'limits' must map joint names to {{velocity, acceleration, jerk}}")
        out = {}
        for joint, values in block.items():
            i = self.axis(joint, block)
            if not isinstance(values, Mapping):
                raise ProgramError(f"{block.at(joint)}limits of {joint!r} must be a mapping {{velocity, acceleration, jerk}}")
            values.check_keys(LIMIT_FIELDS, f"the limits of joint {joint!r}")
            out[str(joint)] = {key: positive(values, key, math.nan, self.scale[i]) for key in values}
        return out

    def cartesian_limits(self) -> CartesianLimits:
        base = CartesianLimits()
        if "cartesian" not in self.data:
            return base
        block = self.data["cartesian"]
        if not isinstance(block, Mapping):
            raise ProgramError(f"{self.data.at('cartesian')}'cartesian' must be a mapping")
        block.check_keys(CARTESIAN_FIELDS, "the cartesian limits")
        return CartesianLimits(
            velocity=positive(block, "velocity", base.velocity),
            acceleration=positive(block, "acceleration", base.acceleration),
            angular_velocity=positive(block, "angular_velocity", base.angular_velocity, self.to_rad),
            angular_acceleration=positive(block, "angular_acceleration", base.angular_acceleration, self.to_rad),
        )

    def axis(self, joint: Any, mapping: Mapping) -> int:
        if joint not in self.robot.joint_names:
            raise JointNotFound(str(joint), self.robot.joint_names, mapping.at(joint))
        return self.robot.joint_names.index(joint)

    def joints(self, value: Any, owner: Mapping, key: str, *, partial: bool) -> np.ndarray:
        """A joint configuration ``(n,)`` in SI units, checked against the limits.

        A list of n values, or a mapping of joint names (NaN for joints left out when
        ``partial``).
        """
        robot, n = self.robot, self.robot.n
        if isinstance(value, Mapping):
            q = np.full(n, np.nan)
            for joint, v in value.items():
                q[self.axis(joint, value)] = _number(v, value, joint)
            missing = [j for j, x in zip(robot.joint_names, q) if np.isnan(x)]
            if missing and not partial:
                raise ProgramError(f"{owner.at(key)}{key} misses joint(s) {', '.join(missing)}")
        elif isinstance(value, list):
            if len(value) != n:
                raise ProgramError(
                    f"{owner.at(key)}{key} must list {n} joint values ({', '.join(robot.joint_names)}), found {len(value)}"
                )
            q = np.array([_number(v, owner, key) for v in value])
        else:
            raise ProgramError(f"{owner.at(key)}{key} must be a list of {n} joint values or a mapping joint: value")
        q = q * self.scale
        self.check_limits(q, owner, key)
        return q

    def check_limits(self, q: np.ndarray, owner: Mapping, key: str) -> None:
        robot = self.robot
        for i, value in enumerate(q):
            if not np.isnan(value) and not robot.lower[i] - 1e-12 <= value <= robot.upper[i] + 1e-12:
                unit = self.unit if robot.joint_types[i] == "revolute" else "m"
                s = self.scale[i]
                what = "target" if key == "ptp" else key
                raise ProgramError(
                    f"{owner.at(key)}joint {robot.joint_names[i]!r} {what} {value / s:.6g} {unit} is outside its "
                    f"limits [{robot.lower[i] / s:.6g}, {robot.upper[i] / s:.6g}] {unit}"
                )

    def move(self, item: Any, index: int):
        data = self.data
        if not isinstance(item, Mapping):
            raise ProgramError(f"{data.at('moves')}move {index} must be a mapping such as {{ptp: [...]}}, found {item!r}")
        kinds = [k for k in item if k in MOVE_TYPES]
        if not kinds:
            other = next((k for k in item if k not in COMMON_FIELDS), None)
            raise ProgramError(
                f"{item.at(other)}move {index}: unknown move type {other!r} (moves: {', '.join(MOVE_TYPES)})"
            )
        if len(kinds) > 1:
            raise ProgramError(f"{item.at(kinds[1])}move {index}: one move per list item, found {', '.join(kinds)}")
        kind = kinds[0]
        item.check_keys(MOVE_FIELDS[kind], f"a {kind} move")
        return getattr(self, kind)(item, index)

    def wait(self, item: Mapping, index: int) -> Wait:
        duration = _number(item["wait"], item, "wait")
        if duration < 0:
            raise ProgramError(f"{item.at('wait')}wait must be a duration >= 0 [s], found {item['wait']!r}")
        return Wait(duration, where=item.at(None), index=index)

    def profile(self, item: Mapping) -> str:
        value = item.get("profile", self.data.get("profile", "trapezoid"))
        if value not in PROFILES:
            at = item.at("profile") if "profile" in item else self.data.at("profile")
            raise ProgramError(f"{at}profile must be one of {', '.join(PROFILES)}, found {value!r}")
        return value

    def frame(self, item: Mapping) -> str:
        return str(item.get("frame", self.data.get("frame", "tool")))

    def ptp(self, item: Mapping, index: int) -> Ptp:
        target = item["ptp"]
        config = item.get("config", "keep")
        if config not in ("keep", "any"):
            raise ProgramError(f"{item.at('config')}config must be 'keep' or 'any', found {config!r}")
        pose = joints = seed = None
        if isinstance(target, Mapping) and set(target) & POSE_FIELDS:
            pose = self.pose(target)
        else:
            joints = self.joints(target, item, "ptp", partial=True)
        if "seed" in item:
            seed = self.joints(item["seed"], item, "seed", partial=False)
        return Ptp(
            joints=joints, pose=pose, frame=self.frame(item), profile=self.profile(item), config=config, seed=seed,
            speed=fraction(item.get("speed", 1.0), item, "speed"),
            accel=fraction(item.get("accel", 1.0), item, "accel"),
            where=item.at(None), index=index,
        )

    def lin(self, item: Mapping, index: int) -> Lin:
        target = item["lin"]
        if not isinstance(target, Mapping):
            raise ProgramError(f"{item.at('lin')}lin needs a pose {{position, rpy | quaternion}} or {{translate}}")
        limits = self.cartesian
        for fraction_key, absolute_key in (("speed", "velocity"), ("accel", "acceleration")):
            if fraction_key in item and absolute_key in item:
                raise ProgramError(f"{item.at(absolute_key)}give {fraction_key} (a fraction) or {absolute_key} (absolute), not both")
        speed = fraction(item.get("speed", 1.0), item, "speed")
        accel = fraction(item.get("accel", 1.0), item, "accel")
        return Lin(
            pose=self.pose(target), frame=self.frame(item), profile=self.profile(item),
            velocity=positive(item, "velocity", speed * limits.velocity),
            acceleration=positive(item, "acceleration", accel * limits.acceleration),
            angular_velocity=positive(item, "angular_velocity", speed * limits.angular_velocity, self.to_rad),
            angular_acceleration=positive(item, "angular_acceleration", accel * limits.angular_acceleration, self.to_rad),
            jerk_time=self.jerk_time, where=item.at(None), index=index,
        )

    def pose(self, target: Mapping) -> Pose:
        target.check_keys(POSE_FIELDS, "a Cartesian pose")
        if "position" in target and "translate" in target:
            raise ProgramError(f"{target.at('translate')}give position (absolute) or translate (relative), not both")
        if "rpy" in target and "quaternion" in target:
            raise ProgramError(f"{target.at('quaternion')}give rpy or quaternion, not both")
        rotation = None
        if "rpy" in target:
            rotation = rpy_matrix(*(a * self.to_rad for a in target.vector("rpy", 3)))
        elif "quaternion" in target:
            x, y, z, w = target.vector("quaternion", 4)
            norm = math.sqrt(x * x + y * y + z * z + w * w)
            if abs(norm - 1.0) > 1e-6:
                raise ProgramError(f"{target.at('quaternion')}quaternion [x, y, z, w] must have norm 1, found {norm:.6g}")
            rotation = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
        position = np.array(target.vector("position", 3)) if "position" in target else None
        translate = np.array(target.vector("translate", 3)) if "translate" in target else None
        return Pose(position=position, rotation=rotation, translate=translate)

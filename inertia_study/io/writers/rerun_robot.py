"""The robot in 3D in a rerun recording, moving along the trajectory.

Two routes, chosen by the robot's description:

* URDF robots (files and example-robot-data): rerun's own URDF loader logs the meshes
  (``package://`` paths resolved through ``ROS_PACKAGE_PATH`` / ``AMENT_PREFIX_PATH``, which
  are pointed at example-robot-data's installed ``share`` folder) and
  ``rerun.urdf.UrdfJoint.compute_transform_columns`` animates every joint.
* any other Pinocchio model (YAML/DH, MJCF): the kinematic chain drawn from its geometry:
  one entity per joint (``<parent entity>/<joint>``) whose transform is the joint placement
  times the joint motion, a capsule from each joint frame to the next one and a sphere at
  each joint, in the axis' colour.

Both send whole columns (``send_columns``), never one sample at a time.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from inertia_study.model.robot import Robot

ENTITY_ROBOT = "/robot"
TRANSFORMS = "joint_transforms"
AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def package_path_env(urdf: Path) -> dict[str, str]:
    """``ROS_PACKAGE_PATH`` and ``AMENT_PREFIX_PATH`` extended so ``package://`` finds the meshes.

    example-robot-data installs its robots under ``<prefix>/share/example-robot-data/``; a
    URDF found below such a folder gets ``<prefix>/share`` (ROS 1 style, ``<entry>/<pkg>``)
    and ``<prefix>`` (ament style, ``<entry>/share/<pkg>``) added in front of the user's own.
    """
    env: dict[str, str] = {}
    for folder in Path(urdf).resolve().parents:
        if folder.parent.name == "share":
            share = folder.parent
            for key, entry in (("ROS_PACKAGE_PATH", share), ("AMENT_PREFIX_PATH", share.parent)):
                old = os.environ.get(key, "")
                env[key] = os.pathsep.join([str(entry), *([old] if old else [])])
            break
    return env


def is_urdf(robot: Robot) -> bool:
    """Whether the robot comes from a URDF file rerun can load."""
    return robot.source is not None and Path(robot.source).suffix.lower() == ".urdf" and Path(robot.source).is_file()


def quaternion_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(x, y, z, w)`` of a rotation matrix."""
    import pinocchio as pin

    return np.array(pin.Quaternion(np.asarray(R, dtype=float)).coeffs())  # x, y, z, w


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions ``(..., 4)`` in ``(x, y, z, w)`` order."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)


def rotation_z_to(direction: np.ndarray) -> np.ndarray:
    """Quaternion ``(x, y, z, w)`` turning +z onto the unit vector ``direction``."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, direction)
    s, c = np.linalg.norm(axis), float(z @ direction)
    if s < 1e-12:
        return np.array([0.0, 0.0, 0.0, 1.0]) if c > 0 else np.array([1.0, 0.0, 0.0, 0.0])
    angle = np.arctan2(s, c)
    return np.r_[axis / s * np.sin(angle / 2), np.cos(angle / 2)]


def joint_transforms(rotation: np.ndarray, translation: np.ndarray, kind: str, axis: np.ndarray,
                     values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Child-to-parent transforms of a 1-DoF joint at ``values`` ``(k,)`` [rad or m].

    The joint frame sits at ``(rotation, translation)`` in its parent; it turns about (or
    slides along) the unit ``axis`` given in the joint frame. Returns translations ``(k, 3)``
    [m] and quaternions ``(k, 4)`` ``(x, y, z, w)``.
    """
    base = quaternion_from_matrix(rotation)
    count = len(values)
    offsets = np.repeat(np.asarray(translation, dtype=float)[None], count, axis=0)
    if kind == "prismatic":
        return offsets + values[:, None] * (rotation @ axis), np.repeat(base[None], count, axis=0)
    half = values[:, None] / 2
    motion = np.hstack([axis * np.sin(half), np.cos(half)])
    return offsets, quaternion_multiply(np.broadcast_to(base, motion.shape), motion)


def joint_motion(model, jid: int) -> tuple[str, np.ndarray]:
    """``("revolute" | "prismatic", unit axis)`` of a 1-DoF Pinocchio joint in its own frame."""
    joint = model.joints[jid]
    short = joint.shortname()
    kind = "prismatic" if short.startswith("JointModelP") else "revolute"
    if "Unaligned" in short:
        return kind, np.asarray(joint.extract().axis, dtype=float)
    letter = short.removeprefix("JointModelRUB").removeprefix("JointModelR").removeprefix("JointModelP")[-1]
    return kind, np.array(AXES[letter])


def safe(name: str) -> str:
    """A joint name usable as one entity-path part."""
    return re.sub(r"[^A-Za-z0-9_\-]", "_", name) or "joint"


class ChainRobot:
    """A Pinocchio chain drawn as capsules and spheres, one entity per joint."""

    def __init__(self, robot: Robot, colors: np.ndarray, *, root: str = ENTITY_ROBOT) -> None:
        model = robot.model
        self.robot = robot
        self.colors = colors
        self.root = root
        self.paths = {0: f"{root}/base"}
        for jid in range(1, model.njoints):
            self.paths[jid] = f"{self.paths[model.parents[jid]]}/{safe(model.names[jid])}"
        self.segments = self._segments()
        total = sum(np.linalg.norm(end) for ends in self.segments.values() for end in ends)
        self.radius = float(np.clip(0.03 * total, 0.01, 0.06))

    def _segments(self) -> dict[int, list[np.ndarray]]:
        """Per joint (0 = base), the far ends of its link's segments in its frame [m]."""
        model = self.robot.model
        ends: dict[int, list[np.ndarray]] = {jid: [] for jid in range(model.njoints)}
        for jid in range(1, model.njoints):
            ends[model.parents[jid]].append(np.array(model.jointPlacements[jid].translation))
        for frame in model.frames:
            if frame.parentJoint > 0 and not any(model.parents[j] == frame.parentJoint for j in range(1, model.njoints)):
                ends[frame.parentJoint].append(np.array(frame.placement.translation))
        return {jid: [e for e in points if np.linalg.norm(e) > 1e-6] for jid, points in ends.items()}

    hidden: tuple[str, ...] = ()

    def log_static(self, rec) -> None:
        """The links and joints, static, in each joint's entity."""
        import rerun as rr

        rec.log(self.root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, strict=True)
        grey = np.array([150, 150, 150])
        for jid, path in self.paths.items():
            color = grey if jid == 0 else self.colors[jid - 1]
            ends = self.segments[jid]
            if ends:
                rec.log(f"{path}/link", rr.Capsules3D(
                    lengths=[float(np.linalg.norm(e)) for e in ends],
                    radii=[self.radius] * len(ends),
                    translations=[[0.0, 0.0, 0.0]] * len(ends),
                    quaternions=[rotation_z_to(e / np.linalg.norm(e)) for e in ends],
                    colors=[color] * len(ends),
                ), static=True, strict=True)
            if jid > 0:
                rec.log(f"{path}/joint", rr.Points3D([[0.0, 0.0, 0.0]], radii=[1.5 * self.radius], colors=[color],
                                                      labels=[self.robot.model.names[jid]], show_labels=False),
                        static=True, strict=True)

    def send(self, rec, index, q: np.ndarray) -> None:
        """Every joint's transform at the samples of ``q`` ``(k, n)``; ``index`` is the time column."""
        import rerun as rr

        model = self.robot.model
        for axis, jid in enumerate(range(1, model.njoints)):
            placement = model.jointPlacements[jid]
            kind, u = joint_motion(model, jid)
            translation, quaternion = joint_transforms(placement.rotation, placement.translation, kind, u, q[:, axis])
            rec.send_columns(self.paths[jid], indexes=[index],
                             columns=rr.Transform3D.columns(translation=translation, quaternion=quaternion),
                             strict=True)


class UrdfRobot:
    """A URDF robot with its meshes, loaded by rerun, joints animated by ``UrdfTree``."""

    def __init__(self, robot: Robot, *, root: str = ENTITY_ROBOT) -> None:
        import rerun.urdf as rru

        assert robot.source is not None, "a URDF robot is read from its file"
        self.robot = robot
        self.source = Path(robot.source)
        self.root = root
        self.tree = rru.UrdfTree.from_file_path(self.source, entity_path_prefix=root.strip("/"))
        self.joints = {joint.name: joint for joint in self.tree.joints()}
        self.hidden = (f"{root}/{self.tree.name}/collision_geometries/**",)  # the visual meshes are shown
        self._framed: set[str] = set()

    def log_static(self, rec) -> None:
        """Meshes and fixed transforms (``package://`` resolved via example-robot-data)."""
        import rerun as rr

        rec.log(self.root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, strict=True)
        saved = {key: os.environ.get(key) for key in ("ROS_PACKAGE_PATH", "AMENT_PREFIX_PATH")}
        os.environ.update(package_path_env(self.source))
        try:
            self.tree.log_urdf_to_recording(rec)
        finally:
            for key, value in saved.items():
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value

    def send(self, rec, index, q: np.ndarray) -> None:
        """Every moving joint's transform at the samples of ``q`` ``(k, n)``.

        The same transforms as ``UrdfJoint.compute_transform_columns``, computed with numpy
        from the joint's origin and axis (that method takes Python lists, 20 us a sample).
        """
        import pinocchio as pin
        import rerun as rr

        for axis, name in enumerate(self.robot.joint_names):
            joint = self.joints.get(name)
            if joint is None or joint.joint_type not in ("revolute", "continuous", "prismatic"):
                continue
            kind = "prismatic" if joint.joint_type == "prismatic" else "revolute"
            rotation = pin.rpy.rpyToMatrix(*joint.origin_rpy)
            u = np.asarray(joint.axis, dtype=float)
            translation, quaternion = joint_transforms(rotation, np.asarray(joint.origin_xyz), kind,
                                                       u / np.linalg.norm(u), q[:, axis])
            entity = f"{self.root}/{TRANSFORMS}/{safe(name)}"
            if entity not in self._framed:  # the frames once, static: a string per row was most of the file
                rec.log(entity, rr.Transform3D.from_fields(parent_frame=joint.parent_link, child_frame=joint.child_link),
                        static=True, strict=True)
                self._framed.add(entity)
            columns = rr.Transform3D.columns(translation=translation, quaternion=quaternion)
            rec.send_columns(entity, indexes=[index], columns=columns, strict=True)


def reach(robot: Robot) -> float:
    """Sum of the joint offsets [m]: a length scale of the robot for the camera."""
    model = robot.model
    return sum((float(np.linalg.norm(model.jointPlacements[j].translation)) for j in range(1, model.njoints)), 0.0) or 1.0


def eye_controls(robot: Robot):
    """A camera that frames the whole robot from the front right, z up."""
    import rerun.blueprint as rrb

    size = reach(robot)
    return rrb.EyeControls3D(position=[0.7 * size, -0.9 * size, 0.6 * size], look_target=[0.0, 0.0, 0.3 * size],
                             eye_up=[0.0, 0.0, 1.0])


def robot_drawing(robot: Robot, colors: np.ndarray) -> ChainRobot | UrdfRobot:
    """The 3D drawing of ``robot``: its URDF meshes when it has them, else its chain."""
    if is_urdf(robot):
        return UrdfRobot(robot)
    return ChainRobot(robot, colors)

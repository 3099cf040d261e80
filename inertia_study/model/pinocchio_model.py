"""A Pinocchio model as this package sees it: joint kinds, configurations, the Robot around it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from inertia_study.errors import DescriptionError, UnsupportedModel
from inertia_study.model.drives import Drives
from inertia_study.model.limits import MAX_JOINTS, MAX_MAGNITUDE
from inertia_study.model.robot import Robot

REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
            "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned")


PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


FREE_FLYER = "JointModelFreeFlyer"


BASE_AXES = ("base_x", "base_y", "base_z", "base_rx", "base_ry", "base_rz")


def robot_from_model(model: pin.Model, *, name: str, kind: str, source: Path | None) -> Robot:
    """Wrap a Pinocchio model of 1-DoF revolute and prismatic joints as a :class:`Robot`.

    A free-flyer first joint (a floating base) becomes the six base axes :data:`BASE_AXES`
    in front of the joints (see :class:`~inertia_study.robot.Robot`).
    """
    floating = model.njoints > 1 and model.joints[1].shortname() == FREE_FLYER
    names = list(BASE_AXES) if floating else []
    types = ["prismatic"] * 3 + ["revolute"] * 3 if floating else []
    for jid in range(2 if floating else 1, model.njoints):
        joint = model.joints[jid]
        short = joint.shortname()
        if short in REVOLUTE:
            types.append("revolute")
        elif short in PRISMATIC:
            types.append("prismatic")
        else:
            raise UnsupportedModel(
                f"{source or name}: joint {model.names[jid]!r} is a {short}; only 1-DoF revolute and "
                "prismatic joints are supported (and a free-flyer root)"
            )
        names.append(model.names[jid])
    lower = np.full(len(names), -np.inf)
    upper = np.full(len(names), np.inf)
    velocity = np.full(len(names), np.nan)
    for jid in range(2 if floating else 1, model.njoints):  # the base axes have no limits
        joint = model.joints[jid]
        axis = joint.idx_v
        if joint.nq == 1:  # unbounded joints (nq = 2) have no position limits
            lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            if lo < hi and np.isfinite(lo) and np.isfinite(hi) and max(abs(lo), abs(hi)) < 1e10:
                lower[axis], upper[axis] = lo, hi
        vel = model.velocityLimit[joint.idx_v]
        if np.isfinite(vel) and 0 < vel < 1e10:
            velocity[axis] = vel
    MAX_JOINTS.check(len(names), f"{source or name}: the model has ")
    if not names:
        raise DescriptionError(f"{source or name}: the model has no movable joint (only fixed ones): there is no "
                               "inertia matrix to study")
    check_inertias(model, source or name)
    check_moving_mass(model, source or name)
    model.armature[:] = 0.0
    return Robot(
        name=name,
        model=model,
        joint_names=tuple(names),
        joint_types=tuple(types),
        lower=lower,
        upper=upper,
        max_velocity=velocity,
        drives=Drives.none(len(names)),
        kind=kind,
        source=source,
        base_dofs=6 if floating else 0,
    )


def check_inertias(model: pin.Model, where: Path | str) -> None:
    """Reject bodies with negative mass or a rotational inertia that is not positive definite."""
    for jid in range(1, model.njoints):
        inertia = model.inertias[jid]
        values = np.r_[inertia.mass, inertia.lever, inertia.inertia.ravel()]
        if not np.all(np.abs(values) <= MAX_MAGNITUDE):
            raise DescriptionError(
                f"{where}: the bodies on joint {model.names[jid]!r} have a mass, centre of mass or inertia beyond "
                f"{MAX_MAGNITUDE:g} in SI units (mass {inertia.mass:.3g} kg): not a robot's link"
            )
        moments = np.linalg.eigvalsh(inertia.inertia)
        if inertia.mass < 0 or (inertia.mass > 0 and moments.min() <= 1e-12 * max(1.0, moments.max())):
            raise DescriptionError(
                f"{where}: the bodies on joint {model.names[jid]!r} have mass {inertia.mass:.6g} kg and "
                f"principal moments {np.array2string(moments, precision=6)} kg m^2 about their centre of mass: "
                "not a physical rigid body"
            )


def check_moving_mass(model: pin.Model, where: Path | str) -> None:
    """Reject a joint that moves no mass (every body beyond it massless): its row of H would be zero.

    Such an H is singular: effective inertias of 0, couplings and ratios divided by 0.
    """
    subtree = [float(model.inertias[jid].mass) for jid in range(model.njoints)]
    for jid in range(model.njoints - 1, 0, -1):
        subtree[model.parents[jid]] += subtree[jid]
    massless = [model.names[jid] for jid in range(1, model.njoints) if not subtree[jid] > 0]
    if massless:
        every = "every joint" if len(massless) == model.njoints - 1 else f"joint(s) {', '.join(map(repr, massless))}"
        raise DescriptionError(
            f"{where}: {every} moves no mass (every body beyond it is massless), so H has a zero row: "
            "give the links their masses and inertias"
        )


def rotation_vector_quaternion(r: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(T, 4)`` as ``(x, y, z, w)`` of rotation vectors ``r`` ``(T, 3)`` [rad]."""
    angle = np.linalg.norm(r, axis=1)
    half = 0.5 * angle
    scale = np.where(angle > 1e-8, np.sin(half) / np.where(angle > 1e-8, angle, 1.0), 0.5 - angle**2 / 48.0)
    return np.column_stack([r * scale[:, None], np.cos(half)])


def pinocchio_configuration(model, q: np.ndarray) -> np.ndarray:
    """Pinocchio configurations ``(T, nq)`` from joint coordinates ``(T, nv)``.

    Unbounded revolute joints store ``(cos q, sin q)``; every other 1-DoF joint stores q. A
    free-flyer root takes the base axes' coordinates: position ``(x, y, z)`` [m] and rotation
    vector ``(rx, ry, rz)`` [rad], stored as position and unit quaternion.
    """
    out = np.empty((q.shape[0], model.nq))
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        axis = joint.idx_v
        if joint.shortname() == "JointModelFreeFlyer":
            out[:, joint.idx_q:joint.idx_q + 3] = q[:, axis:axis + 3]
            out[:, joint.idx_q + 3:joint.idx_q + 7] = rotation_vector_quaternion(q[:, axis + 3:axis + 6])
        elif joint.nq == 2:
            out[:, joint.idx_q] = np.cos(q[:, axis])
            out[:, joint.idx_q + 1] = np.sin(q[:, axis])
        else:
            out[:, joint.idx_q] = q[:, axis]
    return out


def last_body_frame(model: pin.Model) -> str:
    """The frame of the last joint's child body, the default tool frame.

    The first ``BODY`` frame on the model's last joint (URDF, MJCF); else its first
    operational frame (a YAML description's ``link<n>``, the DH frame of the last link); else
    the joint's own frame.
    """
    last = model.njoints - 1
    attached = [frame for frame in model.frames if frame.parentJoint == last]
    for kind in (pin.FrameType.BODY, pin.FrameType.OP_FRAME):
        for frame in attached:
            if frame.type == kind:
                return str(frame.name)
    return str(model.names[last])

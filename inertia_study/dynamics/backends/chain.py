"""A Pinocchio model flattened into plain arrays, the input of the compiled kernels.

Only 1-DoF joints (revolute or prismatic, any fixed axis) appear, so joint ``j`` (0-based)
is axis ``j`` and coordinate ``j``; ``parent[j]`` is -1 for a joint on the base. A free-flyer
root (a floating base) is not a joint of the chain: its body is kept in ``base`` and the
joints it carries have parent -1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inertia_study.model.pinocchio_model import PRISMATIC, REVOLUTE


@dataclass(frozen=True)
class Chain:
    """Kinematic tree and inertias as arrays (all ``float64``, SI units).

    Attributes:
        parent: ``(n,)`` parent joint index, -1 for the base.
        prismatic: ``(n,)`` 1 for prismatic joints, 0 for revolute.
        axis: ``(n, 3)`` unit joint axis in the joint frame.
        placement_rotation: ``(n, 3, 3)`` rotation of the joint frame in its parent's frame.
        placement_translation: ``(n, 3)`` origin of the joint frame in its parent's frame [m].
        mass: ``(n,)`` mass of the bodies the joint carries [kg].
        lever: ``(n, 3)`` their centre of mass in the joint frame [m].
        inertia: ``(n, 3, 3)`` their rotational inertia about the centre of mass [kg m^2].
        base: ``(mass, lever, inertia)`` of the floating base body in its own frame (same
            meanings), or ``None`` for a fixed base.

    """

    parent: np.ndarray
    prismatic: np.ndarray
    axis: np.ndarray
    placement_rotation: np.ndarray
    placement_translation: np.ndarray
    mass: np.ndarray
    lever: np.ndarray
    inertia: np.ndarray
    base: tuple[float, np.ndarray, np.ndarray] | None = None

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.parent)


def joint_axis(short: str, joint) -> np.ndarray:
    """Unit axis of a 1-DoF Pinocchio joint in its own frame."""
    last = short[-1]
    if last in "XYZ" and not short.endswith("Unaligned"):
        axis = np.zeros(3)
        axis["XYZ".index(last)] = 1.0
        return axis
    return np.array(joint.extract().axis, dtype=float)


FREE_FLYER = "JointModelFreeFlyer"


def is_floating(model) -> bool:
    """True when the model's first joint is a free flyer (a floating base)."""
    return model.njoints > 1 and model.joints[1].shortname() == FREE_FLYER


def chain_from_model(model) -> Chain:
    """Flatten a model whose joints are all 1-DoF revolute or prismatic.

    A free-flyer first joint is allowed: it becomes ``base`` and is left out of the arrays.
    """
    first = 2 if is_floating(model) else 1
    n = model.njoints - first
    parent = np.array([max(model.parents[j] - first, -1) for j in range(first, model.njoints)], dtype=np.int64)
    prismatic = np.zeros(n, dtype=np.int64)
    axis = np.zeros((n, 3))
    rotation = np.zeros((n, 3, 3))
    translation = np.zeros((n, 3))
    mass = np.zeros(n)
    lever = np.zeros((n, 3))
    inertia = np.zeros((n, 3, 3))
    for k, j in enumerate(range(first, model.njoints)):
        joint = model.joints[j]
        short = joint.shortname()
        if short not in REVOLUTE + PRISMATIC:
            raise ValueError(f"joint {model.names[j]!r} ({short}) is not a 1-DoF joint")
        prismatic[k] = short in PRISMATIC
        axis[k] = joint_axis(short, joint)
        placement = model.jointPlacements[j]
        rotation[k] = placement.rotation
        translation[k] = placement.translation
        body = model.inertias[j]
        mass[k] = body.mass
        lever[k] = body.lever
        inertia[k] = body.inertia
    base = None
    if first == 2:
        body = model.inertias[1]
        base = (float(body.mass), np.array(body.lever), np.array(body.inertia))
    return Chain(parent, prismatic, axis, rotation, translation, mass, lever, inertia, base)

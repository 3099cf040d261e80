"""Random robots with physically valid inertias, for cross-checks and operation counts.

Pure: builds Pinocchio models in memory from a seed; nothing is read or written.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from inertia_study.model.dh import dh_split
from inertia_study.model.pinocchio_model import robot_from_model
from inertia_study.model.robot import Robot

AXIS_JOINTS = {
    ("revolute", 0): pin.JointModelRX, ("revolute", 1): pin.JointModelRY, ("revolute", 2): pin.JointModelRZ,
    ("prismatic", 0): pin.JointModelPX, ("prismatic", 1): pin.JointModelPY, ("prismatic", 2): pin.JointModelPZ,
}


def random_inertia(rng: np.random.Generator) -> pin.Inertia:
    """A box-like body with random mass, centre of mass and principal axes.

    Mass in [0.1, 10] kg, centre of mass within 0.3 m of the frame, principal moments of a box
    with sides in [0.02, 0.5] m (triangle inequality holds), principal axes randomly rotated.
    """
    mass = rng.uniform(0.1, 10.0)
    a, b, c = rng.uniform(0.02, 0.5, 3)
    principal = mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    R = pin.Quaternion(rng.normal(size=4)).normalized().matrix()
    return pin.Inertia(mass, rng.uniform(-0.3, 0.3, 3), R @ np.diag(principal) @ R.T)


def random_dh_model(n: int, *, seed: int, prismatic: float = 0.3, convention: str = "modified_dh") -> pin.Model:
    """A serial chain of ``n`` joints with random DH parameters and inertias.

    Args:
        n: number of joints.
        seed: random seed.
        prismatic: probability that a joint is prismatic (the first is always revolute).
        convention: ``standard_dh`` or ``modified_dh``.

    """
    rng = np.random.default_rng(seed)
    model = pin.Model()
    model.name = f"random-dh-{n}-{seed}"
    parent, post = 0, pin.SE3.Identity()
    for j in range(n):
        a, d = rng.uniform(-0.5, 0.5, 2)
        alpha, theta = rng.uniform(-np.pi, np.pi, 2)
        pre, new_post = dh_split(convention, a, alpha, d, theta)
        kind = "prismatic" if j > 0 and rng.random() < prismatic else "revolute"
        joint = pin.JointModelPZ() if kind == "prismatic" else pin.JointModelRZ()
        jid = model.addJoint(parent, joint, post * pre, f"j{j + 1}")
        model.appendBodyToJoint(jid, random_inertia(rng), new_post)
        parent, post = jid, new_post
    return model


def random_axis_joint(rng: np.random.Generator, kind: str):
    """A joint about (or along) x, y, z or a random unit axis."""
    choice = rng.integers(4)
    if choice < 3:
        return AXIS_JOINTS[(kind, int(choice))]()
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return pin.JointModelRevoluteUnaligned(axis) if kind == "revolute" else pin.JointModelPrismaticUnaligned(axis)


def random_tree_model(n: int, *, seed: int, prismatic: float = 0.3, branching: float = 0.4,
                      floating: bool = False) -> pin.Model:
    """A kinematic tree of ``n`` joints with random axes, placements and inertias.

    Each joint hangs from the previous one, or with probability ``branching`` from a random
    joint on the path from the base to it (or the base), which keeps the joints in
    depth-first order as Pinocchio requires (its CRBA assumes contiguous subtrees). With
    ``floating`` the root is a free flyer with a body.
    """
    rng = np.random.default_rng(seed)
    model = pin.Model()
    model.name = f"random-tree-{n}-{seed}"
    first = 0
    if floating:
        first = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
        model.appendBodyToJoint(first, random_inertia(rng), pin.SE3.Identity())
    path = [first]  # from the root to the last joint added
    for j in range(n):
        at = len(path) - 1 if rng.random() > branching else int(rng.integers(len(path)))
        parent = path[at]
        kind = "prismatic" if rng.random() < prismatic else "revolute"
        placement = pin.SE3(pin.Quaternion(rng.normal(size=4)).normalized().matrix(), rng.uniform(-0.5, 0.5, 3))
        jid = model.addJoint(parent, random_axis_joint(rng, kind), placement, f"j{j + 1}")
        model.appendBodyToJoint(jid, random_inertia(rng), pin.SE3.Identity())
        path = path[: at + 1] + [jid]
    return model


def random_robot(model: pin.Model) -> Robot:
    """Wrap a random model as a :class:`Robot` (no limits, no drives)."""
    return robot_from_model(model, name=model.name, kind="random", source=None)

"""Robot descriptions in YAML: Denavit-Hartenberg kinematics, link inertias, drive trains.

The schema is documented in docs/robot-format.md. Angles use the file's ``angle_unit``
(``deg`` or ``rad``); lengths are in [m], masses in [kg], inertias in [kg m^2].

Both DH conventions map onto a Pinocchio chain of 1-DoF joints about (or along) z:

* standard DH, ``T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``: joint i moves about
  z_{i-1}; the link frame i sits at the far end of link i, reached by ``Tx(a_i) Rx(alpha_i)``
  from the moving joint frame.
* modified DH (Craig; Khalil-Kleinfinger with a = d_KK, d = r_KK),
  ``T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)``: row i holds alpha_{i-1} and a_{i-1};
  the link frame is the moving joint frame.

``theta`` is the joint angle offset of a revolute joint (its fixed angle for a prismatic one);
``d`` is the fixed offset of a revolute joint (the position offset of a prismatic one).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from inertia_study.io.readers.drives_yaml import drives_from_blocks, parse_drive
from inertia_study.io.readers.yaml_loader import Mapping, load_yaml
from inertia_study.model.dh import dh_split
from inertia_study.model.limits import MAX_JOINTS
from inertia_study.model.pinocchio_model import check_inertias, check_moving_mass
from inertia_study.model.robot import Robot

TOP_FIELDS = {"name", "description", "convention", "angle_unit", "gravity", "joints", "sources",
              "notes", "base", "tool"}
JOINT_FIELDS = {"name", "type", "dh", "limits", "link", "drive", "note"}
LINK_FIELDS = {"mass", "com", "inertia", "inertia_about", "note"}
INERTIA_KEYS = ("xx", "yy", "zz", "xy", "xz", "yz")


def link_inertia(link: Mapping, joint: str) -> tuple[pin.Inertia, str | None]:
    """The spatial inertia of a link in its link frame, checked for physical validity.

    Returns the inertia and a note when the tensor is positive definite but breaks the
    triangle inequality (some published data sets do; the computation still runs).
    """
    what = f"the link of joint {joint!r}"
    link.check_keys(LINK_FIELDS, what)
    mass = link.number("mass", what=what)
    if mass < 0:
        raise link.fail("mass", f"mass of the link of joint {joint!r} must be >= 0, found {mass}")
    com = np.array(link.vector("com", 3, [0.0, 0.0, 0.0]))
    tensor = inertia_tensor(link, joint)
    about = link.get("inertia_about", "com")
    if about not in ("com", "frame"):
        raise link.fail("inertia_about", f"inertia_about must be 'com' or 'frame', found {about!r}")
    if about == "frame":  # parallel-axis theorem: I_frame = I_com + m (|c|^2 E - c c^T)
        tensor = tensor - mass * (com @ com * np.eye(3) - np.outer(com, com))
    note = check_inertia(tensor, mass, link, joint, about)
    return pin.Inertia(mass, com, tensor), note


def inertia_tensor(link: Mapping, joint: str) -> np.ndarray:
    """The 3x3 tensor from ``{xx, yy, zz, xy, xz, yz}`` (products default to 0) [kg m^2]."""
    value = link.get("inertia", None)
    if value is None:
        return np.zeros((3, 3))
    if not isinstance(value, Mapping):
        raise link.fail("inertia", f"inertia of joint {joint!r} must be a mapping {{xx, yy, zz, xy, xz, yz}}")
    value.check_keys(set(INERTIA_KEYS), f"the inertia of joint {joint!r}")
    xx, yy, zz = (value.number(k, what=f"the inertia of joint {joint!r}") for k in INERTIA_KEYS[:3])
    xy, xz, yz = (value.number(k, 0.0) for k in INERTIA_KEYS[3:])
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def check_inertia(tensor: np.ndarray, mass: float, link: Mapping, joint: str, about: str) -> str | None:
    """Reject a rotational inertia about the centre of mass that no body can have.

    A body with mass needs a positive definite tensor whose principal moments satisfy the
    triangle inequality; a massless link may have none (zero tensor) or a positive
    semi-definite one.
    """
    moments = np.linalg.eigvalsh(tensor)
    scale = max(1.0, float(np.abs(moments).max()))
    tol = 1e-12 * scale
    ok = moments.min() > tol if mass > 0 else moments.min() >= -tol
    suffix = " (after moving it from the link frame to the centre of mass)" if about == "frame" else ""
    if not ok:
        raise link.fail(
            "inertia",
            f"inertia tensor of the link of joint {joint!r} is not positive definite{suffix}: "
            f"principal moments {np.array2string(moments, precision=6)} kg m^2",
        )
    a, b, c = moments
    if mass > 0 and a + b < c - tol:
        return (
            f"{link.at('inertia')}inertia tensor of the link of joint {joint!r} breaks the triangle "
            f"inequality{suffix} (principal moments {np.array2string(moments, precision=6)} kg m^2): "
            "no rigid body has it"
        )
    return None


def parse_limits(joint: Mapping, name: str, scale: float) -> tuple[float, float, float]:
    """``(lower, upper, velocity)`` of a joint in SI units; infinite or NaN when not given."""
    limits = joint.get("limits")
    if limits is None:
        return -math.inf, math.inf, math.nan
    if not isinstance(limits, Mapping):
        raise joint.fail("limits", f"'limits' of joint {name!r} must be a mapping {{lower, upper, velocity}}")
    limits.check_keys({"lower", "upper", "velocity"}, f"the limits of joint {name!r}")
    lower = limits.number("lower", -math.inf) * scale
    upper = limits.number("upper", math.inf) * scale
    if lower >= upper:
        raise limits.fail("lower", f"joint {name!r}: lower limit must be below the upper limit")
    velocity = limits.number("velocity", math.nan) * scale
    if velocity <= 0:
        raise limits.fail("velocity", f"joint {name!r}: velocity limit must be > 0")
    return lower, upper, velocity


def load_robot_yaml(path: Path) -> Robot:
    """Read a DH robot description into a :class:`Robot`."""
    data = load_yaml(path)
    data.check_keys(TOP_FIELDS, "a robot description", anchors=True)
    convention = data.require("convention", "a robot description")
    if convention not in ("standard_dh", "modified_dh"):
        raise data.fail("convention", f"convention must be 'standard_dh' or 'modified_dh', found {convention!r}")
    unit = data.require("angle_unit", "a robot description")
    if unit not in ("deg", "rad"):
        raise data.fail("angle_unit", f"angle_unit must be 'deg' or 'rad', found {unit!r}")
    to_rad = math.pi / 180.0 if unit == "deg" else 1.0
    joints = data.require("joints", "a robot description")
    if not isinstance(joints, list) or not joints:
        raise data.fail("joints", "'joints' must be a non-empty list")

    model = pin.Model()
    model.name = str(data.get("name", path.stem))
    model.gravity.linear = np.array(data.vector("gravity", 3, [0.0, 0.0, -9.81]))
    names: list[str] = []
    types: list[str] = []
    lower, upper, velocity = [], [], []
    drive_blocks: dict[str, dict[str, float]] = {}
    notes: list[str] = []
    parent = 0
    post = pin.SE3.Identity()
    for index, joint in enumerate(joints, start=1):
        if not isinstance(joint, Mapping):
            raise data.fail("joints", f"joint {index} must be a mapping")
        joint.check_keys(JOINT_FIELDS, f"joint {index}")
        name = str(joint.require("name", f"joint {index}"))
        if name in names:
            raise joint.fail("name", f"duplicate joint name {name!r}")
        kind = joint.require("type", f"joint {name!r}")
        if kind not in ("revolute", "prismatic"):
            raise joint.fail("type", f"type of joint {name!r} must be 'revolute' or 'prismatic', found {kind!r}")
        dh = joint.require("dh", f"joint {name!r}")
        if not isinstance(dh, Mapping):
            raise joint.fail("dh", f"'dh' of joint {name!r} must be a mapping {{a, alpha, d, theta}}")
        dh.check_keys({"a", "alpha", "d", "theta"}, f"the DH row of joint {name!r}")
        what = f"the DH row of joint {name!r}"
        pre, new_post = dh_split(
            convention,
            dh.number("a", what=what),
            dh.number("alpha", what=what) * to_rad,
            dh.number("d", what=what),
            dh.number("theta", 0.0) * to_rad,
        )
        joint_model = pin.JointModelRZ() if kind == "revolute" else pin.JointModelPZ()
        lo, hi, vel = parse_limits(joint, name, to_rad if kind == "revolute" else 1.0)
        jid = model.addJoint(parent, joint_model, post * pre, name)
        link = joint.get("link")
        if link is not None:
            if not isinstance(link, Mapping):
                raise joint.fail("link", f"'link' of joint {name!r} must be a mapping")
            inertia, note = link_inertia(link, name)
            model.appendBodyToJoint(jid, inertia, new_post)
            if note:
                notes.append(note)
        model.addFrame(pin.Frame(f"link{index}", jid, parent, new_post, pin.FrameType.OP_FRAME))
        if "drive" in joint:
            if not isinstance(joint["drive"], Mapping):
                raise joint.fail("drive", f"'drive' of joint {name!r} must be a mapping")
            drive_blocks[name] = parse_drive(joint["drive"], name)
        names.append(name)
        types.append(kind)
        lower.append(lo)
        upper.append(hi)
        velocity.append(vel)
        parent, post = jid, new_post
    model.addFrame(pin.Frame("tool", parent, parent, post, pin.FrameType.OP_FRAME))
    model.lowerPositionLimit = np.array(lower)
    model.upperPositionLimit = np.array(upper)
    MAX_JOINTS.check(len(names), f"{path}: the robot has ")
    check_inertias(model, path)
    check_moving_mass(model, path)
    joint_names = tuple(names)
    return Robot(
        name=path.stem,
        model=model,
        joint_names=joint_names,
        joint_types=tuple(types),
        lower=np.array(lower),
        upper=np.array(upper),
        max_velocity=np.array(velocity),
        drives=drives_from_blocks(drive_blocks, joint_names, str(path) if drive_blocks else None),
        kind="yaml",
        source=path,
        notes=tuple(notes),
    )

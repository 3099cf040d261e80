"""Drive-train data in YAML: the ``drive:`` block of a robot description, or an overlay file.

An overlay (``--drives FILE``) gives drive trains for robots whose description has none
(URDF, MJCF, example-robot-data)::

    source: "where the numbers come from"
    drives:
      shoulder_pan_joint: {gear_ratio: 101, rotor_inertia: 3.3e-5, max_torque: 1.3}

Fields of one drive, all on the motor side of the gearbox:
``gear_ratio`` [-] (motor angle / joint angle, signed, not 0), ``rotor_inertia`` [kg m^2],
``rated_torque`` and ``max_torque`` [N m], ``max_speed_rpm`` [rev/min], ``viscous``
[N m s/rad] and ``coulomb`` [N m] friction; and the gearbox ``efficiency`` in (0, 1] [-]
(default 1, lossless).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from inertia_study.errors import JointNotFound
from inertia_study.io.readers.yaml_loader import Mapping, load_yaml
from inertia_study.model.drives import RPM, Drives, referral_problem

DRIVE_FIELDS = {
    "gear_ratio",
    "rotor_inertia",
    "rated_torque",
    "max_torque",
    "max_speed_rpm",
    "viscous",
    "coulomb",
    "efficiency",
    "note",
}


def parse_drive(block: Mapping, joint: str) -> dict[str, float]:
    """Validate one drive block; returns SI values keyed like :class:`Drives` fields."""
    what = f"the drive of joint {joint!r}"
    block.check_keys(DRIVE_FIELDS, what)
    gear = block.number("gear_ratio", what=what)
    if gear == 0.0:
        raise block.fail("gear_ratio", f"gear_ratio of joint {joint!r} must not be 0")
    values = {
        "gear_ratio": gear,
        "rotor_inertia": block.number("rotor_inertia", 0.0),
        "rated_torque": block.number("rated_torque", np.nan),
        "max_torque": block.number("max_torque", np.nan),
        "max_speed": block.number("max_speed_rpm", np.nan) * RPM,
        "viscous": block.number("viscous", 0.0),
        "coulomb": block.number("coulomb", 0.0),
        "efficiency": block.number("efficiency", 1.0),
    }
    for key, label in (
        ("rotor_inertia", "rotor_inertia"),
        ("viscous", "viscous"),
        ("coulomb", "coulomb"),
    ):
        if values[key] < 0:
            raise block.fail(label, f"{label} of joint {joint!r} must be >= 0, found {values[key]}")
    problem = referral_problem(gear, values["rotor_inertia"])
    if problem:
        raise block.fail("gear_ratio", f"drive of joint {joint!r}: {problem}")
    for key, label in (
        ("rated_torque", "rated_torque"),
        ("max_torque", "max_torque"),
        ("max_speed", "max_speed_rpm"),
    ):
        if values[key] <= 0:
            raise block.fail(label, f"{label} of joint {joint!r} must be > 0, found {block[label]}")
    if not 0.0 < values["efficiency"] <= 1.0:
        raise block.fail("efficiency", f"efficiency of joint {joint!r} must lie in (0, 1], found {block['efficiency']}")
    return values


def drives_from_blocks(
    blocks: dict[str, dict[str, float]], joint_names: tuple[str, ...], source: str | None
) -> Drives:
    """Assemble :class:`Drives` from validated per-joint values; missing joints get none."""
    base = Drives.none(len(joint_names))
    arrays = {name: getattr(base, name).copy() for name in (
        "gear_ratio", "rotor_inertia", "rated_torque", "max_torque",
        "max_speed", "viscous", "coulomb", "known", "efficiency",
    )}
    for i, joint in enumerate(joint_names):
        values = blocks.get(joint)
        if values is None:
            continue
        for key, value in values.items():
            arrays[key][i] = value
        arrays["known"][i] = True
    return Drives(**arrays, source=source)


def load_drives(path: Path, joint_names: tuple[str, ...]) -> Drives:
    """Read a drives overlay for a model with ``joint_names``."""
    data = load_yaml(path)
    data.check_keys({"source", "drives", "note", "robot"}, "a drives file", anchors=True)
    table = data.require("drives", "a drives file")
    if not isinstance(table, Mapping):
        raise data.fail("drives", "'drives' must map joint names to drive blocks")
    blocks = {}
    for joint, block in table.items():
        if joint not in joint_names:
            raise JointNotFound(str(joint), joint_names, table.at(joint))
        if not isinstance(block, Mapping):
            raise table.fail(joint, f"the drive of joint {joint!r} must be a mapping")
        blocks[joint] = parse_drive(block, joint)
    return drives_from_blocks(blocks, joint_names, str(path))

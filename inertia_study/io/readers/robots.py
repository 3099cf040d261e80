"""Finding robots by name or path: ``robots/`` descriptions, example-robot-data, files."""

from __future__ import annotations

import difflib
import os
from pathlib import Path

from inertia_study.errors import RobotNotFound, UnsupportedModel
from inertia_study.io.readers.drives_yaml import load_drives
from inertia_study.io.readers.robot_files import (
    check_base,
    example_robot_names,
    load_example_robot,
    load_robot_file,
)
from inertia_study.io.readers.robot_yaml import load_robot_yaml
from inertia_study.io.resources import ROBOTS
from inertia_study.model.robot import Robot

MODEL_SUFFIXES = (".urdf", ".xml", ".mjcf")


def robots_dir() -> Path:
    """The folder of shipped descriptions (``$INERTIA_STUDY_ROBOTS`` overrides it)."""
    override = os.environ.get("INERTIA_STUDY_ROBOTS")
    if override:
        return Path(override)
    return ROBOTS


def shipped_robots() -> dict[str, Path]:
    """Robot descriptions in ``robots/`` by name (drive overlays are not robots)."""
    folder = robots_dir()
    if not folder.is_dir():
        return {}
    return {
        path.stem: path
        for path in sorted(folder.glob("*.yaml"))
        if not path.stem.endswith("-drives")
    }


def shipped_drives(name: str) -> Path | None:
    """The drives overlay shipped for an example-robot-data robot, if any."""
    path = robots_dir() / f"{name}-drives.yaml"
    return path if path.is_file() else None


def load_robot(spec: str, *, drives: Path | None = None, base: str = "auto") -> Robot:
    """Load a robot from a name in ``robots/``, an example-robot-data name or a file path.

    Args:
        spec: ``rl15``, ``ur5``, ``path/to/robot.yaml``, ``arm.urdf`` or ``arm.xml``.
        drives: a drives overlay; when omitted, example-robot-data robots use the overlay
            shipped in ``robots/`` (``ur5-drives.yaml``) if there is one.
        base: ``fixed``, ``floating`` (a free-flyer root: six base axes before the joints), or
            ``auto``: as the description says, and for example-robot-data robots as the loader
            declares, except table-top arms (so100, so101), which are fixed.

    """
    check_base(base)
    path = Path(spec)
    shipped = shipped_robots()
    if path.suffix.lower() in (".yaml", ".yml"):
        robot = fixed_only(load_robot_yaml(path), base)
    elif path.suffix.lower() in MODEL_SUFFIXES:
        robot = load_robot_file(path, base=base)
    elif spec in shipped:
        robot = fixed_only(load_robot_yaml(shipped[spec]), base)
    elif spec in example_robot_names():
        robot = load_example_robot(spec, base=base)
        drives = drives or shipped_drives(spec)
    else:
        choices = list(shipped) + example_robot_names()
        raise RobotNotFound(spec, difflib.get_close_matches(spec, choices, n=3, cutoff=0.5))
    if drives is not None:
        robot = robot.with_drives(load_drives(drives, robot.joint_names))
    return robot


def fixed_only(robot: Robot, base: str) -> Robot:
    """A YAML (DH) robot: always fixed-base."""
    if base == "floating":
        raise UnsupportedModel(f"{robot.source or robot.name}: a DH description has a fixed base; {{base=floating}} "
                               "needs a URDF, MJCF or example-robot-data robot", parameters=("base",))
    return robot

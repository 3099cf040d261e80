"""Robots that Pinocchio reads itself: URDF and MJCF files, and example-robot-data names."""

from __future__ import annotations

from pathlib import Path

import pinocchio as pin

from inertia_study.errors import DescriptionError
from inertia_study.io.readers.urdf_check import check_urdf
from inertia_study.model.pinocchio_model import robot_from_model
from inertia_study.model.robot import Robot


def load_robot_file(path: Path) -> Robot:
    """Read a URDF (``.urdf``) or MJCF (``.xml``/``.mjcf``) file."""
    if not path.is_file():
        raise DescriptionError(f"{path}: no such file")
    kind = "urdf" if path.suffix.lower() == ".urdf" else "mjcf"
    if kind == "urdf":
        check_urdf(path)
    try:
        if kind == "urdf":
            model = pin.buildModelFromUrdf(str(path))
        else:
            model = pin.buildModelFromMJCF(str(path))
    except Exception as err:  # Pinocchio raises bare ValueError/RuntimeError with C++ text
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise DescriptionError(f"{path}: invalid {kind.upper()}: {first}") from err
    return robot_from_model(model, name=path.stem, kind=kind, source=path)


def example_robot_names() -> list[str]:
    """The names example-robot-data-loaders knows."""
    import example_robot_data

    return sorted(example_robot_data.ROBOTS)


def load_example_robot(name: str) -> Robot:
    """Load a robot shipped by example-robot-data (no network needed)."""
    import example_robot_data
    from example_robot_data.robots_loader import ROBOTS

    loader = ROBOTS[name]()
    wrapper = example_robot_data.load(name)
    source = Path(loader.df_path).resolve() if getattr(loader, "df_path", None) else None
    return robot_from_model(wrapper.model, name=name, kind="example-robot-data", source=source)

"""Robots that Pinocchio reads itself: URDF and MJCF files, and example-robot-data names."""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import pinocchio as pin

from inertia_study.errors import DescriptionError, UnsupportedModel
from inertia_study.io.readers.mjcf_check import check_mjcf
from inertia_study.io.readers.urdf_check import check_urdf
from inertia_study.model.pinocchio_model import robot_from_model
from inertia_study.model.robot import Robot

BASES = ("auto", "fixed", "floating")

# example-robot-data arms whose loader declares a free flyer although they stand on a table:
# `auto` analyses them fixed-base (a recording of one carries no base axes)
TABLE_TOP_ARMS = ("so100", "so101")


def check_base(base: str) -> str:
    """``base`` if it is one of :data:`BASES`."""
    if base not in BASES:
        raise UnsupportedModel(f"{{base}} must be one of {', '.join(BASES)}, found {base!r}", parameters=("base",))
    return base


def load_robot_file(path: Path, *, base: str = "auto") -> Robot:
    """Read a URDF (``.urdf``) or MJCF (``.xml``/``.mjcf``) file.

    ``base``: ``auto`` or ``fixed`` as the file says (a URDF has a fixed base), ``floating``
    adds a free-flyer root (the six base axes in front of the joints).

    Pinocchio's parsers print their complaints on the process's stderr (file descriptor 2)
    before raising; that output is captured, and its first error line becomes our message.
    """
    check_base(base)
    if not path.is_file():
        raise DescriptionError(f"{path}: no such file")
    kind = "urdf" if path.suffix.lower() == ".urdf" else "mjcf"
    if kind == "urdf":
        check_urdf(path)
    else:
        check_mjcf(path)
    with captured_stderr() as printed:
        try:
            model = build_model(path, kind, floating=base == "floating")
        except Exception as err:  # Pinocchio raises bare ValueError/RuntimeError with C++ text
            failure: Exception | None = err
        else:
            failure = None
    if failure is not None:
        reason = parser_message(str(failure), printed.text) or type(failure).__name__
        raise DescriptionError(f"{path}: invalid {kind.upper()}: {reason}") from failure
    notes = [f"{path}: Pinocchio's {kind.upper()} parser said: {line}" for line in error_lines(printed.text)[:1]]
    robot = robot_from_model(model, name=path.stem, kind=kind, source=path)
    if base == "fixed" and robot.base_dofs:
        raise UnsupportedModel(f"{path}: the model's root joint is a free flyer; it cannot be analysed with "
                               "{base=fixed}", parameters=("base",))
    return replace(robot, notes=(*robot.notes, *notes)) if notes else robot


def build_model(path: Path, kind: str, *, floating: bool) -> pin.Model:
    """Kinematics and inertias only (no visual or collision geometry, so no meshes are read)."""
    if kind == "urdf":
        return pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer()) if floating else pin.buildModelFromUrdf(str(path))
    if floating:
        return pin.buildModelFromMJCF(str(path), pin.JointModelFreeFlyer())
    return pin.buildModelFromMJCF(str(path))


class _Printed:
    text = ""


@contextmanager
def captured_stderr() -> Iterator[_Printed]:
    """Collect what C++ code writes to file descriptor 2 while the block runs (none of it reaches the terminal)."""
    printed = _Printed()
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield printed
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            printed.text = sink.read(1 << 16).decode("utf-8", errors="replace")


def error_lines(text: str) -> list[str]:
    """The ``Error: ...`` lines urdfdom and Pinocchio print, without the prefix and the source locations."""
    found = []
    for line in text.splitlines():
        line = line.strip()
        if line.lower().startswith(("error:", "warning:")):
            found.append(line.split(":", 1)[1].strip())
    return [line for line in found if line]


def parser_message(exception: str, printed: str) -> str:
    """The one line that says what is wrong: Pinocchio's ``message:`` part, or the first error printed."""
    text = exception.strip()
    if "message:" in text:  # From file: ... in function: ... at line: ... message: WHAT
        text = text.split("message:", 1)[1].strip()
    printed_errors = error_lines(printed)
    if printed_errors and ("does not contain a valid" in text or not text):
        text = printed_errors[0]
    first = text.splitlines()[0].strip() if text else ""
    return first if len(first) <= 300 else first[:297] + "..."


def example_robot_names() -> list[str]:
    """The names example-robot-data-loaders knows."""
    import example_robot_data

    return sorted(example_robot_data.ROBOTS)


def example_robot_file(name: str) -> tuple[Path | None, bool]:
    """``(URDF path, declares a free flyer)`` of an example-robot-data robot.

    The path is ``None`` for the robots whose loader does more than read one URDF (an SDF
    file, or a loader of its own that edits the model): those are loaded by the loader.
    """
    import os

    from example_robot_data.robots_loader import ROBOTS
    from example_robot_data.utils import RobotLoader, getModelPath

    loader = ROBOTS[name]
    own = any("__init__" in vars(k) for k in loader.__mro__ if k is not RobotLoader and issubclass(k, RobotLoader))
    if own or not loader.urdf_filename or loader.sdf_filename:
        return None, bool(loader.free_flyer)
    relative = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    return Path(loader.model_path or getModelPath(relative), relative).resolve(), bool(loader.free_flyer)


def example_base(name: str, declared: bool, base: str) -> bool:
    """Whether example-robot-data robot ``name`` gets a floating base for ``base``."""
    if base == "auto":
        return declared and name not in TABLE_TOP_ARMS
    return base == "floating"


def load_example_robot(name: str, *, base: str = "auto") -> Robot:
    """Load a robot shipped by example-robot-data: kinematics and inertias, no meshes (no network needed).

    The URDF the loader names is read by ``pin.buildModelFromUrdf``, with a free-flyer root
    when the robot floats (:func:`example_base`): its loader declares one and it is not a
    table-top arm (:data:`TABLE_TOP_ARMS`), or ``base="floating"``. The loader itself (which
    also builds the visual and collision geometry, reading every mesh) runs only for the few
    robots it builds in its own way.
    """
    check_base(base)
    path, declared = example_robot_file(name)
    floating = example_base(name, declared, base)
    if path is not None:
        robot = robot_from_model(build_model(path, "urdf", floating=floating), name=name, kind="example-robot-data",
                                 source=path)
    else:
        robot = load_with_loader(name)
        if robot.base_dofs and not floating:
            raise UnsupportedModel(f"{name}: example-robot-data builds it with a floating base; it cannot be "
                                   "analysed with {base=fixed}", parameters=("base",))
        if floating and not robot.base_dofs:
            raise UnsupportedModel(f"{name}: example-robot-data builds it with a fixed base; use its URDF "
                                   "file with {base=floating}", parameters=("base",))
    return robot


def load_with_loader(name: str) -> Robot:
    """The robot as example-robot-data's own loader builds it (meshes included)."""
    from example_robot_data.robots_loader import ROBOTS

    loader = ROBOTS[name]()
    source = Path(loader.df_path).resolve() if getattr(loader, "df_path", None) else None
    return robot_from_model(loader.robot.model, name=name, kind="example-robot-data", source=source)

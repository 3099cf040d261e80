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

from inertia_study.errors import DescriptionError
from inertia_study.io.readers.mjcf_check import check_mjcf
from inertia_study.io.readers.urdf_check import check_urdf
from inertia_study.model.pinocchio_model import robot_from_model
from inertia_study.model.robot import Robot


def load_robot_file(path: Path) -> Robot:
    """Read a URDF (``.urdf``) or MJCF (``.xml``/``.mjcf``) file.

    Pinocchio's parsers print their complaints on the process's stderr (file descriptor 2)
    before raising; that output is captured, and its first error line becomes our message.
    """
    if not path.is_file():
        raise DescriptionError(f"{path}: no such file")
    kind = "urdf" if path.suffix.lower() == ".urdf" else "mjcf"
    if kind == "urdf":
        check_urdf(path)
    else:
        check_mjcf(path)
    build = pin.buildModelFromUrdf if kind == "urdf" else pin.buildModelFromMJCF
    with captured_stderr() as printed:
        try:
            model = build(str(path))
        except Exception as err:  # Pinocchio raises bare ValueError/RuntimeError with C++ text
            failure: Exception | None = err
        else:
            failure = None
    if failure is not None:
        reason = parser_message(str(failure), printed.text) or type(failure).__name__
        raise DescriptionError(f"{path}: invalid {kind.upper()}: {reason}") from failure
    notes = [f"{path}: Pinocchio's {kind.upper()} parser said: {line}" for line in error_lines(printed.text)[:1]]
    robot = robot_from_model(model, name=path.stem, kind=kind, source=path)
    return replace(robot, notes=(*robot.notes, *notes)) if notes else robot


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


def load_example_robot(name: str) -> Robot:
    """Load a robot shipped by example-robot-data (no network needed)."""
    import example_robot_data
    from example_robot_data.robots_loader import ROBOTS

    loader = ROBOTS[name]()
    wrapper = example_robot_data.load(name)
    source = Path(loader.df_path).resolve() if getattr(loader, "df_path", None) else None
    return robot_from_model(wrapper.model, name=name, kind="example-robot-data", source=source)

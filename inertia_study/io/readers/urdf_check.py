"""Checks of a URDF file before Pinocchio reads it.

urdfdom (Pinocchio's URDF parser) prints some errors to the terminal and goes on, e.g. it
drops an ``<inertial>`` whose numbers do not parse, leaving a massless link, and it reads a
``<mimic>`` joint as an independent axis. These checks turn such problems into one located
error instead.
"""

from __future__ import annotations

import math
from pathlib import Path
from xml.parsers import expat

from inertia_study.errors import DescriptionError, where
from inertia_study.model.limits import MAX_JOINTS, MAX_XML_BYTES

NUMERIC = {  # element -> attributes that must be numbers, and how many each
    "origin": {"xyz": 3, "rpy": 3},
    "mass": {"value": 1},
    "inertia": {k: 1 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
    "axis": {"xyz": 3},
    "limit": {"lower": 1, "upper": 1, "effort": 1, "velocity": 1},
}


def read_description(path: Path) -> bytes:
    """The bytes of a URDF or MJCF file, within :data:`~inertia_study.model.limits.MAX_XML_BYTES`."""
    try:
        with path.open("rb") as handle:
            data = handle.read(MAX_XML_BYTES.value() + 1)
    except OSError as err:
        raise DescriptionError(f"{path}: cannot read: {err.strerror or err}") from err
    MAX_XML_BYTES.check(len(data), f"{path}: a robot description of at least ")
    return data


def check_urdf(path: Path) -> None:
    """Raise :class:`DescriptionError` naming file, line and link for malformed content."""
    data = read_description(path)
    parser = expat.ParserCreate()
    stack: list[tuple[str, str | None]] = []

    joints = [0]

    def start(tag: str, attrs: dict[str, str]) -> None:
        owner = attrs.get("name") if tag in ("link", "joint") else None
        if tag == "joint" and attrs.get("type") != "fixed":
            joints[0] += 1
            if joints[0] > MAX_JOINTS.value():
                MAX_JOINTS.check(joints[0], f"{where(path, parser.CurrentLineNumber)}the model has at least ")
        stack.append((tag, owner))
        for attribute, count in NUMERIC.get(tag, {}).items():
            if attribute in attrs:
                check_numbers(attrs[attribute], count, tag, attribute, parser.CurrentLineNumber)
        if tag == "mass" and "value" in attrs and float(attrs["value"]) < 0:
            fail(f"negative mass {attrs['value']}", parser.CurrentLineNumber)
        if tag == "mimic":
            fail(f"mimics joint {attrs.get('joint', '?')!r}: mimic joints are not supported (every axis must move "
                 "on its own; make it a fixed joint or drop the <mimic> and give it its own motion)",
                 parser.CurrentLineNumber)

    def check_numbers(text: str, count: int, tag: str, attribute: str, line: int) -> None:
        parts = text.split()
        try:
            values = [float(p) for p in parts]
        except ValueError:
            values = []
        if len(values) != count or not all(math.isfinite(v) for v in values):
            fail(f"<{tag} {attribute}={text!r}> must be {count} finite number(s)", line)

    def fail(message: str, line: int) -> None:
        owners = [f"{tag} {name!r}" for tag, name in stack if name]
        context = f" in {owners[-1]}" if owners else ""
        raise DescriptionError(f"{where(path, line)}invalid URDF{context}: {message}")

    parser.StartElementHandler = start
    parser.EndElementHandler = lambda tag: stack.pop()
    try:
        parser.Parse(data, True)
    except expat.ExpatError as err:
        raise DescriptionError(f"{where(path, err.lineno)}invalid URDF: {expat.errors.messages[err.code]}") from None

"""Checks of an MJCF (MuJoCo XML) file before Pinocchio reads it.

Pinocchio's MJCF parser takes ``mass="-1"`` as a massless body, ignores ``<include>`` (so a
missing or an existing included file both vanish from the model) and reports a bad number
without saying where. These checks turn such problems into one error naming the file, the
line and the element.
"""

from __future__ import annotations

import math
from pathlib import Path
from xml.parsers import expat

from inertia_study.errors import DescriptionError, where
from inertia_study.io.readers.urdf_check import read_description
from inertia_study.model.limits import MAX_JOINTS

NUMERIC: dict[str, dict[str, int | None]] = {  # element -> attribute -> how many numbers (None: one or more)
    "body": {"pos": 3, "quat": 4, "euler": 3, "axisangle": 4, "xyaxes": 6, "zaxis": 3},
    "inertial": {"pos": 3, "quat": 4, "euler": 3, "axisangle": 4, "mass": 1, "diaginertia": 3, "fullinertia": 6},
    "joint": {"pos": 3, "axis": 3, "range": 2, "ref": 1, "damping": None, "armature": None, "stiffness": None},
    "geom": {"pos": 3, "quat": 4, "euler": 3, "size": None, "fromto": 6, "mass": 1, "density": 1},
}
NON_NEGATIVE = {("inertial", "mass"), ("inertial", "diaginertia"), ("geom", "mass"), ("geom", "density")}
JOINT_TYPES = ("hinge", "slide", "ball", "free")
NAMED = ("body", "joint", "geom", "inertial", "site")


def check_mjcf(path: Path) -> None:
    """Raise :class:`DescriptionError` naming file, line and element for malformed content.

    Refused: XML that does not parse, an ``<include>`` (Pinocchio does not read them: a
    missing file would vanish silently, and so would an existing one), numbers that do not
    parse or are not finite, a negative mass, inertia or density, an unknown joint type.
    """
    data = read_description(path)
    parser = expat.ParserCreate()
    stack: list[tuple[str, str | None]] = []

    def fail(message: str) -> None:
        owners = [f"{tag} {name!r}" for tag, name in stack if name]
        context = f" in {owners[-1]}" if owners else ""
        raise DescriptionError(f"{where(path, parser.CurrentLineNumber)}invalid MJCF{context}: {message}")

    names: dict[tuple[str, str], int] = {}
    joints = [0]

    def start(tag: str, attrs: dict[str, str]) -> None:
        stack.append((tag, attrs.get("name") if tag in NAMED else None))
        if tag in ("body", "joint") and "name" in attrs:
            first = names.setdefault((tag, attrs["name"]), parser.CurrentLineNumber)
            if first != parser.CurrentLineNumber:
                fail(f"a second {tag} named {attrs['name']!r} (the first is on line {first})")
        if tag in ("joint", "freejoint"):
            joints[0] += 1
            if joints[0] > MAX_JOINTS.value():
                MAX_JOINTS.check(joints[0], f"{where(path, parser.CurrentLineNumber)}the model has at least ")
        if tag == "include":
            included = path.parent / attrs.get("file", "")
            if not attrs.get("file") or not included.is_file():
                fail(f"<include file={attrs.get('file', '')!r}>: no such file {included}")
            fail(f"<include file={attrs['file']!r}>: included files are not read by Pinocchio's MJCF parser; "
                 "copy their contents into the model file")
        if tag == "joint" and attrs.get("type", "hinge") not in JOINT_TYPES:
            fail(f"<joint type={attrs['type']!r}>: the type must be one of {', '.join(JOINT_TYPES)}")
        for attribute, count in NUMERIC.get(tag, {}).items():
            if attribute in attrs:
                values = numbers(attrs[attribute], count, tag, attribute)
                if (tag, attribute) in NON_NEGATIVE and min(values) < 0:
                    fail(f"<{tag} {attribute}={attrs[attribute]!r}> must not be negative")

    def numbers(text: str, count: int | None, tag: str, attribute: str) -> list[float]:
        try:
            values = [float(part) for part in text.split()]
        except ValueError:
            values = []
        if not values or (count is not None and len(values) != count) or not all(map(math.isfinite, values)):
            how_many = f"{count} finite number(s)" if count is not None else "finite numbers"
            fail(f"<{tag} {attribute}={text!r}> must be {how_many}")
        return values

    parser.StartElementHandler = start
    parser.EndElementHandler = lambda tag: stack.pop()
    try:
        parser.Parse(data, True)
    except expat.ExpatError as err:
        raise DescriptionError(f"{where(path, err.lineno)}invalid MJCF: {expat.errors.messages[err.code]}") from None

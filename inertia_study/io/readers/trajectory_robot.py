"""Which robot a trajectory file is for, when the command line does not say.

In order: a motion program's ``robot:``; the ``inertia_study`` metadata record of an MCAP
file, or the ``# robot: NAME`` comment that ``trajectory generate`` writes at the top of a
CSV file; else the joint names the file carries (CSV columns, the first JointState message),
matched against the known robots (``robots/`` and example-robot-data): the robots whose
joints all appear in the file, the largest if one is largest, preferring those with drive
data shipped in ``robots/``. Nothing found: the default robot, and the caller says so.

Also the joint names a file carries, which decide ``--base auto`` (a recording without the
base axes is of a fixed-base arm).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from inertia_study.errors import TrajectoryError

CSV_ROBOT_COMMENT = "# robot:"  # the first line of a CSV file written by `trajectory generate`
PROGRAM_SUFFIXES = (".yaml", ".yml")


@dataclass(frozen=True)
class RobotChoice:
    """The robot for a trajectory file and how it was found.

    Attributes:
        spec: what :func:`~inertia_study.io.readers.robots.load_robot` takes.
        how: ``given``, ``program``, ``metadata`` (MCAP), ``comment`` (CSV), ``joint names``
            or ``default``.
        others: for ``joint names``, the other robots whose joints also match.

    """

    spec: str
    how: str
    others: tuple[str, ...] = ()


def csv_robot(path: Path) -> str | None:
    """The robot named by a ``# robot: NAME`` comment before the header line of a CSV file."""
    try:
        with path.open(encoding="utf-8") as handle:
            for line in handle:
                text = line.strip()
                if text.startswith(CSV_ROBOT_COMMENT):
                    return text[len(CSV_ROBOT_COMMENT):].strip() or None
                if text and not text.startswith("#"):
                    return None
    except (OSError, UnicodeDecodeError):
        return None  # the reader proper reports it
    return None


def csv_joint_names(path: Path) -> tuple[str, ...] | None:
    """The joint columns of a CSV trajectory (not ``t``, ``<joint>.qd``, ``<joint>.qdd``)."""
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            for line in handle:
                if line.strip() and not line.lstrip().startswith("#"):
                    columns = [c.strip() for c in next(csv.reader([line]))]
                    return tuple(c for c in columns if c != "t" and not c.endswith((".qd", ".qdd")))
    except (OSError, UnicodeDecodeError, StopIteration):
        return None
    return None


def mcap_joint_names(path: Path, topic: str | None = None) -> tuple[str, ...] | None:
    """The joint names of the first JointState message (on ``topic``, or on any JointState topic)."""
    from mcap.reader import make_reader

    from inertia_study.io.codecs.jointstate_cdr import JOINT_STATE, parse_layout

    try:
        with path.open("rb") as handle:
            for schema, channel, message in make_reader(handle).iter_messages():
                if schema is None or schema.name != JOINT_STATE or (topic is not None and channel.topic != topic):
                    continue
                return tuple(parse_layout(message.data).names)
    except Exception:  # a damaged file: the reader proper reports it with context
        return None
    return None


def trajectory_joint_names(path: Path, topic: str | None = None) -> tuple[str, ...] | None:
    """The joints a CSV or MCAP file carries; ``None`` for programs and unreadable files."""
    suffix = path.suffix.lower()
    if not path.is_file():
        return None
    if suffix == ".csv":
        return csv_joint_names(path)
    if suffix == ".mcap":
        return mcap_joint_names(path, topic)
    return None


def known_robot_joints() -> dict[str, tuple[str, ...]]:
    """Joint names of every robot in ``robots/`` and of every example-robot-data URDF (no meshes)."""
    import pinocchio as pin

    from inertia_study.io.readers.robot_files import example_robot_file, example_robot_names
    from inertia_study.io.readers.robot_yaml import load_robot_yaml
    from inertia_study.io.readers.robots import shipped_robots

    joints: dict[str, tuple[str, ...]] = {}
    for name, path in shipped_robots().items():
        try:
            joints[name] = load_robot_yaml(path).joint_names
        except Exception:  # a broken description is reported when it is loaded by name
            continue
    for name in example_robot_names():
        urdf, _ = example_robot_file(name)
        if urdf is None or name in joints:
            continue
        try:
            model = pin.buildModelFromUrdf(str(urdf))
        except Exception:
            continue
        joints[name] = tuple(model.names[j] for j in range(1, model.njoints) if model.joints[j].nv == 1)
    return joints


def match_joint_names(names: tuple[str, ...], known: dict[str, tuple[str, ...]],
                      preferred: set[str]) -> tuple[str, ...]:
    """The robots for a file with joints ``names``, best first; empty when none fits.

    A robot fits when every joint of it is in the file (base axes aside: a recording may lack
    them). Of those, the ones with the most joints; of those, the ``preferred`` ones (drive
    data shipped) if any. One left: the match; several: ambiguous.
    """
    from inertia_study.model.pinocchio_model import BASE_AXES

    carried = set(names) - set(BASE_AXES)
    fits = {robot: set(joints) for robot, joints in known.items() if joints and set(joints) <= carried}
    if not fits:
        return ()
    most = max(len(j) for j in fits.values())
    best = sorted(robot for robot, j in fits.items() if len(j) == most)
    liked = [robot for robot in best if robot in preferred]
    return tuple(liked + [robot for robot in best if robot not in liked])


def choose_robot(path: Path, given: str | None, default: str, *, topic: str | None = None) -> RobotChoice:
    """The robot for trajectory file ``path`` (see the module docstring).

    Raises:
        TrajectoryError: the joint names match several robots equally well.

    """
    if given is not None:
        return RobotChoice(given, "given")
    suffix = path.suffix.lower()
    if suffix in PROGRAM_SUFFIXES and path.is_file():
        from inertia_study.io.readers.program_yaml import is_program, program_robot

        if is_program(path):
            named = program_robot(path)
            return RobotChoice(named, "program") if named else RobotChoice(default, "default")
    if suffix == ".mcap" and path.is_file():
        from inertia_study.io.readers.jointstate_mcap import recorded_robot

        if named := recorded_robot(path):
            return RobotChoice(named, "metadata")
    if suffix == ".csv" and path.is_file() and (named := csv_robot(path)):
        return RobotChoice(named, "comment")
    names = trajectory_joint_names(path, topic)
    if not names:
        return RobotChoice(default, "default")
    from inertia_study.io.readers.robots import shipped_drives, shipped_robots

    known = known_robot_joints()
    preferred = set(shipped_robots()) | {name for name in known if shipped_drives(name) is not None}
    matches = match_joint_names(names, known, preferred)
    if not matches:
        return RobotChoice(default, "default")
    liked = [robot for robot in matches if robot in preferred]
    if len(liked) > 1 or (not liked and len(matches) > 1):
        raise TrajectoryError(f"{path}: its joints ({', '.join(names)}) match several robots: {', '.join(matches)}; "
                              "choose one with {robot}", parameters=("robot",))
    return RobotChoice(matches[0], "joint names", others=matches[1:])

"""Reading a robot and a trajectory from the command line, shared by every command that does.

The options for recorded MCAP files, the choice of robot (``--robot``, else the one a program
or recording names, else rl15), and the joint-limit check (a warning, or an error with
``--strict-limits``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

if TYPE_CHECKING:  # the readers load numpy and more: imported when a command runs, not for --help
    from inertia_study.io.readers.trajectories import TrajectoryOptions

Topic = Annotated[str | None, typer.Option(help="MCAP: JointState topic (default: the only one).")]
Fix = Annotated[list[str] | None, typer.Option(
    "--fix", help="MCAP: JOINT=VALUE [rad or m] for a model joint the recording lacks (repeatable).")]
Time = Annotated[str, typer.Option("--time", help="MCAP: time from the header stamp or the log time: auto | header | log.")]
Resample = Annotated[float | None, typer.Option(help="MCAP: interpolate onto a uniform grid of this period [s].")]
Start = Annotated[float | None, typer.Option(help="Keep samples from this time on [s] (MCAP: t = 0 at the first message).")]
End = Annotated[float | None, typer.Option(help="Keep samples up to this time [s].")]
Base = Annotated[str, typer.Option(help="fixed | floating | auto: fixed unless the trajectory carries the base axes "
                                        "(base_x .. base_rz); without a trajectory, as the description declares "
                                        "(table-top arms so100/so101 fixed).")]
TIME_CHOICES = ("auto", "header", "log")


def parse_fix(items: list[str] | None) -> dict[str, float]:
    """``["A1=0.5", ...]`` as ``{"A1": 0.5}``; a bad item is a usage error."""
    values = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not sep or not name or not math.isfinite(value):
            raise typer.BadParameter(f"expected JOINT=VALUE with a finite number, found {item!r}", param_hint="--fix")
        values[name.strip()] = value
    return values


def trajectory_options(topic: str | None, fix: list[str] | None, time: str, resample: float | None,
                       start: float | None, end: float | None) -> TrajectoryOptions:
    """Validate the options into a :class:`TrajectoryOptions`."""
    from inertia_study.io.readers.trajectories import TrajectoryOptions

    if time not in TIME_CHOICES:
        raise typer.BadParameter(f"{time!r} is not one of {', '.join(TIME_CHOICES)}", param_hint="--time")
    if resample is not None and not resample > 0:
        raise typer.BadParameter(f"the period must be > 0 [s], found {resample}", param_hint="--resample")
    if start is not None and end is not None and end <= start:
        raise typer.BadParameter(f"--end ({end}) must be after --start ({start})", param_hint="--end")
    return TrajectoryOptions(topic=topic, fix=parse_fix(fix), time=time, resample=resample, start=start, end=end)


def robot_choice(trajectory_file: Path, robot_spec: str | None, default: str,
                 topic: str | None = None) -> tuple[str, str | None, bool]:
    """The robot to load: ``--robot``, else the one the file names or whose joints it carries, else ``default``.

    Returns ``(spec, what to tell the user or None, assumed)``; ``assumed``: nothing named or
    matched the robot.
    """
    from inertia_study.io.readers.trajectory_robot import choose_robot

    choice = choose_robot(trajectory_file, robot_spec, default, topic=topic)
    if choice.how == "default":
        return choice.spec, f"no --robot given: assumed {choice.spec}", True
    if choice.how == "joint names" and choice.others:  # a unique match needs no word: the output names the robot
        return (choice.spec, f"robot {choice.spec} chosen by the joint names of {trajectory_file}, which also match "
                f"{', '.join(choice.others)}; --robot chooses another", False)
    return choice.spec, None, False


def choose_base(base: str, trajectory_file: Path, topic: str | None) -> str:
    """``--base``: ``auto`` becomes ``fixed`` or ``floating`` when the file's joints say (the base axes or not)."""
    from inertia_study.io.readers.robot_files import check_base
    from inertia_study.io.readers.trajectory_robot import trajectory_joint_names
    from inertia_study.model.pinocchio_model import BASE_AXES

    if check_base(base) != "auto":
        return base
    names = trajectory_joint_names(trajectory_file, topic)
    if names is None:
        return "auto"
    return "floating" if set(BASE_AXES) <= set(names) else "fixed"


def load_inputs(robot_spec: str | None, trajectory_file: Path, drives: Path | None,
                options: TrajectoryOptions | None = None, *, strict_limits: bool = False, check_limits: bool = True,
                base: str = "auto"):
    """The robot and the trajectory of a command; reading notes and limit violations go to stderr.

    Returns ``(Robot, Trajectory)``. A position outside the joint limits is a warning, or a
    :class:`~inertia_study.errors.TrajectoryError` with ``strict_limits``. ``base`` ``auto``:
    fixed unless the trajectory carries the six base axes (a recording of a table-top arm has
    none), as the description says when the file does not tell (a program).
    """
    from inertia_study.cli import FLAGS, fail, warn
    from inertia_study.cli.console import Progress
    from inertia_study.errors import InertiaStudyError, TrajectoryError
    from inertia_study.io.readers.robots import load_robot
    from inertia_study.io.readers.trajectories import limit_messages, load_trajectory
    from inertia_study.io.resources import DEFAULT_ROBOT

    topic = options.topic if options is not None else None
    spec, told, assumed = robot_choice(trajectory_file, robot_spec, DEFAULT_ROBOT, topic)
    try:
        robot = load_robot(spec, drives=drives, base=choose_base(base, trajectory_file, topic))
        with Progress().stage(f"reading {trajectory_file}", unit=""):
            trajectory = load_trajectory(trajectory_file, robot, options)
    except InertiaStudyError as err:
        if assumed and trajectory_file.exists():  # the file may be for another robot: say which one was tried
            raise fail(f"{err.spelled(FLAGS)} ({told}; give --robot)") from None
        raise
    for note in trajectory.notes:
        warn(note)
    for message in limit_messages(trajectory_file, robot, trajectory) if check_limits else []:
        if strict_limits:
            raise TrajectoryError(message)
        warn(message)
    if told:  # last: an error above stays the only line
        warn(told)
    return robot, trajectory

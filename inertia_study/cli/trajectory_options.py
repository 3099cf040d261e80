"""Reading a robot and a trajectory from the command line, shared by every command that does.

The options for recorded MCAP files, the choice of robot (``--robot``, else the one a program
or recording names, else rl15), and the joint-limit check (a warning, or an error with
``--strict-limits``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from inertia_study.io.readers.trajectories import TrajectoryOptions

Topic = Annotated[str | None, typer.Option(help="MCAP: JointState topic (default: the only one).")]
Fix = Annotated[list[str] | None, typer.Option(
    "--fix", help="MCAP: JOINT=VALUE [rad or m] for a model joint the recording lacks (repeatable).")]
Time = Annotated[str, typer.Option("--time", help="MCAP: time from the header stamp or the log time: auto | header | log.")]
Resample = Annotated[float | None, typer.Option(help="MCAP: interpolate onto a uniform grid of this period [s].")]
Start = Annotated[float | None, typer.Option(help="Keep samples from this time on [s] (MCAP: t = 0 at the first message).")]
End = Annotated[float | None, typer.Option(help="Keep samples up to this time [s].")]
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
    if time not in TIME_CHOICES:
        raise typer.BadParameter(f"{time!r} is not one of {', '.join(TIME_CHOICES)}", param_hint="--time")
    if resample is not None and not resample > 0:
        raise typer.BadParameter(f"the period must be > 0 [s], found {resample}", param_hint="--resample")
    if start is not None and end is not None and end <= start:
        raise typer.BadParameter(f"--end ({end}) must be after --start ({start})", param_hint="--end")
    return TrajectoryOptions(topic=topic, fix=parse_fix(fix), time=time, resample=resample, start=start, end=end)


def robot_for(trajectory_file: Path, robot_spec: str | None, default: str) -> str:
    """The robot to load: ``--robot``, else the one a program or a recording names, else ``default``."""
    if robot_spec is not None:
        return robot_spec
    from inertia_study.io.readers.program_yaml import is_program, program_robot

    if is_program(trajectory_file) and trajectory_file.is_file():
        return program_robot(trajectory_file) or default
    if trajectory_file.suffix.lower() == ".mcap" and trajectory_file.is_file():
        from inertia_study.io.readers.jointstate_mcap import recorded_robot

        return recorded_robot(trajectory_file) or default
    return default


def load_inputs(robot_spec: str | None, trajectory_file: Path, drives: Path | None,
                options: TrajectoryOptions | None = None, *, strict_limits: bool = False, check_limits: bool = True):
    """The robot and the trajectory of a command; reading notes and limit violations go to stderr.

    Returns ``(Robot, Trajectory)``. A position outside the joint limits is a warning, or a
    :class:`~inertia_study.errors.TrajectoryError` with ``strict_limits``.
    """
    from inertia_study.cli import warn
    from inertia_study.errors import TrajectoryError
    from inertia_study.io.readers.robots import load_robot
    from inertia_study.io.readers.trajectories import limit_messages, load_trajectory
    from inertia_study.io.resources import DEFAULT_ROBOT

    robot = load_robot(robot_for(trajectory_file, robot_spec, DEFAULT_ROBOT), drives=drives)
    trajectory = load_trajectory(trajectory_file, robot, options)
    for note in trajectory.notes:
        warn(note)
    if not check_limits:
        return robot, trajectory
    for message in limit_messages(trajectory_file, robot, trajectory):
        if strict_limits:
            raise TrajectoryError(message)
        warn(message)
    return robot, trajectory

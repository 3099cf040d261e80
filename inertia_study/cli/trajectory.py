"""``inertia-study trajectory generate | show``: motion programs and trajectory files."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from inertia_study.cli import app, user_errors, warn
from inertia_study.cli.console import wrote
from inertia_study.cli.outputs import check_outputs, run_inputs
from inertia_study.cli.trajectory_options import (
    Base,
    End,
    Fix,
    Resample,
    Start,
    Time,
    Topic,
    load_inputs,
    robot_choice,
    trajectory_options,
)
from inertia_study.errors import OutputError, ProgramError
from inertia_study.io.resources import DEFAULT_ROBOT

if TYPE_CHECKING:  # numpy loads when a command runs, not for --help
    import numpy as np

trajectory_app = typer.Typer(
    help="Trajectory sources: generate one from a motion program, show what a file holds.",
    no_args_is_help=True,
)
app.add_typer(trajectory_app, name="trajectory")

RobotOption = Annotated[str | None, typer.Option("--robot", help="Robot (default: the program's 'robot:', else rl15).")]
DrivesOption = Annotated[Path | None, typer.Option(help="Drive-train overlay (YAML keyed by joint name).")]
OUTPUT_SUFFIXES = (".csv", ".mcap")


@trajectory_app.command()
@user_errors
def generate(
    program: Annotated[Path, typer.Argument(help="Motion program (.yaml).")],
    output: Annotated[Path, typer.Option("-o", "--output", help="Output file: .csv or .mcap (rosbag2 JointState).")],
    robot_spec: RobotOption = None,
    drives: DrivesOption = None,
    topic: Annotated[str, typer.Option(help="MCAP topic to write.")] = "/joint_states",
    base: Base = "auto",
    force: Annotated[bool, typer.Option(help="Replace an existing output file.")] = False,
) -> None:
    """Run a motion program and write its trajectory (exact velocities and accelerations)."""
    from inertia_study.io.readers.program_yaml import read_program
    from inertia_study.io.readers.robots import load_robot
    from inertia_study.io.tables import table
    from inertia_study.io.writers.trajectories import write_trajectory
    from inertia_study.trajectory.programs import generate_program

    if output.suffix.lower() not in OUTPUT_SUFFIXES:
        raise OutputError(f"{output}: unsupported output format {output.suffix!r} (use .csv or .mcap)")
    if not program.is_file():
        raise ProgramError(f"{program}: no such program file")
    check_outputs([output], inputs=run_inputs(robot_spec, program, drives), force=force)
    spec, told, assumed = robot_choice(program, robot_spec, DEFAULT_ROBOT)
    robot = load_robot(spec, drives=drives, base=base)
    result = generate_program(read_program(program, robot), robot)
    # a path is stored absolute so that the recording finds its robot from anywhere
    write_trajectory(output, result.trajectory, topic=topic, robot=str(Path(spec).resolve()) if Path(spec).suffix else spec)
    trajectory = result.trajectory
    rows = [[str(m.index), m.kind, f"{m.start:.4f}", f"{m.duration:.4f}", m.detail] for m in result.moves]
    print(table(["move", "type", "start [s]", "duration [s]", "speed set by"], rows))
    print(f"\n{trajectory.samples} samples, {trajectory.duration:.6g} s, "
          f"period {trajectory.period * 1e3:.4g} ms, robot {robot.name}")
    if assumed and told:
        warn(told)
    wrote(output)


@trajectory_app.command()
@user_errors
def show(
    file: Annotated[Path, typer.Argument(help="Trajectory: .csv, .yaml program or .mcap recording.")],
    robot_spec: RobotOption = None,
    drives: DrivesOption = None,
    topic: Topic = None,
    fix: Fix = None,
    time: Time = "auto",
    resample: Resample = None,
    start: Start = None,
    end: End = None,
    base: Base = "auto",
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object (SI units) instead of the report.")] = False,
) -> None:
    """Duration, samples, period, and per-axis ranges of q, qd and qdd against the limits."""
    options = trajectory_options(topic, fix, time, resample, start, end)
    robot, trajectory = load_inputs(robot_spec, file, drives, options, check_limits=False, base=base)  # the table shows them
    velocity, acceleration = axis_limits_for(file, robot)
    if json_out:
        print(json.dumps(trajectory_dict(robot, trajectory, velocity, acceleration), indent=1, allow_nan=False))
    else:
        print(describe(robot, trajectory, velocity, acceleration))


def _number(x: float) -> float | None:
    import numpy as np

    return float(x) if np.isfinite(x) else None


def trajectory_dict(robot, trajectory, velocity: np.ndarray, acceleration: np.ndarray) -> dict:
    """What ``trajectory show`` reports, as one JSON-ready object (SI units: s, rad or m; null: no limit)."""
    import numpy as np

    steps = np.diff(trajectory.t)
    axes = []
    for i, name in enumerate(robot.joint_names):
        qd, qdd = float(np.abs(trajectory.qd[:, i]).max()), float(np.abs(trajectory.qdd[:, i]).max())
        axes.append({
            "name": name, "type": robot.joint_types[i], "unit": "rad" if robot.joint_types[i] == "revolute" else "m",
            "q_min": float(trajectory.q[:, i].min()), "q_max": float(trajectory.q[:, i].max()),
            "lower": _number(robot.lower[i]), "upper": _number(robot.upper[i]),
            "qd_max_abs": qd, "qd_limit": _number(velocity[i]),
            "qdd_max_abs": qdd, "qdd_limit": _number(acceleration[i]),
        })
    return {
        "trajectory": trajectory.source, "robot": robot.name, "robot_source": str(robot.source) if robot.source else None,
        "joint_names": list(robot.joint_names), "samples": trajectory.samples, "duration_s": trajectory.duration,
        "t_start_s": float(trajectory.t[0]), "t_end_s": float(trajectory.t[-1]),
        "period_s": {"median": float(np.median(steps)), "min": float(steps.min()), "max": float(steps.max())},
        "derivatives": trajectory.derivatives, "notes": list(trajectory.notes), "axes": axes,
    }


def axis_limits_for(path: Path, robot) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration limits to compare with.

    A program's own limits; for other files the robot's speed limits and no acceleration
    limits (NaN).
    """
    import numpy as np

    from inertia_study.io.readers.program_yaml import is_program, read_program
    from inertia_study.trajectory.programs.limits import model_velocity_limits

    if is_program(path):
        limits = read_program(path, robot).limits
        return limits.velocity, limits.acceleration
    velocity, _ = model_velocity_limits(robot)
    return velocity, np.full(robot.n, np.nan)


def _percent(value: float, limit: float) -> str:
    import numpy as np

    return f"{100.0 * value / limit:.0f}%" if np.isfinite(limit) and limit > 0 else "-"


def describe(robot, trajectory, velocity: np.ndarray, acceleration: np.ndarray) -> str:
    """The report of ``trajectory show``."""
    import numpy as np

    from inertia_study.io.tables import table

    steps = np.diff(trajectory.t)
    lines = [
        f"trajectory  {trajectory.source}",
        f"robot       {robot.name} ({robot.n} axes)",
        f"samples     {trajectory.samples}, duration {trajectory.duration:.6g} s (t = {trajectory.t[0]:.6g} .. {trajectory.t[-1]:.6g} s)",
        f"period      median {np.median(steps) * 1e3:.4g} ms (min {steps.min() * 1e3:.4g}, max {steps.max() * 1e3:.4g})",
        f"velocities  {trajectory.derivatives}",
    ]
    lines += [f"note        {note}" for note in trajectory.notes]
    rows = []
    for i, name in enumerate(robot.joint_names):
        angular = robot.joint_types[i] == "revolute"
        scale, unit = (180.0 / np.pi, "deg") if angular else (1.0, "m")
        q = trajectory.q[:, i] * scale
        vmax, amax = np.abs(trajectory.qd[:, i]).max(), np.abs(trajectory.qdd[:, i]).max()
        rows.append([
            f"{i + 1} {name}",
            f"{q.min():.4g} .. {q.max():.4g} {unit}",
            f"{robot.lower[i] * scale:.4g} .. {robot.upper[i] * scale:.4g}",
            f"{vmax * scale:.4g}", _percent(vmax, velocity[i]),
            f"{amax * scale:.4g}", _percent(amax, acceleration[i]),
        ])
    lines += ["", table(["axis", "q range", "q limits", "|qd| max [/s]", "of limit", "|qdd| max [/s^2]", "of limit"], rows)]
    return "\n".join(lines)

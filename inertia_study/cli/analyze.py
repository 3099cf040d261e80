"""``inertia-study analyze``: the paper's Table 1 for a robot along a trajectory."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from inertia_study.analysis.statistics import ElementStats, study_inertia
from inertia_study.analysis.summary import FRAME_MEANING, inertia_summary
from inertia_study.cli import app, user_errors, warn
from inertia_study.cli.trajectory_options import (
    End,
    Fix,
    Resample,
    Start,
    Time,
    Topic,
    load_inputs,
    trajectory_options,
)
from inertia_study.dynamics.backends import BACKENDS, DEFAULT_METHOD
from inertia_study.io.resources import DEFAULT_TRAJECTORY
from inertia_study.io.tables import fmt, matrix_table, table
from inertia_study.io.writers.outputs import check_output, write_text_atomic
from inertia_study.model.drives import FRAMES
from inertia_study.model.units import element_units


def check_choice(value: str, choices: tuple[str, ...] | list[str], option: str) -> str:
    """Reject a value outside ``choices`` with the list of valid ones."""
    if value not in choices:
        raise typer.BadParameter(f"{value!r} is not one of {', '.join(choices)}", param_hint=option)
    return value


@app.command()
@user_errors
def analyze(
    ctx: typer.Context,
    robot_spec: Annotated[str | None, typer.Option("--robot",
        help="Name in robots/, example-robot-data name, or .yaml/.urdf/.xml path (default: the program's robot, else rl15).")] = None,
    trajectory_file: Annotated[Path, typer.Option("--trajectory",
        help="Trajectory: .csv, motion program .yaml, or rosbag2 .mcap.")] = DEFAULT_TRAJECTORY,
    drives: Annotated[Path | None, typer.Option(help="Drive-train overlay (YAML keyed by joint name).")] = None,
    frame: Annotated[str, typer.Option(help="link | paper | motor.")] = "paper",
    method: Annotated[str, typer.Option(help=f"Inertia backend: {', '.join(BACKENDS)}.")] = DEFAULT_METHOD,
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object instead of tables.")] = False,
    strict_limits: Annotated[bool, typer.Option(help="Positions outside joint limits are an error, not a warning.")] = False,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Write the tables (or JSON) to this file.")] = None,
    mcap: Annotated[Path | None, typer.Option(help="Record to MCAP (ROS 2 cdr, for Foxglove and rerun) and a Foxglove layout beside it.")] = None,
    rrd: Annotated[Path | None, typer.Option(help="Record to a rerun .rrd with its dashboard (matrix of --frame).")] = None,
    spawn: Annotated[bool, typer.Option(help="Open the rerun viewer on the recording.")] = False,
    force: Annotated[bool, typer.Option(help="Overwrite existing recordings.")] = False,
    topic: Topic = None,
    fix: Fix = None,
    time: Time = "auto",
    resample: Resample = None,
    start: Start = None,
    end: End = None,
) -> None:
    """Tabulate max |h| of every inertia-matrix element along a trajectory (the RL15 paper's Table 1).

    Also the variation of each axis' effective inertia (min, max, max/min of the diagonal).
    """
    check_choice(frame, FRAMES, "--frame")
    check_choice(method, list(BACKENDS), "--method")
    if output is not None:
        check_output(output, force=True)
    options = trajectory_options(topic, fix, time, resample, start, end)
    robot, trajectory = load_inputs(robot_spec, trajectory_file, drives, options, strict_limits=strict_limits)
    recording = rrd or mcap  # the one the viewer opens
    if recording is None:
        if spawn:
            raise typer.BadParameter("needs --rrd or --mcap", param_hint="--spawn")
        link_stats = study_inertia(robot, trajectory, method=method)
    else:
        link_stats = record_study(robot, trajectory, trajectory_file, drives, frame=frame, method=method, mcap=mcap,
                                  rrd=rrd, force=force, command=command_line(ctx))
        if spawn:
            from inertia_study.io.viewer import open_viewer

            open_viewer(recording)
    stats = link_stats.referred(robot.drives, frame)
    for note in robot.notes:
        warn(note)
    text = json.dumps(inertia_summary(robot, trajectory, stats, method), indent=1) if json_out else report(robot, trajectory, stats)
    if output is None:
        print(text)
    else:
        write_text_atomic(output, text + "\n")


def command_line(ctx: typer.Context) -> str:
    """The command with every option it ran with, as one shell line (for the recording's metadata)."""
    import shlex

    words = ["inertia-study", ctx.info_name or "analyze"]
    for param in ctx.command.params:
        value = ctx.params.get(param.name)
        flag = max(param.opts, key=len)
        if value is None or value is False:
            continue
        words += [flag] if value is True else [flag, str(value)]
    return shlex.join(words)


def record_study(robot, trajectory, path: Path, drives: Path | None, *, frame: str, method: str,
                 mcap: Path | None, rrd: Path | None, force: bool, command: str) -> ElementStats:
    """The study with its recordings written by the study's sinks."""
    from inertia_study.io.writers.recordings import (
        check_recordings,
        open_recordings,
        recording_attachments,
        run_metadata,
    )

    check_recordings(mcap=mcap, rrd=rrd, inputs=[path, drives, robot.source], force=force)
    metadata = run_metadata(robot, trajectory, trajectory_path=path, frame=frame, method=method,
                            frame_meanings=FRAME_MEANING, command_line=command)
    with open_recordings(robot, trajectory, mcap=mcap, rrd=rrd, frame=frame, metadata=metadata,
                         attachments=recording_attachments(robot, path)) as sinks:
        return study_inertia(robot, trajectory, method=method, sinks=sinks)


def report(robot, trajectory, stats: ElementStats) -> str:
    """The tables of ``analyze``."""
    labels = [str(k + 1) for k in range(robot.n)]
    units = element_units(robot, stats.frame)
    unit_set = sorted({u for row in units for u in row})
    lines = [
        f"robot       {robot.name} ({robot.n} axes: {', '.join(robot.joint_names)})",
        f"trajectory  {trajectory.source}: {trajectory.samples} samples, {trajectory.duration:.6g} s, "
        f"period {trajectory.period * 1e3:.4g} ms",
        f"velocities  {trajectory.derivatives}",
        f"frame       {stats.frame}: {FRAME_MEANING[stats.frame]}",
    ]
    if not robot.drives.any_known:
        lines.append("drives      none given: r = 1 and J_m = 0 on every axis (paper and motor frames equal link)")
    else:
        missing = [robot.joint_names[i] for i in range(robot.n) if not robot.drives.known[i]]
        lines.append(f"drives      {robot.drives.source}" + (f" (none for {', '.join(missing)}: r = 1, J_m = 0)" if missing else ""))
    lines += [
        "",
        f"Maximum absolute value of each element [{', '.join(unit_set)}]",
        matrix_table(stats.max_abs, labels, upper_only=stats.frame != "paper"),
        "",
        "Effective inertia: variation of the diagonal along the trajectory",
    ]
    diagonal = stats.diagonal()
    rows = [
        [f"{k + 1} {robot.joint_names[k]}", fmt(diagonal["min"][k]), fmt(diagonal["max"][k]), f"{diagonal['ratio'][k]:.4f}", units[k][k]]
        for k in range(robot.n)
    ]
    lines.append(table(["axis", "min", "max", "max/min", "unit"], rows))
    if robot.base_dofs:
        lines += ["", *floating_report(robot, stats)]
    return "\n".join(lines)


def floating_report(robot, stats: ElementStats) -> list[str]:
    """The partitions of H for a floating base (Khalil, section 7)."""
    from inertia_study.analysis.floating import partitions

    b = robot.base_dofs
    mean, peak = partitions(stats.mean, b), partitions(stats.max_abs, b)
    base = [name.removeprefix("base_") for name in robot.joint_names[:b]]
    joints = [str(k + 1) for k in range(b, robot.n)]
    return [
        f"Floating base: axes 1-{b} are the base twist in the base frame (linear, angular); "
        f"H = [[A11, A12], [A12^T, A22]], total mass {fmt(mean['A11'][0, 0])} kg",
        "A11, the composite inertia of the whole robot at the base (mean over the trajectory)",
        matrix_table(mean["A11"], base, upper_only=True, symbol="A11"),
        "",
        "A12, base-joint coupling: maximum absolute value (rows: base axes, columns: joint axes)",
        rectangle_table(peak["A12"], base, joints),
        "",
        f"A22, the joints with the base held (axes {b + 1}-{robot.n}): the Table above, rows and columns {b + 1}-{robot.n}",
    ]


def rectangle_table(values: np.ndarray, rows: list[str], columns: list[str]) -> str:
    """A matrix with row and column labels."""
    return table(["", *columns], [[rows[i], *(fmt(x) for x in values[i])] for i in range(len(rows))])

"""``inertia-study analyze``: the paper's Table 1 for a robot along a trajectory."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from inertia_study.analysis.statistics import ElementStats, study_inertia
from inertia_study.cli import app, user_errors, warn
from inertia_study.cli.console import Progress, wrote
from inertia_study.cli.trajectory_options import (
    Base,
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

FRAME_MEANING = {
    "link": "link torque per link acceleration, H",
    "paper": "motor torque per link acceleration, h_aij = h_ij / r_i (the RL15 paper's Eq. 3)",
    "motor": "motor torque per motor acceleration, R^-1 H R^-1 (diagonal: effective motor inertia)",
}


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
    cartesian: Annotated[bool, typer.Option(
        help="Also the operational-space inertia at the tool, Lambda = (J H^-1 J^T)^-1, and its 3x3 translational block.")] = False,
    tool_frame: Annotated[str | None, typer.Option(
        help="Tool frame for --cartesian (default: the last joint's child body).")] = None,
    topic: Topic = None,
    fix: Fix = None,
    time: Time = "auto",
    resample: Resample = None,
    start: Start = None,
    end: End = None,
    base: Base = "auto",
) -> None:
    """Tabulate max |h| of every inertia-matrix element along a trajectory (the RL15 paper's Table 1).

    Also the variation of each axis' effective inertia (min, max, max/min of the diagonal).
    """
    check_choice(frame, FRAMES, "--frame")
    check_choice(method, list(BACKENDS), "--method")
    if output is not None:
        check_output(output, force=True)
    options = trajectory_options(topic, fix, time, resample, start, end)
    if tool_frame is not None and not cartesian:
        raise typer.BadParameter("needs --cartesian", param_hint="--tool-frame")
    robot, trajectory = load_inputs(robot_spec, trajectory_file, drives, options, strict_limits=strict_limits, base=base)
    operational = None
    if cartesian:
        from inertia_study.analysis.cartesian import OperationalSpaceAccumulator

        operational = OperationalSpaceAccumulator(robot, trajectory.q, tool_frame=tool_frame)
    recording = rrd or mcap  # the one the viewer opens
    if recording is None and spawn:
        raise typer.BadParameter("needs --rrd or --mcap", param_hint="--spawn")
    with Progress().stage("inertia matrices", total=trajectory.samples) as advance:
        sinks = [chunk_counter(advance), *([operational] if operational else [])]
        if recording is None:
            link_stats = study_inertia(robot, trajectory, method=method, sinks=sinks)
        else:
            link_stats = record_study(robot, trajectory, trajectory_file, drives, frame=frame, method=method, mcap=mcap,
                                      rrd=rrd, force=force, command=command_line(ctx), sinks=sinks)
    if recording is not None:
        from inertia_study.io.writers.foxglove_layout import layout_path

        for path in (mcap, layout_path(mcap) if mcap is not None else None, rrd):
            if path is not None:
                wrote(path)
        if spawn:
            from inertia_study.io.viewer import open_viewer

            open_viewer(recording)
    stats = link_stats.referred(robot.drives, frame)
    for note in robot.notes:
        warn(note)
    operational_stats = operational.result() if operational else None
    if json_out:
        text = json.dumps(summary(robot, trajectory, stats, method, cartesian=operational_stats), indent=1)
    else:
        text = report(robot, trajectory, stats, cartesian=operational_stats)
    if output is None:
        print(text)
    else:
        write_text_atomic(output, text + "\n")
        wrote(output)


def chunk_counter(advance):
    """A study sink that reports each chunk's samples to ``advance``."""

    def sink(samples: slice, H) -> None:
        advance(samples.stop - samples.start)

    return sink


def command_line(ctx: typer.Context) -> str:
    """The command with every option it ran with, as one shell line (for the recording's metadata)."""
    import shlex

    words = ["inertia-study", ctx.info_name or "analyze"]
    for param in ctx.command.params:
        value = ctx.params.get(param.name)
        flag = max(param.opts, key=len)
        if value is None or value is False or value == []:
            continue
        if isinstance(value, list | tuple):
            for item in value:
                words += [flag, str(item)]
        else:
            words += [flag] if value is True else [flag, str(value)]
    return shlex.join(words)


def record_study(robot, trajectory, path: Path, drives: Path | None, *, frame: str, method: str,
                 mcap: Path | None, rrd: Path | None, force: bool, command: str, sinks=()) -> ElementStats:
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
                         attachments=recording_attachments(robot, path)) as writers:
        return study_inertia(robot, trajectory, method=method, sinks=[*writers, *sinks])


def matrix_list(values: np.ndarray) -> list[list[float]]:
    """Row-major nested lists of plain floats."""
    return [[float(x) for x in row] for row in values]


def summary(robot, trajectory, stats: ElementStats, method: str, *, cartesian=None) -> dict:
    """The JSON object of ``analyze --json`` (with ``cartesian``: a ``cartesian`` key)."""
    diagonal = stats.diagonal()
    out = {
        "robot": robot.name,
        "robot_source": str(robot.source) if robot.source else None,
        "joint_names": list(robot.joint_names),
        "frame": stats.frame,
        "frame_meaning": FRAME_MEANING[stats.frame],
        "units": element_units(robot, stats.frame),
        "drives_known": [bool(k) for k in robot.drives.known],
        "drives_source": robot.drives.source,
        "method": method,
        "trajectory": trajectory.source,
        "derivatives": trajectory.derivatives,
        "trajectory_notes": list(trajectory.notes),
        "samples": trajectory.samples,
        "duration_s": trajectory.duration,
        "max_abs": matrix_list(stats.max_abs),
        "min": matrix_list(stats.min),
        "max": matrix_list(stats.max),
        "mean": matrix_list(stats.mean),
        "std": matrix_list(stats.std),
        "diagonal": {key: [float(x) for x in value] for key, value in diagonal.items()},
    }
    if robot.base_dofs:  # floating base: Khalil's partitions A11, A12, A22
        from inertia_study.analysis.floating import block_summary

        out["base_dofs"] = robot.base_dofs
        out["partitions"] = block_summary(stats, robot.base_dofs, robot.joint_names)
    if cartesian is not None:
        from inertia_study.cli.cartesian import cartesian_summary

        out["cartesian"] = cartesian_summary(cartesian)
    return out


def report(robot, trajectory, stats: ElementStats, *, cartesian=None) -> str:
    """The tables of ``analyze`` (with ``cartesian``: the operational-space inertia after them)."""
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
    if cartesian is not None:
        from inertia_study.cli.cartesian import cartesian_report

        lines += ["", *cartesian_report(cartesian)]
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

"""``inertia-study analyze``: the paper's Table 1 for a robot along a trajectory."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from inertia_study.cli import app, user_errors, warn
from inertia_study.cli.console import Progress, wrote
from inertia_study.cli.load_options import (
    CoulombSpeed,
    Gravity,
    PayloadFrame,
    PayloadOption,
    PayloadSweep,
    Wrench,
    WrenchFrame,
    loads_of,
    payload_robot,
    payload_summary,
    sweep_masses,
)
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
    trajectory_options,
)
from inertia_study.dynamics.backends import BACKENDS, DEFAULT_METHOD
from inertia_study.io.resources import DEFAULT_TRAJECTORY
from inertia_study.io.writers.outputs import check_output, write_text_atomic
from inertia_study.stages import stage

if TYPE_CHECKING:  # for annotations only: the modules load when a command runs, not for --help
    import numpy as np

    from inertia_study.analysis.statistics import ElementStats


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
    force: Annotated[bool, typer.Option(help="Overwrite existing outputs (-o, --mcap, --rrd).")] = False,
    cartesian: Annotated[bool, typer.Option(
        help="Also the operational-space inertia at the tool, Lambda = (J H^-1 J^T)^-1, and its 3x3 translational block.")] = False,
    tool_frame: Annotated[str | None, typer.Option(
        help="Tool frame for --cartesian (default: the last joint's child body).")] = None,
    lossless: Annotated[bool, typer.Option(
        help="Record every series at every sample (about 6 GB per hour at 1 kHz); by default the link-frame "
             "matrix is at every sample and the other series are min/max envelopes for display (docs/recordings.md).")] = False,
    profile: Annotated[bool, typer.Option(
        help="Print the time of every stage (read, derivatives, H, statistics, recordings) to stderr.")] = False,
    topic: Topic = None,
    fix: Fix = None,
    time: Time = "auto",
    resample: Resample = None,
    start: Start = None,
    end: End = None,
    base: Base = "auto",
    payload: PayloadOption = None,
    payload_frame: PayloadFrame = None,
    payload_sweep: PayloadSweep = None,
    wrench: Wrench = None,
    wrench_frame: WrenchFrame = None,
    gravity: Gravity = None,
    coulomb_speed: CoulombSpeed = None,
) -> None:
    """Tabulate max |h| of every inertia-matrix element along a trajectory (the RL15 paper's Table 1).

    Also the variation of each axis' effective inertia (min, max, max/min of the diagonal), the
    joint torques with their parts and the drive check of every axis (docs/torques.md).
    """
    from inertia_study.analysis.drive_check import check_drives
    from inertia_study.analysis.statistics import study_inertia
    from inertia_study.model.drives import FRAMES

    if profile:
        import time as clock

        from inertia_study.stages import profiling

        begin = clock.perf_counter()
        with profiling() as stages:
            ctx.invoke(analyze, ctx, **{**ctx.params, "profile": False})
        print(profile_table(stages, clock.perf_counter() - begin), file=sys.stderr)
        return
    from inertia_study.analysis.torques import TorqueSink

    check_choice(frame, FRAMES, "--frame")
    check_choice(method, list(BACKENDS), "--method")
    options = trajectory_options(topic, fix, time, resample, start, end)
    check_outputs([output, mcap, rrd, layout_for(mcap)], inputs=run_inputs(robot_spec, trajectory_file, drives),
                  force=force)
    if rrd is not None:
        from inertia_study.io.writers.recordings import preload_rerun

        preload_rerun()  # rerun's 0.3 s of import beside reading the inputs
    masses = sweep_masses(payload_sweep)
    loads = loads_of(gravity, wrench, wrench_frame, coulomb_speed)
    if tool_frame is not None and not cartesian:
        raise typer.BadParameter("needs --cartesian", param_hint="--tool-frame")
    with stage("read"):
        base_robot, trajectory = load_inputs(robot_spec, trajectory_file, drives, options, strict_limits=strict_limits,
                                             base=base)
    robot, carried = payload_robot(base_robot, payload, payload_frame, payload_sweep)
    # a floating base gets no torques unless loads ask for them (then TorqueModel refuses them)
    torque_sink = TorqueSink(robot, trajectory, loads) if loads is not None or not robot.base_dofs else None
    operational = None
    if cartesian:
        from inertia_study.analysis.cartesian import OperationalSpaceAccumulator

        operational = OperationalSpaceAccumulator(robot, trajectory.q, tool_frame=tool_frame)
    recording = rrd or mcap  # the one the viewer opens
    if recording is None and spawn:
        raise typer.BadParameter("needs --rrd or --mcap", param_hint="--spawn")
    with Progress().stage("inertia matrices", total=trajectory.samples) as advance:
        sinks = [chunk_counter(advance), *(s for s in (torque_sink, operational) if s is not None)]
        if recording is None:
            link_stats = study_inertia(robot, trajectory, method=method, sinks=sinks)
        else:
            link_stats = record_study(robot, trajectory, trajectory_file, drives, frame=frame, method=method, mcap=mcap,
                                      rrd=rrd, force=force, command=command_line(ctx), sinks=sinks,
                                      layout="lossless" if lossless else "display", torques=torque_sink,
                                      payload=payload_summary(carried, payload_frame, robot))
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
    torques = None if torque_sink is None else torque_sink.result()
    checks = [] if torques is None else check_drives(robot.drives, torques, link_stats, robot.joint_names)
    sweep = None
    if masses is not None:
        from inertia_study.analysis.payload_sweep import sweep_inertia

        sweep = sweep_inertia(base_robot, trajectory, masses, payload=carried, frame=payload_frame, loads=loads,
                              method=method)
    if json_out:
        out = summary(robot, trajectory, stats, method, cartesian=operational_stats)
        out.update(torque_outputs(torques, checks))
        out["payload"] = payload_summary(carried, payload_frame, robot)
        if sweep is not None:
            out["payload_sweep"] = sweep_summary(sweep, robot, frame)
        text = json.dumps(json_ready(out), indent=1, allow_nan=False)
    else:
        described = payload_summary(carried, payload_frame, robot)
        header = [] if described is None else [f"payload     {described['description']} in frame {described['frame']}"]
        text = report(robot, trajectory, stats, header, cartesian=operational_stats)
        if torques is not None:
            text += "\n\n" + torque_report(robot, torques, checks)
        elif robot.base_dofs:
            text += "\n\ntorques     not computed: a floating base's axes are not driven"
        if sweep is not None:
            text += "\n\n" + sweep_report(sweep, robot, frame)
    if output is None:
        print(text)
    else:
        check_output(output, inputs=[robot.source, robot.drives.source], force=True)  # existence checked above
        write_text_atomic(output, text + "\n")
        wrote(output)


def json_ready(value):
    """``value`` with every NaN or infinity (a max/min ratio of a zero diagonal) as ``None``: valid JSON."""
    if isinstance(value, float):
        return value if value == value and abs(value) != float("inf") else None
    if isinstance(value, dict):
        return {key: json_ready(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(item) for item in value]
    return value


def chunk_counter(advance):
    """A study sink that reports each chunk's samples to ``advance``."""

    def sink(samples: slice, H) -> None:
        advance(samples.stop - samples.start)

    return sink


def profile_table(stages, wall: float) -> str:
    """The stages of ``analyze --profile``: busy time, share of the wall time, calls.

    ``read`` is the reading alone: the derivative estimation inside it is its own row.
    Stages on other threads (compression, file writes) overlap the main thread's.
    """
    from inertia_study.io.tables import table

    rows = []
    seconds = dict(stages.seconds)
    if "read" in seconds and "derivatives" in seconds:
        seconds["read"] -= seconds["derivatives"]
    for name, _, calls in stages.rows():
        rows.append([name, f"{seconds[name]:.3f}", f"{100 * seconds[name] / wall:.0f} %", str(calls)])
    rows.append(["wall (whole command)", f"{wall:.3f}", "100 %", ""])

    note = "stages on other threads (MCAP compress, MCAP write, rrd write) overlap the others"
    return "profile\n" + table(["stage", "busy [s]", "of wall", "calls"], rows) + f"\n{note}"


def layout_for(mcap: Path | None) -> Path | None:
    """The Foxglove layout written beside an MCAP recording."""
    if mcap is None:
        return None
    from inertia_study.io.writers.foxglove_layout import layout_path

    return layout_path(mcap)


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
                 mcap: Path | None, rrd: Path | None, force: bool, command: str, sinks=(),
                 layout: str = "display", torques=None, payload: dict | None = None) -> ElementStats:
    """The study with its recordings written by the study's sinks (and ``sinks``, called first).

    ``torques``: the :class:`~inertia_study.analysis.torques.TorqueSink` among ``sinks``,
    whose series are recorded too; ``payload``: the payload carried, for the metadata.

    MCAP times start at the trajectory's own time base (a recording's first stamp), else at
    the start of this run (``created_utc`` in the metadata, whole seconds).
    """
    from inertia_study.analysis.statistics import study_inertia
    from inertia_study.analysis.summary import FRAME_MEANING
    from inertia_study.io.writers.recordings import (
        check_recordings,
        open_recordings,
        recording_attachments,
        run_metadata,
    )

    check_recordings(mcap=mcap, rrd=rrd, inputs=[path, drives, robot.source], force=force)
    metadata = run_metadata(robot, trajectory, trajectory_path=path, frame=frame, method=method,
                            frame_meanings=FRAME_MEANING, command_line=command, payload=payload,
                            loads=None if torques is None else torques.model)
    origin = trajectory.start_time_ns
    if origin is None:
        from datetime import datetime

        origin = int(datetime.fromisoformat(metadata["created_utc"]).timestamp()) * 1_000_000_000
    with open_recordings(robot, trajectory, mcap=mcap, rrd=rrd, frame=frame, metadata=metadata,
                         attachments=recording_attachments(robot, path), layout=layout,
                         time_origin_ns=origin, torques=torques) as writers:
        return study_inertia(robot, trajectory, method=method, sinks=[*sinks, *writers])


def summary(robot, trajectory, stats: ElementStats, method: str, *, cartesian=None) -> dict:
    """The JSON object of ``analyze --json`` (with ``cartesian``: a ``cartesian`` key)."""
    from inertia_study.analysis.summary import inertia_summary

    out = inertia_summary(robot, trajectory, stats, method)
    if cartesian is not None:
        from inertia_study.cli.cartesian import cartesian_summary

        out["cartesian"] = cartesian_summary(cartesian)
    return out


def report(robot, trajectory, stats: ElementStats, header: list[str] | None = None, *, cartesian=None) -> str:
    """The tables of ``analyze``; ``header`` lines go below the drives line; ``cartesian``: the operational-space inertia after them."""
    from inertia_study.analysis.summary import FRAME_MEANING
    from inertia_study.io.tables import fmt, matrix_table, table
    from inertia_study.model.units import element_units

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
    lines += header or []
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
    from inertia_study.io.tables import fmt, matrix_table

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
    from inertia_study.io.tables import fmt, table


    return table(["", *columns], [[rows[i], *(fmt(x) for x in values[i])] for i in range(len(rows))])


def torque_outputs(torques, checks) -> dict:
    """The ``torque`` and ``drive_check`` entries of ``analyze --json`` (``null`` and ``[]`` without torques)."""
    from inertia_study.analysis.drive_check import drive_check_summary
    from inertia_study.analysis.torques import torque_summary

    if torques is None:
        return {"torque": None, "drive_check": []}
    return {"torque": torque_summary(torques), "drive_check": drive_check_summary(checks)}


def torque_report(robot, torques, checks) -> str:
    """The torque and drive-check tables of ``analyze``."""
    from inertia_study.analysis.drive_check import drive_check_summary
    from inertia_study.dynamics.torque import PARTS
    from inertia_study.io.tables import ZERO, fmt, table

    names = [f"{i + 1} {robot.joint_names[i]}" for i in range(robot.n)]
    loads = [f"gravity ({', '.join(f'{g:g}' for g in torques.gravity)}) m/s^2"]
    if torques.wrench is not None:
        loads.append(f"tool wrench on the environment f = ({', '.join(f'{x:g}' for x in torques.wrench[:3])}) N, "
                     f"m = ({', '.join(f'{x:g}' for x in torques.wrench[3:])}) N m, world axes, at {torques.wrench_frame}")
    heads = ["H_ii qdd_i", "coupling", "Coriolis", "gravity", "friction", "external"]
    scale = float(max(torques.link.peak.max(), *(p.peak.max() for p in torques.parts.values())))

    def small(x: float) -> str:  # zero up to rounding next to the largest torque, as in the tables above
        return "~0" if 0 < abs(x) < ZERO * scale else fmt(x)

    rows = [[names[i], small(torques.link.peak[i]), small(torques.link.rms[i]),
             *(small(torques.parts[part].peak[i]) for part in PARTS)] for i in range(robot.n)]
    lines = [
        f"Joint torques, link side [N m; N for a prismatic axis]: {'; '.join(loads)}",
        "(peak = max |tau| over the trajectory; the parts' peaks are reached at different times)",
        table(["axis", "peak", "RMS", *[f"peak {h}" for h in heads]], rows),
        "",
        "Drive check, motor side (gearbox efficiency applied; margin = 1 - value / limit)",
    ]
    rows = []
    for row in drive_check_summary(checks):
        m = row["margins"]
        rows.append([names[row["axis"] - 1], limit_cell(row["peak_motor_torque"], row["max_torque"], m["peak_torque"]),
                     limit_cell(row["rms_motor_torque"], row["rated_torque"], m["rms_torque"]),
                     limit_cell(row["peak_motor_speed_rpm"], row["max_speed_rpm"], m["speed"]),
                     limit_cell(row["inertia_ratio"], row["max_inertia_ratio"], m["inertia_ratio"]),
                     fmt(row["peak_power"]), {True: "ok", False: "FAIL", None: "-"}[row["ok"]]])
    lines.append(table(["axis", "peak tau_m / max [N m]", "RMS tau_m / rated [N m]", "peak speed / max [rpm]",
                        "load/rotor inertia / limit", "peak power [W]", "check"], rows))
    missing = [reason for row in checks for reason in row.not_checked]
    if missing:
        lines.append("not checked: " + "; ".join(missing))
    return "\n".join(lines)


def limit_cell(value, limit, margin) -> str:
    """``value / limit (margin %)``, or the value alone when there is no limit."""
    from inertia_study.io.tables import fmt

    if value is None:
        return "-"
    if limit is None:
        return fmt(value)
    return f"{fmt(value)} / {fmt(limit)} ({100 * margin:+.3g} %)"


def sweep_summary(points, robot, frame: str) -> dict:
    """The ``payload_sweep`` object of ``analyze --json``: per mass, the diagonal in ``frame`` and the drive check."""
    from inertia_study.analysis.drive_check import drive_check_summary
    from inertia_study.analysis.torques import plain

    out = []
    for point in points:
        stats = point.elements.referred(robot.drives, frame)
        diagonal = stats.diagonal()
        out.append({
            "mass": point.mass,
            "diagonal": {key: plain(value) for key, value in diagonal.items()},
            "max_abs": plain(stats.max_abs),
            "motor_torque": None if point.torques is None else {"peak": plain(point.torques.motor.peak),
                                                                 "rms": plain(point.torques.motor.rms)},
            "drive_check": drive_check_summary(point.drive_check),
        })
    return {"frame": frame, "masses": [p.mass for p in points], "points": out}


def sweep_report(points, robot, frame: str) -> str:
    """The payload sweep of ``analyze``: one column per mass."""
    from inertia_study.io.tables import fmt, table

    masses = [f"{p.mass:g} kg" for p in points]
    rows = []
    for i in range(robot.n):
        label = f"{i + 1} {robot.joint_names[i]}"
        diag = [p.elements.referred(robot.drives, frame).diagonal() for p in points]
        rows.append([f"{label} max/min", *(f"{d['ratio'][i]:.4f}" for d in diag)])
        rows.append([f"{label} max h_{i + 1}{i + 1}", *(fmt(d["max"][i]) for d in diag)])
        if points[0].torques is not None:
            rows.append([f"{label} peak tau_m [N m]", *(fmt(p.torques.motor.peak[i]) for p in points)])
            rows.append([f"{label} drive check",
                         *({True: "ok", False: "FAIL", None: "-"}[p.drive_check[i].ok] for p in points)])
    return "\n".join([f"Payload sweep ({frame} frame): the study rerun for each payload mass",
                      table(["", *masses], rows)])

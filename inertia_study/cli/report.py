"""``inertia-study export`` and ``inertia-study report``: couplings, simplified models, control.

Both run the coupling study (:func:`inertia_study.analysis.coupling.study.study_coupling`) with the
same options; ``export`` writes MODEL.json for python-control, ``report`` a folder with
Markdown, HTML and figures. matplotlib and python-control are imported only when used.
"""

from __future__ import annotations

import json
from contextlib import nullcontext
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from inertia_study.cli import app, user_errors, warn
from inertia_study.cli.analyze import check_choice, command_line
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
from inertia_study.cli.outputs import check_outputs, run_inputs, warn_stale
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

if TYPE_CHECKING:  # for annotations only: the modules load when a command runs, not for --help
    from inertia_study.io.readers.trajectories import TrajectoryOptions

RobotOption = Annotated[str | None, typer.Option("--robot",
    help="Name in robots/, example-robot-data name, or .yaml/.urdf/.xml path (default: the program's or recording's robot, else rl15).")]
TrajectoryOption = Annotated[Path, typer.Option("--trajectory", help="Trajectory: .csv, motion program .yaml, or rosbag2 .mcap.")]
DrivesOption = Annotated[Path | None, typer.Option(help="Drive-train overlay (YAML keyed by joint name).")]
Method = Annotated[str, typer.Option(help=f"Inertia backend: {', '.join(BACKENDS)}.")]
TorqueShare = Annotated[float, typer.Option(help="Pair droppable when its coupling torque stays <= this fraction of the rated torque, (0, 1].")]
Coupling = Annotated[float, typer.Option(help="... and its normalised coupling max |k_ij| <= this, (0, 1].")]
Budget = Annotated[float, typer.Option(help="Error budget of a simplified model, fraction of the rated torque (> 0).")]
BudgetOn = Annotated[str, typer.Option(help="Budget on the max or rms torque error.")]
Nominal = Annotated[str, typer.Option(help="Constant diagonal / nominal inertia: mean, max or min over the trajectory.")]
Blocks = Annotated[str, typer.Option(help="Block-diagonal model: 'auto' (from the coupling structure) or e.g. 1-3/4-6.")]
Reference = Annotated[str, typer.Option(help="Reference torque: rated or max motor torque (times |r|), or inertial (peak of H qdd).")]
BandwidthHz = Annotated[float, typer.Option(help="Closed-loop natural frequency of the per-axis controllers [Hz].")]
FilterRatio = Annotated[float, typer.Option(
    help="Derivative filter: its closed-loop pole at this many times the bandwidth (inf: no filter, improper).")]
ControlPeriod = Annotated[float, typer.Option(
    help="Period of the sampled controller [s], separate from the trajectory's sample period.")]
Damping = Annotated[float, typer.Option(help="Damping ratio of the per-axis controllers.")]
Controller = Annotated[str, typer.Option(help="pd or pid.")]
StrictLimits = Annotated[bool, typer.Option(help="Positions outside joint limits are an error, not a warning.")]
Force = Annotated[bool, typer.Option(help="Replace an existing output.")]


def run_study(robot_spec: str | None, trajectory_file: Path, drives: Path | None, method: str, strict_limits: bool,
              reading: TrajectoryOptions, *, needs_drives: bool = False, base: str = "auto", **choices):
    """Load the inputs, check the options and run the coupling study (see :func:`run_studies`)."""
    return run_studies(robot_spec, trajectory_file, drives, method, strict_limits, reading, needs_drives=needs_drives, base=base,
                       **choices)[0]


def run_studies(robot_spec: str | None, trajectory_file: Path, drives: Path | None, method: str, strict_limits: bool,
                reading: TrajectoryOptions, *, needs_drives: bool = False, base: str = "auto", payload: str | None = None,
                payload_frame: str | None = None, payload_sweep: str | None = None, loads=None, **choices):
    """Load the inputs, check the options and run the coupling study, with a payload and per sweep mass.

    Returns ``(study, payload summary or None, sweep)``: ``sweep`` is ``(mass, CouplingStudy)``
    per mass of ``payload_sweep`` (None without one).
    """
    from inertia_study.analysis.coupling.metrics import CouplingThresholds
    from inertia_study.analysis.coupling.simplify import parse_partition
    from inertia_study.analysis.coupling.study import CouplingOptions, study_coupling
    from inertia_study.control.export import require_drives

    check_choice(method, list(BACKENDS), "--method")
    thresholds = CouplingThresholds(torque_share=choices.pop("torque_share"), coupling=choices.pop("coupling"))
    blocks = choices.pop("blocks")
    options = CouplingOptions(thresholds=thresholds, **choices)  # checks budget, nominal, metric, reference
    masses = sweep_masses(payload_sweep)
    base_robot, trajectory = load_inputs(robot_spec, trajectory_file, drives, reading, strict_limits=strict_limits,
                                         base=base)
    robot, carried = payload_robot(base_robot, payload, payload_frame, payload_sweep)
    if needs_drives:
        require_drives(robot)
    if blocks != "auto":
        options = replace(options, blocks=parse_partition(blocks, robot.n))
    if not robot.drives.any_known:
        warn(f"robot {robot.name!r} has no drive data: r = 1, J_m = 0")
    from inertia_study.io.spill import spill_inertia

    # pass 1's H kept for pass 2 in an unlinked temporary file when there is room (else computed again)
    with spill_inertia(robot.n, trajectory.samples) or nullcontext() as spill:
        study = study_coupling(robot, trajectory, options=options, method=method, loads=loads, progress=Progress(),
                               keep=spill)
    fallback = [name for name, basis in zip(robot.joint_names, study.reference.basis, strict=True) if basis == "inertial"]
    if fallback:
        warn(f"no {options.reference} motor torque for {', '.join(fallback)}: their torque shares and errors are "
             "relative to the full model's peak inertial torque along the trajectory")
    sweep = None
    if masses is not None:
        from inertia_study.analysis.payload_sweep import sweep_coupling

        sweep = sweep_coupling(base_robot, trajectory, masses, payload=carried, frame=payload_frame, options=options,
                               loads=loads, method=method)
    return study, payload_summary(carried, payload_frame, robot), sweep


def simulation_options(**choices):
    """The closed-loop options, checked."""
    from inertia_study.control.simulation.study import SimulationOptions

    return SimulationOptions(**choices)


def warn_closed_loop(closed_loop) -> None:
    """Each model's warnings (saturation that never ends, divergence) on stderr, one line each."""
    for run in closed_loop.runs:
        for line in run.warnings:
            warn(f"closed loop, model {run.name}: {line}")


@app.command("export")
@user_errors
def export(
    output: Annotated[Path, typer.Option("-o", "--output", help="MODEL.json to write.")],
    robot_spec: RobotOption = None,
    trajectory_file: TrajectoryOption = DEFAULT_TRAJECTORY,
    drives: DrivesOption = None,
    frame: Annotated[str, typer.Option(help="motor (torque/angle of each motor; needs drive data) or link.")] = "motor",
    mask: Annotated[str, typer.Option(
        "--model", help="Mask to export: recommended, full, masked, block, diagonal, constant.")] = "recommended",
    at: Annotated[list[float] | None, typer.Option(help="Time in s of an operating point of the coupled model (repeatable).")] = None,
    control_period: ControlPeriod = 0.001,
    dt: Annotated[float | None, typer.Option(hidden=True, help="Deprecated: --control-period.")] = None,
    bandwidth_hz: BandwidthHz = 10.0,
    damping: Damping = 0.7,
    controller: Controller = "pd",
    filter_ratio: FilterRatio = 10.0,
    torque_share: TorqueShare = 0.01,
    coupling: Coupling = 0.1,
    budget: Budget = 0.05,
    budget_on: BudgetOn = "max",
    nominal: Nominal = "mean",
    blocks: Blocks = "auto",
    reference: Reference = "rated",
    method: Method = DEFAULT_METHOD,
    strict_limits: StrictLimits = False,
    topic: Topic = None,
    fix: Fix = None,
    time: Time = "auto",
    resample: Resample = None,
    start: Start = None,
    end: End = None,
    base: Base = "auto",
    payload: PayloadOption = None,
    payload_frame: PayloadFrame = None,
    force: Force = False,
) -> None:
    """Write MODEL.json: the simplified inertia model, per-axis plants and tuned controllers for python-control."""
    import numpy as np

    from inertia_study.control.export import EXPORT_FRAMES, build_export
    from inertia_study.control.tuning import check_request
    from inertia_study.io.model_json import write_model
    check_choice(frame, EXPORT_FRAMES, "--frame")
    check_outputs([output], inputs=run_inputs(robot_spec, trajectory_file, drives), force=force)
    check_request(2 * np.pi * bandwidth_hz, damping, controller, filter_ratio=filter_ratio)
    if dt is not None:
        warn("--dt is deprecated: use --control-period (the period of the sampled controller and plants)")
        control_period = dt
    reading = trajectory_options(topic, fix, time, resample, start, end)
    study, carried, _ = run_studies(robot_spec, trajectory_file, drives, method, strict_limits, reading,
                                    needs_drives=frame == "motor", payload=payload, payload_frame=payload_frame,
                                    torque_share=torque_share, coupling=coupling, budget=budget, budget_metric=budget_on,
                                    nominal=nominal, blocks=blocks, reference=reference, base=base)
    export = build_export(study, frame=frame, at=at, control_period=control_period, bandwidth_hz=bandwidth_hz,
                          damping=damping, controller=controller, filter_ratio=filter_ratio, mask=mask, payload=carried)
    write_model(output, export)
    print(f"{export.n} axes, {export.frame} frame, model {export.models.exported} "
          f"({int((export.mask.sum() - export.n) // 2)} coupling pairs kept), {len(export.samples)} operating points; "
          f"load with inertia_study.load_model({str(output)!r})")
    wrote(output)


@app.command("report")
@user_errors
def report(
    ctx: typer.Context,
    output: Annotated[Path, typer.Option("-o", "--output", help="Report folder to write (an earlier report is replaced with --force).")],
    robot_spec: RobotOption = None,
    trajectory_file: TrajectoryOption = DEFAULT_TRAJECTORY,
    drives: DrivesOption = None,
    frame: Annotated[str, typer.Option(help="Frame of Table 1 and the time plots: link, paper or motor.")] = "paper",
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as one JSON object.")] = False,
    bounds: Annotated[bool, typer.Option(
        "--bounds", help="Add the bounds of every element over the joint limits (as `inertia-study bounds`).")] = False,
    bandwidth_hz: BandwidthHz = 10.0,
    damping: Damping = 0.7,
    controller: Controller = "pd",
    filter_ratio: FilterRatio = 10.0,
    simulate: Annotated[bool, typer.Option(help="Add the closed-loop section: every model simulated on the robot.")] = True,
    control_period: ControlPeriod = 0.001,
    compensation: Annotated[str, typer.Option(help="Closed loop: feedforward compensation full, gravity or none.")] = "full",
    tool_budget_mm: Annotated[float, typer.Option(help="Closed loop: worst tool error a recommended model may reach [mm].")] = 0.1,
    torque_share: TorqueShare = 0.01,
    coupling: Coupling = 0.1,
    budget: Budget = 0.05,
    budget_on: BudgetOn = "max",
    nominal: Nominal = "mean",
    blocks: Blocks = "auto",
    reference: Reference = "rated",
    method: Method = DEFAULT_METHOD,
    strict_limits: StrictLimits = False,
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
    force: Force = False,
) -> None:
    """Coupling report: Table 1, Fig. 3-style plots, coupling flags, simplified-model errors, pole spread, torques, drive check."""
    import numpy as np

    from inertia_study.control.tuning import check_request
    from inertia_study.io.writers.report import build_report, check_report_target, write_report
    from inertia_study.model.drives import FRAMES

    check_choice(frame, FRAMES, "--frame")
    check_report_target(output, inputs=run_inputs(robot_spec, trajectory_file, drives), force=force)
    warn_stale([output.parent])
    check_request(2 * np.pi * bandwidth_hz, damping, controller, filter_ratio=filter_ratio)
    options = simulation_options(control_period=control_period, bandwidth_hz=bandwidth_hz, damping=damping,
                                 controller=controller, filter_ratio=filter_ratio, compensation=compensation,
                                 tool_budget_mm=tool_budget_mm) if simulate else None
    reading = trajectory_options(topic, fix, time, resample, start, end)
    loads = loads_of(gravity, wrench, wrench_frame, coulomb_speed)
    study, carried, sweep = run_studies(robot_spec, trajectory_file, drives, method, strict_limits, reading,
                                        payload=payload, payload_frame=payload_frame, payload_sweep=payload_sweep,
                                        loads=loads, torque_share=torque_share, coupling=coupling, budget=budget,
                                        budget_metric=budget_on, nominal=nominal, blocks=blocks, reference=reference,
                                        base=base)
    workspace = None
    if bounds:
        from inertia_study.analysis.bounds import workspace_bounds

        workspace = workspace_bounds(study.robot)
    closed_loop = None
    if options is not None:
        if study.robot.base_dofs:
            warn(f"robot {study.robot.name!r} has a floating base: no closed-loop section (fixed-base arms only)")
        else:
            from inertia_study.cli import FLAGS
            from inertia_study.control.simulation.study import simulate_study
            from inertia_study.control.tuning import TuningError

            try:
                closed_loop = simulate_study(study, options)
            except TuningError as err:  # a controller the control period cannot sample: the rest still holds
                warn(f"no closed-loop section: {err.spelled(FLAGS)}")
            else:
                warn_closed_loop(closed_loop)
    result = build_report(study, frame=frame, bandwidth_hz=bandwidth_hz, damping=damping, controller=controller,
                          filter_ratio=filter_ratio, closed_loop=closed_loop, payload=carried, sweep=sweep,
                          bounds=workspace, command_line=command_line(ctx))
    write_report(output, result)
    if json_out:
        print(json.dumps(result.summary, indent=1, allow_nan=False))
    else:
        recommended = next(m for m in result.summary["models"] if m["name"] == result.summary["recommended"])
        print(f"{output}/report.md, report.html, summary.json, figures/; recommended: {recommended['label']}")
    wrote(output)


@app.command("model")
@user_errors
def show_model(
    path: Annotated[Path, typer.Argument(help="MODEL.json written by `inertia-study export`.")],
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Check MODEL.json and show its per-axis plants, gains, closed-loop poles and margins."""
    from inertia_study.control.model import model_overview
    from inertia_study.io.model_json import load_model
    from inertia_study.io.tables import fmt, table

    overview = model_overview(load_model(path))
    if json_out:
        print(json.dumps(overview, indent=1, allow_nan=False))
        return
    print(f"{path}: {len(overview['axes'])} axes, {overview['frame']} frame, model {overview['model']}, "
          f"{overview['controller']} at {overview['bandwidth_hz']:.4g} Hz, damping {overview['damping']:g}, "
          f"control period {overview['dt']:.4g} s (Tustin, one period of delay)")
    rows = []
    for a in overview["axes"]:
        rows.append([a["name"], *(fmt(a["inertia"][b]) for b in ("min", "nominal", "max")), fmt(a["kp"]), fmt(a["kd"]),
                     f"{a['phase_margin']['max']:.1f} .. {a['phase_margin']['min']:.1f}",
                     f"{a['bandwidth']['max']:.4g} .. {a['bandwidth']['min']:.4g}"])
    print(table(["axis", "J min", "J nominal", "J max", "kp", "kd", "sampled PM at J max .. min [deg]",
                 "-3 dB bandwidth at J max .. min [rad/s]"], rows))

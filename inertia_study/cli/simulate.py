"""``inertia-study simulate``: every simplified model in closed loop on the full nonlinear robot.

Runs the coupling study (the five models) and then
:func:`inertia_study.control.simulation.study.simulate_study`; prints a table, or with
``--json`` one object (docs/simulation.md).
"""

from __future__ import annotations

import json
from typing import Annotated

import typer

from inertia_study.cli import app, user_errors
from inertia_study.cli.report import (
    BandwidthHz,
    Blocks,
    Budget,
    BudgetOn,
    Controller,
    ControlPeriod,
    Coupling,
    Damping,
    DrivesOption,
    FilterRatio,
    Method,
    Nominal,
    Reference,
    RobotOption,
    StrictLimits,
    TorqueShare,
    TrajectoryOption,
    run_study,
    simulation_options,
    warn_closed_loop,
)
from inertia_study.cli.trajectory_options import End, Fix, Resample, Start, Time, Topic, trajectory_options
from inertia_study.dynamics.backends import DEFAULT_METHOD
from inertia_study.io.resources import DEFAULT_TRAJECTORY


@app.command("simulate")
@user_errors
def simulate(
    robot_spec: RobotOption = None,
    trajectory_file: TrajectoryOption = DEFAULT_TRAJECTORY,
    drives: DrivesOption = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object instead of a table.")] = False,
    control_period: ControlPeriod = 0.001,
    bandwidth_hz: BandwidthHz = 10.0,
    damping: Damping = 0.7,
    controller: Controller = "pd",
    filter_ratio: FilterRatio = 10.0,
    compensation: Annotated[str, typer.Option(
        help="Feedforward compensation besides H_s qdd: full (Coriolis, centrifugal, gravity), gravity or none.")] = "full",
    friction_compensation: Annotated[bool, typer.Option(help="Add the drives' friction to the feedforward.")] = True,
    delay: Annotated[bool, typer.Option(help="One control period of computation delay.")] = True,
    substeps: Annotated[int, typer.Option(help="Runge-Kutta steps per control period.")] = 1,
    tool_budget_mm: Annotated[float, typer.Option(help="Worst tool error a recommended model may reach [mm].")] = 0.1,
    tool: Annotated[str | None, typer.Option(help="Frame whose origin is the tool point (default: tool, else the last).")] = None,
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
) -> None:
    """Simulate the five simplified models in closed loop: tracking errors (joint, tool), saturation, recommendation."""
    import numpy as np

    from inertia_study.control.simulation.study import closed_loop_summary, simulate_study
    from inertia_study.control.tuning import check_request

    check_request(2 * np.pi * bandwidth_hz, damping, controller, filter_ratio=filter_ratio)
    options = simulation_options(control_period=control_period, bandwidth_hz=bandwidth_hz, damping=damping,
                                 controller=controller, filter_ratio=filter_ratio, compensation=compensation,
                                 friction_compensation=friction_compensation, delay=delay, substeps=substeps,
                                 tool_budget_mm=tool_budget_mm, tool=tool)
    reading = trajectory_options(topic, fix, time, resample, start, end)
    study = run_study(robot_spec, trajectory_file, drives, method, strict_limits, reading,
                      torque_share=torque_share, coupling=coupling, budget=budget, budget_metric=budget_on,
                      nominal=nominal, blocks=blocks, reference=reference)
    closed_loop = simulate_study(study, options)
    warn_closed_loop(closed_loop)
    summary = closed_loop_summary(closed_loop, study.robot.joint_names)
    if json_out:
        print(json.dumps(summary, indent=1, allow_nan=False))
    else:
        print(closed_loop_text(summary, study.robot.name, str(trajectory_file)))


def closed_loop_text(s: dict, robot: str, trajectory: str) -> str:
    """The table ``simulate`` prints."""
    import numpy as np

    from inertia_study.io.tables import table

    c = s["controller"]
    names = s["joint_names"]
    head = (f"{robot} on {trajectory}: {s['periods']} periods of {1e3 * s['control_period']:g} ms; "
            f"{c['kind'].upper()} at {c['bandwidth_hz']:.4g} Hz, damping {c['damping']:g}, tuned in the {c['frame']} frame, "
            f"Tustin, {c['delay_periods']} period of delay; feedforward H_s qdd + {s['compensation']} compensation")
    rows = []
    for m in s["models"]:
        errors = np.array([np.nan if x is None else x for x in m["max_error"]])
        worst = int(np.nanargmax(errors)) if np.isfinite(errors).any() else 0
        sat = sum(m["saturated_s"])
        rows.append([m["label"], str(m["kept_pairs"]), f"{m['tool_error_mm']['max']:.4g}", f"{m['tool_error_mm']['rms']:.4g}",
                     f"{1e3 * errors[worst]:.4g} ({names[worst]})", f"{sat:.4g}", "yes" if m["within_budget"] else "no"])
    out = [head, "", table(["model", "pairs kept", "tool max [mm]", "tool rms [mm]", "worst joint error [mrad]",
                            "saturated [s]", f"within {s['tool_budget_mm']:g} mm"], rows), ""]
    label = next(m["label"] for m in s["models"] if m["name"] == s["recommended"])
    if s["recommended_within_budget"]:
        out.append(f"recommended in closed loop: {label}: {s['statement']}")
    else:
        out.append(f"no model keeps the tool within {s['tool_budget_mm']:g} mm: {s['statement']}")
    if s["torque_recommended"] != s["recommended"]:
        out.append(f"the torque-error budget recommends {s['torque_recommended']}: {s['torque_statement']}")
    for c in s["containments"]:
        why = "equal within 1 %" if c["equal"] else "the dropped terms happen to offset part of the tracking error"
        out.append(f"note: {c['larger']} keeps every term of {c['smaller']} but its tool error is {c['excess_mm']:.3g} mm "
                   f"larger ({why})")
    return "\n".join(out)

"""Payload, external wrench, gravity and friction options, shared by every command that takes them.

Parsing and checking happen in the library (:mod:`inertia_study.model.payload`,
:mod:`inertia_study.dynamics.torque`), which raises typed errors naming its parameters; the
CLI maps them onto these flags (``FLAGS`` in :mod:`inertia_study.cli`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

import typer

if TYPE_CHECKING:
    from inertia_study.dynamics.torque import Loads
    from inertia_study.model.payload import Payload
    from inertia_study.model.robot import Robot

PayloadOption = Annotated[str | None, typer.Option(
    "--payload", help="Payload MASS[@X,Y,Z[,IXX,IYY,IZZ]]: kg, centre of mass in m and principal moments about it "
                      "in kg m^2, in --payload-frame (default: the last joint's body frame).")]
PayloadFrame = Annotated[str | None, typer.Option(
    "--payload-frame", help="Frame of the model that carries the payload (default: the last joint's body frame).")]
PayloadSweep = Annotated[str | None, typer.Option(
    "--payload-sweep", help="Rerun the study for each payload mass, START:STOP:STEP or M1,M2,... [kg] (the payload's "
                            "centre of mass from --payload, its inertia scaled with the mass).")]
Wrench = Annotated[str | None, typer.Option(
    "--wrench", help="FX,FY,FZ[,MX,MY,MZ] [N, N m]: the wrench the tool exerts on its environment, in world axes, "
                     "acting at the origin of --wrench-frame.")]
WrenchFrame = Annotated[str | None, typer.Option(
    "--wrench-frame", help="Frame at whose origin --wrench acts (default: the last joint's body frame).")]
Gravity = Annotated[str | None, typer.Option(
    "--gravity", help="Gravity GX,GY,GZ [m/s^2] in world axes (default: the model's, usually 0,0,-9.81).")]
CoulombSpeed = Annotated[float | None, typer.Option(
    "--coulomb-speed", help="Joint speed v_eps of the Coulomb friction's smooth sign tanh(qd / v_eps) "
                            "[rad/s] (default 0.001).")]


def payload_robot(robot: Robot, payload: str | None, payload_frame: str | None,
                  sweep: str | None = None) -> tuple[Robot, Payload | None]:
    """The robot carrying ``--payload`` (unchanged without one) and the parsed payload."""
    if payload is None:
        if payload_frame is not None and sweep is None:
            from inertia_study.cli import fail

            raise fail("--payload-frame names where a payload goes, but no --payload (or --payload-sweep) is given")
        if payload_frame is not None:  # the sweep's frame: check it now, before any study runs
            from inertia_study.model.frames import find_frame

            find_frame(robot.model, payload_frame, what="payload frame")
        return robot, None
    from inertia_study.model.payload import parse_payload, with_payload

    parsed = parse_payload(payload)
    return with_payload(robot, parsed, payload_frame), parsed


def sweep_masses(sweep: str | None) -> tuple[float, ...] | None:
    """The masses of ``--payload-sweep``, or None."""
    if sweep is None:
        return None
    from inertia_study.model.payload import parse_sweep

    return parse_sweep(sweep)


def loads_of(gravity: str | None, wrench: str | None, wrench_frame: str | None,
             coulomb_speed: float | None) -> Loads | None:
    """The loads the options give; None when none is given (the defaults then apply)."""
    if gravity is None and wrench is None and wrench_frame is None and coulomb_speed is None:
        return None
    from inertia_study.dynamics.torque import COULOMB_SPEED, Loads, parse_gravity, parse_wrench

    return Loads(gravity=None if gravity is None else parse_gravity(gravity),
                 wrench=None if wrench is None else parse_wrench(wrench), wrench_frame=wrench_frame,
                 coulomb_speed=COULOMB_SPEED if coulomb_speed is None else coulomb_speed)


def payload_summary(payload: Payload | None, frame: str | None, robot: Robot) -> dict | None:
    """The ``payload`` object of the JSON outputs (:func:`inertia_study.model.payload.payload_summary`)."""
    if payload is None:
        return None
    from inertia_study.model.payload import payload_summary as summary

    return summary(payload, frame, robot)

"""``inertia-study robots`` and ``inertia-study robot NAME``."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from inertia_study.cli import app, user_errors
from inertia_study.cli.trajectory_options import Base
from inertia_study.errors import InertiaStudyError

if TYPE_CHECKING:  # for annotations only: the modules load when a command runs, not for --help
    from inertia_study.model.robot import Robot


@app.command("robots")
@user_errors
def list_robots(
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object instead of the table.")] = False,
) -> None:
    """List the robots: descriptions in robots/, and example-robot-data names."""
    from inertia_study.io.tables import table

    entries = robot_entries()
    if json_out:
        print(json.dumps({"robots": entries}, indent=1))
        return
    rows = [[e["name"], e["from"], str(e["dof"]) if e["dof"] is not None else "-",
             drive_text(e) if e["supported"] else f"not supported: {e['error']}"]
            for e in entries if e["drives"] is not None or e["error"]]
    others = [e["name"] for e in entries if e["drives"] is None and not e["error"]]
    print(table(["name", "from", "DoF", "drive data"], rows))
    print()
    print("Other example-robot-data robots, without drive data here (give --drives FILE):")
    print(textwrap.fill(", ".join(others), width=100, initial_indent="  ", subsequent_indent="  "))


def robot_entries() -> list[dict]:
    """Every robot that can be named: ``robots/`` descriptions, then example-robot-data.

    Robots with drive data (a description, or an overlay shipped in ``robots/``) are loaded, to
    give their axes; the other example-robot-data names are listed only (loading all of them
    would take seconds).
    """
    from inertia_study.io.readers.robot_files import example_robot_names
    from inertia_study.io.readers.robots import load_robot, shipped_drives, shipped_robots

    entries = []
    for name, path in shipped_robots().items():
        robot = load_robot(name)
        entries.append(robot_entry(name, "robots/", robot, str(path)))
    for name in example_robot_names():
        overlay = shipped_drives(name)
        if overlay is None:
            entries.append({"name": name, "from": "example-robot-data", "dof": None, "joint_names": None,
                            "supported": True, "error": None, "drives": None, "drives_source": None, "source": None})
            continue
        try:
            robot = load_robot(name)
        except InertiaStudyError as err:
            entries.append({"name": name, "from": "example-robot-data", "dof": None, "joint_names": None,
                            "supported": False, "error": str(err), "drives": None, "drives_source": str(overlay),
                            "source": None})
            continue
        entries.append(robot_entry(name, "example-robot-data", robot, str(robot.source) if robot.source else None))
    return entries


def robot_entry(name: str, origin: str, robot: Robot, source: str | None) -> dict:
    """One loaded robot of ``robots --json``."""
    return {"name": name, "from": origin, "dof": robot.n, "joint_names": list(robot.joint_names), "supported": True,
            "error": None, "drives": drive_summary(robot), "drives_source": robot.drives.source, "source": source}


def drive_text(entry: dict) -> str:
    """The drive-data column of ``robots``."""
    return entry["drives"] or "none"


def base_text(name: str, robot: Robot) -> str:
    """``fixed`` or ``floating``, and how to get the other where there is one."""
    from inertia_study.io.readers.robot_files import example_robot_file

    if robot.base_dofs:
        return "floating (axes 1-6 are the base; --base fixed drops them)"
    if robot.kind == "yaml":
        return "fixed"
    if robot.kind == "example-robot-data" and example_robot_file(name)[1]:
        return "fixed (example-robot-data declares a free flyer; --base floating adds the six base axes)"
    return "fixed (--base floating adds the six base axes)"


def drive_summary(robot: Robot) -> str:
    """``all axes``, ``none`` or ``k of n axes``, with the source file."""
    known = int(robot.drives.known.sum())
    if known == 0:
        return "none"
    what = "all axes" if known == robot.n else f"{known} of {robot.n} axes"
    return f"{what} ({Path(robot.drives.source).name})" if robot.drives.source else what


def robot_dict(robot: Robot) -> dict:
    """Joints, limits and drive trains as one JSON-ready object (SI units)."""
    import numpy as np


    def num(x: float) -> float | None:
        return float(x) if np.isfinite(x) else None

    return {
        "name": robot.name,
        "kind": robot.kind,
        "source": str(robot.source) if robot.source else None,
        "joint_names": list(robot.joint_names),
        "joint_types": list(robot.joint_types),
        "limits": {
            name: {"lower": num(robot.lower[k]), "upper": num(robot.upper[k]), "velocity": num(robot.max_velocity[k])}
            for k, name in enumerate(robot.joint_names)
        },
        "drives_source": robot.drives.source,
        "drives": {
            name: {key: (num(v) if isinstance(v, float) else v) for key, v in robot.drives.axis(k).items()}
            for k, name in enumerate(robot.joint_names)
        },
        "mass": float(sum(robot.model.inertias[j].mass for j in range(1, robot.model.njoints))),
    }


@app.command("robot")
@user_errors
def show_robot(
    name: Annotated[str, typer.Argument(help="Name in robots/, example-robot-data name, or a file path.")],
    drives: Annotated[Path | None, typer.Option(help="Drive-train overlay (YAML).")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    base: Base = "auto",
) -> None:
    """Show a robot's joints, limits and drive trains."""
    import numpy as np

    from inertia_study.io.readers.robots import load_robot
    from inertia_study.io.tables import fmt, table
    from inertia_study.model.drives import RPM

    robot = load_robot(name, drives=drives, base=base)
    if json_out:
        print(json.dumps(robot_dict(robot), indent=1))
        return
    print(f"{robot.name}: {robot.n} axes, {robot.kind}, {robot.source}")
    print(f"base: {base_text(name, robot)}")
    print(f"drives: {robot.drives.source or 'none given (r = 1, J_m = 0)'}")
    rows = []
    for k, joint in enumerate(robot.joint_names):
        unit = "deg" if robot.joint_types[k] == "revolute" else "m"
        scale = 180 / np.pi if unit == "deg" else 1.0
        d = robot.drives
        rows.append([
            f"{k + 1} {joint}", robot.joint_types[k],
            f"{fmt(robot.lower[k] * scale)} .. {fmt(robot.upper[k] * scale)} {unit}",
            fmt(robot.max_velocity[k] * scale),
            fmt(d.gear_ratio[k]) if d.known[k] else "-",
            fmt(d.rotor_inertia[k]) if d.known[k] else "-",
            fmt(d.rated_torque[k]), fmt(d.max_torque[k]),
            fmt(d.max_speed[k] / RPM),
        ])
    print(table(["axis", "type", "limits", "v max [unit/s]", "r", "J_m [kg m^2]", "rated [N m]", "max [N m]", "max [rpm]"], rows))

"""``inertia-study bounds``: every inertia-matrix element over the joint limits, not one trajectory."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from inertia_study.cli import app, user_errors
from inertia_study.cli.analyze import check_choice
from inertia_study.cli.load_options import PayloadFrame, PayloadOption, payload_robot
from inertia_study.cli.trajectory_options import Base
from inertia_study.io.resources import DEFAULT_ROBOT

if TYPE_CHECKING:  # for annotations only: the modules load when a command runs, not for --help
    import numpy as np

    from inertia_study.analysis.bounds import WorkspaceBounds
    from inertia_study.model.robot import Robot


@app.command("bounds")
@user_errors
def bounds(
    robot_spec: Annotated[str, typer.Option("--robot",
        help="Name in robots/, example-robot-data name, or .yaml/.urdf/.xml path.")] = DEFAULT_ROBOT,
    drives: Annotated[Path | None, typer.Option(help="Drive-train overlay (YAML keyed by joint name).")] = None,
    frame: Annotated[str, typer.Option(help="link | paper | motor.")] = "paper",
    samples: Annotated[int | None, typer.Option(min=1, show_default=False, help="Sobol points over the joint limits (rounded up to a power of two; default 2^18).")] = None,
    starts: Annotated[int | None, typer.Option(min=0, show_default=False, help="Local refinements (SLSQP) per extreme; 0: sampling only (default 4).")] = None,
    seed: Annotated[int, typer.Option(help="Seed of the scrambled Sobol sequence.")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object instead of tables.")] = False,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Write the tables (or JSON) to this file.")] = None,
    base: Base = "auto",
    payload: PayloadOption = None,
    payload_frame: PayloadFrame = None,
) -> None:
    """Min, max and max |h| of every inertia-matrix element over the joint limits, and where each is reached.

    Also each motor's effective inertia and each normalised coupling |k_ij|. H is the robot's
    (rotors included); axes it does not depend on are found and held fixed.
    """
    from inertia_study.analysis.bounds import workspace_bounds
    from inertia_study.io.readers.robots import load_robot
    from inertia_study.io.writers.outputs import check_output, write_text_atomic
    from inertia_study.model.drives import FRAMES

    check_choice(frame, FRAMES, "--frame")
    if output is not None:
        check_output(output, force=True)
    robot, _ = payload_robot(load_robot(robot_spec, drives=drives, base=base), payload, payload_frame)
    from inertia_study.analysis.bounds import DEFAULT_SAMPLES, DEFAULT_STARTS

    samples = DEFAULT_SAMPLES if samples is None else samples
    starts = DEFAULT_STARTS if starts is None else starts
    link = workspace_bounds(robot, samples=samples, starts=starts, seed=seed)
    result = link.referred(robot.drives, frame)
    if json_out:
        text = json.dumps(bounds_summary(robot, link, result, starts), indent=1)
    else:
        text = bounds_report(robot, link, result, starts)
    if output is None:
        print(text)
    else:
        write_text_atomic(output, text + "\n")


def vectors(values: np.ndarray) -> Any:
    """Nested lists of plain floats, NaN as null."""
    import numpy as np

    return [vectors(v) for v in values] if values.ndim else (float(values) if np.isfinite(values) else None)


def tightness(link: WorkspaceBounds) -> dict:
    """How far refinement moved the sampled extremes, and how many starts agreed (JSON-ready)."""
    import numpy as np

    out = {}
    for name, extremes in (("inertia", link.inertia), ("coupling", link.coupling)):
        n = extremes.min.shape[0]
        keep = np.triu(np.ones((n, n), dtype=bool), k=1 if name == "coupling" else 0)
        gap = np.nan_to_num(extremes.gap())[keep]
        runs = np.stack([extremes.starts_min, extremes.starts_max], axis=-1)[keep]
        agree = np.stack([extremes.agreeing_min, extremes.agreeing_max], axis=-1)[keep]
        refined = runs > 0
        out[name] = {
            "largest_gap": float(gap.max(initial=0.0)),
            "extremes": int(keep.sum() * 2),
            "refined": int(refined.sum()),
            "all_starts_agree": int((refined & (agree == runs)).sum()),
            "one_start_only": int((refined & (runs == 1)).sum()),
        }
    return out


def bounds_summary(robot: Robot, link: WorkspaceBounds, result: WorkspaceBounds, starts: int) -> dict:
    """The JSON object of ``bounds --json``: ``max_abs``, ``min``, ``max``, ``argmax`` in the chosen frame, and more."""
    import numpy as np

    from inertia_study.analysis.summary import FRAME_MEANING, matrix_list
    from inertia_study.model.units import element_units

    inertia = result.inertia
    effective = link.effective_inertia(robot.drives)
    rows, cols = np.triu_indices(robot.n, k=1)
    return {
        "robot": robot.name,
        "robot_source": str(robot.source) if robot.source else None,
        "joint_names": list(robot.joint_names),
        "frame": result.frame,
        "frame_meaning": FRAME_MEANING[result.frame],
        "units": element_units(robot, result.frame),
        "drives_known": [bool(k) for k in robot.drives.known],
        "drives_source": robot.drives.source,
        "lower": vectors(link.lower),
        "upper": vectors(link.upper),
        "held": [name for name, held in zip(robot.joint_names, link.held, strict=True) if held],
        "held_at": vectors(link.held_at),
        "samples": link.samples,
        "seed": link.seed,
        "starts": starts,
        "max_abs": matrix_list(inertia.max_abs),
        "min": matrix_list(inertia.min),
        "max": matrix_list(inertia.max),
        "argmax": vectors(inertia.argmax),
        "argmin": vectors(inertia.argmin),
        "argmax_abs": vectors(inertia.argmax_abs),
        "sampled_min": matrix_list(inertia.sampled_min),
        "sampled_max": matrix_list(inertia.sampled_max),
        "effective_inertia": {key: vectors(value) for key, value in effective.items()},
        "coupling": [
            {"pair": [int(i) + 1, int(j) + 1], "min": float(link.coupling.min[i, j]), "max": float(link.coupling.max[i, j]),
             "argmin": vectors(link.coupling.argmin[i, j]), "argmax": vectors(link.coupling.argmax[i, j])}
            for i, j in zip(rows, cols, strict=True)
        ],
        "tightness": tightness(link),
    }


def where(robot: Robot, q: np.ndarray, axes: np.ndarray | None = None) -> str:
    """A joint vector (of ``axes``, default all) as ``(0.0, 12.5, -90.0)``: deg for revolute axes, m for prismatic ones."""
    import numpy as np

    kinds = np.array(robot.joint_types)[axes if axes is not None else slice(None)]
    parts = [f"{np.degrees(x):.1f}" if kind == "revolute" else f"{x:.3g}m" for x, kind in zip(q, kinds, strict=True)]
    return "(" + ", ".join("0.0" if p == "-0.0" else p for p in parts) + ")"


def flat(extremes, scale: float) -> np.ndarray:
    """``(n, n)`` bool: elements whose range is below rounding (:data:`CONSTANT` of ``scale``), reached anywhere."""
    from inertia_study.analysis.bounds import CONSTANT

    return extremes.max - extremes.min <= CONSTANT * scale


def extreme_cells(robot: Robot, extremes, i: int, j: int, constant: np.ndarray, floor: float) -> list[str]:
    """``[min, where, max, where]`` of element ``(i, j)``; ``~0`` below ``floor``, ``(any)`` where constant."""
    from inertia_study.io.tables import fmt

    def value(x: float) -> str:
        return "~0" if abs(x) < floor else fmt(x)

    anywhere = bool(constant[i, j])
    return [value(extremes.min[i, j]), "(any)" if anywhere else where(robot, extremes.argmin[i, j]),
            value(extremes.max[i, j]), "(any)" if anywhere else where(robot, extremes.argmax[i, j])]


def bounds_report(robot: Robot, link: WorkspaceBounds, result: WorkspaceBounds, starts: int) -> str:
    """The tables of ``bounds``."""
    import numpy as np

    from inertia_study.analysis.summary import FRAME_MEANING
    from inertia_study.io.tables import ZERO, fmt, matrix_table, table
    from inertia_study.model.units import element_units

    labels = [str(k + 1) for k in range(robot.n)]
    units = element_units(robot, result.frame)
    unit_set = sorted({u for row in units for u in row})
    inertia = result.inertia
    box = [f"{name} {where_range(robot, k, link)}" for k, name in enumerate(robot.joint_names)]
    held = [robot.joint_names[k] for k in np.flatnonzero(link.held)]
    lines = [
        f"robot       {robot.name} ({robot.n} axes: {', '.join(robot.joint_names)})",
        f"frame       {result.frame}: {FRAME_MEANING[result.frame]}",
        "drives      " + (robot.drives.source or "none given: r = 1 and J_m = 0 on every axis"),
        f"box         {', '.join(box)} (deg; m for prismatic axes)",
        "structure   " + (f"H does not depend on {', '.join(held)} (verified on random configurations): "
                          f"held at {where(robot, link.held_at[link.held], link.held)}" if held else "H depends on every axis"),
        f"search      {link.samples} Sobol points (seed {link.seed}), then SLSQP from up to {starts} starts per extreme",
        "",
        f"Maximum absolute value of each element over the joint limits [{', '.join(unit_set)}]",
        matrix_table(inertia.max_abs, labels, upper_only=result.frame != "paper"),
        "",
        "Range of each element over the joint limits, and where (joint angles in deg)",
    ]
    scale = float(inertia.max_abs.max())
    constant, floor = flat(inertia, scale), ZERO * scale
    rows = []
    for i in range(robot.n):
        for j in range(i if result.frame != "paper" else 0, robot.n):
            rows.append([f"h_{i + 1}_{j + 1}", *extreme_cells(robot, inertia, i, j, constant, floor), units[i][j]])
    lines += [table(["element", "min", "at", "max", "at", "unit"], rows), ""]
    effective = link.effective_inertia(robot.drives)
    motor_units = element_units(robot, "motor")
    lines.append("Effective inertia of each motor (motor-frame diagonal) over the joint limits")
    steady = np.diag(flat(link.inertia, float(link.inertia.max_abs.max())))
    lines.append(table(["axis", "min", "max", "max/min", "unit", "at min", "at max"], [
        [f"{k + 1} {robot.joint_names[k]}", fmt(effective["min"][k]), fmt(effective["max"][k]),
         f"{effective['ratio'][k]:.4f}", motor_units[k][k],
         *(["(any)", "(any)"] if steady[k] else [where(robot, effective["argmin"][k]), where(robot, effective["argmax"][k])])]
        for k in range(robot.n)]))
    if robot.n > 1:
        coupling = link.coupling
        lines += ["", "Normalised coupling |k_ij| = |h_ij| / sqrt(h_ii h_jj) over the joint limits"]
        fixed = flat(coupling, 1.0)
        cells = [[f"{i + 1}-{j + 1}", *extreme_cells(robot, coupling, int(i), int(j), fixed, ZERO)]
                 for i, j in zip(*np.triu_indices(robot.n, k=1), strict=True)]
        lines.append(table(["pair", "min", "at min", "max", "at max"], cells))
    lines += ["", *tightness_lines(tightness(link))]
    return "\n".join(lines)


def where_range(robot: Robot, k: int, link: WorkspaceBounds) -> str:
    """``lo..hi`` of axis ``k`` in deg (revolute) or m."""
    import numpy as np

    from inertia_study.io.tables import fmt

    scale = 180.0 / np.pi if robot.joint_types[k] == "revolute" else 1.0
    return f"{fmt(link.lower[k] * scale)}..{fmt(link.upper[k] * scale)}"


def tightness_lines(tight: dict) -> list[str]:
    """The closing lines on how tight the bounds are."""
    from inertia_study.analysis.bounds import AGREEMENT

    lines = ["Tightness (every extreme is a value H takes in the box: the true range is at least this wide)"]
    for name, what in (("inertia", "elements of H"), ("coupling", "couplings")):
        t = tight[name]
        lines.append(
            f"  {what}: refinement moved a sampled extreme by at most {t['largest_gap']:.2%} of the element's range; "
            f"{t['all_starts_agree']} of {t['refined']} refined extremes reached by every start (to {AGREEMENT:g} of the range), "
            f"{t['one_start_only']} from one start only; {t['extremes'] - t['refined']} constant up to rounding")
    return lines

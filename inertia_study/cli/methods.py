"""``inertia-study methods`` and ``inertia-study op-counts``: the backends compared."""

from __future__ import annotations

import json
from typing import Annotated

import typer

from inertia_study.cli import FLAGS, app, user_errors
from inertia_study.cli.trajectory_options import Base
from inertia_study.dynamics.backends import BACKENDS


def check_methods(methods: list[str] | None) -> list[str] | None:
    """Reject unknown backend names with the list of valid ones."""
    for method in methods or []:
        if method not in BACKENDS:
            raise typer.BadParameter(f"{method!r} is not one of {', '.join(BACKENDS)}", param_hint="--method")
    return methods or None


@app.command("methods")
@user_errors
def methods(
    robot_spec: Annotated[str, typer.Option(
        "--robot", help="Name in robots/, example-robot-data name, or .yaml/.urdf/.xml path.")] = "rl15",
    samples: Annotated[int, typer.Option(min=1, help="Samples of the timed trajectory (random configurations).")] = 100_000,
    method: Annotated[list[str] | None, typer.Option(help="Only these backends (repeat the option).")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object instead of a table.")] = False,
    base: Base = "auto",
) -> None:
    """Per backend: agreement with CRBA, products and additions per sample, time per sample."""
    from inertia_study.dynamics.methods import compare_methods
    from inertia_study.io.readers.robots import load_robot
    from inertia_study.io.tables import table

    robot = load_robot(robot_spec, base=base)
    from inertia_study.cli.console import Progress

    reports = compare_methods(robot, samples=samples, methods=check_methods(method), progress=Progress())
    if json_out:
        print(json.dumps({"robot": robot.name, "joints": robot.n, "samples": samples,
                          "methods": [report_dict(r) for r in reports]}, indent=1))
        return
    rows = [[r.method,
             f"{r.max_difference:.1e}" if r.supported else "-",
             str(r.products) if r.products is not None else "-",
             str(r.additions) if r.additions is not None else "-",
             str(r.trig) if r.trig is not None else "-",
             f"{r.seconds_per_sample * 1e9:.0f}" if r.supported else "-",
             f"{r.setup_seconds:.2f}" if r.supported else "-"] for r in reports]
    print(f"robot {robot.name}: {robot.n} axes; time per sample over {samples} random configurations (best of 3)")
    print(table(["method", "max |H - H_crba| / max |H|", "products", "additions", "sin+cos", "ns/sample", "setup [s]"], rows))
    for r in reports:
        if r.note:
            print(f"  {r.method}: {report_dict(r)['note']}")


def report_dict(report) -> dict:
    """A :class:`~inertia_study.dynamics.methods.MethodReport` as plain JSON values (NaN as null)."""
    out = dict(report.__dict__)
    error = out.pop("error")
    if error is not None:
        out["note"] = error.spelled(FLAGS)
    for key, value in out.items():
        if isinstance(value, float) and value != value:
            out[key] = None
    return out


@app.command("op-counts")
@user_errors
def op_counts(
    max_joints: Annotated[int, typer.Option(min=1, max=40, help="Generic chains of 1..N joints.")] = 20,
    symbolic_joints: Annotated[int, typer.Option(min=0, max=7, help="Closed form up to this many joints (slow beyond 5).")] = 5,
) -> None:
    """Count products and additions per inertia matrix of each backend, beside the published formulas.

    On generic chains N = 1..20, and the closed form of the VIBRAN paper's robot.
    """
    from inertia_study.dynamics.complexity import (
        COLUMNS,
        LEGEND,
        VIBRAN_PUBLISHED,
        crossover,
        generic_counts,
        vibran_counts,
    )
    from inertia_study.io.tables import table

    rows = generic_counts(max_joints, symbolic_joints=symbolic_joints)
    labels = [label for label, _, _ in COLUMNS]
    for k, what in enumerate(("Products", "Additions")):
        print(f"{what} per inertia matrix, generic all-revolute chains (paper = published formula)")
        body = [[str(r.joints)] + ["n/a" if label in r.outside else fmt_count(r.values.get(label), k) for label in labels]
                for r in rows]
        print(table(["N", *labels], body))
        print()
    print(LEGEND)
    print()
    ip = {r.joints: r.values["IP total"] for r in rows}
    cp = {r.joints: r.values["CP total"] for r in rows}
    for k, what in enumerate(("products", "additions")):
        at = crossover({N: v[k] for N, v in ip.items()}, {N: v[k] for N, v in cp.items()})
        when = f"from N = {at}" if at is not None else f"nowhere in N = 1..{max_joints}"
        print(f"central-path cheaper than inverse-path in {what} {when} (paper: above twelve joints)")
    print()
    print(f"Closed form (symbolic) for the VIBRAN Table 1 robot (published: {VIBRAN_PUBLISHED[0]} products, "
          f"{VIBRAN_PUBLISHED[1]} sums)")
    print(table(["robot", "products", "additions", "sin+cos"], [[name, str(m), str(a), str(t)] for name, m, a, t in vibran_counts()]))


def fmt_count(value, k: int) -> str:
    """One count of a ``(products, additions)`` pair, or ``-`` when not computed."""
    if value is None:
        return "-"
    x = value[k]
    return str(int(x)) if float(x).is_integer() else f"{x:g}"

"""Trajectories as CSV: a time column ``t`` [s] and one position column per joint.

Optional columns ``<joint>.qd`` and ``<joint>.qdd`` carry velocities and accelerations; when
absent they are estimated (:func:`inertia_study.trajectory.trajectory.local_polynomial_derivatives`).
Lines starting with ``#`` are comments. Writing them is :mod:`inertia_study.io.writers.trajectory_csv`.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from inertia_study.errors import TrajectoryError, where
from inertia_study.trajectory.trajectory import Trajectory, make_trajectory


def read_header(path: Path) -> tuple[list[str], int]:
    """The column names and the 1-based line they are on."""
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            for number, line in enumerate(handle, start=1):
                if line.strip() and not line.lstrip().startswith("#"):
                    return [c.strip() for c in next(csv.reader([line]))], number
    except OSError as err:
        raise TrajectoryError(f"{path}: cannot read: {err.strerror or err}") from err
    except UnicodeDecodeError as err:
        raise TrajectoryError(f"{path}: not a text CSV file") from err
    raise TrajectoryError(f"{path}: empty file (expected a header line starting with 't')")


def find_bad_cell(path: Path, header_line: int, columns: list[str]) -> str:
    """Locate the first cell that is not a finite number, as ``file:line (column 'x'): ...``."""
    with path.open(newline="", encoding="utf-8") as handle:
        for number, row in enumerate(csv.reader(handle), start=1):
            if number <= header_line or not row or row[0].lstrip().startswith("#"):
                continue
            if len(row) != len(columns):
                return f"{where(path, number)}expected {len(columns)} values, found {len(row)}"
            for name, cell in zip(columns, row):
                try:
                    value = float(cell)
                except ValueError:
                    return f"{where(path, number, name)}not a number: {cell.strip()!r}"
                if not math.isfinite(value):
                    return f"{where(path, number, name)}value must be finite, found {cell.strip()!r}"
    return f"{path}: unreadable numbers"


def read_csv_trajectory(path: Path, joint_names: tuple[str, ...], *, half_width: int = 3) -> Trajectory:
    """Read a CSV trajectory for a robot with ``joint_names``."""
    columns, header_line = read_header(path)
    if "t" not in columns:
        raise TrajectoryError(f"{where(path, header_line)}no time column 't' (columns: {', '.join(columns)})")
    known = {"t"} | set(joint_names)
    known |= {f"{j}.qd" for j in joint_names} | {f"{j}.qdd" for j in joint_names}
    for name in columns:
        if name not in known:
            raise TrajectoryError(
                f"{where(path, header_line, name)}unknown column {name!r} (expected 't', joint names "
                f"{', '.join(joint_names)}, and optional '<joint>.qd', '<joint>.qdd')"
            )
    if len(set(columns)) != len(columns):
        duplicate = next(c for c in columns if columns.count(c) > 1)
        raise TrajectoryError(f"{where(path, header_line, duplicate)}duplicate column {duplicate!r}")
    missing = [j for j in joint_names if j not in columns]
    if missing:
        raise TrajectoryError(f"{where(path, header_line)}missing joint column(s): {', '.join(missing)}")
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=header_line, comments="#", ndmin=2)
    except ValueError:
        raise TrajectoryError(find_bad_cell(path, header_line, columns)) from None
    if data.shape[0] and data.shape[1] != len(columns):
        raise TrajectoryError(find_bad_cell(path, header_line, columns))
    if not np.all(np.isfinite(data)):
        raise TrajectoryError(find_bad_cell(path, header_line, columns))
    if data.shape[0] < 2:
        raise TrajectoryError(f"{path}: a trajectory needs at least 2 samples, found {data.shape[0]}")
    col = {name: k for k, name in enumerate(columns)}
    t = data[:, col["t"]].copy()
    q = data[:, [col[j] for j in joint_names]]

    def optional(suffix: str) -> np.ndarray | None:
        names = [f"{j}.{suffix}" for j in joint_names]
        present = [n in col for n in names]
        if not any(present):
            return None
        if not all(present):
            absent = [n for n, p in zip(names, present) if not p]
            raise TrajectoryError(f"{where(path, header_line)}give '.{suffix}' for every joint or none; missing {', '.join(absent)}")
        return data[:, [col[n] for n in names]]

    return make_trajectory(t, q, joint_names, qd=optional("qd"), qdd=optional("qdd"), source=str(path), half_width=half_width)


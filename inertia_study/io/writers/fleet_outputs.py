"""The outputs of ``inertia-study batch``: tables (Parquet, CSV), ``summary.json``, ``fleet.json``, report.

Every file is written atomically (:mod:`inertia_study.io.writers.outputs`), so a reader never
sees half a table. ``recordings.jsonl`` holds each row whole (one JSON object a line, with the
``analyze --json`` object of the recording under ``summary``). Columns of ``recordings.parquet`` / ``recordings.csv`` (one row per
recording, docs/fleet.md): ``path``, ``error``, ``samples``, ``duration_s``, ``derivatives``,
``recommended``, ``significant``, ``droppable``, ``notes``, ``max_abs_<i>_<j>`` and
``t_max_abs_<i>_<j>`` per element (the chosen frame; joint names for ``i``, ``j``),
``ratio_<i>``, ``diag_min_<i>``, ``diag_max_<i>``, ``t_diag_min_<i>``, ``t_diag_max_<i>`` per
axis, ``coupling_<k>``, ``coupling_<k>_k_max``, ``coupling_<k>_share`` for the largest
couplings, and when the rows have drive checks, per axis ``peak_motor_torque_<i>``,
``rms_motor_torque_<i>`` [N m], ``peak_motor_speed_rpm_<i>``, ``inertia_ratio_<i>`` (the names
of ``analyze --json``'s ``drive_check``), ``drive_ok_<i>`` (true, false, or null: not every
check could be made) and ``t_peak_motor_torque_<i>``, ``t_peak_motor_speed_<i>`` [s].
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

from inertia_study.analysis.fleet import (
    DRIVE_FIGURES,
    LARGEST_COUPLINGS,
    FleetCouplings,
    FleetEnvelope,
    fleet_drive_check,
    ok_rows,
)
from inertia_study.io.writers.outputs import atomic_path, write_text_atomic
from inertia_study.model.robot import Robot
from inertia_study.model.units import element_units

TABLE = "recordings"
FIGURES = "figures"


def pair_text(pairs: Sequence[Sequence[int]], names: Sequence[str]) -> str:
    """``A1-A2 A2-A3``."""
    return " ".join(f"{names[i]}-{names[j]}" for i, j in pairs)


def plain(x: float | None) -> float | None:
    """A JSON number: None for NaN and infinities."""
    return None if x is None or not math.isfinite(x) else float(x)


def table_columns(rows: Sequence[dict], names: Sequence[str]) -> dict[str, list]:
    """The per-recording table as columns (None where a row has no value)."""
    n = len(names)
    columns: dict[str, list] = {key: [] for key in ("path", "error", "samples", "duration_s", "derivatives",
                                                     "recommended", "significant", "droppable", "notes")}
    element = [(i, j) for i in range(n) for j in range(n)]
    numeric = {
        **{f"max_abs_{names[i]}_{names[j]}": ("summary", "max_abs", i, j) for i, j in element},
        **{f"t_max_abs_{names[i]}_{names[j]}": ("t_max_abs", i, j) for i, j in element},
        **{f"ratio_{names[i]}": ("ratio", i) for i in range(n)},
        **{f"diag_min_{names[i]}": ("summary", "diagonal", "min", i) for i in range(n)},
        **{f"diag_max_{names[i]}": ("summary", "diagonal", "max", i) for i in range(n)},
        **{f"t_diag_min_{names[i]}": ("t_diagonal_min", i) for i in range(n)},
        **{f"t_diag_max_{names[i]}": ("t_diagonal_max", i) for i in range(n)},
    }
    for name in numeric:
        columns[name] = []
    for k in range(1, LARGEST_COUPLINGS + 1):
        columns[f"coupling_{k}"], columns[f"coupling_{k}_k_max"], columns[f"coupling_{k}_share"] = [], [], []
    checks = any(row.get("drive_check") for row in rows)
    drive: dict[str, tuple] = {}
    if checks:
        for i in range(n):
            for figure in DRIVE_FIGURES:
                drive[f"{figure}_{names[i]}"] = ("drive_check", i, figure)
            drive[f"drive_ok_{names[i]}"] = ("drive_check", i, "ok")
            drive[f"t_peak_motor_torque_{names[i]}"] = ("t_peak_motor_torque", i)
            drive[f"t_peak_motor_speed_{names[i]}"] = ("t_peak_motor_speed", i)
        for name in drive:
            columns[name] = []
    for row in rows:
        good = row["error"] is None
        columns["path"].append(row["path"])
        columns["error"].append(row["error"])
        columns["samples"].append(row["samples"])
        columns["duration_s"].append(row["duration_s"])
        columns["derivatives"].append(row["summary"]["derivatives"] if good else None)
        columns["recommended"].append(row.get("recommended"))
        columns["significant"].append(pair_text(row["significant"], names) if good else None)
        columns["droppable"].append(pair_text(row["droppable"], names) if good else None)
        columns["notes"].append("; ".join(row["notes"]) or None)
        for name, route in numeric.items():
            value = row
            if good:
                for step in route:
                    value = value[step]
            columns[name].append(float(value) if good else None)  # type: ignore[arg-type]
        for k in range(1, LARGEST_COUPLINGS + 1):
            pair = row["largest_couplings"][k - 1] if good and len(row["largest_couplings"]) >= k else None
            columns[f"coupling_{k}"].append("-".join(pair["joints"]) if pair else None)
            columns[f"coupling_{k}_k_max"].append(pair["k_max"] if pair else None)
            columns[f"coupling_{k}_share"].append(pair["share"] if pair else None)
        for name, route in drive.items():
            cell = None
            if good and row.get("drive_check"):
                cell = row
                for step in route:
                    cell = cell[step]
            columns[name].append(cell)
    return columns


def arrow_table(columns: dict[str, list]):
    """A pyarrow table with explicit types (strings, int64 samples, float64 numbers)."""
    import pyarrow as pa

    types = {"samples": pa.int64()}
    text = {"path", "error", "derivatives", "recommended", "significant", "droppable", "notes",
            *(f"coupling_{k}" for k in range(1, LARGEST_COUPLINGS + 1))}
    arrays = {}
    for name, values in columns.items():
        kind = types.get(name, pa.string() if name in text else pa.bool_() if name.startswith("drive_ok_")
                         else pa.float64())
        arrays[name] = pa.array(values, type=kind)
    return pa.table(arrays)


def write_tables(folder: Path, rows: Sequence[dict], names: Sequence[str]) -> list[Path]:
    """``recordings.parquet`` and ``recordings.csv``."""
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    data = arrow_table(table_columns(rows, names))
    parquet, csv = folder / f"{TABLE}.parquet", folder / f"{TABLE}.csv"
    with atomic_path(parquet) as partial:
        pq.write_table(data, partial)
    with atomic_path(csv) as partial:
        pacsv.write_csv(data, partial)
    return [parquet, csv]


def summary_object(rows: Sequence[dict], envelope: FleetEnvelope | None, *, options: dict | None = None) -> dict:
    """``summary.json``.

    ``recordings`` (path, samples, max_abs, error, and ``drive_check``: the list of ``analyze
    --json``, null for a failed recording), ``envelope`` (max_abs, where), ``drive_check``:
    the fleet's worst case per axis (:func:`~inertia_study.analysis.fleet.fleet_drive_check`),
    and ``options``: what the rows were computed with.
    """
    return {
        "recordings": [
            {"path": row["path"], "samples": row["samples"],
             "max_abs": row["summary"]["max_abs"] if row["error"] is None else None, "error": row["error"],
             "drive_check": row.get("drive_check") if row["error"] is None else None}
            for row in rows
        ],
        "envelope": None if envelope is None else {
            "max_abs": [[float(x) for x in line] for line in envelope.max_abs],
            "where": envelope.where,
        },
        "drive_check": fleet_drive_check(rows),
        "options": options or {},
    }


def fleet_object(rows: Sequence[dict], *, robot: Robot, frame: str, envelope: FleetEnvelope | None,
                 couplings: FleetCouplings, worst: list[dict], run: dict) -> dict:
    """``fleet.json``: the robot, frame and units, the run's counts, the envelope with ratios, couplings."""
    names = list(robot.joint_names)
    out: dict = {
        "robot": robot.name,
        "joint_names": names,
        "frame": frame,
        "units": element_units(robot, frame),
        "run": run,
        "failed": [{"path": row["path"], "error": row["error"]} for row in rows if row["error"] is not None],
        "envelope": None,
        "couplings": {
            "significant": [{"pair": p, "joints": [names[p[0]], names[p[1]]], "recordings": c}
                            for p, c in zip(couplings.significant, couplings.significant_in)],
            "droppable_everywhere": [{"pair": p, "joints": [names[p[0]], names[p[1]]]}
                                     for p in couplings.droppable_everywhere],
            "k_max": [[float(x) for x in line] for line in couplings.k_max],
        },
        "worst": worst,
        "drive_check": fleet_drive_check(rows),
        "recommended": {name: sum(row.get("recommended") == name for row in ok_rows(rows))
                        for name in sorted({row["recommended"] for row in ok_rows(rows)})},
    }
    if envelope is not None:
        out["envelope"] = {
            "max_abs": [[float(x) for x in line] for line in envelope.max_abs],
            "where": envelope.where,
            "ratio": [plain(x) for x in envelope.ratio],
            "ratio_where": envelope.ratio_where,
        }
    return out


def envelope_csv(envelope: FleetEnvelope, robot: Robot, frame: str) -> str:
    """One line per element: its joints, the fleet maximum, unit, recording and time."""
    units = element_units(robot, frame)
    names = robot.joint_names
    lines = ["row,column,max_abs,unit,path,time"]
    for i in range(robot.n):
        for j in range(robot.n):
            where = envelope.where[i][j]
            path = where["path"].replace('"', '""')
            lines.append(f'{names[i]},{names[j]},{envelope.max_abs[i, j]!r},{units[i][j]},"{path}",{where["time"]!r}')
    return "\n".join(lines) + "\n"


def write_fleet(folder: Path, rows: Sequence[dict], *, robot: Robot, frame: str, envelope: FleetEnvelope | None,
                couplings: FleetCouplings, worst: list[dict], run: dict, options: dict | None = None) -> list[Path]:
    """Write every fleet output into ``folder`` (``options``: see :func:`summary_object`); return the paths written."""
    from inertia_study.io.writers.fleet_report import fleet_figures, fleet_markdown

    names = robot.joint_names
    written = write_tables(folder, rows, names)
    targets = {
        f"{TABLE}.jsonl": "".join(json.dumps(row) + "\n" for row in rows),
        "summary.json": json.dumps(summary_object(rows, envelope, options=options), indent=1),
        "fleet.json": json.dumps(fleet_object(rows, robot=robot, frame=frame, envelope=envelope, couplings=couplings,
                                              worst=worst, run=run), indent=1),
    }
    if envelope is not None:
        targets["envelope.csv"] = envelope_csv(envelope, robot, frame)
    figures = fleet_figures(rows, robot=robot, frame=frame, envelope=envelope, worst=worst) if envelope else {}
    (folder / FIGURES).mkdir(exist_ok=True)
    for name, data in figures.items():
        path = folder / FIGURES / name
        with atomic_path(path) as partial:
            partial.write_bytes(data)
        written.append(path)
    targets["report.md"] = fleet_markdown(rows, robot=robot, frame=frame, envelope=envelope, couplings=couplings,
                                          worst=worst, run=run, figures=[f"{FIGURES}/{name}" for name in figures])
    for name, text in targets.items():
        write_text_atomic(folder / name, text if text.endswith("\n") else text + "\n")
        written.append(folder / name)
    return written


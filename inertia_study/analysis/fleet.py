"""A fleet of recordings: one row per recording, and what holds over all of them.

Pure: a row is built from one :class:`~inertia_study.analysis.coupling.study.CouplingStudy`
as plain JSON numbers (so it can be cached, shipped between processes and compared), and
the fleet functions fold rows; nothing here reads a file or knows where the work ran.

A row (:func:`recording_row`) holds

* ``summary``: the object of ``analyze --json`` for that recording (element statistics in
  the chosen frame), built by :func:`~inertia_study.analysis.summary.inertia_summary`;
* ``t_max_abs``: the time [s] at which each ``|h_ij|`` peaks, ``(n, n)``;
* ``ratio``: ``max/min`` of each diagonal element ``(n,)`` (the same in every frame), with the
  times of that minimum and maximum (``t_diagonal_min``, ``t_diagonal_max``);
* ``k_max`` and ``share``: the normalised coupling ``max_t |k_ij|`` and the pair's torque
  share (docs/coupling.md), ``(n, n)``; ``largest_couplings``: the pairs with the largest
  ``k_max``; ``significant`` and ``droppable``: the flagged pairs ``[i, j]``, ``i < j``;
* ``recommended``: the simplest simplified model within the error budget;
* ``drive_check``: per axis the drive check of ``analyze --json`` (``[]`` without torques),
  with ``t_peak_motor_torque`` and ``t_peak_motor_speed``, the times of those peaks ``(n,)``.

A recording that could not be studied has a row with ``error`` (its one-line message) and
``None`` elsewhere (:func:`failed_row`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from inertia_study.analysis.coupling.study import CouplingStudy
from inertia_study.analysis.drive_check import check_drives, drive_check_summary
from inertia_study.analysis.summary import inertia_summary, matrix_list

LARGEST_COUPLINGS = 3


def pairs(mask: np.ndarray) -> list[list[int]]:
    """The pairs ``[i, j]``, ``i < j``, where the symmetric ``mask`` ``(n, n)`` is True."""
    rows, cols = np.nonzero(np.triu(mask, 1))
    return [[int(i), int(j)] for i, j in zip(rows, cols)]


def largest_couplings(k_max: np.ndarray, share: np.ndarray, joint_names: Sequence[str], count: int) -> list[dict]:
    """The ``count`` pairs (i < j) with the largest ``max_t |k_ij|``, largest first."""
    rows, cols = np.triu_indices(len(k_max), 1)
    order = np.argsort(-k_max[rows, cols], kind="stable")[:count]
    return [
        {"pair": [int(rows[k]), int(cols[k])], "joints": [joint_names[rows[k]], joint_names[cols[k]]],
         "k_max": float(k_max[rows[k], cols[k]]), "share": float(share[rows[k], cols[k]])}
        for k in order
    ]


def recording_row(study: CouplingStudy, *, frame: str, path: str, couplings: int = LARGEST_COUPLINGS) -> dict:
    """The fleet row of one recording's coupling study, element statistics in ``frame``.

    Args:
        study: the coupling study of the recording (its ``elements`` are the statistics
            ``analyze`` computes, bit for bit: the same chunks through the same accumulator).
        frame: ``link``, ``paper`` or ``motor``.
        path: the recording, as the user named it.
        couplings: how many of the largest couplings to list.

    """
    robot, trajectory = study.robot, study.trajectory
    stats = study.elements.referred(robot.drives, frame)
    t = trajectory.t
    diagonal_argmax = np.diag(study.elements.argmax_abs)  # H_ii > 0: the peak of |h_ii| is its maximum
    return {
        "path": path,
        "error": None,
        "samples": trajectory.samples,
        "duration_s": float(trajectory.duration),
        "summary": inertia_summary(robot, trajectory, stats, study.method),
        "t_max_abs": matrix_list(t[stats.argmax_abs]),
        "ratio": [float(x) for x in study.ratio],
        "t_diagonal_min": [float(x) for x in t[study.coupling.diagonal_argmin]],
        "t_diagonal_max": [float(x) for x in t[diagonal_argmax]],
        "k_max": matrix_list(study.flags.k_max),
        "share": matrix_list(study.flags.share),
        "largest_couplings": largest_couplings(study.flags.k_max, study.flags.share, robot.joint_names, couplings),
        "significant": pairs(study.flags.significant),
        "droppable": pairs(study.flags.droppable),
        "recommended": study.recommended,
        "notes": list(trajectory.notes),
        **drive_check_entries(study),
    }


def drive_check_entries(study: CouplingStudy) -> dict:
    """``drive_check`` (the list of ``analyze --json``, ``[]`` without torques) and the times [s] of the peaks.

    ``t_peak_motor_torque`` and ``t_peak_motor_speed`` ``(n,)`` (None without torques) say
    when each axis' peak motor torque and speed occur; the inertia ratio peaks where the
    diagonal does (``t_diagonal_max``); an RMS has no time.
    """
    torques = study.torques
    if torques is None:
        return {"drive_check": [], "t_peak_motor_torque": None, "t_peak_motor_speed": None}
    robot, t = study.robot, study.trajectory.t
    checks = check_drives(robot.drives, torques, study.elements, robot.joint_names)
    return {"drive_check": drive_check_summary(checks),
            "t_peak_motor_torque": [float(x) for x in t[torques.motor.argmax]],
            "t_peak_motor_speed": [float(x) for x in t[torques.motor_speed.argmax]]}


def failed_row(path: str, error: str) -> dict:
    """The row of a recording that could not be studied: its path and one-line ``error``."""
    return {"path": path, "error": error, "samples": None, "duration_s": None, "summary": None, "notes": []}


def ok_rows(rows: Sequence[dict]) -> list[dict]:
    """The rows without an error."""
    return [row for row in rows if row["error"] is None]


@dataclass(frozen=True)
class FleetEnvelope:
    """The worst case of every element and of every diagonal ratio over the recordings.

    Ties go to the first recording in the order given.

    Attributes:
        max_abs: ``max`` over recordings of each row's ``max_abs`` (its frame), ``(n, n)``.
        where: per element the recording and time [s] of that maximum: ``{"path", "time"}``.
        ratio: ``max`` over recordings of each diagonal ``max/min``, ``(n,)``.
        ratio_where: per axis ``{"path", "t_min", "t_max"}``: the recording and the times of
            its diagonal minimum and maximum.

    """

    max_abs: np.ndarray
    where: list[list[dict]]
    ratio: np.ndarray
    ratio_where: list[dict]


def fleet_envelope(rows: Sequence[dict]) -> FleetEnvelope | None:
    """The envelope over the rows without an error (None when there is none)."""
    good = ok_rows(rows)
    if not good:
        return None
    peaks = np.array([row["summary"]["max_abs"] for row in good])  # (R, n, n)
    times = np.array([row["t_max_abs"] for row in good])
    best = peaks.argmax(axis=0)  # first recording of a tie
    n = peaks.shape[1]
    where = [[{"path": good[best[i, j]]["path"], "time": float(times[best[i, j], i, j])} for j in range(n)]
             for i in range(n)]
    ratios = np.array([row["ratio"] for row in good])  # (R, n)
    worst = ratios.argmax(axis=0)
    ratio_where = [{"path": good[r]["path"], "t_min": good[r]["t_diagonal_min"][i], "t_max": good[r]["t_diagonal_max"][i]}
                   for i, r in enumerate(worst)]
    return FleetEnvelope(max_abs=peaks.max(axis=0), where=where, ratio=ratios.max(axis=0), ratio_where=ratio_where)


@dataclass(frozen=True)
class FleetCouplings:
    """Coupling flags over the recordings.

    Attributes:
        significant: pairs ``[i, j]`` significant in at least one recording.
        significant_in: for each of those, the number of recordings where it is.
        droppable_everywhere: pairs droppable in every recording.
        k_max: the largest ``max_t |k_ij|`` of any recording, ``(n, n)``.

    """

    significant: list[list[int]]
    significant_in: list[int]
    droppable_everywhere: list[list[int]]
    k_max: np.ndarray


def fleet_couplings(rows: Sequence[dict], n: int) -> FleetCouplings:
    """Union of the significant pairs and intersection of the droppable ones, over the good rows."""
    good = ok_rows(rows)
    count = np.zeros((n, n), dtype=np.int64)
    droppable = np.ones((n, n), dtype=bool)
    k_max = np.zeros((n, n))
    for row in good:
        for i, j in row["significant"]:
            count[i, j] += 1
        mask = np.zeros((n, n), dtype=bool)
        for i, j in row["droppable"]:
            mask[i, j] = True
        droppable &= mask
        k_max = np.maximum(k_max, row["k_max"])
    significant = pairs(count > 0)
    return FleetCouplings(significant=significant, significant_in=[int(count[i, j]) for i, j in significant],
                          droppable_everywhere=pairs(droppable) if good else [], k_max=k_max)


def worst_recordings(rows: Sequence[dict], envelope: FleetEnvelope, count: int = 10) -> list[dict]:
    """The recordings closest to the envelope, worst first.

    Each gets ``held`` (the number of elements whose fleet maximum it holds) and ``score``,
    the mean over the non-zero elements of its ``max_abs`` divided by the envelope's [-]
    (1 for a recording that is the envelope). Sorted by ``score``, then ``held``.
    """
    good = ok_rows(rows)
    nonzero = envelope.max_abs > 0
    held: dict[str, int] = {}
    for line in envelope.where:
        for cell in line:
            held[cell["path"]] = held.get(cell["path"], 0) + 1
    scored = []
    for row in good:
        peak = np.asarray(row["summary"]["max_abs"])
        score = float(np.mean(peak[nonzero] / envelope.max_abs[nonzero])) if nonzero.any() else 0.0
        scored.append({"path": row["path"], "score": score, "held": held.get(row["path"], 0),
                       "max_ratio": float(max(row["ratio"]))})
    scored.sort(key=lambda item: (-item["score"], -item["held"]))
    return scored[:count]


DRIVE_FIGURES = ("peak_motor_torque", "rms_motor_torque", "peak_motor_speed_rpm", "inertia_ratio")
FIGURE_TIMES = {"peak_motor_torque": "t_peak_motor_torque", "peak_motor_speed_rpm": "t_peak_motor_speed",
                "inertia_ratio": "t_diagonal_max", "rms_motor_torque": None}


def fleet_drive_check(rows: Sequence[dict]) -> list[dict]:
    """The fleet's worst case of each axis' drive check, over the rows that have one (``[]`` when none has).

    Per axis: ``axis``, ``joint``; each of :data:`DRIVE_FIGURES` (the names of ``analyze
    --json``'s ``drive_check``) as its maximum over the recordings (None when no recording has
    a value: an inertia ratio without rotor inertia), with ``where[figure]`` the recording and
    time [s] of it (``time`` None for the RMS); the limits (``max_torque``, ``rated_torque``,
    ``max_speed_rpm``, ``max_inertia_ratio``, the same drives in every row); ``ok``: True when
    every recording passes, False when one fails, else None; ``failed``: the recordings where
    the axis fails; ``recordings``: how many were checked. Ties go to the first recording.
    """
    checked = [row for row in ok_rows(rows) if row.get("drive_check")]
    if not checked:
        return []
    out = []
    for i, first in enumerate(checked[0]["drive_check"]):
        axis: dict = {"axis": first["axis"], "joint": first["joint"]}
        where = {}
        for figure in DRIVE_FIGURES:
            best, holder = None, None
            for row in checked:
                value = row["drive_check"][i][figure]
                if value is not None and (best is None or value > best):
                    best, holder = value, row
            axis[figure] = best
            times = FIGURE_TIMES[figure]
            where[figure] = None if holder is None else {
                "path": holder["path"], "time": None if times is None else holder[times][i]}
        axis["where"] = where
        for limit in ("max_torque", "rated_torque", "max_speed_rpm", "max_inertia_ratio"):
            axis[limit] = first[limit]
        results = [row["drive_check"][i]["ok"] for row in checked]
        axis["ok"] = False if False in results else (True if None not in results else None)
        axis["failed"] = [row["path"] for row, ok in zip(checked, results) if ok is False]
        axis["recordings"] = len(checked)
        out.append(axis)
    return out


def worst_drive_recordings(rows: Sequence[dict], count: int = 10) -> list[dict]:
    """The recordings that come closest to (or beyond) a drive limit, worst first.

    Each gets ``use``, the largest ``value / limit`` of any check made on any axis
    (``1 - margin``; above 1: exceeded), with the ``axis`` (1-based), ``joint`` and ``check``
    where it is, and ``failed``: the joints whose check fails. Recordings without any check
    made are left out.
    """
    scored = []
    for row in ok_rows(rows):
        worst = None
        for axis in row.get("drive_check") or []:
            for check, margin in axis["margins"].items():
                if margin is not None and (worst is None or 1.0 - margin > worst[0]):
                    worst = (1.0 - margin, axis["axis"], axis["joint"], check)
        if worst is not None:
            scored.append({"path": row["path"], "use": worst[0], "axis": worst[1], "joint": worst[2],
                           "check": worst[3], "failed": [a["joint"] for a in row["drive_check"] if a["ok"] is False]})
    scored.sort(key=lambda item: -item["use"])
    return scored[:count]

"""Recording a study: the MCAP and rerun writers as study sinks, with the run's metadata.

:func:`check_recordings` refuses bad output paths before any work starts;
:func:`open_recordings` yields the sinks for :func:`inertia_study.analysis.statistics.study_inertia` and
finishes every file when the study completes, or removes every partial file when it fails.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from inertia_study.io.writers.outputs import check_output
from inertia_study.model.robot import Robot
from inertia_study.trajectory.trajectory import Trajectory
from inertia_study.version import __version__

PROGRAM_SUFFIXES = (".yaml", ".yml")  # trajectory files that are motion programs (attached)
MEDIA_TYPES = {".urdf": "application/xml", ".xml": "application/xml", ".mjcf": "application/xml",
               ".yaml": "application/yaml", ".yml": "application/yaml", ".csv": "text/csv"}


def check_recordings(*, mcap: Path | None, rrd: Path | None, inputs: Sequence[Path | str | None],
                     force: bool) -> None:
    """Raise :class:`~inertia_study.errors.OutputError` for any output that cannot be written."""
    from inertia_study.io.writers.foxglove_layout import layout_path

    outputs = [p for p in (mcap, rrd) if p is not None]
    if mcap is not None:
        outputs.append(layout_path(mcap))
    for path in outputs:
        check_output(path, inputs=inputs, force=force)
    resolved = [Path(p).resolve() for p in outputs]
    if len(set(resolved)) < len(resolved):
        from inertia_study.errors import OutputError

        raise OutputError(f"{outputs[0]}: the same file is given for two outputs")


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def trajectory_sha256(trajectory: Trajectory, path: Path | None) -> str:
    """SHA-256 of the trajectory file, or of its ``t`` and ``q`` arrays when it has none."""
    if path is not None and Path(path).is_file():
        return file_sha256(Path(path))
    digest = hashlib.sha256(np.ascontiguousarray(trajectory.t, dtype="<f8").tobytes())
    digest.update(np.ascontiguousarray(trajectory.q, dtype="<f8").tobytes())
    return "arrays:" + digest.hexdigest()


def run_metadata(robot: Robot, trajectory: Trajectory, *, trajectory_path: Path | None, frame: str,
                 method: str, frame_meanings: dict[str, str], command_line: str, payload: dict | None = None,
                 loads=None) -> dict[str, str]:
    """The run as the MCAP metadata record (every value a ``str``).

    ``payload``: the payload carried (the ``payload`` object of ``analyze --json``);
    ``loads``: the :class:`~inertia_study.dynamics.torque.TorqueModel` of the recorded torques.
    """
    from inertia_study.model.units import element_units

    drives = robot.drives
    found = {
        "tool": "inertia-study",
        "tool_version": __version__,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "command_line": command_line,
        "robot": robot.name,
        "robot_kind": robot.kind,
        "robot_source": str(robot.source or ""),
        "joint_names": json.dumps(list(robot.joint_names)),
        "joint_types": json.dumps(list(robot.joint_types)),
        "drives_source": str(drives.source or "none: r = 1, J_m = 0 on every axis"),
        "drives_known": json.dumps([bool(k) for k in drives.known]),
        "gear_ratio": json.dumps([float(r) for r in drives.gear_ratio]),
        "rotor_inertia_kg_m2": json.dumps([float(j) for j in drives.rotor_inertia]),
        "trajectory_source": str(trajectory.source),
        "trajectory_sha256": trajectory_sha256(trajectory, trajectory_path),
        "trajectory_samples": str(trajectory.samples),
        "trajectory_duration_s": repr(trajectory.duration),
        "trajectory_derivatives": trajectory.derivatives,
        "method": method,
        "analysis_frame": frame,
        "frames": json.dumps(frame_meanings),
        "units": json.dumps({f: element_units(robot, f) for f in frame_meanings}),
        "time": "log_time = publish_time = header stamp = round((t + time_offset_s) * 1e9) ns",
        "payload": "none" if payload is None else json.dumps(payload),
        "motor_limits": json.dumps({"rated_torque_n_m": finite(drives.rated_torque), "max_torque_n_m": finite(drives.max_torque),
                                    "max_speed_rad_s": finite(drives.max_speed),
                                    "gearbox_efficiency": finite(drives.efficiency)}),
    }
    if loads is not None:
        wrench = loads.loads.wrench
        found["torques"] = json.dumps({
            "gravity_m_s2": finite(loads.gravity),
            "wrench": None if wrench is None else {"force_n": finite(wrench[:3]), "moment_n_m": finite(wrench[3:]),
                                                   "frame": loads.wrench_frame, "axes": "world"},
            "coulomb_speed": loads.loads.coulomb_speed,
        })
    return found


def finite(values) -> list[float | None]:
    """Plain floats, ``None`` for NaN (unknown): JSON-ready."""
    return [float(v) if np.isfinite(v) else None for v in np.asarray(values, dtype=float)]


def recording_attachments(robot: Robot, trajectory_path: Path | None) -> list[tuple[str, str, bytes]]:
    """``(name, media type, bytes)``: the robot description, the drives file, the motion program."""
    files = [robot.source, robot.drives.source]
    if trajectory_path is not None and Path(trajectory_path).suffix.lower() in PROGRAM_SUFFIXES:
        files.append(trajectory_path)
    found: list[tuple[Path, bytes]] = []
    for path in files:
        if path is not None and Path(path).is_file() and Path(path) not in [p for p, _ in found]:
            found.append((Path(path), Path(path).read_bytes()))
    return [(path.name, MEDIA_TYPES.get(path.suffix.lower(), "application/octet-stream"), data)
            for path, data in found]


@contextmanager
def open_recordings(robot: Robot, trajectory: Trajectory, *, mcap: Path | None = None, rrd: Path | None = None,
                    frame: str = "motor", metadata: dict[str, str] | None = None,
                    attachments: Sequence[tuple[str, str, bytes]] = (), chunk_size: int = 16384,
                    layout: str = "display", time_origin_ns: int = 0, torques=None) -> Iterator[list]:
    """The sinks writing ``mcap`` and/or ``rrd``, finished on success and removed on failure.

    ``torques`` (a :class:`~inertia_study.analysis.torques.TorqueSink` that the study calls
    before these sinks): the torque series are recorded too, and the dashboard gets its
    Drives tab.

    The rerun recording holds the matrix rows and heatmap of ``frame``; the MCAP file holds
    every frame. The Foxglove layout is written beside the MCAP file. ``layout`` is
    ``display`` (the link frame at full rate, every other series as its min/max envelope)
    or ``lossless`` (every series at every sample); see
    :mod:`inertia_study.io.writers.recording_series`. MCAP log times are
    ``time_origin_ns + round(t * 1e9)``.
    """
    from inertia_study.io.writers.foxglove_layout import LayoutFile, layout_path
    from inertia_study.io.writers.recording_mcap import DisplayMcapRecording, McapRecording
    from inertia_study.io.writers.recording_rrd import RrdRecording
    from inertia_study.io.writers.recording_series import RecordedSeries, check_layout

    check_layout(layout)
    series = RecordedSeries(robot, trajectory, torques=torques is not None)
    if torques is not None:
        torques.subscribe(series.add_torques)
    sinks: list = []
    try:
        if mcap is not None and layout == "display":
            sinks.append(DisplayMcapRecording(mcap, robot, trajectory, series=series, metadata=metadata or {},
                                              attachments=attachments, chunk_size=chunk_size,
                                              time_origin_ns=time_origin_ns))
        elif mcap is not None:
            sinks.append(McapRecording(mcap, robot, trajectory, metadata=metadata or {}, attachments=attachments,
                                       chunk_size=chunk_size, time_origin_ns=time_origin_ns, series=series))
        if rrd is not None:
            sinks.append(RrdRecording(rrd, robot, trajectory, frames=(frame,), properties=metadata or {},
                                      series=series, lossless=layout == "lossless"))
        yield sinks
        for sink in list(sinks):
            sink.finish()
        if mcap is not None:
            sinks.append(LayoutFile(layout_path(mcap), robot, lossless=layout == "lossless", torques=series.torques))
    except BaseException:
        for sink in sinks:
            sink.abort()
        raise
    for sink in sinks:  # every file is complete: name them all
        sink.commit()

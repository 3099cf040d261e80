"""Recording a study: the MCAP and rerun writers as study sinks, with the run's metadata.

:func:`check_recordings` refuses bad output paths before any work starts;
:func:`open_recordings` yields the sinks for :func:`inertia_study.analysis.statistics.study_inertia` and
finishes every file when the study completes, or removes every partial file when it fails.
"""

from __future__ import annotations

import contextvars
import hashlib
import json
import queue
import sys
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from inertia_study.io.background import run_behind
from inertia_study.io.writers.outputs import check_output
from inertia_study.model.robot import Robot
from inertia_study.trajectory.trajectory import Trajectory
from inertia_study.version import __version__

PROGRAM_SUFFIXES = (".yaml", ".yml")  # trajectory files that are motion programs (attached)
BUFFERS = 3  # chunks in flight: one the study fills (in place, see WriterThread.buffers), two for the writers
MEDIA_TYPES = {".urdf": "application/xml", ".xml": "application/xml", ".mjcf": "application/xml",
               ".yaml": "application/yaml", ".yml": "application/yaml", ".csv": "text/csv"}


def preload_rerun() -> None:
    """Start importing rerun on a thread of its own, once.

    About 0.3 s of start-up here, which then overlaps the work done before the ``.rrd``
    recording opens (reading, hashing the trajectory). An import that fails is left for the recording's own ``import rerun`` to report.
    """
    global _preloading
    if _preloading or "rerun" in sys.modules:
        return
    _preloading = True

    def load() -> None:
        run_behind()
        try:
            import rerun  # noqa: F401
            import rerun.blueprint  # noqa: F401
        except Exception:  # noqa: BLE001, S110 (raised again where rerun is used)
            pass

    threading.Thread(target=load, name="rerun-import", daemon=True).start()


_preloading = False


def check_recordings(*, mcap: Path | None, rrd: Path | None, inputs: Sequence[Path | str | None],
                     force: bool) -> None:
    """Raise :class:`~inertia_study.errors.OutputError` for any output that cannot be written.

    With ``rrd``, rerun starts loading meanwhile (:func:`preload_rerun`).
    """
    from inertia_study.io.writers.foxglove_layout import layout_path

    if rrd is not None:
        preload_rerun()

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
    digest = hashlib.sha256(np.ascontiguousarray(trajectory.t, dtype="<f8").data.cast("B"))  # the bytes, not a copy
    digest.update(np.ascontiguousarray(trajectory.q, dtype="<f8").data.cast("B"))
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


class WriterThread:
    """The recording writers on a thread of their own, one study chunk behind the study.

    A study sink (``(samples, H)``), and with torques a consumer of the
    :class:`~inertia_study.analysis.torques.TorqueSink` (:meth:`torques`, called before the
    sink for the same chunk): each chunk's H and torques are in one of :data:`BUFFERS`
    buffers, computed there by the study's one-pass kernel (:meth:`buffers`) or copied, and
    handed to the thread, which feeds the :class:`RecordedSeries` and every writer in order;
    the study computes the next chunk meanwhile (the kernels release the GIL). The study
    waits when every buffer is in use. The first error of a writer is raised by the
    next call or by :meth:`finish`, unchanged (an :class:`~inertia_study.errors.OutputError`
    stays one). The thread runs in a copy of the caller's context, so ``analyze --profile``
    sees its stages.
    """

    def __init__(self, writers: Sequence, series, robot: Robot, chunk_size: int) -> None:
        from inertia_study.dynamics.torque import PARTS, TorqueChunk

        self.writers = list(writers)
        self.series = series
        n = robot.n
        self._free: queue.Queue = queue.Queue()
        for _ in range(BUFFERS):
            torques = None
            if series.torques:
                torques = TorqueChunk(parts={name: np.empty((chunk_size, n)) for name in PARTS}, link=np.empty((chunk_size, n)),
                                      motor=np.empty((chunk_size, n)), motor_speed=np.empty((chunk_size, n)),
                                      power=np.empty((chunk_size, n)))
            self._free.put((np.empty((chunk_size, n, n)), torques))
        self._jobs: queue.Queue = queue.Queue()
        self._held: tuple[int, tuple] | None = None  # the buffers of the chunk being handed over
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=contextvars.copy_context().run, args=(self._run,), name="recordings",
                                        daemon=True)
        self._thread.start()

    def _buffers(self, samples: slice) -> tuple:
        if self._error is not None:
            raise self._error
        if self._held is None or self._held[0] != samples.start:
            self._held = (samples.start, self._free.get())  # waits while the thread has both
        return self._held[1]

    def buffers(self, samples: slice) -> tuple:
        """``(H, torques)``: the arrays the chunk ``samples`` is handed over in; waits while the thread has both.

        Given to :meth:`~inertia_study.analysis.torques.TorqueSink.write_into`, the study
        computes into them and nothing is copied.
        """
        return self._buffers(samples)

    def torques(self, samples: slice, chunk) -> None:
        """Copy the chunk's torques (a ``TorqueSink`` consumer), unless they were computed in place."""
        _, torques = self._buffers(samples)
        k = len(chunk.link)
        if shares(chunk.link, torques.link):
            return
        for name, values in chunk.parts.items():
            np.copyto(torques.parts[name][:k], values)
        for name in ("link", "motor", "motor_speed"):
            np.copyto(getattr(torques, name)[:k], getattr(chunk, name))
        if chunk.power is None:
            np.multiply(chunk.motor, chunk.motor_speed, out=torques.power[:k])
        else:
            np.copyto(torques.power[:k], chunk.power)

    def __call__(self, samples: slice, H: np.ndarray) -> None:
        """Copy the chunk's H (unless computed in place) and hand the chunk to the thread."""
        matrices, torques = self._buffers(samples)
        if not shares(H, matrices):
            np.copyto(matrices[: len(H)], H)
        self._held = None
        self._jobs.put((samples, matrices, torques))

    def _run(self) -> None:
        from inertia_study.dynamics.torque import TorqueChunk

        run_behind()
        while True:
            job = self._jobs.get()
            if job is None:
                return
            samples, matrices, torques = job
            k = samples.stop - samples.start
            try:
                if self._error is None:
                    if torques is not None:
                        self.series.add_torques(samples, TorqueChunk(
                            parts={name: values[:k] for name, values in torques.parts.items()}, link=torques.link[:k],
                            motor=torques.motor[:k], motor_speed=torques.motor_speed[:k], power=torques.power[:k]))
                    for writer in self.writers:
                        writer(samples, matrices[:k])
            except BaseException as err:  # noqa: BLE001 (raised again on the study's thread)
                self._error = err
            finally:
                self._free.put((matrices, torques))

    def finish(self) -> None:
        """Wait until every chunk handed over is written; raise a writer's error."""
        self.stop()
        if self._error is not None:
            raise self._error

    def stop(self) -> None:
        """Let the thread finish what it has and end."""
        if self._thread.is_alive():
            self._jobs.put(None)
            self._thread.join()


def shares(view: np.ndarray, buffer: np.ndarray) -> bool:
    """True when ``view`` is the first rows of ``buffer`` (computed in place, nothing to copy)."""
    return view is buffer or view.base is buffer


@contextmanager
def open_recordings(robot: Robot, trajectory: Trajectory, *, mcap: Path | None = None, rrd: Path | None = None,
                    frame: str = "motor", metadata: dict[str, str] | None = None,
                    attachments: Sequence[tuple[str, str, bytes]] = (), chunk_size: int = 16384,
                    layout: str = "display", time_origin_ns: int = 0, torques=None) -> Iterator[list]:
    """The sinks writing ``mcap`` and/or ``rrd``, finished on success and removed on failure.

    ``torques`` (a :class:`~inertia_study.analysis.torques.TorqueSink` that the study calls
    before these sinks): the torque series are recorded too, and the dashboard gets its
    Drives tab. The writers run on a :class:`WriterThread`, the one sink yielded.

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
    sinks: list = []
    thread: WriterThread | None = None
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
        thread = WriterThread(sinks, series, robot, min(chunk_size, trajectory.samples))
        if torques is not None:
            torques.subscribe(thread.torques)
            torques.write_into(thread.buffers)  # the one-pass route computes into the thread's buffers
        yield [thread]
        thread.finish()
        for sink in list(sinks):
            sink.finish()
        if mcap is not None:
            sinks.append(LayoutFile(layout_path(mcap), robot, lossless=layout == "lossless", torques=series.torques))
    except BaseException:
        if thread is not None:
            thread.stop()
        for sink in sinks:
            sink.abort()
        raise
    for sink in sinks:  # every file is complete: name them all
        sink.commit()

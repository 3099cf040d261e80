"""The study as a rerun recording (``.rrd``) with a dashboard blueprint saved into it.

Every series is sent with ``send_columns``, one call per entity per study chunk (memory is
one chunk, whatever the trajectory length), on the duration timeline :data:`TIMELINE`
(trajectory time, [ns] since t = 0). Entities (docs/recordings.md):

* ``/joints/q``, ``/joints/qd``, ``/joints/qdd``: one series per joint.
* ``/effective_inertia``: motor-side effective inertia per axis.
* ``/matrix/<frame>/row_<i>``: row i of the matrix in each recorded frame, series
  ``h_i_1 ... h_i_n``; ``/matrix/<frame>/heatmap``: the matrix as a tensor.
* ``/coupling``: the normalised couplings ``k_i_j`` (link-side H); the Overview shows the
  four largest of them (the blueprint, sent when the study ends, makes only those visible).
* ``/coupling_matrix``: ``|k_ij|`` as a tensor on the fixed range 0..1; ``/colour_scale/...``:
  the heatmaps' colour-scale bars.
* ``/robot``: the robot in 3D (:mod:`inertia_study.io.writers.rerun_robot`).
* with torques (the Drives and Torques tabs): ``/drives/torque`` the motor torque of every
  axis and ``/drives/limits/axis_<i>`` the motor's max and rated torque (where given, +-);
  ``/drives/speed`` and ``/drives/power`` per axis; ``/drives/operating/axis_<i>`` the
  torque-speed operating points (whole samples,
  :meth:`~inertia_study.io.writers.recording_series.RecordedSeries.operating_points`) in
  per-unit of the motor's limits, against the limit box: ``points`` all of them, ``now`` the
  one at the time cursor; ``/torques/axis_<i>`` the link-side
  joint torque with its parts.

The scalar series hold every sample (``lossless``) or the min/max envelope points of
:class:`~inertia_study.io.writers.recording_series.RecordedSeries` (the display layout, the
same points as the MCAP file's); the heatmap tensors and the 3D robot, which the viewer only
shows at the time cursor, are sent at most :data:`DISPLAY_RATE` times per second of
trajectory. Axis i has one colour everywhere (its joint series, its effective inertia,
column i of every matrix row, its links in 3D); the couplings take distinct colours.

The rerun SDK writes the file through a pipe that this module drains into a partial file,
so a full disk is an error here (rerun's own file sink blocks forever on one) and the file
gets its final name only when complete.
"""

from __future__ import annotations

import contextvars
import os
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from inertia_study.analysis.elements import coupling, coupling_matrix, coupling_pairs, element_names
from inertia_study.io.background import run_behind
from inertia_study.io.writers.outputs import AtomicOutput, WriteBehind, write_error
from inertia_study.io.writers.recording_series import DISPLAY_RATE, RecordedSeries
from inertia_study.io.writers.rerun_robot import ENTITY_ROBOT, eye_controls, robot_drawing
from inertia_study.model.drives import RPM, Frame
from inertia_study.model.robot import Robot
from inertia_study.model.units import element_units
from inertia_study.stages import current, stage
from inertia_study.trajectory.trajectory import Trajectory
from inertia_study.version import __version__

APPLICATION_ID = "inertia_study"
TIMELINE = "trajectory_time"
ENTITY_JOINTS = "/joints"
ENTITY_EFFECTIVE_INERTIA = "/effective_inertia"
ENTITY_MATRIX = "/matrix/{frame}"
ENTITY_COUPLING = "/coupling"
TAB_NAMES = ("Overview", "Matrix", "Joints", "Robot")
TORQUE_TAB_NAMES = ("Drives", "Torques")  # after TAB_NAMES, when the recording has torques
ENTITY_TORQUE = "/drives/torque"
ENTITY_LIMITS = "/drives/limits/axis_{axis}"
ENTITY_MOTOR_SPEED = "/drives/speed"
ENTITY_MOTOR_POWER = "/drives/power"
ENTITY_OPERATING = "/drives/operating/axis_{axis}"
ENTITY_PARTS = "/torques/axis_{axis}"
OPERATING_BOUND = 1.25  # the torque-speed plots show +-1.25 per unit of the limits
ENTITY_COUPLING_MATRIX = "/coupling_matrix"
ENTITY_COLOUR_SCALE = "/colour_scale/{name}"
LARGEST_COUPLINGS = 4
OPERATING_PIECE = 1 << 16  # operating points per send of their time-cursor marks at the end
SMALL_AXIS = 0.05  # an axis whose largest effective inertia is below this share of the largest axis' is drawn apart
# couplings: colours of maximum contrast (Kelly's, without white and black), cycled
PAIR_COLORS = np.array([
    [243, 195, 0], [135, 86, 146], [243, 132, 0], [161, 202, 241], [190, 0, 50], [194, 178, 128], [132, 132, 130],
    [0, 136, 86], [230, 143, 172], [0, 103, 165], [249, 147, 121], [96, 78, 151], [246, 166, 0], [179, 68, 108],
    [220, 211, 0], [136, 45, 23], [141, 182, 0], [101, 69, 34], [226, 88, 34], [43, 61, 38],
], dtype=np.uint8)
SCALE_STEPS = 64  # rows of a colour-scale bar
# one colour per axis (Tableau 10), cycled beyond ten axes
AXIS_COLORS = np.array([
    [31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
    [140, 86, 75], [227, 119, 194], [127, 127, 127], [188, 189, 34], [23, 190, 207],
], dtype=np.uint8)
PIPE_READ = 1 << 20
FLUSH_SAMPLES = 65536  # wait for rerun to write out every this many samples: its queues have no bound
DISPLAY_FLUSH_SAMPLES = 131072  # the same for the display layout, whose points are about 1/50 of the samples


def axis_colors(n: int) -> np.ndarray:
    """``(n, 3)`` RGB colours, one per axis."""
    return AXIS_COLORS[np.arange(n) % len(AXIS_COLORS)]


def display_samples(t: np.ndarray, t0: float, last: float) -> np.ndarray:
    """Indices into ``t`` of the samples that open a new ``1 / DISPLAY_RATE`` slot after ``last``.

    ``last`` is the slot index of the previous sample kept (``-inf`` at the start).
    """
    slot = np.floor((t - t0) * DISPLAY_RATE)
    keep = np.r_[slot[0] > last, slot[1:] > slot[:-1]]
    return np.flatnonzero(keep)


class _Pump(threading.Thread):
    """Copies what rerun writes into the pipe to the partial file; keeps draining after an error."""

    def __init__(self, read_fd: int, stream) -> None:
        super().__init__(name="rrd-writer", daemon=True)
        self.read_fd = read_fd
        self.stream = stream
        self.error: OSError | None = None
        self.stages = current()

    def run(self) -> None:
        run_behind()
        while True:
            data = os.read(self.read_fd, PIPE_READ)
            if not data:
                break
            if self.error is None:
                begin = time.perf_counter()
                try:
                    self.stream.write(data)
                except OSError as err:
                    self.error = err
                if self.stages is not None:
                    self.stages.add("rrd write", time.perf_counter() - begin)
        os.close(self.read_fd)


class RrdRecording:
    """A study sink writing the rerun recording chunk by chunk (call it with ``(samples, H)``).

    Args:
        path: the final file name.
        robot: the robot.
        trajectory: the trajectory the sinks are called along.
        frames: the frames whose matrix rows and heatmap are recorded.
        properties: run metadata stored as a recording property (values ``str``).

    """

    def __init__(self, path: Path, robot: Robot, trajectory: Trajectory, *, frames: Sequence[str] = ("motor",),
                 properties: dict[str, str] | None = None, series: RecordedSeries | None = None,
                 lossless: bool = True) -> None:
        self.path = Path(path)
        self.robot = robot
        self.trajectory = trajectory
        self.frames = tuple(frames)
        self.lossless = lossless
        self.series = series or RecordedSeries(robot, trajectory)
        self._effective_max = np.zeros(robot.n)
        self._heat_range = {frame: [np.inf, -np.inf] for frame in self.frames}
        self.colors = axis_colors(robot.n)
        self._scales = {frame: robot.drives.scale(frame) for frame in self.frames}
        self._motor = robot.drives.scale(Frame.MOTOR)
        self._pairs = coupling_pairs(robot.n)
        self._pair_names = element_names(*self._pairs, prefix="k")
        self._max_coupling = np.zeros(len(self._pair_names))
        self._last_slot = -np.inf
        self._unflushed = 0
        self.torques = self.series.torques
        # whole samples for the torque-speed plots, sent at the end: per chunk the times [s] and the motor speeds
        # then torques side by side in float32 (what Points2D stores), and the running peaks |w_m|, |tau_m| (float64)
        self._operating: list[tuple[np.ndarray, np.ndarray]] = []
        self._operating_peak = np.zeros((2, robot.n))
        self._time_span = [np.inf, -np.inf]
        self._collected_points: list = []  # display layout: what the chunks since the last send gave
        self._collected_shown: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._output = AtomicOutput(self.path)
        self._pump: _Pump | None = None
        self.rec: Any = None  # the rerun.RecordingStream, once _open has started it
        self._open_error: BaseException | None = None
        self._opener = threading.Thread(target=contextvars.copy_context().run, args=(self._open, properties or {}),
                                        name="rrd-open", daemon=True)
        self._opener.start()

    def _open(self, properties: dict[str, str]) -> None:
        """Start the rerun stream into the partial file and send the static content (on the ``rrd-open`` thread).

        Importing rerun, drawing the robot (its meshes) and the static entities take about
        half a second; the study runs meanwhile, and the display layout keeps what the first
        chunks give (:meth:`_collect`) until the stream is open.
        """
        run_behind()  # rerun's threads, started from this one, inherit it
        try:
            import rerun as rr

            read_fd, write_fd = os.pipe()
            self._pump = _Pump(read_fd, WriteBehind(self._output.stream))
            self._pump.start()
            self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=f"inertia-study-{os.getpid()}-{id(self):x}")
            try:
                self.rec.save(f"/dev/fd/{write_fd}")
            finally:
                os.close(write_fd)  # rerun holds its own descriptor; closing it ends the pipe
            self.drawing = robot_drawing(self.robot, self.colors)
            self._log_static(properties)
        except BaseException as err:  # noqa: BLE001 (raised by the next call, finish or abort's caller)
            self._open_error = err

    def _opened(self, *, wait: bool) -> bool:
        """Whether the stream is open (``wait``: until it is); an error of :meth:`_open` is raised here."""
        if wait:
            self._opener.join()
        elif self._opener.is_alive():
            return False
        if self._open_error is not None:
            raise self._open_error
        return True

    # -- static content -------------------------------------------------------------------

    def _log_static(self, properties: dict[str, str]) -> None:
        import rerun as rr

        rec, robot = self.rec, self.robot
        rec.send_recording_name(f"{robot.name} along {Path(self.trajectory.source).name or 'trajectory'}")
        rec.send_property("inertia_study", rr.AnyValues(drop_untyped_nones=True, **{"tool_version": __version__, **{k: str(v) for k, v in properties.items()}}))
        joints = list(robot.joint_names)
        for name in ("q", "qd", "qdd"):
            rec.log(f"{ENTITY_JOINTS}/{name}", rr.SeriesLines(names=joints, colors=self.colors), static=True, strict=True)
        rec.log(ENTITY_EFFECTIVE_INERTIA, rr.SeriesLines(names=joints, colors=self.colors), static=True, strict=True)
        columns = np.arange(robot.n)
        for frame in self.frames:
            for i in range(robot.n):
                names = element_names(np.full(robot.n, i), columns)
                rec.log(f"{ENTITY_MATRIX.format(frame=frame)}/row_{i + 1}",
                        rr.SeriesLines(names=names, colors=self.colors), static=True, strict=True)
        rec.log(ENTITY_COUPLING, rr.SeriesLines(names=self._pair_names, colors=self.pair_colors()), static=True,
                strict=True)
        rec.log(ENTITY_COUPLING_MATRIX, rr.Tensor.from_fields(value_range=[0.0, 1.0]), static=True, strict=True)
        rec.log(ENTITY_COLOUR_SCALE.format(name="coupling"), rr.Tensor(scale_bar(0.0, 1.0), value_range=[0.0, 1.0]),
                static=True, strict=True)
        self.drawing.log_static(rec)
        if self.torques:
            self._log_torque_static()

    def _log_torque_static(self) -> None:
        import rerun as rr

        from inertia_study.dynamics.torque import PARTS

        rec, robot = self.rec, self.robot
        joints = list(robot.joint_names)
        rec.log(ENTITY_TORQUE, rr.SeriesLines(names=[f"tau_m {joint}" for joint in joints], colors=self.colors),
                static=True, strict=True)
        for i in range(robot.n):
            names = ["total", *PARTS]
            rec.log(ENTITY_PARTS.format(axis=i + 1),
                    rr.SeriesLines(names=names, colors=AXIS_COLORS[np.arange(len(names)) % len(AXIS_COLORS)]),
                    static=True, strict=True)
        for entity in (ENTITY_MOTOR_SPEED, ENTITY_MOTOR_POWER):
            rec.log(entity, rr.SeriesLines(names=joints, colors=self.colors), static=True, strict=True)

    # -- per chunk ------------------------------------------------------------------------

    def __call__(self, samples: slice, H: np.ndarray) -> None:
        """Send the chunk ``samples`` with its link-frame matrices ``H`` ``(k, n, n)``.

        The display layout collects the chunks' envelope points and display samples and sends
        them every :data:`DISPLAY_FLUSH_SAMPLES` samples (fewer, longer columns: rerun's cost is per call;
        the lossless layout sends each chunk and waits every :data:`FLUSH_SAMPLES`).
        """
        pump = self._pump if self._opened(wait=self.lossless) else None
        if pump is not None and pump.error is not None:
            raise write_error(self.path, pump.error)
        points = self.series.points(samples, H)  # computed once for both writers ("envelopes")
        with stage("rrd encode"):
            if self.lossless:
                self._send(samples, H)
            else:
                self._collect(samples, H, points)
            if self.torques:
                t, speed, torque = self.series.operating_points(samples)
                if len(t):
                    np.maximum(self._operating_peak, [np.abs(speed).max(axis=0), np.abs(torque).max(axis=0)],
                               out=self._operating_peak)
                    self._operating.append((t.copy(), np.hstack([speed, torque]).astype(np.float32)))
        self._unflushed += samples.stop - samples.start
        every = FLUSH_SAMPLES if self.lossless else DISPLAY_FLUSH_SAMPLES
        if self._unflushed >= every and self._opened(wait=False):  # else kept until the stream is open
            self._send_collected()
            with stage("rrd write"):
                self.rec.flush()  # blocks until written to the pipe, i.e. until the disk takes it
            self._unflushed = 0

    def _collect(self, samples: slice, H: np.ndarray, points) -> None:
        """Keep the chunk's envelope points and its display samples (time, H, q) for :meth:`_send_collected`."""
        self._collected_points.append(points)
        t, keep = self._display_keep(samples)
        if len(keep):
            self._collected_shown.append((t[keep], H[keep], self.trajectory.q[samples][keep]))

    def _send_collected(self) -> None:
        """Send what :meth:`_collect` kept."""
        from inertia_study.io.writers.recording_series import DisplayPoints

        with stage("rrd encode"):
            if self._collected_points:
                self._send_points(DisplayPoints.concatenate(self._collected_points))
                self._collected_points.clear()
            if self._collected_shown:
                t, H, q = (np.concatenate(part) for part in zip(*self._collected_shown, strict=True))
                self._send_shown(t, H, q)
                self._collected_shown.clear()

    def _send(self, samples: slice, H: np.ndarray) -> None:
        """The scalar series (every sample, or the display envelope); the heatmaps and the robot at the display rate."""
        import rerun as rr

        rec, traj, n = self.rec, self.trajectory, self.robot.n

        def send(entity: str, values: np.ndarray, index) -> None:
            rec.send_columns(entity, indexes=[index], columns=[scalar_column(values)], strict=True)

        self._send_points(self.series.points(samples, H))
        matrices = {frame: H if frame == "link" else H * self._scales[frame] for frame in self.frames}
        index = rr.TimeColumn(TIMELINE, duration=durations(traj.t[samples]))
        for name in ("q", "qd", "qdd"):
            send(f"{ENTITY_JOINTS}/{name}", getattr(traj, name)[samples], index)
        diagonal = np.arange(n)
        send(ENTITY_EFFECTIVE_INERTIA, H[:, diagonal, diagonal] * self._motor[diagonal, diagonal], index)
        k_values = coupling(H)
        np.maximum(self._max_coupling, np.abs(k_values).max(axis=0), out=self._max_coupling)
        send(ENTITY_COUPLING, k_values, index)
        for frame, matrix in matrices.items():
            for i in range(n):
                send(f"{ENTITY_MATRIX.format(frame=frame)}/row_{i + 1}", matrix[:, i, :], index)
        if self.torques:
            self._send_torques(index, lambda name: self.series.torque_values(samples, name), traj.t[samples])
        self._send_display(samples, matrices, H)

    def _send_torques(self, index, values, t: np.ndarray) -> None:
        """The torque series at the times of ``index``; ``values(name)`` gives each of ``TORQUE_SERIES`` ``(p, n)``."""
        from inertia_study.dynamics.torque import PARTS

        rec = self.rec

        def send(entity: str, column: np.ndarray) -> None:
            rec.send_columns(entity, indexes=[index], columns=[scalar_column(column)], strict=True)

        send(ENTITY_TORQUE, values("motor"))  # one entity: a time column for all axes
        parts = np.stack([values(name) for name in ("link", *PARTS)], axis=2)  # (p, n, parts)
        for i in range(self.robot.n):
            send(ENTITY_PARTS.format(axis=i + 1), parts[:, i, :])
        send(ENTITY_MOTOR_SPEED, values("motor_speed"))
        send(ENTITY_MOTOR_POWER, values("power"))
        self._time_span[0] = min(self._time_span[0], float(t[0]))
        self._time_span[1] = max(self._time_span[1], float(t[-1]))

    def _send_points(self, points) -> None:
        """The envelope points: the running maxima (the largest couplings, the small axes); sent as every series unless lossless."""
        import rerun as rr

        if not len(points):
            return
        rec, n, series = self.rec, self.robot.n, self.series
        index = rr.TimeColumn(TIMELINE, duration=durations(points.t))

        def send(entity: str, values: np.ndarray) -> None:
            rec.send_columns(entity, indexes=[index], columns=[scalar_column(values)], strict=True)

        np.maximum(self._max_coupling, np.abs(points.coupling).max(axis=0), out=self._max_coupling)
        effective = series.effective(points)
        np.maximum(self._effective_max, effective.max(axis=0), out=self._effective_max)
        if self.lossless:
            return
        for name in ("q", "qd", "qdd"):
            send(f"{ENTITY_JOINTS}/{name}", getattr(points, name))
        send(ENTITY_EFFECTIVE_INERTIA, effective)
        send(ENTITY_COUPLING, points.coupling)
        columns = np.arange(n)
        for frame in self.frames:
            for i in range(n):
                send(f"{ENTITY_MATRIX.format(frame=frame)}/row_{i + 1}", series.frame(points, frame, np.full(n, i), columns))
        if self.torques:
            self._send_torques(index, lambda name: series.torque(points, name), points.t)

    def _display_keep(self, samples: slice) -> tuple[np.ndarray, np.ndarray]:
        """The chunk's times and the indices of its samples that open a new display slot."""
        traj = self.trajectory
        t = traj.t[samples]
        keep = display_samples(t, float(traj.t[0]), self._last_slot)
        if len(keep):
            self._last_slot = float(np.floor((t[keep[-1]] - traj.t[0]) * DISPLAY_RATE))
        return t, keep

    def _send_display(self, samples: slice, matrices: dict[str, np.ndarray], H: np.ndarray) -> None:
        """The heatmaps and the robot at the chunk's display samples (lossless: from its matrices in every frame)."""
        t, keep = self._display_keep(samples)
        if len(keep):
            self._send_shown(t[keep], H[keep], self.trajectory.q[samples][keep],
                             {frame: matrix[keep] for frame, matrix in matrices.items()})

    def _send_shown(self, t: np.ndarray, H: np.ndarray, q: np.ndarray, matrices: dict[str, np.ndarray] | None = None) -> None:
        """The heatmaps (the matrix, and |k_ij|) and the robot's joints at times ``t`` with link-frame ``H`` and joints ``q``."""
        import rerun as rr

        if matrices is None:
            matrices = {frame: H if frame == "link" else H * self._scales[frame] for frame in self.frames}
        shown = rr.TimeColumn(TIMELINE, duration=durations(t))
        for frame, matrix in matrices.items():
            self.rec.send_columns(f"{ENTITY_MATRIX.format(frame=frame)}/heatmap", indexes=[shown],
                                  columns=[tensor_column(matrix)], strict=True)
            span = self._heat_range[frame]
            span[0], span[1] = min(span[0], float(matrix.min())), max(span[1], float(matrix.max()))
        k = np.abs(coupling_matrix(H))
        k[:, np.arange(self.robot.n), np.arange(self.robot.n)] = 0.0  # the diagonal (1) is no coupling
        self.rec.send_columns(ENTITY_COUPLING_MATRIX, indexes=[shown], columns=[tensor_column(k)], strict=True)
        self.drawing.send(self.rec, shown, q)

    def operating_scale(self) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Per axis: the speed and torque of 1 per unit, and what they are (the motor's limits, else the peaks seen)."""
        drives = self.robot.drives
        speed_ref, torque_ref, notes = np.ones(self.robot.n), np.ones(self.robot.n), []
        for i in range(self.robot.n):
            peak_w, peak_tau = float(self._operating_peak[0, i]), float(self._operating_peak[1, i])
            w_max, tau_max = float(drives.max_speed[i]), float(drives.max_torque[i])
            speed_ref[i] = w_max if w_max == w_max else (peak_w or 1.0)
            torque_ref[i] = tau_max if tau_max == tau_max else (peak_tau or 1.0)
            notes.append(", ".join([f"w_max {w_max / RPM:.4g} rpm" if w_max == w_max else "no max speed: scaled to the peak",
                                    f"T_max {tau_max:.4g} N m" if tau_max == tau_max else "no max torque: scaled to the peak"]))
        return speed_ref, torque_ref, notes

    def _send_drive_limits(self) -> None:
        """The motors' torque limits as lines over the recording's time span, and the torque-speed plots."""
        import rerun as rr

        rec, drives, n = self.rec, self.robot.drives, self.robot.n
        span = np.array(self._time_span if self._time_span[0] <= self._time_span[1] else [0.0, 0.0])
        index = rr.TimeColumn(TIMELINE, duration=durations(span))
        for i in range(n):
            limits = [(name, value) for name, value in (("max", drives.max_torque[i]), ("rated", drives.rated_torque[i]))
                      if value == value]
            if not limits:
                continue
            names = [f"{sign}{name} torque" for name, _ in limits for sign in "+-"]
            values = np.array([[sign * value for _, value in limits for sign in (1.0, -1.0)]] * 2)
            entity = ENTITY_LIMITS.format(axis=i + 1)
            colors = [[214, 39, 40] if label.endswith("max torque") else [127, 127, 127] for label in names]
            rec.log(entity, rr.SeriesLines(names=names, colors=colors), static=True, strict=True)
            rec.send_columns(entity, indexes=[index], columns=[scalar_column(values)], strict=True)
        speed_ref, torque_ref, notes = self.operating_scale()
        t = np.concatenate([t for t, _ in self._operating]) if self._operating else np.zeros(0)
        for i in range(n):
            entity = ENTITY_OPERATING.format(axis=i + 1)
            rated = drives.rated_torque[i] / torque_ref[i] if drives.rated_torque[i] == drives.rated_torque[i] else None
            frame, labels = operating_frame(rated, notes[i])
            rec.log(f"{entity}/limits", frame, static=True, strict=True)
            rec.log(f"{entity}/labels", labels, static=True, strict=True)
            if not self._operating:
                continue
            # y grows downwards in a 2D view: torque up is -y; filled chunk by chunk (no full-length float64 copies)
            xy = np.empty((len(t), 2), dtype=np.float32)
            at = 0
            for _, values in self._operating:
                k = len(values)
                xy[at:at + k, 0] = values[:, i].astype(np.float64) / speed_ref[i]
                xy[at:at + k, 1] = -(values[:, n + i].astype(np.float64) / torque_ref[i])
                at += k
            # every operating point at once, and the one at the time cursor larger
            rec.log(f"{entity}/points", rr.Points2D(xy, colors=[self.colors[i]], radii=[-1.5]), static=True, strict=True)
            rec.log(f"{entity}/now", rr.Points2D.from_fields(colors=[[255, 255, 255]], radii=[-5.0]), static=True, strict=True)
            for a in range(0, len(t), OPERATING_PIECE):  # in pieces, each written out before the next: rerun's
                piece = slice(a, a + OPERATING_PIECE)     # queue would otherwise hold them all (50 MB at 2.5 h)
                rec.send_columns(f"{entity}/now", indexes=[rr.TimeColumn(TIMELINE, duration=durations(t[piece]))],
                                 columns=rr.Points2D.columns(positions=xy[piece]), strict=True)
                rec.flush()
        self._operating.clear()

    def pair_colors(self) -> np.ndarray:
        """Colour of each coupling (i, j): :data:`PAIR_COLORS` in pair order (distinct, unlike mixed axis colours)."""
        return PAIR_COLORS[np.arange(len(self._pair_names)) % len(PAIR_COLORS)]

    # -- the end ---------------------------------------------------------------------------

    def blueprint(self, *, active_tab: int = 0):
        """The dashboard: tabs Overview, Matrix, Joints, Robot, and with torques Drives and Torques."""
        return dashboard(self.robot, self.frames, self.largest_couplings(), self._pair_names, self.pair_colors(),
                         hidden=self.drawing.hidden, active_tab=active_tab, small_axes=self.small_axes(),
                         heat_range={frame: tuple(span) for frame, span in self._heat_range.items()},
                         torques=self.torques)

    def small_axes(self) -> list[int]:
        """Axes whose largest effective inertia is below :data:`SMALL_AXIS` of the largest axis' (drawn in their own panel)."""
        top = float(self._effective_max.max())
        return [i for i in range(self.robot.n) if self._effective_max[i] < SMALL_AXIS * top]

    def largest_couplings(self) -> list[str]:
        """Names of the couplings with the largest ``max |k_ij|`` so far, largest first."""
        order = np.argsort(-self._max_coupling, kind="stable")[:LARGEST_COUPLINGS]
        return [self._pair_names[k] for k in order]

    def finish(self) -> None:
        """Send the blueprint and close the stream (the file keeps its partial name until :meth:`commit`)."""
        import rerun as rr

        self._opened(wait=True)
        assert self.rec is not None and self._pump is not None
        try:
            self._send_collected()
            self._send_points(self.series.finish())
            if self.torques:
                self._send_drive_limits()
            for frame, (lo, hi) in self._heat_range.items():
                if lo <= hi:
                    self.rec.log(f"{ENTITY_MATRIX.format(frame=frame)}/heatmap", rr.Tensor.from_fields(value_range=[lo, hi]),
                                 static=True, strict=True)
                    self.rec.log(ENTITY_COLOUR_SCALE.format(name=frame), rr.Tensor(scale_bar(lo, hi), value_range=[lo, hi]),
                                 static=True, strict=True)
            self.rec.send_blueprint(self.blueprint(), make_active=True, make_default=True)
            self.rec.flush()
        finally:
            self.rec.disconnect()
            self._pump.join()
        if self._pump.error is not None:
            raise write_error(self.path, self._pump.error)
        self._output.flush()

    def commit(self) -> None:
        """Give the finished file its final name."""
        self._output.commit()

    def abort(self) -> None:
        """Close the stream and remove the partial file."""
        self._opener.join()
        try:
            if self.rec is not None:
                self.rec.disconnect()
        finally:
            if self._pump is not None:
                self._pump.join(timeout=30)
            self._output.abort()


def operating_frame(rated: float | None, note: str) -> tuple:
    """The torque-speed plot's frame, per unit: the limit box (+-1), the rated torque (+-``rated``), the axes; and their labels.

    y grows downwards in a 2D view, so a torque ``tau`` is drawn at ``y = -tau``.
    """
    import rerun as rr

    b = OPERATING_BOUND
    strips: list[list[list[float]]] = [[[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]], [[-b, 0], [b, 0]], [[0, -b], [0, b]]]
    colors = [[214, 39, 40], [160, 160, 160], [160, 160, 160]]
    spots = [[0.0, -1.0], [b, 0.0], [0.0, -b]]
    labels = [f"limits: {note}", "w_m / w_max", "tau_m / T_max"]
    if rated is not None:
        strips += [[[-1, -rated], [1, -rated]], [[-1, rated], [1, rated]]]
        colors += [[127, 127, 127]] * 2
        spots.append([-1.0, -rated])
        labels.append("rated torque")
    return (rr.LineStrips2D(strips, colors=colors, radii=[-1.0]),
            rr.Points2D(spots, labels=labels, radii=[-2.0], colors=[[200, 200, 200]], show_labels=True))


def durations(t: np.ndarray) -> np.ndarray:
    """Times [s] as ``timedelta64[ns]`` for the duration timeline (plain numbers would mean seconds)."""
    return np.rint(t * 1e9).astype(np.int64).astype("timedelta64[ns]")


def scale_bar(lo: float, hi: float) -> np.ndarray:
    """A colour-scale bar ``(SCALE_STEPS, 1)``: ``hi`` at the top row down to ``lo`` at the bottom."""
    return np.linspace(hi, lo, SCALE_STEPS)[:, None]


def scalar_column(values: np.ndarray):
    """A ``Scalars:scalars`` column: one row per sample of ``values`` ``(k,)`` or ``(k, m)``."""
    import pyarrow as pa
    import rerun as rr

    values = np.ascontiguousarray(values, dtype=np.float64)
    width = 1 if values.ndim == 1 else values.shape[1]
    offsets = np.arange(len(values) + 1, dtype=np.int32) * width
    return rr.ComponentColumn(rr.Scalars.descriptor_scalars(), _ArrowBatch(pa.array(values.reshape(-1))), offsets=offsets)


def tensor_column(matrices: np.ndarray):
    """A ``Tensor:data`` column of ``k`` matrices ``(k, n, m)``, built as one Arrow array."""
    import pyarrow as pa
    import rerun as rr

    kind = _tensor_type()
    k, n, m = matrices.shape
    starts = np.arange(k + 1, dtype=np.int32)
    shape = pa.ListArray.from_arrays(pa.array(starts * 2), pa.array(np.tile(np.array([n, m], np.uint64), k)),
                                     type=kind.field("shape").type)
    names = pa.ListArray.from_arrays(pa.array(starts * 2), pa.array(["row i", "column j"] * k, pa.string()),
                                     type=kind.field("names").type)
    union = kind.field("buffer").type
    f64 = union.type_codes.index(11)  # F64
    children = [pa.array([], type=union.field(c).type) if c else pa.nulls(0) for c in range(union.num_fields)]
    children[f64] = pa.ListArray.from_arrays(pa.array(starts * (n * m)), pa.array(np.ascontiguousarray(matrices).reshape(-1)),
                                             type=union.field(f64).type)
    buffer = pa.Array.from_buffers(union, k, [None, pa.py_buffer(np.full(k, 11, np.int8)),
                                              pa.py_buffer(np.arange(k, dtype=np.int32))], children=children)
    data = pa.Array.from_buffers(kind, k, [None], children=[shape, names, buffer])
    return rr.ComponentColumn(rr.Tensor.descriptor_data(), _ArrowBatch(data))


class _ArrowBatch:
    def __init__(self, array) -> None:
        self.array = array

    def as_arrow_array(self):
        return self.array


_TENSOR_TYPE = None


def _tensor_type():
    global _TENSOR_TYPE
    if _TENSOR_TYPE is None:
        import rerun as rr

        _TENSOR_TYPE = rr.components.TensorDataBatch(rr.encodings.TensorData(array=np.zeros((1, 1)))).as_arrow_array().type
    return _TENSOR_TYPE


def dashboard(robot: Robot, frames: Sequence[str], largest: Sequence[str], pairs: Sequence[str], pair_colors: np.ndarray,
              *, hidden: Sequence[str] = (), active_tab: int = 0, small_axes: Sequence[int] = (),
              heat_range: dict | None = None, torques: bool = False):
    """The blueprint: tabs Overview, Matrix, Joints, Robot (:data:`TAB_NAMES`), ``active_tab`` shown.

    With ``torques``, also :data:`TORQUE_TAB_NAMES`: Drives (each axis' motor torque with its
    limits, its torque-speed operating points against the limit box, the one at the time cursor marked;
    motor speeds and powers) and Torques (each axis' joint torque with its parts).

    The Overview draws the effective inertia of the ``small_axes`` (wrist axes, typically)
    in a panel of their own, so that each panel's y axis fits its axes, and the ``largest``
    of the couplings (``/coupling`` with only those visible: nothing is kept or sent again for
    them, so the writer's memory does not grow with the trajectory). The Matrix tab has the
    row panels, the heatmap of the matrix and of ``|k_ij|`` (fixed scale 0..1), each with
    its colour scale; the 3D view leaves out the ``hidden`` entity paths.
    """
    import rerun.blueprint as rrb

    motor_unit = element_units(robot, "motor")[0][0]
    small = [i for i in range(robot.n) if i in set(small_axes)]
    large = [i for i in range(robot.n) if i not in set(small)]

    def effective(axes: list[int], title: str):
        return rrb.TimeSeriesView(origin=ENTITY_EFFECTIVE_INERTIA, name=title,
                                  overrides={ENTITY_EFFECTIVE_INERTIA: _visible(robot.n, axes)})

    def listing(axes: list[int]) -> str:
        return ", ".join(str(i + 1) for i in axes)

    panels = [effective(large, f"Effective inertia, motor side, axes {listing(large)} [{motor_unit}]")]
    if small:
        panels.append(effective(small, f"Effective inertia, motor side, axes {listing(small)} [{motor_unit}]"))
    shown = [list(pairs).index(name) for name in largest]
    panels.append(rrb.TimeSeriesView(origin=ENTITY_COUPLING, name="Largest couplings k_ij = h_ij / sqrt(h_ii h_jj) [-]",
                                     overrides={ENTITY_COUPLING: _visible(len(pairs), shown)}))
    overview = rrb.Vertical(*panels, name=TAB_NAMES[0])
    if len(frames) == 1:
        matrix = matrix_view(robot, frames[0], name=TAB_NAMES[1], heat_range=(heat_range or {}).get(frames[0]))
    else:
        matrix = rrb.Tabs(*[matrix_view(robot, frame, name=f"{TAB_NAMES[1]} ({frame})",
                                        heat_range=(heat_range or {}).get(frame)) for frame in frames],
                          name=TAB_NAMES[1])
    joint_tab = rrb.Vertical(
        *[rrb.TimeSeriesView(origin=f"{ENTITY_JOINTS}/{name}", name=f"{name} [{joint_unit(robot, order)}]")
          for order, name in enumerate(("q", "qd", "qdd"))],
        name=TAB_NAMES[2],
    )
    robot_tab = rrb.Horizontal(
        rrb.Spatial3DView(origin=ENTITY_ROBOT, name=f"{robot.name} along the trajectory",
                          contents=[f"{ENTITY_ROBOT}/**", *(f"- {path}" for path in hidden)], eye_controls=eye_controls(robot)),
        rrb.TimeSeriesView(origin=ENTITY_EFFECTIVE_INERTIA, name=f"Effective inertia [{motor_unit}]"),
        column_shares=[2, 1],
        name=TAB_NAMES[3],
    )
    tabs = [overview, matrix, joint_tab, robot_tab, *(drive_tabs(robot) if torques else [])]
    return rrb.Blueprint(rrb.Tabs(*tabs, active_tab=active_tab), collapse_panels=True)


def drive_tabs(robot: Robot) -> list:
    """The Drives and Torques tabs (:data:`TORQUE_TAB_NAMES`)."""
    import rerun.blueprint as rrb

    from inertia_study.model.units import motor_speed_units, torque_units

    n, joints = robot.n, list(robot.joint_names)
    motor, link = torque_units(robot, "motor"), torque_units(robot, "link")
    torque_views = [rrb.TimeSeriesView(origin="/drives", name=f"Motor torque, axis {i + 1} ({joints[i]}) [{motor[i]}]",
                                       contents=[ENTITY_TORQUE, ENTITY_LIMITS.format(axis=i + 1)],
                                       overrides={ENTITY_TORQUE: _visible(n, [i])})
                    for i in range(n)]
    bounds = rrb.VisualBounds2D(x_range=[-OPERATING_BOUND, OPERATING_BOUND], y_range=[-OPERATING_BOUND, OPERATING_BOUND])
    operating = [rrb.Spatial2DView(origin=ENTITY_OPERATING.format(axis=i + 1), name=f"Torque-speed, axis {i + 1} (per unit)",
                                   visual_bounds=bounds) for i in range(n)]
    speed_unit = " or ".join(sorted(set(motor_speed_units(robot))))
    drives = rrb.Vertical(
        rrb.Horizontal(rrb.Grid(*torque_views, grid_columns=2), rrb.Grid(*operating, grid_columns=2), column_shares=[3, 2]),
        rrb.Horizontal(rrb.TimeSeriesView(origin=ENTITY_MOTOR_SPEED, name=f"Motor speed [{speed_unit}]"),
                       rrb.TimeSeriesView(origin=ENTITY_MOTOR_POWER, name="Motor power tau_m w_m [W]")),
        row_shares=[3, 1], name=TORQUE_TAB_NAMES[0])
    parts = rrb.Grid(*[rrb.TimeSeriesView(origin=ENTITY_PARTS.format(axis=i + 1),
                                          name=f"Joint torque and parts, axis {i + 1} ({joints[i]}), link side [{link[i]}]")
                       for i in range(n)], grid_columns=2, name=TORQUE_TAB_NAMES[1])
    return [drives, parts]


def _visible(n: int, axes: list[int]):
    """The series-lines override showing only ``axes`` of an ``n``-series entity."""
    import rerun as rr

    return rr.SeriesLines.from_fields(visible_series=[i in axes for i in range(n)]).visualizer()


def joint_unit(robot: Robot, order: int) -> str:
    """The unit of the ``order``-th derivative of the joint coordinates (``rad or m`` when mixed)."""
    suffix = ["", "/s", "/s^2"][order]
    kinds = sorted({"rad" if kind == "revolute" else "m" for kind in robot.joint_types}, reverse=True)
    return " or ".join(kind + suffix for kind in kinds)


def matrix_view(robot: Robot, frame: str, *, name: str, heat_range: tuple[float, float] | None = None):
    """One time-series panel per row of the matrix in ``frame``; its heatmap and that of ``|k_ij|``, with colour scales."""
    import rerun.blueprint as rrb

    entity = ENTITY_MATRIX.format(frame=frame)
    units = element_units(robot, frame)
    rows = [rrb.TimeSeriesView(origin=f"{entity}/row_{i + 1}", name=f"{frame} row {i + 1}: h_{i + 1}_j [{units[i][i]}]")
            for i in range(robot.n)]
    mapping = rrb.TensorScalarMapping(colormap="viridis")
    lo, hi = heat_range if heat_range is not None and heat_range[0] <= heat_range[1] else (0.0, 0.0)
    unit = " or ".join(sorted({u for row in units for u in row}))
    heatmap = rrb.TensorView(origin=f"{entity}/heatmap", name=f"{frame} matrix at the time cursor", scalar_mapping=mapping)
    heat_scale = rrb.TensorView(origin=ENTITY_COLOUR_SCALE.format(name=frame), scalar_mapping=mapping,
                                name=f"scale: {lo:.3g} (bottom) to {hi:.3g} (top) [{unit}]")
    couplings = rrb.TensorView(origin=ENTITY_COUPLING_MATRIX, scalar_mapping=mapping,
                               name="|k_ij| at the time cursor (diagonal left at 0)")
    coupling_scale = rrb.TensorView(origin=ENTITY_COLOUR_SCALE.format(name="coupling"), scalar_mapping=mapping,
                                    name="scale: 0 (bottom) to 1 (top)")
    heatmaps = rrb.Vertical(rrb.Horizontal(heatmap, heat_scale, column_shares=[5, 1]),
                            rrb.Horizontal(couplings, coupling_scale, column_shares=[5, 1]))
    return rrb.Horizontal(rrb.Grid(*rows, grid_columns=2), heatmaps, column_shares=[3, 2], name=name)

"""The study as a rerun recording (``.rrd``) with a dashboard blueprint saved into it.

Every series is sent with ``send_columns``, one call per entity per study chunk (memory is
one chunk, whatever the trajectory length), on the duration timeline :data:`TIMELINE`
(trajectory time, [ns] since t = 0). Entities (docs/recordings.md):

* ``/joints/q``, ``/joints/qd``, ``/joints/qdd``: one series per joint.
* ``/effective_inertia``: motor-side effective inertia per axis.
* ``/matrix/<frame>/row_<i>``: row i of the matrix in each recorded frame, series
  ``h_i_1 ... h_i_n``; ``/matrix/<frame>/heatmap``: the matrix as a tensor.
* ``/coupling/k_<i>_<j>``: the normalised couplings (link-side H).
* ``/robot``: the robot in 3D (:mod:`inertia_study.io.writers.rerun_robot`).

Every sample is in the scalar series; the heatmap tensors and the 3D robot, which the viewer
only shows at the time cursor, are sent at most :data:`DISPLAY_RATE` times per second of
trajectory. Axis i has one colour everywhere (its joint series, its effective inertia,
column i of every matrix row, its links in 3D).

The rerun SDK writes the file through a pipe that this module drains into a partial file,
so a full disk is an error here (rerun's own file sink blocks forever on one) and the file
gets its final name only when complete.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from inertia_study.analysis.elements import coupling, coupling_pairs, element_names
from inertia_study.io.writers.outputs import AtomicOutput, write_error
from inertia_study.io.writers.rerun_robot import ENTITY_ROBOT, eye_controls, robot_drawing
from inertia_study.model.drives import Frame
from inertia_study.model.robot import Robot
from inertia_study.model.units import element_units
from inertia_study.trajectory.trajectory import Trajectory
from inertia_study.version import __version__

APPLICATION_ID = "inertia_study"
TIMELINE = "trajectory_time"
ENTITY_JOINTS = "/joints"
ENTITY_EFFECTIVE_INERTIA = "/effective_inertia"
ENTITY_MATRIX = "/matrix/{frame}"
ENTITY_COUPLING = "/coupling"
TAB_NAMES = ("Overview", "Matrix", "Joints", "Robot")
DISPLAY_RATE = 50.0  # [Hz] heatmap and 3D robot, at most
LARGEST_COUPLINGS = 4
# one colour per axis (Tableau 10), cycled beyond ten axes
AXIS_COLORS = np.array([
    [31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
    [140, 86, 75], [227, 119, 194], [127, 127, 127], [188, 189, 34], [23, 190, 207],
], dtype=np.uint8)
PIPE_READ = 1 << 20
FLUSH_SAMPLES = 65536  # wait for rerun to write out every this many samples: its queues have no bound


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

    def run(self) -> None:
        while True:
            data = os.read(self.read_fd, PIPE_READ)
            if not data:
                break
            if self.error is None:
                try:
                    self.stream.write(data)
                except OSError as err:
                    self.error = err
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
                 properties: dict[str, str] | None = None) -> None:
        import rerun as rr

        self.path = Path(path)
        self.robot = robot
        self.trajectory = trajectory
        self.frames = tuple(frames)
        self.colors = axis_colors(robot.n)
        self._scales = {frame: robot.drives.scale(frame) for frame in self.frames}
        self._motor = robot.drives.scale(Frame.MOTOR)
        self._pairs = coupling_pairs(robot.n)
        self._pair_names = element_names(*self._pairs, prefix="k")
        self._max_coupling = np.zeros(len(self._pair_names))
        self._last_slot = -np.inf
        self._unflushed = 0
        self._output = AtomicOutput(self.path)
        read_fd, write_fd = os.pipe()
        self._pump = _Pump(read_fd, self._output.stream)
        self._pump.start()
        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=f"inertia-study-{os.getpid()}-{id(self):x}")
        try:
            try:
                self.rec.save(f"/dev/fd/{write_fd}")
            finally:
                os.close(write_fd)  # rerun holds its own descriptor; closing it ends the pipe
            self.drawing = robot_drawing(robot, self.colors)
            self._log_static(properties or {})
        except BaseException:
            self.abort()
            raise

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
        rec.log(ENTITY_COUPLING, rr.SeriesLines(names=self._pair_names, colors=self.pair_colors()), static=True, strict=True)
        self.drawing.log_static(rec)

    # -- per chunk ------------------------------------------------------------------------

    def __call__(self, samples: slice, H: np.ndarray) -> None:
        """Send the chunk ``samples`` with its link-frame matrices ``H`` ``(k, n, n)``."""
        if self._pump.error is not None:
            raise write_error(self.path, self._pump.error)
        self._send(samples, H)
        self._unflushed += samples.stop - samples.start
        if self._unflushed >= FLUSH_SAMPLES:
            self.rec.flush()  # blocks until written to the pipe, i.e. until the disk takes it
            self._unflushed = 0

    def _send(self, samples: slice, H: np.ndarray) -> None:
        """Every sample of the scalar series; the heatmap and the robot at the display rate."""
        import rerun as rr

        rec, traj, n = self.rec, self.trajectory, self.robot.n
        index = rr.TimeColumn(TIMELINE, duration=durations(traj.t[samples]))

        def send(entity: str, values: np.ndarray) -> None:
            rec.send_columns(entity, indexes=[index], columns=[scalar_column(values)], strict=True)

        for name in ("q", "qd", "qdd"):
            send(f"{ENTITY_JOINTS}/{name}", getattr(traj, name)[samples])
        diagonal = np.arange(n)
        send(ENTITY_EFFECTIVE_INERTIA, H[:, diagonal, diagonal] * self._motor[diagonal, diagonal])
        k_values = coupling(H)
        np.maximum(self._max_coupling, np.abs(k_values).max(axis=0), out=self._max_coupling)
        send(ENTITY_COUPLING, k_values)
        matrices = {frame: H if frame == "link" else H * self._scales[frame] for frame in self.frames}
        for frame, matrix in matrices.items():
            for i in range(n):
                send(f"{ENTITY_MATRIX.format(frame=frame)}/row_{i + 1}", matrix[:, i, :])
        self._send_display(samples, matrices)

    def _send_display(self, samples: slice, matrices: dict[str, np.ndarray]) -> None:
        """The heatmaps and the robot's joints at the samples opening a new display slot."""
        import rerun as rr

        traj = self.trajectory
        t = traj.t[samples]
        keep = display_samples(t, float(traj.t[0]), self._last_slot)
        if not len(keep):
            return
        self._last_slot = float(np.floor((t[keep[-1]] - traj.t[0]) * DISPLAY_RATE))
        shown = rr.TimeColumn(TIMELINE, duration=durations(t[keep]))
        for frame, matrix in matrices.items():
            self.rec.send_columns(f"{ENTITY_MATRIX.format(frame=frame)}/heatmap", indexes=[shown],
                                  columns=[tensor_column(matrix[keep])], strict=True)
        self.drawing.send(self.rec, shown, traj.q[samples][keep])

    def pair_colors(self) -> np.ndarray:
        """Colour of coupling (i, j): the mean of the axes' colours."""
        i, j = self._pairs
        return ((self.colors[i].astype(int) + self.colors[j]) // 2).astype(np.uint8)

    # -- the end ---------------------------------------------------------------------------

    def blueprint(self, *, active_tab: int = 0):
        """The dashboard: tabs Overview, Matrix, Joints, Robot."""
        return dashboard(self.robot, self.frames, self.largest_couplings(), self._pair_names, self.pair_colors(),
                         hidden=self.drawing.hidden, active_tab=active_tab)

    def largest_couplings(self) -> list[str]:
        """Names of the couplings with the largest ``max |k_ij|`` so far, largest first."""
        order = np.argsort(-self._max_coupling, kind="stable")[:LARGEST_COUPLINGS]
        return [self._pair_names[k] for k in order]

    def finish(self) -> None:
        """Send the blueprint and close the stream (the file keeps its partial name until :meth:`commit`)."""
        try:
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
        try:
            self.rec.disconnect()
        finally:
            self._pump.join(timeout=30)
            self._output.abort()


def durations(t: np.ndarray) -> np.ndarray:
    """Times [s] as ``timedelta64[ns]`` for the duration timeline (plain numbers would mean seconds)."""
    return np.rint(t * 1e9).astype(np.int64).astype("timedelta64[ns]")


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
              *, hidden: Sequence[str] = (), active_tab: int = 0):
    """The blueprint: tabs Overview, Matrix, Joints, Robot (:data:`TAB_NAMES`), ``active_tab`` shown.

    The Overview's coupling panel shows only the ``largest`` of the ``pairs``; the 3D view
    leaves out the ``hidden`` entity paths.
    """
    import rerun as rr
    import rerun.blueprint as rrb

    motor_unit = element_units(robot, "motor")[0][0]
    overview = rrb.Vertical(
        rrb.TimeSeriesView(origin=ENTITY_EFFECTIVE_INERTIA, name=f"Effective inertia per axis, motor side [{motor_unit}]"),
        rrb.TimeSeriesView(origin=ENTITY_COUPLING, name="Largest couplings k_ij = h_ij / sqrt(h_ii h_jj) [-]",
                           overrides={ENTITY_COUPLING: rr.SeriesLines.from_fields(
                               names=list(pairs), colors=pair_colors,
                               visible_series=[name in largest for name in pairs]).visualizer()}),
        name=TAB_NAMES[0],
    )
    if len(frames) == 1:
        matrix = matrix_view(robot, frames[0], name=TAB_NAMES[1])
    else:
        matrix = rrb.Tabs(*[matrix_view(robot, frame, name=f"{TAB_NAMES[1]} ({frame})") for frame in frames],
                          name=TAB_NAMES[1])
    joints = rrb.Vertical(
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
    return rrb.Blueprint(rrb.Tabs(overview, matrix, joints, robot_tab, active_tab=active_tab), collapse_panels=True)


def joint_unit(robot: Robot, order: int) -> str:
    """The unit of the ``order``-th derivative of the joint coordinates (``rad or m`` when mixed)."""
    suffix = ["", "/s", "/s^2"][order]
    kinds = sorted({"rad" if kind == "revolute" else "m" for kind in robot.joint_types}, reverse=True)
    return " or ".join(kind + suffix for kind in kinds)


def matrix_view(robot: Robot, frame: str, *, name: str):
    """One time-series panel per row of the matrix in ``frame``, and its heatmap."""
    import rerun.blueprint as rrb

    entity = ENTITY_MATRIX.format(frame=frame)
    units = element_units(robot, frame)
    rows = [rrb.TimeSeriesView(origin=f"{entity}/row_{i + 1}", name=f"{frame} row {i + 1}: h_{i + 1}_j [{units[i][i]}]")
            for i in range(robot.n)]
    heatmap = rrb.TensorView(origin=f"{entity}/heatmap", name=f"{frame} matrix at the time cursor",
                             scalar_mapping=rrb.TensorScalarMapping(colormap="viridis"))
    return rrb.Horizontal(rrb.Grid(*rows, grid_columns=2), heatmap, column_shares=[3, 2], name=name)

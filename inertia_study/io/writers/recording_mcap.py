"""The study as an MCAP file that Foxglove and rerun both plot: ROS 2 ``cdr`` JointState messages.

The topics are those of :mod:`inertia_study.io.writers.recording_topics`; one message per topic per
trajectory sample, with ``log_time`` = ``publish_time`` = header stamp = the sample's time in
integer [ns] (``round((t + time_offset) * 1e9)``, the offset being 0 unless the trajectory
starts before t = 0, which MCAP cannot store). Chunks hold at most :data:`CHUNK_SECONDS` of
trajectory, so a killed run loses less than that; the file carries its final name only once
complete (:class:`~inertia_study.io.writers.outputs.AtomicOutput`).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from inertia_study.analysis.elements import coupling, frame_elements
from inertia_study.errors import OutputError
from inertia_study.io.codecs.jointstate_cdr import JOINT_STATE, JOINT_STATE_DEFINITION
from inertia_study.io.codecs.mcap_bulk import ZSTD_LEVEL, BulkMcapWriter
from inertia_study.io.codecs.mcap_records import METADATA_NAME, filled, first_record, sample_records
from inertia_study.io.codecs.record_fill import fill_messages
from inertia_study.io.writers.outputs import AtomicOutput, WriteBehind, write_error
from inertia_study.io.writers.recording_topics import (
    TOPIC_COUPLING,
    TOPIC_EFFECTIVE_INERTIA,
    TOPIC_INERTIA,
    TOPIC_JOINTS,
    recording_topics,
)
from inertia_study.model.drives import FRAMES, Frame
from inertia_study.model.robot import Robot
from inertia_study.stages import stage
from inertia_study.trajectory.trajectory import Trajectory
from inertia_study.version import __version__

PROFILE = "ros2"
CHUNK_SECONDS = 1.0  # trajectory time per MCAP chunk, at most
DISPLAY_CHUNK_SECONDS = 4.0  # the same in the display layout: about 1 MB of messages, a quarter of the calls
CHUNK_BYTES = 8 << 20  # uncompressed bytes per MCAP chunk, at most
NS = 1_000_000_000
# zstd level of the display layout, measured on its chunks (with the torques) here (ratio, GB/s on one thread):
# UR5 -3 1.69 at 0.6-0.9, -7 1.60 at 0.8-1.05, -10 1.34 at 1.65, -15 1.49 at 1.3-1.5, -17 1.34 at 1.9; Panda (9 joints)
# -7 1.32 at 0.84, -15 1.23 at 1.57. Negative levels are not monotonic on these records (the search's stride meets
# their period or not). -15 takes about 0.5 CPU-s less per hour of UR5 than -7 for 47 MB more (0.76 GB/h), and the
# study with both recordings 4 % less wall time (analyze's calls on the bench's hour, six alternated pairs, 5 won)
DISPLAY_ZSTD_LEVEL = -15


def flat_elements(robot: Robot) -> dict[str, tuple[np.ndarray, np.ndarray | None]]:
    """Per frame (and ``effective``): indices into a flattened H ``(k, n * n)`` and their scale.

    The scale is ``None`` where it is 1 (the link frame).
    """
    n = robot.n
    found: dict[str, tuple[np.ndarray, np.ndarray | None]] = {}
    for frame in FRAMES:
        rows, cols = frame_elements(n, frame)
        scale = robot.drives.scale(frame)[rows, cols]
        found[frame] = (rows * n + cols, None if frame == "link" else scale)
    diagonal = np.arange(n)
    found["effective"] = (diagonal * (n + 1), robot.drives.scale(Frame.MOTOR)[diagonal, diagonal])
    return found


def time_ns(t: np.ndarray, offset: float) -> np.ndarray:
    """Sample times [s] as integer nanoseconds after adding ``offset`` [s]."""
    return np.rint((t + offset) * NS).astype(np.int64)


def time_metadata(origin_ns: int, offset: float) -> dict[str, str]:
    """The metadata keys of the time base: log_time = origin + round((t + offset) * 1e9) ns."""
    utc = datetime.fromtimestamp(origin_ns // NS, UTC).isoformat() if origin_ns else "1970-01-01T00:00:00+00:00 (none given)"
    return {"time_origin_ns": str(origin_ns), "time_origin_utc": utc, "time_offset_s": repr(offset),
            "time": "log_time = publish_time (= header stamp) = time_origin_ns + round((t + time_offset_s) * 1e9) ns"}


def envelope_capacity(t: np.ndarray, chunk: int, bucket: float) -> int:
    """At least the most envelope points one study chunk of ``chunk`` samples can complete (two per bucket it touches).

    Any ``chunk`` consecutive samples lie within two consecutive blocks of ``chunk`` samples
    from the start, so the longest span of two blocks bounds their span (one pass over the
    block edges, not over every window of a long trajectory).
    """
    if len(t) <= chunk:
        span = float(t[-1] - t[0])
    else:
        starts = np.arange(0, len(t), chunk)
        span = float(np.max(t[np.minimum(starts + 2 * chunk, len(t)) - 1] - t[starts]))
    return int(min(chunk + 2, 2 * (np.ceil(span / bucket) + 3)))


def chunk_bounds(t: np.ndarray, t0: float, max_samples: int, seconds: float = CHUNK_SECONDS) -> list[tuple[int, int]]:
    """Runs of samples within one window of ``seconds`` from ``t0``, at most ``max_samples`` long."""
    window = np.floor((t - t0) / seconds).astype(np.int64)
    cuts = np.flatnonzero(np.diff(window)) + 1
    bounds = []
    for start, stop in zip(np.r_[0, cuts], np.r_[cuts, len(t)], strict=True):
        for a in range(int(start), int(stop), max_samples):
            bounds.append((a, min(int(stop), a + max_samples)))
    return bounds


class _RecordingFile:
    """An MCAP recording under its partial name: opened, started, finished, committed or aborted.

    Both recording layouts write their file this way; they differ in their topics and messages.
    """

    path: Path
    topics: Sequence

    def _open(self, path: Path, *, level: int, schema: tuple[str, str], metadata: dict[str, str],
              attachments: Sequence[tuple[str, str, bytes]]) -> list[int]:
        """Create the partial file and start it: ``schema`` (name, ros2msg text), one channel per topic."""
        self.path = Path(path)
        self._output = AtomicOutput(self.path)
        try:
            self._writer = BulkMcapWriter(WriteBehind(self._output.stream), level=level)
        except BaseException:
            self._output.abort()
            raise
        try:
            return self._start(schema, metadata, attachments)
        except OSError as err:
            self.abort()
            raise write_error(self.path, err) from err
        except BaseException:
            self.abort()
            raise

    def _start(self, schema: tuple[str, str], metadata: dict[str, str],
               attachments: Sequence[tuple[str, str, bytes]]) -> list[int]:
        writer = self._writer
        writer.start(profile=PROFILE, library=f"inertia-study {__version__}")
        schema_id = writer.register_schema(schema[0], "ros2msg", schema[1].encode())
        channels = [writer.register_channel(topic.topic, "cdr", schema_id, topic.channel_metadata()) for topic in self.topics]
        writer.add_metadata(METADATA_NAME, {str(k): str(v) for k, v in metadata.items()})
        for name, media_type, data in attachments:
            writer.add_attachment(name, media_type, data)
        return channels

    def _write_last(self) -> None:
        """What is still buffered when the trajectory ends (nothing by default)."""

    def finish(self) -> None:
        """Write what is left, the summary and the footer (the file keeps its partial name until :meth:`commit`)."""
        try:
            self._write_last()
            self._writer.finish()
        except OSError as err:
            raise write_error(self.path, err) from err
        self._output.flush()

    def commit(self) -> None:
        """Give the finished file its final name."""
        self._output.commit()

    def abort(self) -> None:
        """Stop and remove the partial file."""
        self._writer.close()
        self._output.abort()


class McapRecording(_RecordingFile):
    """A study sink writing the MCAP file chunk by chunk (call it with ``(samples, H)``).

    Args:
        path: the final file name; written as a partial file until :meth:`commit`.
        robot: the robot (joint names, types, gear ratios).
        trajectory: the trajectory the sinks are called along.
        metadata: the run's metadata record (values ``str``).
        attachments: ``(name, media_type, bytes)`` to attach.
        chunk_size: the largest chunk the study passes.
        level: zstd level.
        series: the torques of each chunk (a :class:`~inertia_study.io.writers.recording_series.RecordedSeries`
            given them), recorded at every sample too; ``None``: no torques.

    """

    def __init__(self, path: Path, robot: Robot, trajectory: Trajectory, *, metadata: dict[str, str],
                 attachments: Sequence[tuple[str, str, bytes]] = (), chunk_size: int = 16384,
                 level: int = ZSTD_LEVEL, time_origin_ns: int = 0, series=None) -> None:
        self.robot = robot
        self.trajectory = trajectory
        self.series = series if series is not None and series.torques else None
        self.topics = recording_topics(robot, torques=self.series is not None)
        self.time_origin_ns = int(time_origin_ns)
        self.time_offset = max(0.0, -(float(trajectory.t[0]) + self.time_origin_ns / NS))
        self._flat = flat_elements(robot)
        self._last_ns = -1
        layout = {"recording_layout": "lossless", "full_rate_topics": json.dumps([topic.topic for topic in self.topics]),
                  "decimated_topics": "[]"}
        self._channels = self._open(path, level=level, schema=(JOINT_STATE, JOINT_STATE_DEFINITION),
                                    metadata={**metadata, **time_metadata(self.time_origin_ns, self.time_offset), **layout},
                                    attachments=attachments)
        self._records = sample_records([topic.unnamed for topic in self.topics], self._channels)
        self._named = sample_records([topic.named for topic in self.topics], self._channels)
        capacity = min(chunk_size, trajectory.samples)
        self._buffers = [filled(self._records, capacity) for _ in range(2)]  # filled in turns
        self._futures: list[list] = [[], []]
        self._turn = 0
        self._max_samples = max(1, CHUNK_BYTES // self._records.size)

    def values(self, samples: slice, H: np.ndarray) -> list[dict[str, np.ndarray]]:
        """The values of every topic for a chunk, in topic order: ``{field: (k, m)}``."""
        traj = self.trajectory
        flat = H.reshape(len(H), -1)
        out = [{"position": traj.q[samples], "velocity": traj.qd[samples]}, {"position": traj.qdd[samples]}]
        for frame in FRAMES:
            index, scale = self._flat[frame]
            out.append({"position": flat[:, index] if scale is None else flat[:, index] * scale})
        index, scale = self._flat["effective"]
        out.append({"position": flat[:, index] * scale})
        out.append({"position": coupling(H)})
        if self.series is not None:
            from inertia_study.io.writers.recording_series import TORQUE_SERIES

            out += [{"position": self.series.torque_values(samples, name)} for name in TORQUE_SERIES]
        return out

    def __call__(self, samples: slice, H: np.ndarray) -> None:
        """Encode and queue the chunk ``samples`` with its link-frame matrices ``H`` ``(k, n, n)``."""
        try:
            with stage("MCAP encode"):
                self._write(samples, H)
        except OSError as err:
            raise write_error(self.path, err) from err

    def _times(self, samples: slice) -> np.ndarray:
        ns = time_ns(self.trajectory.t[samples], self.time_offset) + self.time_origin_ns
        if ns[0] <= self._last_ns or np.any(np.diff(ns) <= 0):
            raise OutputError(f"{self.path}: sample times closer than 1 ns cannot be recorded")
        self._last_ns = int(ns[-1])
        return ns

    def _write(self, samples: slice, H: np.ndarray) -> None:
        for future in self._futures[self._turn]:
            future.result()  # the buffer's earlier chunks are written: it can be refilled
        self._futures[self._turn] = []
        buffer = self._buffers[self._turn]
        ns = self._times(samples)
        columns = {"log_time": ns, "publish_time": ns, "sequence": np.arange(samples.start, samples.stop) & 0xFFFFFFFF}
        columns["sec"], columns["nanosec"] = np.divmod(ns, NS)
        values = self.values(samples, H)
        t = self.trajectory.t[samples]
        for a, b in chunk_bounds(t, float(self.trajectory.t[0]), self._max_samples):
            rows = buffer[a:b]  # filled one MCAP chunk at a time, while it is in the cache
            for number, fields in enumerate(values):
                for name, column in columns.items():
                    rows[f"{number}.{name}"] = column[a:b]
                for name, value in fields.items():
                    rows[f"{number}.{name}"] = value[a:b]
            self._futures[self._turn].append(self._queue_chunk(rows, ns[a:b]))
        self._turn = 1 - self._turn

    def _queue_chunk(self, rows: np.ndarray, ns: np.ndarray):
        """Queue one MCAP chunk: the first sample with names, the others without."""
        first = first_record(self._named, rows[:1])
        size, named_size = self._records.size, self._named.size
        step = named_size + np.arange(-1, len(rows) - 1, dtype=np.int64) * size
        offsets = {}
        for channel, start, named_start in zip(self._channels, self._records.starts, self._named.starts, strict=True):
            where = step + start
            where[0] = named_start
            offsets[channel] = where
        parts = [first.view(np.uint8), rows[1:].view(np.uint8)]
        return self._writer.add_chunk(parts, ns, offsets)


class DisplayMcapRecording(_RecordingFile):
    """A study sink writing the ``display`` layout (call it with ``(samples, H)``).

    ``/inertia/link`` at every sample (float64: lossless for every frame, each being
    ``H * frame_scale``), every other topic as the min/max envelope points of
    :class:`~inertia_study.io.writers.recording_series.RecordedSeries`; every topic a
    ``std_msgs/msg/Float64MultiArray``. In each MCAP chunk (at most :data:`DISPLAY_CHUNK_SECONDS` of
    trajectory) the full-rate messages come first, then the envelope points completed
    with them; every channel's messages are in time order and indexed.

    Args:
        path: the final file name; written as a partial file until :meth:`commit`.
        robot: the robot.
        trajectory: the trajectory the sinks are called along.
        series: the envelopes shared with the rerun writer.
        metadata: the run's metadata record (values ``str``).
        attachments: ``(name, media_type, bytes)`` to attach.
        chunk_size: the largest chunk the study passes.
        level: zstd level.
        time_origin_ns: the time of ``t = 0`` [ns since the epoch]; log times are
            ``time_origin_ns + round(t * 1e9)``.

    """

    def __init__(self, path: Path, robot: Robot, trajectory: Trajectory, *, series, metadata: dict[str, str],
                 attachments: Sequence[tuple[str, str, bytes]] = (), chunk_size: int = 16384,
                 level: int = DISPLAY_ZSTD_LEVEL, time_origin_ns: int = 0) -> None:
        from inertia_study.io.writers.recording_topics import display_topics

        self.robot = robot
        self.trajectory = trajectory
        self.series = series
        self.topics = display_topics(robot, torques=series.torques)
        self.full = [topic for topic in self.topics if topic.full_rate]
        self.shown = [topic for topic in self.topics if not topic.full_rate]
        self.time_origin_ns = int(time_origin_ns)
        self.time_offset = max(0.0, -(float(trajectory.t[0]) + self.time_origin_ns / NS))
        self._last_ns = -1
        self._points_written = 0
        from inertia_study.io.codecs.multiarray_cdr import FLOAT64_MULTIARRAY, FLOAT64_MULTIARRAY_DEFINITION

        layout = {**time_metadata(self.time_origin_ns, self.time_offset), **self.layout_metadata()}
        channels = self._open(path, level=level, schema=(FLOAT64_MULTIARRAY, FLOAT64_MULTIARRAY_DEFINITION),
                              metadata={**metadata, **layout}, attachments=attachments)
        self._full_channels, self._shown_channels = channels[: len(self.full)], channels[len(self.full):]
        self._full_records = sample_records([topic.layout for topic in self.full], self._full_channels)
        self._shown_records = sample_records([topic.layout for topic in self.shown], self._shown_channels)
        capacity = min(chunk_size, trajectory.samples)
        shown = envelope_capacity(trajectory.t, capacity, series.bucket)
        self._buffers = [(filled(self._full_records, capacity), filled(self._shown_records, shown)) for _ in range(2)]
        self._futures: list[list] = [[], []]
        self._turn = 0
        self._max_samples = max(1, CHUNK_BYTES // self._full_records.size)
        self._link = flat_elements(robot)["link"][0]
        self._frames = {frame: frame_elements(robot.n, frame) for frame in FRAMES}
        self._arange = np.arange(0, dtype=np.int64)

    def layout_metadata(self) -> dict[str, str]:
        """What is stored at which rate, and how to get every frame back at full rate."""
        return {
            "recording_layout": "display",
            "full_rate_topics": json.dumps([topic.topic for topic in self.full]),
            "decimated_topics": json.dumps([topic.topic for topic in self.shown]),
            "display_bucket_s": repr(self.series.bucket),
            "dropped": ("every sample of the decimated topics: each keeps, per bucket of display_bucket_s, its "
                        "minimum and maximum (at the times of the bucket's first and last sample, in the order "
                        "they occur); every frame at full rate is /inertia/link times frame_scale; "
                        "record with --lossless for every topic at every sample"),
            "frame_scale": json.dumps({frame: self.robot.drives.scale(frame).tolist() for frame in FRAMES}),
        }

    def shown_values(self, points) -> list[np.ndarray]:
        """The envelope values of every decimated topic, in topic order ``(p, m)``."""
        series = self.series
        by_topic = {TOPIC_INERTIA.format(frame=frame): series.frame(points, frame, *self._frames[frame])
                    for frame in FRAMES}
        for name in ("q", "qd", "qdd"):
            by_topic[TOPIC_JOINTS.format(name=name)] = getattr(points, name)
        by_topic[TOPIC_EFFECTIVE_INERTIA] = series.effective(points)
        by_topic[TOPIC_COUPLING] = points.coupling
        if series.torques:
            from inertia_study.io.writers.recording_series import TORQUE_SERIES
            from inertia_study.io.writers.recording_topics import torque_series

            for name, (_, topic, _, _) in zip(TORQUE_SERIES, torque_series(self.robot), strict=True):
                by_topic[topic] = series.torque(points, name)
        return [by_topic[topic.topic] for topic in self.shown]

    def __call__(self, samples: slice, H: np.ndarray) -> None:
        """Encode and queue the chunk ``samples`` with its link-frame matrices ``H`` ``(k, n, n)``."""
        try:
            points = self.series.points(samples, H)
            with stage("MCAP encode"):
                self._write(samples, H, points)
        except OSError as err:
            raise write_error(self.path, err) from err

    def _times(self, t: np.ndarray) -> np.ndarray:
        return time_ns(t, self.time_offset) + self.time_origin_ns

    def _write(self, samples: slice, H: np.ndarray | None, points) -> None:
        for future in self._futures[self._turn]:
            future.result()  # the buffers' earlier chunks are written: they can be refilled
        self._futures[self._turn] = []
        full, shown = self._buffers[self._turn]
        point_ns = self._times(points.t)
        if len(points):
            for number, values in enumerate(self.shown_values(points)):
                fill_messages(shown[: len(points)], prefix=f"{number}.", ns=point_ns, first_sequence=self._points_written,
                              values=values)
            self._points_written += len(points)
        if H is None:  # the last bucket alone
            if len(points):
                self._futures[self._turn].append(self._queue_chunk(full[:0], np.zeros(0, np.int64), shown[: len(points)], point_ns))
            self._turn = 1 - self._turn
            return
        ns = self._times(self.trajectory.t[samples])
        if ns[0] <= self._last_ns or np.any(np.diff(ns) <= 0):
            raise OutputError(f"{self.path}: sample times closer than 1 ns cannot be recorded")
        self._last_ns = int(ns[-1])
        flat = H.reshape(len(H), -1)
        t = self.trajectory.t[samples]
        bounds = chunk_bounds(t, float(self.trajectory.t[0]), self._max_samples, DISPLAY_CHUNK_SECONDS)
        ends = np.searchsorted(point_ns, [ns[b - 1] for _, b in bounds], side="right")
        ends[-1] = len(points)  # points of buckets begun before this chunk go with its first window
        done = 0
        for (a, b), end in zip(bounds, ends, strict=True):
            rows = full[a:b]
            fill_messages(rows, prefix="0.", ns=ns[a:b], first_sequence=samples.start + a, values=flat[a:b],
                          columns=self._link)
            self._futures[self._turn].append(self._queue_chunk(rows, ns[a:b], shown[done:end], point_ns[done:end]))
            done = max(done, int(end))
        self._turn = 1 - self._turn

    def _queue_chunk(self, rows: np.ndarray, ns: np.ndarray, shown: np.ndarray, shown_ns: np.ndarray):
        """Queue one MCAP chunk: the full-rate records, then the envelope points."""
        offsets, times = {}, {}
        size = self._full_records.size
        steps = self._steps(max(len(rows), len(shown)))
        for channel, start in zip(self._full_channels, self._full_records.starts, strict=True):
            if len(rows):
                offsets[channel] = steps[: len(rows)] * size + start
                times[channel] = ns
        base = len(rows) * size
        for channel, start in zip(self._shown_channels, self._shown_records.starts, strict=True):
            if len(shown):
                offsets[channel] = steps[: len(shown)] * self._shown_records.size + (base + start)
                times[channel] = shown_ns
        parts = [part.view(np.uint8) for part in (rows, shown) if len(part)]
        return self._writer.add_chunk(parts, times, offsets)

    def _steps(self, count: int) -> np.ndarray:
        """``0, 1, ..., count - 1`` (int64), kept between chunks."""
        if len(self._arange) < count:
            self._arange = np.arange(count, dtype=np.int64)
        return self._arange[:count]

    def _write_last(self) -> None:
        """The last bucket of the envelopes."""
        self._write(slice(self.trajectory.samples, self.trajectory.samples), None, self.series.finish())

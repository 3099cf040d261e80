"""rosbag2 MCAP files of ``sensor_msgs/msg/JointState`` (ROS 2 cdr): reading and writing.

Reading is built for hour-long, kilohertz logs. mcap's low-level
:class:`~mcap.stream_reader.StreamReader` yields the top-level records (message indexes are
skipped unparsed); each chunk is decompressed once and its records are walked with numpy
(consecutive message records of one size are found in one vectorised step); the payloads of
the JointState topic are then decoded by fixed-offset gathers
(:mod:`inertia_study.io.codecs.jointstate_cdr`), so memory grows with the decoded arrays, not with
Python objects per message. A truncated file (a recorder killed before closing it) yields
every complete chunk, and the notes say how much was lost.

Writing (:func:`write_jointstate_mcap`) produces what rosbag2 records: profile ``ros2``,
schema ``sensor_msgs/msg/JointState`` in ``ros2msg`` with its dependencies, channel
encoding ``cdr``, header stamps and log times equal.
"""

from __future__ import annotations

import io
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from inertia_study.errors import OutputError, TrajectoryError
from inertia_study.io.codecs.jointstate_cdr import (
    JOINT_STATE,
    JOINT_STATE_DEFINITION,
    Layout,
    decode,
    encode,
    gather,
    matches,
    parse_layout,
)
from inertia_study.trajectory.recorded import JointStateSeries, Recording
from inertia_study.trajectory.trajectory import Trajectory

DEFAULT_TOPIC = "/joint_states"
DEFAULT_START_NS = 1_767_225_600 * 1_000_000_000  # 2026-01-01T00:00:00Z: stamp of t = 0 when writing
MESSAGE_OPCODE = 0x05
MESSAGE_HEADER = 31  # opcode 1, length 8, channel 2, sequence 4, log time 8, publish time 8
_BATCH = 65536  # unchunked files: messages decoded per batch
_FIELDS = ("header_ns", "log_ns", "position", "velocity")


def _reader_class():
    """A StreamReader that leaves message-index records unparsed.

    mcap 1.6 parses each index entry in Python, which would cost seconds per hour of 1 kHz
    data; the chunks are walked directly instead.
    """
    from mcap.opcode import Opcode
    from mcap.stream_reader import StreamReader

    class RecordReader(StreamReader):
        def _read_record(self, opcode, length):
            if opcode == Opcode.MESSAGE_INDEX:
                self._stream.read(length)
                return None
            return super()._read_record(opcode, length)

        @property
        def position(self) -> int:
            """Bytes consumed so far."""
            return self._stream.count

    return RecordReader


@dataclass
class _Topic:
    """What is known of one topic while reading."""

    name: str
    schema: str
    encoding: str
    layouts: list[Layout] = field(default_factory=list)
    parts: dict[int, dict[str, list]] = field(default_factory=dict)  # layout -> field -> arrays per chunk
    count: int = 0


class _Scanner:
    """Collects schemas, channels and decoded JointState messages from the records."""

    def __init__(self, path: Path, topic: str | None) -> None:
        self.path, self.wanted = path, topic
        self.schemas: dict[int, tuple[str, str]] = {}
        self.channels: dict[int, _Topic] = {}
        self.topics: dict[str, _Topic] = {}
        self.chunks = 0

    def schema(self, record) -> None:
        self.schemas[record.id] = (record.name, record.encoding)

    def channel(self, record) -> None:
        name, encoding = self.schemas.get(record.schema_id, ("", ""))
        topic = self.topics.setdefault(record.topic, _Topic(record.topic, name, record.message_encoding))
        self.channels[record.id] = topic

    def decodes(self, topic: _Topic) -> bool:
        """Whether messages of ``topic`` are to be decoded."""
        if self.wanted is not None:
            return topic.name == self.wanted and topic.schema == JOINT_STATE and topic.encoding == "cdr"
        return topic.schema == JOINT_STATE and topic.encoding == "cdr"

    def messages(self, buffer: np.ndarray, starts: np.ndarray, lengths: np.ndarray) -> None:
        """Decode the message records at ``starts`` (record lengths ``lengths``) of ``buffer``."""
        if not starts.size:
            return
        channel = gather(buffer, starts, 9, 1, "<u2")[:, 0]
        for cid in np.unique(channel):
            topic = self.channels.get(int(cid))
            if topic is None or not self.decodes(topic):
                continue
            pick = channel == cid
            self._decode(topic, buffer, starts[pick], lengths[pick])

    def _decode(self, topic: _Topic, buffer: np.ndarray, starts: np.ndarray, lengths: np.ndarray) -> None:
        log = gather(buffer, starts, 15, 1, "<u8")[:, 0].astype(np.int64)
        offsets, sizes = starts + MESSAGE_HEADER, lengths - (MESSAGE_HEADER - 9)
        todo = np.ones(len(starts), dtype=bool)
        while todo.any():
            first = int(np.flatnonzero(todo)[0])
            layout = self._layout(topic, buffer, offsets[first], int(sizes[first]), log[first])
            same = todo & (sizes == layout.length)
            same[same] = matches(buffer, offsets[same], layout)
            same[first] = True  # its own layout, by construction
            header, position, velocity = decode(buffer, offsets[same], layout)
            parts = topic.parts.setdefault(topic.layouts.index(layout), {k: [] for k in _FIELDS})
            for key, values in zip(_FIELDS, (header, log[same], position, velocity)):
                parts[key].append(values)
            topic.count += int(same.sum())
            todo &= ~same

    def _layout(self, topic: _Topic, buffer: np.ndarray, offset: int, size: int, log_ns: int) -> Layout:
        payload = buffer[offset:offset + size].tobytes()
        for layout in topic.layouts:
            if layout.length == size and matches(np.frombuffer(payload, np.uint8), np.zeros(1, np.int64), layout)[0]:
                return layout
        context = f"{self.path}: message on {topic.name} at log time {log_ns} ns: "
        layout = parse_layout(payload, context)
        topic.layouts.append(layout)
        return layout


def walk_records(buffer: np.ndarray, scanner: _Scanner) -> None:
    """Walk the records of a decompressed chunk.

    Message records go to the scanner in vectorised batches (runs of equal-size records are
    found with one gather); schema and channel records are parsed by mcap.
    """
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Schema

    size, position = len(buffer), 0
    starts, lengths = [], []
    while position + 9 <= size:
        opcode = int(buffer[position])
        length = int(buffer[position + 1:position + 9].view("<u8")[0])
        record = 9 + length
        if opcode == MESSAGE_OPCODE:
            run = _run_length(buffer, position, length, size)
            starts.append(position + record * np.arange(run))
            lengths.append(np.full(run, length))
            position += run * record
            continue
        if opcode in (0x03, 0x04):  # schema, channel
            stream = ReadDataStream(io.BytesIO(buffer[position + 9:position + record].tobytes()))
            (scanner.schema if opcode == 0x03 else scanner.channel)(
                (Schema if opcode == 0x03 else Channel).read(stream)
            )
        position += record
    if starts:
        scanner.messages(buffer, np.concatenate(starts), np.concatenate(lengths))


def _run_length(buffer: np.ndarray, position: int, length: int, size: int) -> int:
    """How many message records of ``length`` follow each other from ``position``."""
    record = 9 + length
    run, batch = 1, 16
    while True:
        candidates = position + record * np.arange(run, min(run + batch, (size - position) // record))
        if not candidates.size:
            return run
        same = (buffer[candidates] == MESSAGE_OPCODE) & (gather(buffer, candidates, 1, 1, "<u8")[:, 0] == length)
        if not same.all():
            return run + int(np.argmin(same))
        run += len(candidates)
        batch *= 4


class IncompleteChunk(Exception):
    """A chunk whose data does not decompress to its declared size (a cut-short file)."""


def decompress(chunk) -> np.ndarray:
    """The records of a chunk as a byte array.

    Raises:
        IncompleteChunk: the data is cut short or corrupt.

    """
    try:
        if chunk.compression == "zstd":
            import zstandard

            data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == "lz4":
            import lz4.frame

            data = lz4.frame.decompress(chunk.data)
        elif chunk.compression == "":
            data = chunk.data
        else:
            raise TrajectoryError(f"unsupported chunk compression {chunk.compression!r}")
    except TrajectoryError:
        raise
    except Exception as err:  # zstandard.ZstdError, lz4's RuntimeError
        raise IncompleteChunk(str(err)) from err
    if len(data) != chunk.uncompressed_size:
        raise IncompleteChunk(f"{len(data)} bytes instead of {chunk.uncompressed_size}")
    return np.frombuffer(data, np.uint8)


MAGIC = b"\x89MCAP0\r\n"


def check_magic(path: Path) -> int:
    """The file size; an error unless the file starts with the MCAP magic bytes."""
    try:
        with path.open("rb") as handle:
            head = handle.read(len(MAGIC))
        size = path.stat().st_size
    except OSError as err:
        raise TrajectoryError(f"{path}: cannot read: {err.strerror or err}") from err
    if head != MAGIC:
        raise TrajectoryError(f"{path}: not an MCAP file (it does not start with the MCAP magic bytes)")
    return size


def scan(path: Path, topic: str | None) -> tuple[_Scanner, str | None]:
    """Read every complete record of ``path``; the scanner, and a note if the file is cut short."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Schema

    size = check_magic(path)
    scanner = _Scanner(path, topic)
    pending: list = []
    good, data_end, footer = len(MAGIC), False, False
    with path.open("rb", buffering=1 << 20) as handle:
        reader = _reader_class()(handle, emit_chunks=True, record_size_limit=size)
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    walk_records(decompress(record), scanner)
                    scanner.chunks += 1
                elif isinstance(record, Message):
                    pending.append(record)
                    if len(pending) >= _BATCH:
                        _flush(pending, scanner)
                elif isinstance(record, Schema):
                    scanner.schema(record)
                elif isinstance(record, Channel):
                    scanner.channel(record)
                data_end = data_end or isinstance(record, DataEnd)
                footer = footer or isinstance(record, Footer)
                good = reader.position
        except TrajectoryError:
            raise
        except (McapError, IncompleteChunk, struct.error, UnicodeDecodeError, ValueError):
            pass  # cut short (or corrupt) from ``good`` on: keep what was complete
        _flush(pending, scanner)
    if footer:
        return scanner, None
    if data_end:
        return scanner, f"{path}: the summary section is cut short (every message was read)"
    lost = size - good
    return scanner, (f"{path}: file cut short (or corrupt) after byte {good}: read {scanner.chunks} complete "
                     f"chunk(s); the last {lost} bytes ({100.0 * lost / size:.3g}% of the file) were lost")


def _flush(pending: list, scanner: _Scanner) -> None:
    """Decode top-level (unchunked) message records collected in ``pending``."""
    if not pending:
        return
    header = struct.Struct("<BQHIQQ")
    blob = b"".join(header.pack(MESSAGE_OPCODE, 22 + len(m.data), m.channel_id, m.sequence, m.log_time,
                                m.publish_time) + m.data for m in pending)
    lengths = np.array([22 + len(m.data) for m in pending])
    starts = np.concatenate([[0], np.cumsum(lengths + 9)[:-1]])
    scanner.messages(np.frombuffer(blob, np.uint8), starts, lengths)
    pending.clear()


def read_recording(path: Path, topic: str | None = None) -> Recording:
    """The JointState messages of one topic of a rosbag2 MCAP file.

    Args:
        path: the ``.mcap`` file.
        topic: the topic; default the only JointState topic of the file.

    Raises:
        TrajectoryError: not MCAP, no (or several) JointState topics, a topic of another
            type, or payloads that are not valid JointState messages.

    """
    scanner, cut = scan(path, topic)
    try:
        chosen = choose_topic(scanner, topic, path)
    except TrajectoryError as err:
        if cut:  # say why the file may look empty
            raise TrajectoryError(f"{err}; {cut.removeprefix(f'{path}: ')}") from None
        raise
    series = []
    for index, layout in enumerate(chosen.layouts):
        parts = chosen.parts[index]  # one field at a time
        series.append(JointStateSeries(names=layout.names, header_ns=_take(parts["header_ns"]),
                                       log_ns=_take(parts["log_ns"]), position=_take(parts["position"]),
                                       velocity=_take_optional(parts["velocity"])))
    return Recording(topic=chosen.name, series=tuple(series), source=str(path), notes=(cut,) if cut else ())


def _take(pieces: list) -> np.ndarray:
    """Concatenate per-chunk arrays and empty the list (peak memory: one field twice)."""
    whole = np.concatenate(pieces)
    pieces.clear()
    return whole


def _take_optional(pieces: list) -> np.ndarray | None:
    """:func:`_take`, or None for a field absent in this layout (velocity)."""
    if pieces[0] is None:
        pieces.clear()
        return None
    return _take(pieces)


def choose_topic(scanner: _Scanner, topic: str | None, path: Path) -> _Topic:
    """The topic to read, or an error that lists what the file has."""
    listing = ", ".join(f"{t.name} ({t.schema or 'no schema'})" for t in scanner.topics.values()) or "none"
    joint_topics = [t for t in scanner.topics.values() if t.schema == JOINT_STATE]
    if topic is not None:
        if topic not in scanner.topics:
            raise TrajectoryError(f"{path}: no topic {topic!r} (topics: {listing})")
        chosen = scanner.topics[topic]
        if chosen.schema != JOINT_STATE:
            raise TrajectoryError(f"{path}: topic {topic!r} is {chosen.schema or 'schemaless'}, not {JOINT_STATE}")
    elif not joint_topics:
        raise TrajectoryError(f"{path}: no {JOINT_STATE} topic (topics: {listing})")
    elif len(joint_topics) > 1:
        names = ", ".join(t.name for t in joint_topics)
        raise TrajectoryError(f"{path}: several {JOINT_STATE} topics ({names}): choose one with {{topic}}",
                              parameters=("topic",))
    else:
        chosen = joint_topics[0]
    if chosen.encoding != "cdr":
        raise TrajectoryError(f"{path}: topic {chosen.name!r} is encoded as {chosen.encoding!r}; only ROS 2 cdr is read")
    if not chosen.count:
        raise TrajectoryError(f"{path}: no messages on {chosen.name}")
    return chosen


METADATA_NAME = "inertia_study"  # the metadata record this tool writes (also in recordings)


def recorded_robot(path: Path) -> str | None:
    """The robot named in the file's ``inertia_study`` metadata record, if it has one."""
    from mcap.reader import make_reader

    try:
        with path.open("rb") as handle:
            for record in make_reader(handle).iter_metadata():
                if record.name == METADATA_NAME and record.metadata.get("robot"):
                    return record.metadata["robot"]
    except Exception:  # a damaged file: the reader proper reports it with context
        return None
    return None


def write_jointstate_mcap(
    path: Path,
    trajectory: Trajectory,
    *,
    topic: str = DEFAULT_TOPIC,
    start_ns: int = DEFAULT_START_NS,
    frame_id: str = "",
    robot: str | None = None,
) -> None:
    """Write ``trajectory`` as JointState messages.

    With ``robot``, a metadata record ``inertia_study`` names it, so that reading the file
    back needs no ``--robot`` (:func:`recorded_robot`).

    Positions and velocities (JointState has no acceleration); header stamp = log time =
    ``start_ns + t`` [ns].

    Written to a temporary file beside ``path`` and renamed, so a failure never leaves a
    half-written file under the final name.
    """
    from mcap.writer import CompressionType, Writer

    stamps = start_ns + np.round(np.asarray(trajectory.t) * 1e9).astype(np.int64)
    payloads = encode(stamps, trajectory.joint_names, trajectory.q, trajectory.qd, frame_id=frame_id)
    temporary = path.with_name(f".{path.name}.tmp")
    try:
        with temporary.open("wb") as handle:
            writer = Writer(handle, compression=CompressionType.ZSTD)
            writer.start(profile="ros2", library="inertia-study")
            schema = writer.register_schema(JOINT_STATE, "ros2msg", JOINT_STATE_DEFINITION.encode())
            channel = writer.register_channel(topic, "cdr", schema)
            if robot is not None:
                writer.add_metadata(METADATA_NAME, {"robot": robot, "trajectory": trajectory.source})
            for k, stamp in enumerate(stamps.tolist()):
                writer.add_message(channel, stamp, payloads[k].tobytes(), stamp, sequence=k)
            writer.finish()
        os.replace(temporary, path)
    except OSError as err:
        temporary.unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write: {err.strerror or err}") from err

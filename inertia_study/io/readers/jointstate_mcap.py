"""Reading rosbag2 MCAP files of ``sensor_msgs/msg/JointState`` (ROS 2 cdr).

Built for hour-long, kilohertz logs. The records are walked linearly by
:func:`inertia_study.io.codecs.mcap_records.read_linear` (each chunk decompressed and
CRC-checked once on a worker thread; its records found where its message indexes say, checked
to tile the chunk, or by a walk); the payloads of the JointState topic are then decoded by fixed-offset
gathers (:mod:`inertia_study.io.codecs.jointstate_cdr`), so memory grows with the decoded
arrays, not with Python objects per message. A truncated file (a recorder killed before
closing it) yields every complete chunk, and the notes say how much was lost.

Writing them is :mod:`inertia_study.io.writers.jointstate_mcap`.
"""

from __future__ import annotations

import math
import mmap
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from inertia_study.errors import TrajectoryError
from inertia_study.io.codecs.jointstate_cdr import (
    JOINT_STATE,
    Layout,
    decode,
    gather,
    matches,
    parse_layout,
    spacing,
)
from inertia_study.io.codecs.mcap_records import (
    COMPILED_WALK_BYTES,
    MAGIC,
    MESSAGE_HEADER,
    METADATA_NAME,
    RECORD_HEADER,
    message_field,
    message_header_dtype,
    read_linear,
    summary_message_counts,
)
from inertia_study.pages import POPULATE_BYTES, mapped, mapping, populate
from inertia_study.trajectory.recorded import JointStateSeries, Recording

_FIELDS = ("header_ns", "log_ns", "position", "velocity")
_DTYPES = {"header_ns": np.int64, "log_ns": np.int64, "position": np.float64, "velocity": np.float64}
CHANNEL_AT, LOG_TIME_AT = (message_header_dtype(0)[name][1] for name in ("channel_id", "log_time"))


@dataclass
class _Topic:
    """What is known of one topic while reading."""

    name: str
    schema: str
    encoding: str
    layouts: list[Layout] = field(default_factory=list)
    parts: dict[int, dict[str, _Column]] = field(default_factory=dict)  # layout -> field -> its values
    count: int = 0
    pending: dict[int, _Rows] = field(default_factory=dict)  # record length -> its records not decoded yet (this batch)
    pending_count: int = 0
    stores: dict[int, _Rows] = field(default_factory=dict)  # record length -> rows kept from batch to batch
    last: int = 0  # the layout the compiled pass last decoded
    seen: dict[int, None] = field(default_factory=dict)  # record lengths in the order they were first pending (this batch)
    provisional: tuple[Layout, dict[str, _Column]] | None = None  # the first layout, while its first batch is decoded
    expected: int = 0  # messages the file's summary announces: the first layout's first blocks hold as many

    def order(self) -> list[int]:
        """The layouts to try for a chunk's records: the last one decoded first."""
        return [self.last] + [k for k in range(len(self.layouts)) if k != self.last] if self.layouts else []


class _Rows:
    """Records of one size copied out of their chunks, in rows that are kept and refilled from batch to batch.

    A fresh array per batch would cost a page fault every 4 kB, more than the copy itself.
    """

    def __init__(self, size: int) -> None:
        self.size, self.count = size, 0
        self.rows = np.empty((0, size), np.uint8)

    def append(self, records: np.ndarray) -> None:
        """Add ``(m, size)`` records."""
        end = self.count + len(records)
        if end > len(self.rows):
            grown = np.empty((max(end, 2 * len(self.rows)), self.size), np.uint8)
            grown[:self.count] = self.rows[:self.count]
            self.rows = grown
        self.rows[self.count:end] = records
        self.count = end

    def take(self) -> tuple[np.ndarray, np.ndarray]:
        """``(bytes, record starts in them)`` of the records held, which are then forgotten (the rows stay)."""
        count, self.count = self.count, 0
        return self.rows[:count].reshape(-1), self.size * np.arange(count, dtype=np.int64)


class _Scanner:
    """Collects schemas, channels and decoded JointState messages from the records."""

    def __init__(self, path: Path, topic: str | None, *, compiled: bool = False,
                 expected: dict[str, int] | None = None) -> None:
        self.path, self.wanted, self.compiled = path, topic, compiled
        self.expected = expected or {}  # messages per topic the file's summary announces (for sizing, not trusted)
        self.schemas: dict[int, tuple[str, str]] = {}
        self.channels: dict[int, _Topic] = {}
        self.topics: dict[str, _Topic] = {}

    def schema(self, record) -> None:
        self.schemas[record.id] = (record.name, record.encoding)

    def channel(self, record) -> None:
        name, encoding = self.schemas.get(record.schema_id, ("", ""))
        topic = self.topics.setdefault(record.topic, _Topic(record.topic, name, record.message_encoding,
                                                            expected=self.expected.get(record.topic, 0)))
        self.channels[record.id] = topic

    def decodes(self, topic: _Topic) -> bool:
        """Whether messages of ``topic`` are to be decoded."""
        if self.wanted is not None:
            return topic.name == self.wanted and topic.schema == JOINT_STATE and topic.encoding == "cdr"
        return topic.schema == JOINT_STATE and topic.encoding == "cdr"

    def messages(self, buffer: np.ndarray, starts: np.ndarray, lengths: np.ndarray) -> None:
        """Decode the records of the topics read; other channels are skipped on their channel id.

        With :attr:`compiled`, a channel whose records all have a layout already known (and
        nothing pending) is decoded by one compiled pass straight into its columns
        (:mod:`inertia_study.io.codecs.jointstate_decode`). Otherwise, many evenly spaced
        records (a topic alone) are decoded where they lie; others (a topic interleaved with
        others) are copied out as rows (one copy per record), grouped by record size, and
        decoded together once :data:`BATCH` are pending, so that the per-call cost of
        decoding is spread over many chunks. Both routes give the same arrays, in the same
        order, and decode (or fail) at the same moments.
        """
        if not starts.size:
            return
        if self.compiled:
            self._compiled_messages(buffer, starts, lengths)
            return
        channel = message_field(buffer, starts, "channel_id")
        for cid in np.unique(channel):
            topic = self.channels.get(int(cid))
            if topic is None or not self.decodes(topic):
                continue
            pick = channel == cid
            self._channel(topic, buffer, starts[pick], lengths[pick])

    def _channel(self, topic: _Topic, buffer: np.ndarray, starts: np.ndarray, lengths: np.ndarray) -> None:
        """The numpy route for the records of one channel of ``topic`` at ``starts``."""
        if len(starts) >= BATCH // 16 and evenly_spaced(starts, lengths):
            self.flush(topic)  # what is pending comes first
            self._decode(topic, buffer, starts, lengths)  # a run of one topic: decoded where it lies
            return
        for length, at in by_length(starts, lengths):
            if length not in topic.pending:
                topic.pending[length] = topic.stores.setdefault(length, _Rows(RECORD_HEADER + length))
            topic.pending[length].append(record_rows(buffer, at, length))
            topic.seen.setdefault(length)
            topic.pending_count += len(at)
        if topic.pending_count >= BATCH:
            self.flush(topic)

    def _compiled_messages(self, buffer: np.ndarray, starts: np.ndarray, lengths: np.ndarray) -> None:
        """:meth:`messages` with the compiled pass where it applies, channel by channel in ascending id as the numpy route goes."""
        channel = None
        for cid, topic in sorted(self.channels.items()):
            if not self.decodes(topic):
                continue
            if not topic.pending:
                if not topic.layouts and topic.provisional is None:
                    if channel is None:
                        channel = message_field(buffer, starts, "channel_id")
                    topic.provisional = self._first_layout(topic, buffer, starts, lengths, channel == cid)
                if (topic.layouts or topic.provisional) and self._compiled_channel(topic, cid, buffer, starts, lengths):
                    continue
            if channel is None:
                channel = message_field(buffer, starts, "channel_id")
            pick = channel == cid
            if pick.any():
                self._channel(topic, buffer, starts[pick], lengths[pick])

    def _first_layout(self, topic: _Topic, buffer: np.ndarray, starts: np.ndarray, lengths: np.ndarray,
                      pick: np.ndarray) -> tuple[Layout, dict[str, _Column]] | None:
        """The layout of the first record picked, with new columns for it (not yet the topic's); None if it has none.

        The first batch of a topic is decoded in this layout while every record has it: the
        numpy route would find it first of all when it decodes the batch (its record size is
        the first pending, and its first record the first of that size), so it becomes the
        topic's first layout at the batch's end (:meth:`flush`), as there. A message that
        does not parse is left for the numpy route to report at that moment.
        """
        first = np.flatnonzero(pick)
        if not first.size:
            return None
        at = int(starts[first[0]]) + MESSAGE_HEADER
        payload = buffer[at:at + int(lengths[first[0]]) - (MESSAGE_HEADER - RECORD_HEADER)].tobytes()
        try:
            layout = parse_layout(payload)
        except TrajectoryError:
            return None
        parts = {k: _Column(topic.expected) for k in _FIELDS}
        parts["velocity"].absent = not layout.has_velocity
        return layout, parts

    def _compiled_channel(self, topic: _Topic, cid: int, buffer: np.ndarray, starts: np.ndarray,
                          lengths: np.ndarray) -> bool:
        """Decode the records of channel ``cid`` by the compiled pass; False when they are not all of one known layout.

        Called only when ``topic`` has nothing pending (no record of it waits to be decoded
        before these). The batch count, the order in which record sizes were first pending and
        the flushes then follow what the numpy route does with the same records, so that new
        layouts are found, and bad messages reported, at the same moments and in the same
        order as there.
        """
        from inertia_study.io.codecs.jointstate_decode import FULL, decode_channel

        candidates = [topic.provisional] if topic.provisional is not None else [
            (topic.layouts[index], topic.parts[index]) for index in topic.order()]
        for number, (layout, parts) in enumerate(candidates):
            shapes = {"header_ns": (), "log_ns": (), "position": (len(layout.names),), "velocity": (len(layout.names),)}
            found, bad = 0, FULL
            for rows in (0, len(starts)):  # in the room left, else in new blocks
                outputs = tuple(parts[key].space(rows, shapes[key], _DTYPES[key]) for key in _FIELDS)
                found, bad, even = decode_channel(buffer, starts, lengths, channel=cid, layout=layout,
                                                  channel_at=CHANNEL_AT, log_at=LOG_TIME_AT, payload_at=MESSAGE_HEADER,
                                                  record_header=RECORD_HEADER, outputs=outputs)
                if bad != FULL:
                    break
            if found == 0:
                return True
            if bad >= 0:
                continue
            for key in _FIELDS:
                parts[key].commit(found)
            topic.count += found
            if topic.provisional is None:
                topic.last = topic.order()[number]
            if found >= BATCH // 16 and even:
                self.flush(topic)  # the numpy route decodes such a run where it lies (after what is pending: nothing)
            else:
                topic.seen.setdefault(MESSAGE_HEADER - RECORD_HEADER + layout.length)  # as if pending
                topic.pending_count += found  # so that the batch closes where it would
                if topic.pending_count >= BATCH:
                    self.flush(topic)
            return True
        return False

    def flush(self, topic: _Topic | None = None) -> None:
        """Decode the pending records of ``topic`` (default: of every topic), one record size after the other.

        The sizes go in the order they were first pending in (as if the records the compiled
        pass decoded were pending too); a provisional first layout becomes the topic's first.
        """
        for one in [topic] if topic is not None else list(self.topics.values()):
            if one.provisional is not None:
                layout, parts = one.provisional
                one.provisional = None
                if one.count:  # its records were decoded (all those counted: no layout is known yet)
                    one.layouts.append(layout)
                    one.parts[len(one.layouts) - 1] = parts
            for length in one.seen:
                if length in one.pending:
                    records, at = one.pending[length].take()
                    self._decode(one, records, at, np.full(len(at), length, np.int64), step=RECORD_HEADER + length)
            one.stores = {length: one.stores[length] for length in one.pending}  # rows of sizes gone are let go
            one.pending.clear()
            one.seen.clear()
            one.pending_count = 0

    def _decode(self, topic: _Topic, buffer: np.ndarray, starts: np.ndarray, lengths: np.ndarray, *,
                step: int | None = None) -> None:
        """Decode the records at ``starts`` (``step``: known to be equally spaced by it)."""
        step = step or spacing(starts)  # found once: every field of equally spaced records is then read through a view
        log = message_field(buffer, starts, "log_time", step=step).astype(np.int64)
        offsets, sizes = starts + MESSAGE_HEADER, lengths - (MESSAGE_HEADER - RECORD_HEADER)
        todo = np.ones(len(starts), dtype=bool)
        while todo.any():
            first = int(np.flatnonzero(todo)[0])
            layout = self._layout(topic, buffer, offsets[first], int(sizes[first]), log[first])
            same = todo & (sizes == layout.length)
            candidates, known = _subset(offsets, same, step)
            same[same] = matches(buffer, candidates, layout, step=known)
            same[first] = True  # its own layout, by construction
            picked, known = _subset(offsets, same, step)
            header, position, velocity = decode(buffer, picked, layout, step=known)
            expected = 0 if topic.parts else topic.expected  # the first layout found: most likely the only one
            parts = topic.parts.setdefault(topic.layouts.index(layout), {k: _Column(expected) for k in _FIELDS})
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


BATCH = 1 << 16  # messages of a topic collected (as rows of record bytes) before they are decoded


def evenly_spaced(starts: np.ndarray, lengths: np.ndarray) -> bool:
    """Whether the records have one size and follow each other at one step (strided views read them)."""
    return bool(np.all(lengths == lengths[0]) and np.all(np.diff(starts) == starts[1] - starts[0]))


def _subset(offsets: np.ndarray, pick: np.ndarray, step: int | None) -> tuple[np.ndarray, int | None]:
    """``offsets[pick]`` and their step: the same ``step`` when every offset is picked, else unknown."""
    if pick.all():
        return offsets, step
    return offsets[pick], None


def by_length(starts: np.ndarray, lengths: np.ndarray):
    """``(record length, starts)`` for each record size among the records at ``starts``, sizes ascending."""
    if np.all(lengths == lengths[0]):
        yield int(lengths[0]), starts
        return
    for length in np.unique(lengths).tolist():
        yield length, starts[lengths == length]


def record_rows(buffer: np.ndarray, starts: np.ndarray, length: int) -> np.ndarray:
    """The records of ``length`` at ``starts`` copied out: ``(m, RECORD_HEADER + length)`` bytes, one row copy each."""
    return gather(buffer, starts, 0, RECORD_HEADER + length, "u1")


def check_magic(path: Path) -> tuple[int, bool]:
    """The file size, and whether it also ends with the magic (a file written to the end).

    Raises:
        TrajectoryError: unreadable, or the file does not start with the MCAP magic bytes.

    """
    try:
        with path.open("rb") as handle:
            head = handle.read(len(MAGIC))
            size = path.stat().st_size
            handle.seek(max(len(MAGIC), size - len(MAGIC)))
            tail = handle.read(len(MAGIC))
    except OSError as err:
        raise TrajectoryError(f"{path}: cannot read: {err.strerror or err}") from err
    if head != MAGIC:
        raise TrajectoryError(f"{path}: not an MCAP file (it does not start with the MCAP magic bytes)")
    return size, tail == MAGIC


def scan(path: Path, topic: str | None, *, compiled: bool | None = None) -> tuple[_Scanner, str | None]:
    """Read every complete record of ``path``; the scanner, and a note if the file is cut short.

    ``compiled``: decode the JointState records by the compiled pass where it applies
    (default: when the records are walked compiled too, numba's start-up then paid anyway).

    A file that ends with the MCAP magic was written to its end, so a record there that
    cannot be read is corruption, not a cut: an error with its byte offset. A file without
    the closing magic (a recorder killed before closing it) gives every complete chunk.

    Raises:
        TrajectoryError: not MCAP, or a corrupt record in a complete file.

    """
    size, closed = check_magic(path)
    if compiled is None:
        compiled = size >= COMPILED_WALK_BYTES or "numba" in sys.modules
    with path.open("rb", buffering=READ_BUFFER) as handle:
        expected = summary_message_counts(handle, size) if closed else {}
        most = size // LEAST_MESSAGE_BYTES
        scanner = _Scanner(path, topic, compiled=compiled, expected={k: min(n, most) for k, n in expected.items()})
        handle.seek(len(MAGIC))
        done = read_linear(handle, size, scanner, source=str(path))
    scanner.flush()
    if done.footer:
        return scanner, None
    if done.data_end:
        why = f": {done.stopped}" if done.stopped else ""
        return scanner, f"{path}: the summary section is cut short or corrupt (every message was read){why}"
    if closed:
        raise TrajectoryError(f"{path}: corrupt MCAP file: {done.stopped}")
    lost = size - done.good
    return scanner, (f"{path}: file cut short (or corrupt) after byte {done.good}: read {done.chunks} complete "
                     f"chunk(s); the last {lost} bytes ({100.0 * lost / size:.3g}% of the file) were lost")


def read_recording(path: Path, topic: str | None = None, *, compiled: bool | None = None) -> Recording:
    """The JointState messages of one topic of a rosbag2 MCAP file.

    Args:
        path: the ``.mcap`` file.
        topic: the topic; default the only JointState topic of the file.
        compiled: decode by the compiled pass where it applies (default: files whose
            records are walked compiled anyway); False for the numpy route alone (the
            same arrays, for comparisons).

    Raises:
        TrajectoryError: not MCAP, no (or several) JointState topics, a topic of another
            type, or payloads that are not valid JointState messages.

    """
    scanner, cut = scan(path, topic, compiled=compiled)
    try:
        chosen = choose_topic(scanner, topic, path)
    except TrajectoryError as err:
        if cut:  # say why the file may look empty
            raise TrajectoryError(f"{err}; {cut.removeprefix(f'{path}: ')}") from None
        raise
    series = []
    for index, layout in enumerate(chosen.layouts):
        parts = chosen.parts[index]  # one field at a time
        series.append(JointStateSeries(names=layout.names, header_ns=parts["header_ns"].take(),
                                       log_ns=parts["log_ns"].take(), position=parts["position"].take(),
                                       velocity=parts["velocity"].take_optional()))
    return Recording(topic=chosen.name, series=tuple(series), source=str(path), notes=(cut,) if cut else ())


READ_BUFFER = 1 << 16  # the file's read buffer: chunk records (larger) are read past it, in one copy, not two
LEAST_MESSAGE_BYTES = 16  # file bytes per message below which the summary's message count is not believed
BLOCK_BYTES = 32 << 20  # decoded values are kept in blocks of this size: above glibc's largest mmap threshold


class _Column:
    """The decoded values of one field, appended batch by batch into blocks of :data:`BLOCK_BYTES`.

    Per-chunk arrays (tens of kB) would come from the heap, and once concatenated and freed
    stay in the process's memory as fragmented free heap beside the whole arrays (a third
    more at the peak, measured on the 1 h bags of benchmarks/bench_read_mcap.py). Blocks
    that large always get their own mapping, returned to the system when freed.
    """

    def __init__(self, expected: int = 0) -> None:
        self.expected = expected  # values expected in all (the file's statistics): the size of the first block
        self.blocks: list[np.ndarray] = []
        self.filled = 0  # rows used in the last block
        self.absent = False  # the field is None (velocities a layout lacks)
        self.mapping: mmap.mmap | None = None  # the last block's memory
        self.populated = 0  # bytes of it whose pages are in place
        self.row = 0  # bytes of one value of it

    def append(self, values: np.ndarray | None) -> None:
        """Add ``(m, ...)`` values (or None: the field is absent)."""
        if values is None:
            self.absent = True
            return
        at = 0
        while at < len(values):
            if not self.blocks or self.filled == len(self.blocks[-1]):
                self.blocks.append(self._block(len(values) - at, values.shape[1:], values.dtype))
                self.filled = 0
            block = self.blocks[-1]
            count = min(len(values) - at, len(block) - self.filled)
            block[self.filled:self.filled + count] = values[at:at + count]
            self.filled += count
            at += count

    def space(self, rows: int, shape: tuple[int, ...], dtype: type) -> np.ndarray:
        """The room after the values held, to write into (then :meth:`commit`): at least ``rows`` values of ``shape``.

        The room left in the last block when it has any and ``rows`` is 0; else the last block
        is closed where it is filled and a new one holds the room. An absent field gets
        ``(0, *shape)``.
        """
        if self.absent:
            return np.empty((0, *shape), dtype)
        if self.blocks and (len(self.blocks[-1]) - self.filled < max(rows, 1)):
            self.blocks[-1] = self.blocks[-1][:self.filled]
            self.blocks.append(self._block(rows, shape, dtype))
            self.filled = 0
        elif not self.blocks:
            self.blocks.append(self._block(rows, shape, dtype))
        return self.blocks[-1][self.filled:]

    def _block(self, rows: int, shape: tuple[int, ...], dtype) -> np.ndarray:
        """A new block for at least ``rows`` values: :data:`BLOCK_BYTES`, or the expected count for the first."""
        row = max(np.dtype(dtype).itemsize * math.prod(shape), 1)
        first = self.expected if not self.blocks else 0
        block, self.mapping = mapping((max(BLOCK_BYTES // row, rows, first), *shape), dtype)
        self.populated, self.row = 0, row
        return block

    def commit(self, rows: int) -> None:
        """Keep ``rows`` values written into the last :meth:`space`; the pages of the next ones are put in place."""
        if self.absent:
            return
        self.filled += rows
        end = self.filled * self.row
        if end + POPULATE_BYTES // 2 > self.populated and self.mapping is not None:
            self.populated = populate(self.mapping, self.populated, end + POPULATE_BYTES)

    def take_optional(self) -> np.ndarray | None:
        """:meth:`take`, or None for a field absent in this layout (velocity)."""
        return None if self.absent else self.take()

    def take(self) -> np.ndarray:
        """The values as one array, each block let go once copied (peak memory: the field plus one block)."""
        blocks, self.blocks = self.blocks, []
        if len(blocks) == 1 and self.filled == len(blocks[0]):
            return blocks[0]
        total = sum(len(b) for b in blocks[:-1]) + self.filled
        whole = mapped((total, *blocks[0].shape[1:]), blocks[0].dtype)
        row = 0
        blocks.reverse()
        while blocks:
            block = blocks.pop()
            count = len(block) if blocks else self.filled
            whole[row:row + count] = block[:count]
            row += count
            del block
        return whole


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

"""MCAP at the record level: the one module that reads and writes records without mcap's Writer or reader.

mcap's public API (``mcap.writer.Writer``, ``mcap.reader``, ``mcap.stream_reader``) handles
one message at a time in Python: 16-21 us per message written, and every message-index entry
parsed when a file is read linearly. An hour of 1 kHz data has millions of messages, so the
hot paths work on whole chunks with numpy, here:

* writing: :func:`sample_records` lays out the Message records of one trajectory sample as
  a numpy record (every constant byte in a template row), :func:`chunk_header` and
  :func:`message_index_records` frame a chunk of them, :func:`summary_section` writes DataEnd,
  the summary and the footer (:class:`inertia_study.io.codecs.mcap_bulk.BulkMcapWriter` drives them);
* reading: :func:`read_linear` walks the top-level records of a file, decompresses each
  chunk once (checking its CRC when it has one), finds the chunk's record boundaries from
  the message index records that follow it (:func:`indexed_boundaries`, checked to be what a
  walk finds) or else in one compiled pass (:mod:`inertia_study.io.codecs.record_walk`),
  and hands all its message records to a
  :class:`RecordSink` as byte offsets; a corrupt record stops the walk and says where.

Everything else goes through mcap's public record classes (``mcap.records``, ``Opcode``,
``MCAP0_MAGIC``, ``ReadDataStream``, ``RecordBuilder``). The byte layouts here follow the
MCAP specification and equal what mcap 1.6 writes: :func:`require_tested_mcap` refuses
another mcap version, and tests/test_mcap_records.py compares every record written here with
mcap's own encoding, so a change in mcap fails loudly.
"""

from __future__ import annotations

import io
import re
import struct
import sys
import threading
import zlib
from collections import deque
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, BinaryIO, Protocol

import numpy as np
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

from inertia_study.errors import InertiaStudyError, TrajectoryError
from inertia_study.io.codecs.jointstate_cdr import JointStateLayout, gather
from inertia_study.io.codecs.multiarray_cdr import MultiArrayLayout

TESTED_MCAP = (1, 6)  # the mcap release whose record encoding tests/test_mcap_records.py checks
MAGIC = MCAP0_MAGIC
RECORD_HEADER = 9  # opcode u8, length u64
MESSAGE_HEADER = 31  # record header, channel_id u16, sequence u32, log_time u64, publish_time u64
METADATA_NAME = "inertia_study"  # the metadata record this tool writes (trajectories and recordings)
CONSTANT_FIELDS = ("opcode", "length", "channel_id")


class McapVersionError(InertiaStudyError, ImportError):
    """The installed mcap is not the release whose record layout this module was checked against."""


def require_tested_mcap() -> None:
    """Raise :class:`McapVersionError` unless mcap's version is :data:`TESTED_MCAP` (any patch)."""
    import mcap

    version = getattr(mcap, "__version__", "unknown")
    found = re.match(r"(\d+)\.(\d+)", version)
    if found is None or (int(found[1]), int(found[2])) != TESTED_MCAP:
        tested = ".".join(map(str, TESTED_MCAP))
        raise McapVersionError(
            f"mcap {version} is installed, but inertia-study writes and reads MCAP records directly "
            f"as mcap {tested} does: install mcap=={tested}.* (or check tests/test_mcap_records.py "
            f"with {version} and update TESTED_MCAP in inertia_study/io/codecs/mcap_records.py)"
        )


# -- writing -------------------------------------------------------------------------------


def message_header_dtype(offset: int) -> dict[str, tuple[str, int]]:
    """Numpy fields of a Message record header that starts at byte ``offset`` of a row."""
    return {
        "opcode": ("u1", offset),
        "length": ("<u8", offset + 1),
        "channel_id": ("<u2", offset + 9),
        "sequence": ("<u4", offset + 11),
        "log_time": ("<u8", offset + 15),
        "publish_time": ("<u8", offset + 23),
    }


def message_field(buffer: np.ndarray, starts: np.ndarray, name: str, *, step: int | None = None) -> np.ndarray:
    """The header field ``name`` of the Message records at byte offsets ``starts`` of ``buffer``: ``(m,)``.

    ``step``: the records are known to be equally spaced by it (see ``jointstate_cdr.gather``).
    """
    dtype, offset = message_header_dtype(0)[name]
    return gather(buffer, starts, offset, 1, dtype, step=step)[:, 0]


@dataclass(frozen=True)
class SampleRecords:
    """The Message records of one sample (one JointState per topic, back to back) as a numpy record.

    Fields that change are named ``"<topic number>.<field>"``: ``sequence``, ``log_time``,
    ``publish_time``, the header stamp ``sec``/``nanosec`` and the arrays
    ``position``/``velocity``; everything else (opcode, record length, channel id, names,
    array lengths, padding) is constant and filled once from :attr:`template`.

    Attributes:
        dtype: the numpy record of one sample (``itemsize`` bytes).
        starts: byte offset of each topic's Message record in it.
        template: one row with every constant byte filled in.
        variable: the fields that change from sample to sample.

    """

    dtype: np.dtype
    starts: list[int]
    template: np.ndarray
    variable: list[str]

    @property
    def size(self) -> int:
        """Bytes per sample."""
        return self.dtype.itemsize


def layout_fields(layout: JointStateLayout | MultiArrayLayout, at: int) -> dict[str, tuple]:
    """Numpy fields of one Message record starting at byte ``at``: header, stamp, arrays."""
    fields: dict[str, tuple] = dict(message_header_dtype(at))
    payload = at + MESSAGE_HEADER
    if layout.sec is not None and layout.nanosec is not None:  # a message with a header stamp
        fields["sec"] = ("<i4", payload + layout.sec)
        fields["nanosec"] = ("<u4", payload + layout.nanosec)
    for name, where in layout.arrays.items():
        fields[name] = (("<f8", (layout.lengths[name],)), payload + where)
    return fields


def sample_records(layouts: Sequence[JointStateLayout | MultiArrayLayout], channel_ids: Sequence[int]) -> SampleRecords:
    """The records of one sample: a message of ``layouts[k]`` on channel ``channel_ids[k]`` each."""
    names, formats, offsets, starts = [], [], [], []
    at = 0
    for number, layout in enumerate(layouts):
        starts.append(at)
        for name, (fmt, offset) in layout_fields(layout, at).items():
            names.append(f"{number}.{name}")
            formats.append(fmt)
            offsets.append(offset)
        at += MESSAGE_HEADER + len(layout.template)
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": at})
    template = np.zeros(1, dtype=dtype)
    raw = template.view(np.uint8)
    for number, (layout, start, channel_id) in enumerate(zip(layouts, starts, channel_ids, strict=True)):
        raw[start + MESSAGE_HEADER: start + MESSAGE_HEADER + len(layout.template)] = np.frombuffer(layout.template, np.uint8)
        template[f"{number}.opcode"] = Opcode.MESSAGE
        template[f"{number}.length"] = MESSAGE_HEADER - RECORD_HEADER + len(layout.template)
        template[f"{number}.channel_id"] = channel_id
    variable = [name for name in names if name.split(".", 1)[1] not in CONSTANT_FIELDS]
    return SampleRecords(dtype=dtype, starts=starts, template=template, variable=variable)


def filled(records: SampleRecords, count: int) -> np.ndarray:
    """``count`` rows of the template, bytes copied (a structured copy skips the bytes between fields)."""
    rows = np.empty(count, dtype=records.dtype)
    raw = rows.view(np.uint8).reshape(count, records.size)
    raw[:1] = records.template.view(np.uint8)
    done = 1
    while done < count:  # doubling copies of whole rows: memcpy speed, not a broadcast per byte
        step = min(done, count - done)
        raw[done:done + step] = raw[:step]
        done += step
    return rows


def first_record(named: SampleRecords, row: np.ndarray) -> np.ndarray:
    """The ``named`` records of the sample ``row`` (a one-element array of another layout's dtype)."""
    first = filled(named, 1)
    for name in named.variable:
        first[name] = row[name]
    return first


def record_bytes(record: McapRecord) -> bytes:
    """One record as mcap encodes it."""
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


def chunk_header(compressed_size: int, *, compression: str, start: int, end: int, uncompressed_size: int) -> bytes:
    """The bytes of a Chunk record before its ``compressed_size`` bytes of data (uncompressed CRC 0: "not computed").

    The data is written after it as it is, not copied into the record.
    """
    name = compression.encode()
    body = 8 + 8 + 8 + 4 + 4 + len(name) + 8 + compressed_size
    head = struct.pack("<BQQQQII", Opcode.CHUNK, body, start, end, uncompressed_size, 0, len(name))
    return head + name + struct.pack("<Q", compressed_size)


def message_index_records(log_times: np.ndarray | dict[int, np.ndarray], offsets: dict[int, np.ndarray],
                          position: int) -> tuple[bytes, dict[int, int]]:
    """The MessageIndex records of a chunk written at file offset ``position``.

    Args:
        log_times: ``log_time`` of each indexed message ``(k,)`` [ns], shared by the channels,
            or per channel id (channels with different numbers of messages).
        offsets: per channel id, the byte offset of each of its messages in the chunk's records ``(k,)``.
        position: where the records start in the file.

    Returns:
        the bytes, and the file offset of each channel's record.

    """
    parts: list[bytes] = []
    where: dict[int, int] = {}
    for channel_id, at in offsets.items():
        times = log_times[channel_id] if isinstance(log_times, dict) else log_times
        pairs = np.empty((len(times), 2), dtype="<u8")
        pairs[:, 0] = times
        where[channel_id] = position + sum(len(p) for p in parts)
        pairs[:, 1] = at
        parts.append(struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 2 + 4 + pairs.nbytes, channel_id, pairs.nbytes)
                     + pairs.tobytes())
    return b"".join(parts), where


def summary_section(
    position: int,
    *,
    schemas: Sequence[Schema],
    channels: Sequence[Channel],
    statistics: Statistics,
    chunk_indexes: Sequence[ChunkIndex],
    attachment_indexes: Sequence[AttachmentIndex],
    metadata_indexes: Sequence[MetadataIndex],
) -> bytes:
    """DataEnd, the summary section (one group per record type, with its SummaryOffset), Footer, magic.

    ``position`` is the file offset of the DataEnd record. The summary CRC covers the
    summary and the footer's start as the specification says; the data section CRC is 0.
    """
    data_end = record_bytes(DataEnd(data_section_crc=0))
    summary_start = position + len(data_end)
    groups = [(Opcode.SCHEMA, schemas), (Opcode.CHANNEL, channels), (Opcode.STATISTICS, [statistics]),
              (Opcode.CHUNK_INDEX, chunk_indexes), (Opcode.ATTACHMENT_INDEX, attachment_indexes),
              (Opcode.METADATA_INDEX, metadata_indexes)]
    summary = RecordBuilder()
    offsets = []
    for opcode, records in groups:
        if records:
            group_start = summary.count
            for record in records:
                record.write(summary)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + group_start,
                                         group_length=summary.count - group_start))
    summary_offset_start = summary_start + summary.count
    for offset in offsets:
        offset.write(summary)
    data = summary.end()
    crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start), zlib.crc32(data))
    footer = Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc)
    return data_end + data + record_bytes(footer) + MAGIC


# -- reading -------------------------------------------------------------------------------


class RecordSink(Protocol):
    """What :func:`read_linear` hands the records to."""

    def schema(self, record: Schema) -> None:
        """A Schema record."""

    def channel(self, record: Channel) -> None:
        """A Channel record."""

    def messages(self, buffer: np.ndarray, starts: np.ndarray, lengths: np.ndarray) -> None:
        """Message records at byte offsets ``starts`` of ``buffer``, record lengths ``lengths``."""


@dataclass
class LinearRead:
    """How far :func:`read_linear` got.

    Attributes:
        chunks: complete chunks read.
        good: end of the last complete record [bytes from the start of the file].
        data_end: a DataEnd record was read (every message is in what was read).
        footer: the Footer was read (the file is complete).
        stopped: why the walk ended before the footer, at byte ``good`` (a record cut short
            by the end of the file, or one that is corrupt); ``None`` when it reached the footer.

    """

    chunks: int = 0
    good: int = len(MAGIC)
    data_end: bool = False
    footer: bool = False
    stopped: str | None = None


class IncompleteChunk(Exception):
    """A chunk whose data does not decompress to its declared size (a cut-short file)."""


class CorruptRecord(Exception):
    """A record that cannot be what it claims: bad CRC, records overrunning their chunk, absurd sizes."""


UNREADABLE = (McapError, IncompleteChunk, CorruptRecord, struct.error, UnicodeDecodeError, ValueError, OverflowError)
_PARSED = (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.CHUNK, Opcode.MESSAGE, Opcode.DATA_END, Opcode.FOOTER)
_BATCH = 65536  # unchunked files: message records handed over per batch
MAX_CHUNK_BYTES = 1 << 31  # a chunk that claims more uncompressed bytes is refused, not allocated
MAX_INDEX_BYTES = 1 << 28  # a MessageIndex record read to walk its chunk (a larger one is skipped unread)


COMPILED_WALK_BYTES = 32 << 20  # files at least this large walk every chunk compiled (numba's start-up is then paid back)
COMPILED_INDEX_BYTES = 256 << 20  # files at least this large check their chunks' indexes compiled (numba's start-up,
# about 0.5 s and 100 MB, costs more than it saves below about a thousand interleaved chunks)
DECOMPRESS_THREADS = 2  # chunks decompressed (and CRC-checked) while the caller's thread walks earlier ones
_AHEAD = 4  # chunks read ahead of the one being walked


class LentArrays:
    """Byte arrays lent from chunk to chunk (one pool for the chunks' compressed bytes, one for their records).

    An hour-long bag has thousands of 1 MB chunks, and a fresh array for each costs a page
    fault every 4 kB when it is first written (about 2 ns a byte on these machines, more than
    decompressing into it). An array comes back only when nothing else holds it: a view of
    it kept by a sink (part of a chunk) leaves it to the garbage collector, so a view never
    sees its bytes overwritten. Safe to use from several threads (list append and pop).
    """

    KEEP = _AHEAD + DECOMPRESS_THREADS + 2  # arrays kept for lending again (as many as chunks in flight)
    LARGEST = 16 << 20  # [bytes] larger arrays are not kept (a bag of huge chunks keeps no more than it holds)

    def __init__(self) -> None:
        self._free: list[np.ndarray] = []
        self.fresh = 0  # arrays allocated (the others lent again)

    def lend(self, size: int) -> np.ndarray:
        """A writable uint8 array of at least ``size`` bytes (its contents are garbage)."""
        while True:
            try:
                array = self._free.pop()
            except IndexError:
                break
            if len(array) >= size:
                return array
        self.fresh += 1
        return np.empty(size + (size >> 4), np.uint8)  # 1/16 to spare: the next chunk may be a little larger

    def give_back(self, array: Any, *, held: int = 1) -> None:
        """Lend ``array`` again if the caller's ``held`` references are the only ones left and it is an array of ours."""
        if (sys.getrefcount(array) <= held + 2  # the caller's, this parameter, getrefcount's argument
                and isinstance(array, np.ndarray) and array.base is None and array.flags.writeable
                and array.dtype == np.uint8 and len(array) <= self.LARGEST
                and len(self._free) < self.KEEP):
            self._free.append(array)


def read_linear(handle: BinaryIO, size: int, sink: RecordSink, *, source: str = "MCAP file") -> LinearRead:
    """Hand every complete record of an MCAP file (``size`` bytes, positioned after the magic) to ``sink``.

    Records a linear reader needs not are skipped unread; the MessageIndex records after a
    chunk are read (a few bytes per message) and say where its records start. A record cut
    short, corrupt (a chunk whose CRC or records do not add up) or unreadable ends the walk:
    what was complete before it has been handed over, and :attr:`LinearRead.stopped` says
    what was found at byte :attr:`LinearRead.good`. Whether that is a cut-short file or a
    corrupt one is the caller's to judge (a file that ends with the magic was not cut).

    Chunks are decompressed and checked on :data:`DECOMPRESS_THREADS` threads (zstd, lz4
    and crc32 release the GIL), up to :data:`_AHEAD` ahead, their record tables found there
    too (once the MessageIndex records after each are read), and handed to ``sink`` in file
    order from this thread.

    Raises:
        TrajectoryError: a chunk compressed with an unsupported algorithm (prefixed with
            ``source``), or an error of the sink.

    """
    require_tested_mcap()
    compiled = size >= COMPILED_WALK_BYTES or "numba" in sys.modules
    compiled_index = size >= COMPILED_INDEX_BYTES or "numba" in sys.modules
    done = LinearRead()
    bodies, records = LentArrays(), LentArrays()  # arrays of two sizes: each pool lends its own again
    pending: list[bytes] = []
    queue: deque[list] = deque()  # [start, end, its task or None, its indexes or None, its body until submitted]
    indexes: list[bytes] | None = None  # bodies of the MessageIndex records after the last chunk read
    waiting: list | None = None  # the last chunk read, submitted once the MessageIndex records after it are read
    position = done.good  # where the next record starts (done.good lags behind while chunks are queued)
    with ThreadPoolExecutor(max_workers=DECOMPRESS_THREADS, thread_name_prefix="mcap-read") as pool:

        def submit() -> None:
            nonlocal waiting
            if waiting is not None:
                entry, waiting = waiting, None
                entry[2] = pool.submit(_chunk_table, entry[4], entry[3], compiled=compiled,
                                       compiled_index=compiled_index, bodies=bodies, records=records)
                entry[4] = None

        try:
            while not done.footer:
                head = handle.read(RECORD_HEADER)
                if len(head) < RECORD_HEADER:
                    submit()
                    if _drain(queue, done, sink, source, lent=records) and (head or position < size):
                        done.stopped = f"a record header cut short at byte {position} ({size - position} bytes left)"
                    break
                opcode, length = struct.unpack("<BQ", head)
                end = position + RECORD_HEADER + length
                if end > size:
                    submit()
                    if _drain(queue, done, sink, source, lent=records):
                        done.stopped = (f"the record at byte {position} (opcode {opcode:#04x}) claims {length} "
                                        f"bytes, {end - size} more than the file has")
                    break
                if opcode == Opcode.MESSAGE_INDEX and indexes is not None and length <= MAX_INDEX_BYTES:
                    indexes.append(handle.read(length))  # where the chunk's messages start: its walk needs no loop
                    queue.append([position, end, None, None, None])
                    position = end
                    continue
                submit()  # the chunk's indexes are all read
                if opcode not in _PARSED:
                    handle.seek(length, io.SEEK_CUR)
                    queue.append([position, end, None, None, None])
                    indexes = None
                elif opcode == Opcode.CHUNK:
                    indexes = []
                    waiting = [position, end, None, indexes, _read_into(handle, length, bodies)]
                    queue.append(waiting)
                    if len(queue) > _AHEAD and not _drain(queue, done, sink, source, keep=_AHEAD, lent=records):
                        break
                else:
                    indexes = None
                    if not _drain(queue, done, sink, source, lent=records) or not _record(
                            opcode, head, handle.read(length), position, done, sink, pending):
                        break
                    done.good = end
                position = end
            else:
                _drain(queue, done, sink, source, lent=records)
        finally:
            for _, _, future, _, _ in queue:
                if future is not None:
                    future.cancel()
    _hand_over(pending, sink)
    return done


def _read_into(handle: BinaryIO, length: int, lent: LentArrays) -> list:
    """``[array, n]``: the next ``length`` bytes of ``handle`` in a lent array (``n`` of them read, fewer at the end of the file).

    The list is the array's one holder, emptied by whoever takes it (:func:`_chunk_table`).
    """
    array = lent.lend(length)
    view = array.data[:length]
    got = 0
    while got < length:
        more = handle.readinto(view[got:])  # type: ignore[attr-defined]  # files and BytesIO have it, BinaryIO does not say
        if not more:
            break
        got += more
    del view
    return [array, got]


def _chunk_table(held: list, indexes: list[bytes], *, compiled: bool, compiled_index: bool,
                 bodies: LentArrays, records: LentArrays) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """A chunk record's decompressed records and their :func:`record_boundaries`: the work of a reading thread.

    ``held`` is ``[array, n]``, the record's body in an array of ``bodies`` (:func:`_read_into`),
    given back once decompressed; the records are a view of an array of ``records``. Right after its
    decompression the chunk is still in this core's caches: the record table costs less here
    than later on the caller's thread, which it also leaves free.
    """
    body, size = held.pop(0), held.pop()
    chunk = read_chunk(memoryview(body)[:size])
    buffer = decompress(chunk, lent=records)
    del chunk
    bodies.give_back(body)
    return buffer, record_boundaries(buffer, compiled=compiled, indexes=indexes, compiled_index=compiled_index)


FOOTER_BYTES = RECORD_HEADER + 8 + 8 + 4  # a Footer record: summary start, summary offset start, summary CRC
MAX_SUMMARY_BYTES = 1 << 26  # a summary section read for its message counts (a larger one is not read)


def summary_message_counts(handle: BinaryIO, size: int) -> dict[str, int]:
    """Messages per topic as the summary section of a file of ``size`` bytes counts them (Statistics, Channel records).

    For sizing what a reader keeps, not for trusting: empty when the file does not end with
    a footer and the magic, the summary's CRC differs, it has no Statistics record, or
    anything of it does not read.
    ``handle`` is left anywhere.
    """
    tail_at = size - FOOTER_BYTES - len(MAGIC)
    try:
        handle.seek(tail_at)
        tail = handle.read(FOOTER_BYTES + len(MAGIC))
        if len(tail) != FOOTER_BYTES + len(MAGIC) or tail[FOOTER_BYTES:] != MAGIC:
            return {}
        opcode, length, summary_start = struct.unpack_from("<BQQ", tail)
        if opcode != Opcode.FOOTER or length != FOOTER_BYTES - RECORD_HEADER or not len(MAGIC) < summary_start <= tail_at \
                or tail_at - summary_start > MAX_SUMMARY_BYTES:
            return {}
        handle.seek(summary_start)
        data = handle.read(tail_at - summary_start)
        (crc,) = struct.unpack_from("<I", tail, FOOTER_BYTES - 4)
        if crc and crc32(tail[:FOOTER_BYTES - 4], crc32(data)) != crc:
            return {}
        topics: dict[int, str] = {}
        counts: dict[int, int] | None = None
        position = 0
        while position + RECORD_HEADER <= len(data):
            opcode, length = struct.unpack_from("<BQ", data, position)
            body = position + RECORD_HEADER
            if opcode == Opcode.CHANNEL:
                channel = Channel.read(ReadDataStream(io.BytesIO(data[body:body + length])))
                topics[channel.id] = channel.topic
            elif opcode == Opcode.STATISTICS:
                counts = Statistics.read(ReadDataStream(io.BytesIO(data[body:body + length]))).channel_message_counts
            position = body + length
    except (*UNREADABLE, OSError):
        return {}
    found: dict[str, int] = {}
    for channel_id, count in (counts or {}).items():
        if channel_id in topics:
            found[topics[channel_id]] = found.get(topics[channel_id], 0) + int(count)
    return found


def _drain(queue: deque, done: LinearRead, sink: RecordSink, source: str, *, keep: int = 0,
           lent: LentArrays | None = None) -> bool:
    """Hand queued chunks to ``sink`` in order until ``keep`` chunks are left (0: everything queued).

    Only chunks count: the MessageIndex records queued after each (one per channel) do not, so a
    chunk of many channels leaves as many chunks decompressing ahead as one of a single channel.
    False once one is unreadable (the walk ends). Each chunk's records go back to ``lent``
    once walked.
    """
    chunks = sum(entry[3] is not None for entry in queue)
    while queue and (keep == 0 or chunks > keep):
        start, end, future, indexes, _ = queue.popleft()
        chunks -= indexes is not None
        if future is not None:
            try:
                buffer, table = future.result()
                future = None  # its result holds the chunk
                walk_chunk(buffer, sink, table=table)
                if lent is not None:
                    owner = buffer.base
                    del buffer
                    lent.give_back(owner)
                    del owner
            except UnsupportedChunk as err:
                raise TrajectoryError(f"{source}: the chunk at byte {start}: {err}") from None
            except TrajectoryError:
                raise
            except UNREADABLE as err:
                done.stopped = f"the chunk record at byte {start} is unreadable: {_reason(err)}"
                return False
            done.chunks += 1
        done.good = end
    return True


def _record(opcode: int, head: bytes, body: bytes, position: int, done: LinearRead, sink: RecordSink,
            pending: list[bytes]) -> bool:
    """Hand one top-level record other than a chunk to ``sink``; False when it is unreadable."""
    try:
        record = _parse(opcode, body)
    except UNREADABLE as err:
        name = Opcode(opcode).name.lower().replace("_", " ")
        done.stopped = f"the {name} record at byte {position} is unreadable: {_reason(err)}"
        return False
    if opcode == Opcode.MESSAGE:
        pending.append(head + body)
        if len(pending) >= _BATCH:
            _hand_over(pending, sink)
    elif opcode == Opcode.SCHEMA:
        sink.schema(record)
    elif opcode == Opcode.CHANNEL:
        sink.channel(record)
    done.data_end |= opcode == Opcode.DATA_END
    done.footer |= opcode == Opcode.FOOTER
    return True


def _reason(err: Exception) -> str:
    """What an exception from parsing a record says, in one line."""
    text = str(err).strip().splitlines()
    return text[0] if text else type(err).__name__


def _parse(opcode: int, body: bytes):
    """The Schema or Channel record of ``body``; None for others (chunks: :func:`_chunk_table`)."""
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.SCHEMA:
        return Schema.read(stream)
    if opcode == Opcode.CHANNEL:
        return Channel.read(stream)
    return None


def _hand_over(pending: list[bytes], sink: RecordSink) -> None:
    """Hand top-level (unchunked) message records collected in ``pending`` to ``sink``."""
    if not pending:
        return
    lengths = np.array([len(record) - RECORD_HEADER for record in pending])
    starts = np.concatenate([[0], np.cumsum(lengths + RECORD_HEADER)[:-1]])
    sink.messages(np.frombuffer(b"".join(pending), np.uint8), starts, lengths)
    pending.clear()


_CHUNK_HEAD = struct.Struct("<QQQII")  # message start and end time, uncompressed size and CRC, compression name length


def read_chunk(body: bytes | memoryview) -> Chunk:
    """The Chunk record of ``body``, its data a view of ``body`` (not a copy) when the record adds up.

    A record whose fields do not fill it exactly is read by mcap (its errors name the problem).
    """
    if len(body) >= _CHUNK_HEAD.size:
        start, end, uncompressed_size, crc, name_length = _CHUNK_HEAD.unpack_from(body)
        at = _CHUNK_HEAD.size + name_length
        if at + 8 <= len(body) and at + 8 + struct.unpack_from("<Q", body, at)[0] == len(body):
            try:
                compression = bytes(body[_CHUNK_HEAD.size:at]).decode()
            except UnicodeDecodeError:
                compression = None
            if compression is not None:
                return Chunk(message_start_time=start, message_end_time=end, uncompressed_size=uncompressed_size,
                             uncompressed_crc=crc, compression=compression,
                             data=memoryview(body)[at + 8:])  # type: ignore[arg-type]  # bytes-like, read once
    return Chunk.read(ReadDataStream(io.BytesIO(body)))


_LOCAL = threading.local()  # one zstd decompressor per thread, reused from chunk to chunk


def crc32(data, value: int = 0) -> int:
    """The CRC-32 (zlib's, as MCAP uses) of ``data``, continuing ``value``: ISA-L's, several times as fast as zlib's, when installed."""
    try:
        from isal.isal_zlib import crc32 as fast
    except ImportError:  # pragma: no cover - isal is a dependency; zlib gives the same numbers
        return zlib.crc32(data, value)
    return fast(data, value)


class UnsupportedChunk(Exception):
    """A chunk compressed with an algorithm this reader does not have."""


def decompress(chunk: Chunk, *, lent: LentArrays | None = None) -> np.ndarray:
    """The records of a chunk as a byte array, checked against the chunk's CRC when it has one.

    With ``lent``, zstd chunks are decompressed into an array it lends (the view returned).

    Raises:
        IncompleteChunk: the data is cut short or does not decompress.
        CorruptRecord: an absurd uncompressed size, or records whose CRC differs.
        UnsupportedChunk: an unsupported compression.

    """
    if chunk.uncompressed_size > MAX_CHUNK_BYTES:
        raise CorruptRecord(f"it claims {chunk.uncompressed_size} uncompressed bytes (at most {MAX_CHUNK_BYTES} are read)")
    longer = False
    try:
        if chunk.compression == "zstd":
            decompressor = getattr(_LOCAL, "zstd", None)
            if decompressor is None:
                import zstandard

                decompressor = _LOCAL.zstd = zstandard.ZstdDecompressor()
            if lent is None:
                data = decompressor.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
            else:
                data, longer = _zstd_into(decompressor, chunk.data, lent.lend(chunk.uncompressed_size),
                                          chunk.uncompressed_size)
        elif chunk.compression == "lz4":
            import lz4.frame

            data = lz4.frame.decompress(chunk.data)
        elif chunk.compression == "":
            data = chunk.data
        else:
            raise UnsupportedChunk(f"unsupported chunk compression {chunk.compression!r} (zstd, lz4 or none are read)")
    except UnsupportedChunk:
        raise
    except Exception as err:  # zstandard.ZstdError, lz4's RuntimeError
        raise IncompleteChunk(f"its data does not decompress ({_reason(err)})") from err
    if longer:
        raise IncompleteChunk(f"its data decompresses to more than the {chunk.uncompressed_size} bytes it claims")
    if len(data) != chunk.uncompressed_size:
        raise IncompleteChunk(f"its data decompresses to {len(data)} bytes instead of {chunk.uncompressed_size}")
    if chunk.uncompressed_crc:
        found = crc32(data)
        if found != chunk.uncompressed_crc:
            raise CorruptRecord(f"its CRC is {found:#010x}, the chunk says {chunk.uncompressed_crc:#010x}")
    return data if isinstance(data, np.ndarray) else np.frombuffer(data, np.uint8)


def _zstd_into(decompressor, data, out: np.ndarray, size: int) -> tuple[np.ndarray, bool]:
    """``data`` (one zstd frame) decompressed into ``out[:size]``: that view (shorter when the frame is), and whether the frame holds more."""
    view = out.data[:size]
    filled = 0
    with decompressor.stream_reader(data) as reader:
        while filled < size:
            more = reader.readinto(view[filled:])
            if not more:
                break
            filled += more
        del view
        longer = filled == size and bool(reader.read(1))
    return out[:filled], longer


def walk_chunk(buffer: np.ndarray, sink: RecordSink, *, compiled: bool = False, indexes: Sequence[bytes] = (),
               compiled_index: bool = False, table: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> None:
    """Walk the records of a decompressed chunk.

    The record boundaries come from :func:`record_boundaries` (``compiled``: the compiled
    walk from the first record; ``indexes``: the chunk's MessageIndex records), whatever the mix of record
    sizes, unless ``table`` already holds them; schema and channel records are parsed by mcap and handed over first, then every
    message record in one vectorised batch. Records of other channels are handed over as
    offsets only: what the sink does not decode costs nothing more.

    Raises:
        CorruptRecord: a record's length runs past the chunk's end (nothing is handed over).

    """
    if table is None:
        table = record_boundaries(buffer, compiled=compiled, indexes=indexes, compiled_index=compiled_index)
    opcodes, starts, lengths = table
    if opcodes.size and not (opcodes != Opcode.MESSAGE).any():  # messages only, the usual chunk: no masks to take
        sink.messages(buffer, starts, lengths)
        return
    for k in np.flatnonzero((opcodes == Opcode.SCHEMA) | (opcodes == Opcode.CHANNEL)).tolist():
        opcode, at = int(opcodes[k]), int(starts[k])
        parsed = _parse(opcode, buffer[at + RECORD_HEADER:at + RECORD_HEADER + int(lengths[k])].tobytes())
        (sink.schema if opcode == Opcode.SCHEMA else sink.channel)(parsed)
    messages = opcodes == Opcode.MESSAGE
    if messages.any():
        sink.messages(buffer, starts[messages], lengths[messages])


_NUMPY_RUNS = 16  # runs of equal-size records walked with numpy before the compiled walk takes over
_LONG_RUN = 256  # records: a shorter run hands the rest of the chunk to the compiled walk
MESSAGE_BODY = MESSAGE_HEADER - RECORD_HEADER  # the least body of a Message record [bytes]
_CORRUPT = {
    "overrun": "its length runs past the end of the chunk's records",
    "short": f"a Message record shorter than its {MESSAGE_BODY}-byte header",
    "trailing": f"fewer than {RECORD_HEADER} bytes left after the last record",
}


def record_boundaries(buffer: np.ndarray, *, compiled: bool = False, indexes: Sequence[bytes] = (),
                      compiled_index: bool = False) -> tuple[
        np.ndarray, np.ndarray, np.ndarray]:
    """Opcode, byte offset and length field of every record of a decompressed chunk ``(k,)`` each.

    With the chunk's MessageIndex record bodies (``indexes``), the records start where they
    say, checked by :func:`indexed_boundaries` to be exactly what a walk from the first record
    finds. Otherwise (no index, or one that does not add up): a chunk of one topic is a few
    runs of equal-size message records, each found with one vectorised check; when the runs
    are short (topics of other sizes interleaved), or with ``compiled`` from the start (large
    files, where numba's start-up is paid back), the chunk is walked by
    :func:`inertia_study.io.codecs.record_walk.record_table` (numba is imported only then).
    ``compiled_index``: the indexes are checked in one compiled pass (larger files still).

    Raises:
        CorruptRecord: a record that runs past the end, a message record shorter than its
            header, or bytes left over after the last record.

    """
    if indexes:
        table = indexed_boundaries(buffer, indexes, compiled=compiled_index)
        if table is not None:
            return table
    size, position = len(buffer), 0
    runs: list[tuple[int, int, int, int]] = []  # opcode, start, length, count
    for _ in range(0 if compiled else _NUMPY_RUNS):
        if position + RECORD_HEADER > size:
            break
        opcode = int(buffer[position])
        length = int(buffer[position + 1:position + RECORD_HEADER].view("<u8")[0])
        if length > size - position - RECORD_HEADER:
            raise _corrupt("overrun", position, size)
        if opcode == Opcode.MESSAGE and length < MESSAGE_BODY:
            raise _corrupt("short", position, size)
        run = _run_length(buffer, position, length, size) if opcode == Opcode.MESSAGE else 1
        runs.append((opcode, position, length, run))
        position += run * (RECORD_HEADER + length)
        if run < _LONG_RUN:
            break  # sizes change often here: the compiled walk does the rest
    opcodes = [np.full(run, opcode, np.uint8) for opcode, _, _, run in runs]
    starts = [at + (RECORD_HEADER + length) * np.arange(run, dtype=np.int64) for _, at, length, run in runs]
    lengths = [np.full(run, length, np.int64) for _, _, length, run in runs]
    if position + RECORD_HEADER <= size:
        from inertia_study.io.codecs import record_walk

        rest, at, more, status, offset = record_walk.record_table(
            buffer[position:], header=RECORD_HEADER, opcode=int(Opcode.MESSAGE), least=MESSAGE_BODY)
        if status != record_walk.COMPLETE:
            why = {record_walk.OVERRUN: "overrun", record_walk.SHORT: "short", record_walk.TRAILING: "trailing"}
            raise _corrupt(why[status], position + offset, size)
        opcodes.append(rest)
        starts.append(at + position)
        lengths.append(more)
    elif position != size:
        raise _corrupt("trailing", position, size)
    if not opcodes:
        return np.zeros(0, np.uint8), np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(opcodes), np.concatenate(starts), np.concatenate(lengths)


def index_offsets(body: bytes) -> np.ndarray | None:
    """The message offsets of one MessageIndex record body (channel id, then ``(log_time, offset)`` pairs), or None.

    None when the body is not a well-formed MessageIndex (its pairs do not fill it).
    """
    if len(body) < 6:
        return None
    (pairs,) = struct.unpack_from("<I", body, 2)
    if pairs % 16 or 6 + pairs != len(body):
        return None
    return np.frombuffer(body, "<u8", offset=6).reshape(-1, 2)[:, 1]


def indexed_boundaries(buffer: np.ndarray, indexes: Sequence[bytes], *, compiled: bool = False) -> tuple[
        np.ndarray, np.ndarray, np.ndarray] | None:
    """:func:`record_boundaries` from where the MessageIndex records say the messages start, or None.

    Every indexed offset's record header is read at once (with ``compiled``, in one compiled
    pass: :func:`inertia_study.io.codecs.record_walk.indexed_table`, the same table); the
    records must then follow each
    other without overlap from byte 0 to the end of the chunk, each starting where the
    previous one ends, as a walk from the first record would find them. The few records
    no index names (schemas and channels) are walked where they lie between. When anything
    does not add up (an index missing, cut short, pointing elsewhere, or too many records
    between indexed ones) the answer is None and the caller walks the chunk: so a wrong index
    cannot change what is read, nor hide a corrupt record.
    """
    found = []
    for body in indexes:
        offsets = index_offsets(body)
        if offsets is None:
            return None
        found.append(offsets)
    size = len(buffer)
    if compiled:
        from inertia_study.io.codecs import record_walk

        table = record_walk.indexed_table(buffer, found, header=RECORD_HEADER, opcode=int(Opcode.MESSAGE),
                                          least=MESSAGE_BODY)
        if table is None:
            return None
        starts, opcodes, lengths, gaps = table
    else:
        starts = np.concatenate(found) if len(found) > 1 else found[0]
        if not starts.size or int(starts.max()) > size - RECORD_HEADER:
            return None
        starts = np.sort(starts).astype(np.int64)
        opcodes = buffer[starts]
        lengths = gather(buffer, starts, 1, 1, "<u8")[:, 0]
        if np.any(lengths > size) or np.any((opcodes == Opcode.MESSAGE) & (lengths < MESSAGE_BODY)):
            return None
        lengths = lengths.astype(np.int64)
    if compiled and not gaps.size:
        return opcodes, starts, lengths
    ends = starts + RECORD_HEADER + lengths
    bounds = np.concatenate([[0], ends])  # where each record ends, or the chunk starts
    nexts = np.concatenate([starts, [size]])  # where the next indexed record starts, or the chunk ends
    if not compiled:
        if np.any(bounds > nexts):
            return None  # overlapping records: not what a walk finds
        gaps = np.flatnonzero(bounds != nexts)
    if not gaps.size:
        return opcodes, starts, lengths
    extra: list[tuple[int, int, int]] = []
    for k in gaps.tolist():
        records = _walk_between(buffer, int(bounds[k]), int(nexts[k]))
        if records is None or len(extra) + len(records) > _UNINDEXED:
            return None
        extra += records
    at = np.array([start for start, _, _ in extra], np.int64)
    order = np.argsort(np.concatenate([starts, at]), kind="stable")
    return (np.concatenate([opcodes, np.array([op for _, op, _ in extra], np.uint8)])[order],
            np.concatenate([starts, at])[order],
            np.concatenate([lengths, np.array([n for _, _, n in extra], np.int64)])[order])


_UNINDEXED = 64  # records between indexed ones walked one by one; more and the whole chunk is walked


def _walk_between(buffer: np.ndarray, position: int, end: int) -> list[tuple[int, int, int]] | None:
    """``(start, opcode, length)`` of the records from ``position`` exactly to ``end``, or None (at most :data:`_UNINDEXED`)."""
    records: list[tuple[int, int, int]] = []
    while position < end:
        if position + RECORD_HEADER > end or len(records) == _UNINDEXED:
            return None
        opcode, length = struct.unpack_from("<BQ", buffer.data, position)
        if length > end - position - RECORD_HEADER or (opcode == Opcode.MESSAGE and length < MESSAGE_BODY):
            return None
        records.append((position, opcode, length))
        position += RECORD_HEADER + length
    return records


def _corrupt(why: str, offset: int, size: int) -> CorruptRecord:
    return CorruptRecord(f"its record at byte {offset} of {size} uncompressed bytes is corrupt: {_CORRUPT[why]}")


def _run_length(buffer: np.ndarray, position: int, length: int, size: int) -> int:
    """How many message records of ``length`` follow each other from ``position`` (all within ``size``)."""
    record = RECORD_HEADER + length
    run, batch = 1, 16
    while True:
        candidates = position + record * np.arange(run, min(run + batch, (size - position) // record))
        if not candidates.size:
            return run
        same = (buffer[candidates] == Opcode.MESSAGE) & (message_field(buffer, candidates, "length") == length)
        if not same.all():
            return run + int(np.argmin(same))
        run += len(candidates)
        batch *= 4


def iter_records(handle: BinaryIO, size: int) -> Iterator[tuple[int, int, bytes]]:
    """``(opcode, file offset, record bytes)`` of each complete top-level record after the magic.

    ``handle`` is positioned after the magic of a file of ``size`` bytes; the walk stops at
    the first record cut short (a killed writer's last one), without reading it.
    """
    position = len(MAGIC)
    while True:
        head = handle.read(RECORD_HEADER)
        if len(head) < RECORD_HEADER:
            return
        opcode, length = struct.unpack("<BQ", head)
        if position + RECORD_HEADER + length > size:
            return
        body = handle.read(length)
        if len(body) < length:
            return
        yield opcode, position, head + body
        position += RECORD_HEADER + length


def parse_record(record: bytes) -> Any:
    """The mcap record class of one record's bytes (header included); None for an opcode mcap does not parse."""
    opcode = record[0]
    stream = ReadDataStream(io.BytesIO(record[RECORD_HEADER:]))
    classes: dict[int, Any] = {Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel, Opcode.CHUNK: Chunk, Opcode.METADATA: Metadata,
               Opcode.ATTACHMENT: Attachment, Opcode.HEADER: Header}
    cls = classes.get(opcode)
    return cls.read(stream) if cls is not None else None


def record_starts(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """``(opcodes, starts)`` of the records in a decompressed chunk, in order (a record cut short ends the list).

    A plain walk (one struct read per record): chunks of interleaved topics have no long runs
    of equal records for :func:`walk_chunk` to batch.
    """
    opcodes, starts = [], []
    position, size, unpack = 0, len(data), struct.Struct("<BQ").unpack_from
    while position + RECORD_HEADER <= size:
        opcode, length = unpack(data, position)
        if position + RECORD_HEADER + length > size:
            break
        opcodes.append(opcode)
        starts.append(position)
        position += RECORD_HEADER + length
    return np.array(opcodes, dtype=np.uint8), np.array(starts, dtype=np.int64)


def message_index_of(buffer: np.ndarray, starts: np.ndarray, position: int) -> tuple[bytes, dict[int, int], dict[int, int]]:
    """The MessageIndex records of a chunk's messages (records at ``starts`` of the decompressed ``buffer``).

    Returns the bytes (written at file offset ``position``), the offset of each channel's
    record and the number of messages of each channel.
    """
    channel = message_field(buffer, starts, "channel_id")
    log_time = message_field(buffer, starts, "log_time")
    parts: list[bytes] = []
    offsets: dict[int, int] = {}
    counts: dict[int, int] = {}
    for channel_id in np.unique(channel):
        mine = channel == channel_id
        data, where = message_index_records(log_time[mine], {int(channel_id): starts[mine]}, position)
        offsets.update(where)
        counts[int(channel_id)] = int(mine.sum())
        parts.append(data)
        position += len(data)
    return b"".join(parts), offsets, counts

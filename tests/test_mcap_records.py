"""The record-level MCAP module against mcap's own encoding.

io/codecs/mcap_records.py writes and walks MCAP records without mcap's Writer and reader (for
speed). Every byte it writes is compared here with what mcap's record classes and Writer
produce, so an mcap release that changes any of it fails these tests loudly.
"""

from __future__ import annotations

import io
import struct
import zlib

import mcap
import numpy as np
import pytest
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Chunk, Message, MessageIndex
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from inertia_study.io.codecs.jointstate_cdr import (
    JOINT_STATE,
    JOINT_STATE_DEFINITION,
    encode,
    joint_state_layout,
)
from inertia_study.io.codecs.mcap_bulk import BulkMcapWriter
from inertia_study.io.codecs.mcap_records import (
    MAGIC,
    MESSAGE_HEADER,
    McapVersionError,
    chunk_header,
    filled,
    message_field,
    message_index_records,
    read_linear,
    require_tested_mcap,
    sample_records,
    summary_section,
)

NAMES = ("a", "bb")
T0 = 1_700_000_000 * 10**9


def encoded(record) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


def test_the_installed_mcap_is_the_tested_one():
    require_tested_mcap()


def test_another_mcap_release_is_refused_with_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setattr(mcap, "__version__", "1.7.0")
    with pytest.raises(McapVersionError, match=r"mcap 1\.7\.0 is installed.*mcap==1\.6\.\*"):
        require_tested_mcap()
    with pytest.raises(McapVersionError):
        BulkMcapWriter(io.BytesIO())
    with pytest.raises(McapVersionError):
        read_linear(io.BytesIO(b""), 0, None)
    assert isinstance(McapVersionError("x"), ImportError)


def test_magic_and_message_header_are_mcaps():
    stream = io.BytesIO()
    writer = Writer(stream)
    writer.start()
    writer.finish()
    assert stream.getvalue()[:8] == MAGIC == stream.getvalue()[-8:]
    record = Message(channel_id=3, sequence=7, log_time=11, publish_time=13, data=b"abc")
    raw = np.frombuffer(encoded(record), np.uint8)
    assert len(raw) == MESSAGE_HEADER + 3
    expected = {"opcode": Opcode.MESSAGE, "length": len(raw) - 9, "channel_id": 3, "sequence": 7, "log_time": 11,
                "publish_time": 13}
    for name, value in expected.items():
        assert message_field(raw, np.array([0]), name)[0] == value, name


def sample(stamps, q, qd):
    """Rows of two topics' Message records, and the same records as mcap encodes them."""
    layouts = [joint_state_layout(list(NAMES), {"position": 2, "velocity": 2}), joint_state_layout([], {"position": 2})]
    records = sample_records(layouts, [1, 2])
    rows = filled(records, len(stamps))
    sec, nanosec = np.divmod(stamps, 10**9)
    for number in range(2):
        for name, value in {"sequence": np.arange(len(stamps)), "log_time": stamps, "publish_time": stamps + 5,
                            "sec": sec, "nanosec": nanosec, "position": q}.items():
            rows[f"{number}.{name}"] = value
    rows["0.velocity"] = qd
    payloads = [encode(stamps, NAMES, q, qd), encode(stamps, (), q)]
    messages = [[Message(channel_id=number + 1, sequence=k, log_time=int(stamps[k]), publish_time=int(stamps[k]) + 5,
                         data=payloads[number][k].tobytes()) for number in range(2)] for k in range(len(stamps))]
    return records, rows, messages


def test_sample_records_are_mcaps_message_records(rng):
    stamps = T0 + np.arange(4) * 1_000_003
    q, qd = rng.normal(size=(4, 2)), rng.normal(size=(4, 2))
    records, rows, messages = sample(stamps, q, qd)
    for k in range(4):
        assert rows[k:k + 1].view(np.uint8).tobytes() == b"".join(encoded(m) for m in messages[k])
    assert records.starts == [0, len(encoded(messages[0][0]))]


def test_chunk_and_message_index_records_are_mcaps():
    data = bytes(range(37))
    chunk = Chunk(compression="zstd", data=data, message_start_time=5, message_end_time=9, uncompressed_crc=0,
                  uncompressed_size=100)
    assert chunk_header(len(data), compression="zstd", start=5, end=9, uncompressed_size=100) + data == encoded(chunk)
    log_times = np.array([5, 7, 9])
    offsets = {1: np.array([0, 40, 80]), 2: np.array([20, 60, 100])}
    written, where = message_index_records(log_times, offsets, 1000)
    first = encoded(MessageIndex(1, [(5, 0), (7, 40), (9, 80)]))
    assert written == first + encoded(MessageIndex(2, [(5, 20), (7, 60), (9, 100)]))
    assert where == {1: 1000, 2: 1000 + len(first)}


def test_the_summary_section_is_what_mcaps_writer_finishes_with():
    stream = io.BytesIO()
    writer = Writer(stream, chunk_size=200)
    writer.start(profile="ros2", library="test")
    schema = writer.register_schema(JOINT_STATE, "ros2msg", JOINT_STATE_DEFINITION.encode())
    channels = [writer.register_channel(topic, "cdr", schema, {"k": topic}) for topic in ("/a", "/b")]
    writer.add_metadata("inertia_study", {"robot": "ur5"})
    writer.add_attachment(1, 2, "robot.urdf", "application/xml", b"<robot/>")
    for k in range(40):
        writer.add_message(channels[k % 2], T0 + k, bytes(k), T0 + k, sequence=k)
    writer.finish()
    data = stream.getvalue()
    summary = make_reader(io.BytesIO(data)).get_summary()
    (summary_start,) = struct.unpack_from("<Q", data, len(data) - 8 - 20)
    data_end = summary_start - 13  # the DataEnd record (opcode, length, crc) just before the summary
    assert data[data_end] == Opcode.DATA_END
    ours = summary_section(data_end, schemas=list(summary.schemas.values()), channels=list(summary.channels.values()),
                           statistics=summary.statistics, chunk_indexes=summary.chunk_indexes,
                           attachment_indexes=summary.attachment_indexes, metadata_indexes=summary.metadata_indexes)
    assert ours == data[data_end:]


def write_bulk(path, stamps, q, qd, chunks):
    records, rows, messages = sample(stamps, q, qd)
    with path.open("wb") as handle:
        writer = BulkMcapWriter(handle)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema(JOINT_STATE, "ros2msg", JOINT_STATE_DEFINITION.encode())
        for topic in ("/a", "/b"):
            writer.register_channel(topic, "cdr", schema, {"k": topic})
        writer.add_metadata("inertia_study", {"robot": "ur5"})
        writer.add_attachment("robot.urdf", "application/xml", b"<robot/>", log_time=2, create_time=1)
        for part in np.array_split(np.arange(len(stamps)), chunks):
            block = rows[part[0]:part[-1] + 1]  # a view: a structured copy would skip the bytes between fields
            step = np.arange(len(part)) * records.size
            writer.add_chunk([block.view(np.uint8)], stamps[part], {1: step + records.starts[0], 2: step + records.starts[1]})
        writer.finish()
    return messages


def test_a_bulk_file_reads_back_like_one_mcaps_writer_wrote(tmp_path, rng):
    stamps = T0 + np.arange(50) * 1_000_000
    q, qd = rng.normal(size=(50, 2)), rng.normal(size=(50, 2))
    messages = write_bulk(tmp_path / "bulk.mcap", stamps, q, qd, chunks=3)
    data = (tmp_path / "bulk.mcap").read_bytes()
    list(StreamReader(io.BytesIO(data), validate_crcs=True).records)  # every record parses, in order
    reader = make_reader(io.BytesIO(data))
    summary = reader.get_summary()
    stats = summary.statistics
    assert (stats.message_count, stats.channel_message_counts, stats.chunk_count) == (100, {1: 50, 2: 50}, 3)
    assert (stats.message_start_time, stats.message_end_time) == (int(stamps[0]), int(stamps[-1]))
    assert [(m.name, m.metadata) for m in reader.iter_metadata()] == [("inertia_study", {"robot": "ur5"})]
    assert [(a.name, a.data, a.log_time, a.create_time) for a in reader.iter_attachments()] == [
        ("robot.urdf", b"<robot/>", 2, 1)]
    read = [(m.channel_id, m.sequence, m.log_time, m.publish_time, m.data) for _, _, m in reader.iter_messages()]
    assert read == [(m.channel_id, m.sequence, m.log_time, m.publish_time, m.data) for pair in messages for m in pair]
    summary_start, offsets_start, crc = struct.unpack_from("<QQI", data, len(data) - 8 - 20)
    body = data[summary_start:len(data) - 8 - 29]  # the summary section, before the 29-byte Footer record
    assert crc == zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offsets_start), zlib.crc32(body))


class Collect:
    def __init__(self) -> None:
        self.schemas, self.channels, self.seen = [], [], []

    def schema(self, record) -> None:
        self.schemas.append(record.name)

    def channel(self, record) -> None:
        self.channels.append(record.topic)

    def messages(self, buffer, starts, lengths) -> None:
        assert np.all(message_field(buffer, starts, "length") == lengths)
        self.seen.extend(zip(message_field(buffer, starts, "channel_id").tolist(),
                             message_field(buffer, starts, "log_time").tolist()))


@pytest.mark.parametrize("chunked, compression", [(True, CompressionType.ZSTD), (True, CompressionType.LZ4),
                                                  (False, CompressionType.NONE)])
def test_read_linear_hands_over_every_message_and_stops_where_a_file_is_cut(tmp_path, chunked, compression):
    stream = io.BytesIO()
    writer = Writer(stream, chunk_size=300, use_chunking=chunked, compression=compression)
    writer.start()
    schema = writer.register_schema("s", "x", b"")
    channels = [writer.register_channel(topic, "cdr", schema) for topic in ("/a", "/b")]
    for k in range(60):
        writer.add_message(channels[k % 2], T0 + k, bytes(k % 7), T0 + k)
    writer.finish()
    data = stream.getvalue()
    expected = [(m.channel_id, m.log_time) for _, _, m in make_reader(io.BytesIO(data)).iter_messages(log_time_order=False)]
    sink = Collect()
    done = read_linear(io.BytesIO(data[8:]), len(data), sink)
    assert done.footer and done.data_end
    assert set(sink.schemas) == {"s"} and sorted(set(sink.channels)) == ["/a", "/b"]  # the summary repeats them
    assert sink.seen == expected
    cut = Collect()
    done = read_linear(io.BytesIO(data[8:len(data) // 2]), len(data) // 2, cut)
    assert not done.footer and 8 < done.good <= len(data) // 2
    assert cut.seen == expected[:len(cut.seen)] and 0 < len(cut.seen) < len(expected)


def test_chunks_of_many_channels_decompress_ahead(monkeypatch):
    """The read-ahead counts chunks, not the MessageIndex records after each (one per channel)."""
    from inertia_study.io.codecs import mcap_records

    stream = io.BytesIO()
    writer = Writer(stream, chunk_size=500, compression=CompressionType.ZSTD)
    writer.start()
    schema = writer.register_schema("s", "x", b"")
    channels = [writer.register_channel(f"/{k}", "cdr", schema) for k in range(6)]
    for k in range(600):
        writer.add_message(channels[k % 6], T0 + k, bytes(20), T0 + k)
    writer.finish()
    data = stream.getvalue()
    events = []

    class Pool(mcap_records.ThreadPoolExecutor):
        def submit(self, *args, **kwargs):
            events.append("submit")
            return super().submit(*args, **kwargs)

    walk = mcap_records.walk_chunk
    monkeypatch.setattr(mcap_records, "ThreadPoolExecutor", Pool)
    monkeypatch.setattr(mcap_records, "walk_chunk", lambda *args, **kwargs: events.append("walk") or walk(*args, **kwargs))
    sink = Collect()
    read_linear(io.BytesIO(data[8:]), len(data), sink)
    assert events.count("walk") > 2 * mcap_records._AHEAD  # enough chunks to tell
    assert events.index("walk") == mcap_records._AHEAD  # as many chunks submitted as the read-ahead allows
    assert len(sink.seen) == 600


def _many_chunks(compression=CompressionType.ZSTD) -> bytes:
    """An MCAP file of 80 chunks, three channels whose messages have different sizes and contents."""
    stream = io.BytesIO()
    writer = Writer(stream, chunk_size=400, compression=compression)
    writer.start()
    schema = writer.register_schema("s", "x", b"")
    channels = [writer.register_channel(f"/{k}", "cdr", schema) for k in range(3)]
    for k in range(1200):
        writer.add_message(channels[k % 3], T0 + k, bytes([k % 251]) * (5 + k % 3 * 40), T0 + k)
    writer.finish()
    return stream.getvalue()


class KeepViews(Collect):
    """Keeps a view of every chunk handed over, and a copy of its bytes then."""

    def __init__(self) -> None:
        super().__init__()
        self.views, self.copies = [], []

    def messages(self, buffer, starts, lengths) -> None:
        super().messages(buffer, starts, lengths)
        self.views.append(buffer[starts[0]:])
        self.copies.append(buffer[starts[0]:].copy())


def test_chunk_arrays_are_lent_again_and_a_kept_view_is_never_overwritten(monkeypatch):
    """Chunks are read and decompressed into arrays lent from chunk to chunk (no page faults of fresh
    ones), the same records; an array a sink still holds a view of is not lent again."""
    from inertia_study.io.codecs import mcap_records

    data = _many_chunks()
    made = []

    class Counting(mcap_records.LentArrays):
        def __init__(self) -> None:
            super().__init__()
            made.append(self)

    monkeypatch.setattr(mcap_records, "LentArrays", Counting)
    expected = [(m.channel_id, m.log_time) for _, _, m in make_reader(io.BytesIO(data)).iter_messages(log_time_order=False)]
    sink = Collect()
    done = read_linear(io.BytesIO(data[8:]), len(data), sink)
    assert sink.seen == expected and done.chunks >= 60
    bodies, records = made  # compressed bytes, records: each pool about as many arrays as chunks in flight
    assert max(bodies.fresh, records.fresh) <= mcap_records._AHEAD + mcap_records.DECOMPRESS_THREADS + 2 < done.chunks
    keeper = KeepViews()
    done = read_linear(io.BytesIO(data[8:]), len(data), keeper)
    assert keeper.seen == expected
    assert made[3].fresh >= done.chunks  # every chunk's records in a fresh array: each is still viewed
    assert all(np.array_equal(view, copy) for view, copy in zip(keeper.views, keeper.copies))


@pytest.mark.parametrize("compression", [CompressionType.LZ4, CompressionType.NONE])
def test_chunks_not_decompressed_into_lent_arrays_read_the_same(compression):
    data = _many_chunks(compression)
    expected = [(m.channel_id, m.log_time) for _, _, m in make_reader(io.BytesIO(data)).iter_messages(log_time_order=False)]
    sink = KeepViews()
    read_linear(io.BytesIO(data[8:]), len(data), sink)
    assert sink.seen == expected
    assert all(np.array_equal(view, copy) for view, copy in zip(sink.views, sink.copies))


def test_a_zstd_frame_of_another_size_than_its_chunk_says_is_refused():
    import zstandard

    from inertia_study.io.codecs.mcap_records import CorruptRecord, IncompleteChunk, LentArrays, decompress

    records = bytes(range(200)) * 5
    frame = zstandard.ZstdCompressor().compress(records)
    for claimed, found in ((999, "more than the 999 bytes it claims"), (1001, "1000 bytes instead of 1001")):
        chunk = Chunk(message_start_time=0, message_end_time=0, uncompressed_size=claimed, uncompressed_crc=0,
                      compression="zstd", data=frame)
        with pytest.raises(IncompleteChunk, match=found):
            decompress(chunk, lent=LentArrays())
        with pytest.raises(IncompleteChunk, match=f"instead of {claimed}"):
            decompress(chunk)  # zstd's one-shot call: the frame's own size
    chunk = Chunk(message_start_time=0, message_end_time=0, uncompressed_size=1000, uncompressed_crc=zlib.crc32(records),
                  compression="zstd", data=frame)
    assert decompress(chunk, lent=LentArrays()).tobytes() == records == decompress(chunk).tobytes()
    with pytest.raises(CorruptRecord, match="CRC"):
        decompress(Chunk(message_start_time=0, message_end_time=0, uncompressed_size=1000, uncompressed_crc=1,
                         compression="zstd", data=frame), lent=LentArrays())


@pytest.mark.parametrize("sizes", [(5,), (5, 9), (0, 3, 250, 17)])
def test_record_boundaries_numpy_and_compiled_agree_with_mcap(sizes):
    """The runs of equal sizes (numpy) and the compiled walk give the records mcap's own reader finds."""
    from inertia_study.io.codecs.mcap_records import record_boundaries

    stream = io.BytesIO()
    writer = Writer(stream, chunk_size=1 << 30, compression=CompressionType.NONE)
    writer.start()
    schema = writer.register_schema("s", "x", b"")
    channels = [writer.register_channel(f"/{k}", "cdr", schema) for k in range(len(sizes))]
    for k in range(3000):
        which = k % len(sizes)
        wobble = k % 2 * (k % 7 == 0) if len(sizes) > 1 else 0
        writer.add_message(channels[which], T0 + k, bytes(sizes[which] + wobble), T0 + k)
    writer.finish()
    chunk = next(r for r in StreamReader(io.BytesIO(stream.getvalue()), emit_chunks=True).records if isinstance(r, Chunk))
    buffer = np.frombuffer(chunk.data, np.uint8)
    expected, at = [], 0
    while at < len(buffer):
        opcode, length = struct.unpack_from("<BQ", buffer, at)
        expected.append((opcode, at, length))
        at += 9 + length
    for compiled in (False, True):
        opcodes, starts, lengths = record_boundaries(buffer, compiled=compiled)
        assert list(zip(opcodes.tolist(), starts.tolist(), lengths.tolist())) == expected


def test_a_corrupt_chunk_stops_the_walk_with_a_reason(tmp_path):
    from inertia_study.io.codecs.mcap_records import CorruptRecord, record_boundaries

    records = b"".join(struct.pack("<BQ", Opcode.MESSAGE, 22 + k) + bytes(22 + k) for k in range(40))
    for compiled in (False, True):
        with pytest.raises(CorruptRecord, match="past the end"):
            record_boundaries(np.frombuffer(records[:-1], np.uint8), compiled=compiled)
        short = records + struct.pack("<BQ", Opcode.MESSAGE, 3) + bytes(3)
        with pytest.raises(CorruptRecord, match="shorter than its 22-byte header"):
            record_boundaries(np.frombuffer(short, np.uint8), compiled=compiled)
        with pytest.raises(CorruptRecord, match="fewer than 9 bytes left"):
            record_boundaries(np.frombuffer(records + b"\x05\x00", np.uint8), compiled=compiled)


def _chunk_and_indexes(sizes):
    """The records of one chunk that mcap's writer wrote (schema and channels inside it), and its MessageIndex bodies."""
    stream = io.BytesIO()
    writer = Writer(stream, chunk_size=1 << 30, compression=CompressionType.NONE)
    writer.start()
    schema = writer.register_schema("s", "x", b"")
    channels = [writer.register_channel(f"/{k}", "cdr", schema) for k in range(len(sizes))]
    for k in range(2000):
        which = k % len(sizes) if k % 5 else 0
        writer.add_message(channels[which], T0 + k, bytes(sizes[which] + k % 3), T0 + k)
    writer.finish()
    records = list(StreamReader(io.BytesIO(stream.getvalue()), emit_chunks=True).records)
    chunk = next(r for r in records if isinstance(r, Chunk))
    indexes = [encoded(r)[9:] for r in records if isinstance(r, MessageIndex)]
    return np.frombuffer(chunk.data, np.uint8), indexes


@pytest.mark.parametrize("sizes", [(5,), (5, 90), (0, 3, 250, 17)])
def test_the_message_indexes_give_the_records_a_walk_finds(sizes):
    """With a chunk's MessageIndex records, the table of records is the walk's; a wrong index changes nothing."""
    from inertia_study.io.codecs.mcap_records import indexed_boundaries, record_boundaries

    buffer, indexes = _chunk_and_indexes(sizes)
    walked = record_boundaries(buffer, compiled=True)
    assert len(indexes) == len(sizes)
    for table in (indexed_boundaries(buffer, indexes), record_boundaries(buffer, indexes=indexes)):
        assert table is not None
        assert all(np.array_equal(a, b) for a, b in zip(table, walked))
    first = struct.unpack_from("<Q", indexes[0], 6 + 8)[0]

    def with_offset(body, k, value):
        return body[:6 + 16 * k + 8] + struct.pack("<Q", value) + body[6 + 16 * k + 16:]

    def first_pairs(body, n):
        return body[:2] + struct.pack("<I", 16 * n) + body[6:6 + 16 * n]

    wrong = [
        [first_pairs(indexes[0], 100)] + indexes[1:],  # some messages not indexed
        indexes[:-1] if len(indexes) > 1 else [],  # a channel's index missing (or none)
        [with_offset(indexes[0], 0, first + 1)] + indexes[1:],  # pointing inside a record
        [with_offset(indexes[0], 1, first)] + indexes[1:],  # the same record twice
        [indexes[0][:-3]] + indexes[1:],  # cut short
        [with_offset(indexes[0], 0, len(buffer) + 100)] + indexes[1:],  # past the end
    ]
    for bad in wrong:
        assert not bad or indexed_boundaries(buffer, bad) is None
        assert all(np.array_equal(a, b) for a, b in zip(record_boundaries(buffer, indexes=bad), walked))


@pytest.mark.parametrize("sizes", [(5,), (5, 90), (0, 3, 250, 17)])
def test_the_compiled_index_check_gives_the_numpy_table(sizes):
    """The compiled pass over the indexed offsets gives numpy's table, and refuses the same wrong indexes."""
    from inertia_study.io.codecs.mcap_records import indexed_boundaries

    buffer, indexes = _chunk_and_indexes(sizes)
    expected = indexed_boundaries(buffer, indexes)
    found = indexed_boundaries(buffer, indexes, compiled=True)
    assert expected is not None and found is not None
    assert all(np.array_equal(a, b) and a.dtype == b.dtype for a, b in zip(expected, found))
    first = struct.unpack_from("<Q", indexes[0], 6 + 8)[0]
    moved = indexes[0][:6 + 8] + struct.pack("<Q", first + 1) + indexes[0][6 + 16:]
    twice = indexes[0][:6 + 16 + 8] + struct.pack("<Q", first) + indexes[0][6 + 32:]
    past = indexes[0][:6 + 8] + struct.pack("<Q", len(buffer) + 100) + indexes[0][6 + 16:]
    huge = indexes[0][:6 + 8] + struct.pack("<Q", 2**64 - 1) + indexes[0][6 + 16:]
    for body in (moved, twice, past, huge):
        bad = [body] + indexes[1:]
        assert indexed_boundaries(buffer, bad) is None
        assert indexed_boundaries(buffer, bad, compiled=True) is None


def test_compiled_fill_writes_the_bytes_of_a_structured_assignment():
    """record_fill stores sequence, times and the float64 array where numpy's field assignment puts them."""
    from inertia_study.io.codecs.mcap_records import filled, sample_records
    from inertia_study.io.codecs.multiarray_cdr import multiarray_layout
    from inertia_study.io.codecs.record_fill import fill_messages

    rng = np.random.default_rng(3)
    records = sample_records([multiarray_layout(5, "a"), multiarray_layout(21, "link")], [3, 7])
    k = 257
    ns = np.cumsum(rng.integers(1, 10**6, k)) + (1 << 41)
    values = rng.normal(size=(k, 36))
    columns = np.sort(rng.choice(36, 21, replace=False))
    first = 2**32 - 100  # the sequence wraps
    expected, found = filled(records, k), filled(records, k)
    for number, (data, cols) in enumerate([(values[:, :5], None), (values, columns)]):
        expected[f"{number}.log_time"] = ns
        expected[f"{number}.publish_time"] = ns
        expected[f"{number}.sequence"] = (first + np.arange(k)) & 0xFFFFFFFF
        expected[f"{number}.data"] = data if cols is None else data[:, cols]
        fill_messages(found, prefix=f"{number}.", ns=ns, first_sequence=first, values=data, columns=cols)
    assert found.tobytes() == expected.tobytes()

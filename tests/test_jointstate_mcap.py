"""rosbag2 JointState MCAP files, written by mcap_ros2 (the real rosbag2 format) and read back."""

from __future__ import annotations

import io
import re
import struct
import zlib

import numpy as np
import pytest
import zstandard
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Chunk, DataEnd, Footer
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer

from inertia_study.errors import TrajectoryError
from inertia_study.io.codecs.jointstate_cdr import encode
from inertia_study.io.readers.jointstate_mcap import read_recording
from inertia_study.io.writers.jointstate_mcap import write_jointstate_mcap
from inertia_study.trajectory.recorded import recording_trajectory
from inertia_study.trajectory.trajectory import make_trajectory

# sensor_msgs/msg/JointState as rosbag2 stores it: the root definition, then each dependency
# after a line of 80 '=' and 'MSG: pkg/Type' (written out here, independently of the package)
JOINT_STATE_MSGDEF = """\
# This is a message that holds data to describe the state of a set of torque controlled joints.
std_msgs/Header header

string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
# Standard metadata for higher-level stamped data types.
builtin_interfaces/Time stamp

# Transform frame with which this data is associated.
string frame_id
================================================================================
MSG: builtin_interfaces/Time
# This message communicates ROS Time defined here:
int32 sec
uint32 nanosec
"""
STRING_MSGDEF = "string data\n"
JOINTS = ("j1", "j2", "j3")
T0 = 1_700_000_000 * 10**9  # [ns]


def motion(t):
    w = np.array([1.0, 2.0, 3.0])
    return np.sin(w * t[:, None]), w * np.cos(w * t[:, None])


def joint_state(stamp_ns, names, position, velocity=(), frame_id=""):
    return {
        "header": {"stamp": {"sec": int(stamp_ns // 10**9), "nanosec": int(stamp_ns % 10**9)}, "frame_id": frame_id},
        "name": list(names), "position": [float(x) for x in position],
        "velocity": [float(x) for x in velocity], "effort": [],
    }


def write_bag(path, messages, *, topic="/joint_states", chunk_size=1024 * 1024, extra_topics=()):
    """``messages``: (header stamp [ns], log time [ns], message dict) in the order written."""
    with path.open("wb") as handle:
        writer = Writer(handle, chunk_size=chunk_size)
        schema = writer.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_MSGDEF)
        for other, kind in extra_topics:
            if kind == "string":
                s = writer.register_msgdef("std_msgs/msg/String", STRING_MSGDEF)
                writer.write_message(other, s, {"data": "hello"}, log_time=T0)
            else:
                writer.write_message(other, schema, joint_state(T0, JOINTS, [0, 0, 0]), log_time=T0)
        for _, log_ns, message in messages:
            writer.write_message(topic, schema, message, log_time=log_ns)
        writer.finish()
    return path


def smooth_bag(path, samples=400, period=0.005, names=JOINTS, velocity=True, **kwargs):
    t = np.arange(samples) * period
    q, qd = motion(t)
    stamps = T0 + np.round(t * 1e9).astype(np.int64)
    messages = [(s, s + 2_000_000, joint_state(s, names, q[k], qd[k] if velocity else ())) for k, s in enumerate(stamps)]
    return write_bag(path, messages, **kwargs), t, q, qd


def read(path, joints=JOINTS, **kwargs):
    topic = kwargs.pop("topic", None)
    return recording_trajectory(read_recording(path, topic), joints, **kwargs)


def test_round_trip_positions_velocities_and_stamps(tmp_path):
    path, t, q, qd = smooth_bag(tmp_path / "a.mcap")
    tr = read(path)
    np.testing.assert_array_equal(tr.q, q)
    np.testing.assert_array_equal(tr.qd, qd)
    np.testing.assert_allclose(tr.t, t, atol=1e-12)
    assert tr.derivatives.startswith("qd from the messages")
    assert tr.notes == ()
    assert "(/joint_states)" in tr.source
    # qdd derived from qd by the documented local cubic fit: exact up to O(h^3) here
    np.testing.assert_allclose(tr.qdd, -np.array([1, 4, 9]) * q, atol=2e-4)


def test_subset_in_any_order_extra_joints_and_fix(tmp_path):
    t = np.arange(50) * 0.01
    q, qd = motion(t)
    names = ("extra_b", "j3", "j1", "extra_a")
    messages = [(T0 + k * 10**7, T0 + k * 10**7, joint_state(T0 + k * 10**7, names, [9, q[k, 2], q[k, 0], 8])) for k in range(50)]
    path = write_bag(tmp_path / "b.mcap", messages)
    with pytest.raises(TrajectoryError, match=r"model joint\(s\) j2 never appear.*give fix JOINT=VALUE"):
        read(path)
    tr = read(path, fix={"j2": 0.25})
    np.testing.assert_array_equal(tr.q[:, 0], q[:, 0])
    np.testing.assert_array_equal(tr.q[:, 1], 0.25)
    np.testing.assert_array_equal(tr.q[:, 2], q[:, 2])
    assert [n for n in tr.notes if "ignored" in n] == ["ignored joint(s) the model lacks: extra_a, extra_b"]
    assert tr.derivatives.startswith("qd and qdd derived from the positions")


def test_joints_split_over_messages_are_merged(tmp_path):
    t = np.arange(200) * 0.005
    q, _ = motion(t)
    messages = []
    for k in range(200):
        s = T0 + k * 5_000_000
        messages.append((s, s, joint_state(s, ("j1", "j2"), q[k, :2])))
        messages.append((s + 1_000_000, s, joint_state(s + 1_000_000, ("j3",), [q[k, 2]])))
    tr = read(write_bag(tmp_path / "split.mcap", messages))
    assert any("interpolated linearly" in n for n in tr.notes)
    # t = 0 at the first stamp where every joint is known (the first j3 message, 1 ms late);
    # between its own samples a joint is interpolated linearly: error <= h^2/8 max|q''|
    np.testing.assert_allclose(tr.q[:, 0], np.sin(tr.t + 0.001), atol=0.005**2 / 8 * 1 + 1e-12)
    np.testing.assert_allclose(tr.q[:, 1], np.sin(2 * (tr.t + 0.001)), atol=0.005**2 / 8 * 4 + 1e-12)
    np.testing.assert_allclose(tr.q[:, 2], np.sin(3 * tr.t), atol=0.005**2 / 8 * 9 + 1e-12)
    np.testing.assert_array_equal(tr.q[::2, 2], q[: len(tr.q[::2]), 2])  # at its own stamps: exact


def test_header_or_log_time(tmp_path):
    t = np.arange(100) * 0.01
    q, _ = motion(t)
    messages = [(0, T0 + k * 10**7, joint_state(0, JOINTS, q[k])) for k in range(100)]  # header stamps zero
    path = write_bag(tmp_path / "zero.mcap", messages)
    tr = read(path)
    np.testing.assert_allclose(tr.t, t, atol=1e-12)
    assert "header stamps are zero in all messages: using the log time" in tr.notes
    with pytest.raises(TrajectoryError, match="zero header stamp.*time='log'") as err:
        read(path, time="header")
    assert err.value.spelled({"time": "--time"}).endswith("(use --time log)")  # as the CLI prints it
    # both present: header by default, log time on request
    messages = [(T0 + k * 10**7, T0 + 3 * k * 10**7, joint_state(T0 + k * 10**7, JOINTS, q[k])) for k in range(100)]
    path = write_bag(tmp_path / "both.mcap", messages)
    np.testing.assert_allclose(read(path).t, t, atol=1e-12)
    np.testing.assert_allclose(read(path, time="log").t, 3 * t, atol=1e-12)


def test_out_of_order_duplicates_and_gaps(tmp_path):
    t = np.arange(300) * 0.005
    t = np.concatenate([t[:150], t[150:] + 0.5])  # a 0.5 s gap
    q, qd = motion(t)
    order = np.arange(300)
    order[[10, 11]] = order[[11, 10]]  # two messages swapped
    messages = []
    for k in order:
        s = T0 + int(round(t[k] * 1e9))
        messages.append((s, s, joint_state(s, JOINTS, q[k], qd[k])))
        if k == 20:
            messages.append((s, s, joint_state(s, JOINTS, q[k] + 1.0, qd[k])))  # same stamp again
    tr = read(write_bag(tmp_path / "c.mcap", messages))
    assert tr.samples == 300
    np.testing.assert_array_equal(tr.q, q)  # sorted, the first of the duplicates kept
    assert "1 message(s) out of time order: sorted" in tr.notes
    assert "dropped 1 message(s) with a repeated time stamp (kept the first)" in tr.notes
    gap = [n for n in tr.notes if "gap" in n]
    assert gap and gap[0].startswith("1 gap(s) longer than 5 x the median period (5 ms); the longest 0.505 s")


def test_resample_and_window(tmp_path):
    path, t, q, qd = smooth_bag(tmp_path / "d.mcap", samples=401, period=0.0025)
    tr = read(path, resample_period=0.01, start=0.2, end=0.8)
    np.testing.assert_allclose(tr.t, 0.2 + 0.01 * np.arange(61), atol=1e-12)
    expected, _ = motion(tr.t)
    np.testing.assert_allclose(tr.q, expected, atol=1e-5)  # linear interpolation of 2.5 ms samples
    assert any("resampled every 0.01 s" in n for n in tr.notes)
    with pytest.raises(TrajectoryError, match="window"):
        read(path, start=5.0)


def test_inconsistent_or_missing_velocities_are_derived(tmp_path):
    t = np.arange(400) * 0.005
    q, qd = motion(t)
    messages = [(T0 + k * 5_000_000, T0 + k * 5_000_000, joint_state(T0 + k * 5_000_000, JOINTS, q[k], -qd[k])) for k in range(400)]
    tr = read(write_bag(tmp_path / "sign.mcap", messages))
    assert tr.derivatives.startswith("qd and qdd derived from the positions")
    assert any("message velocities disagree with the positions" in n for n in tr.notes)
    np.testing.assert_allclose(tr.qd, qd, atol=1e-4)  # the documented derivative filter
    path, *_ = smooth_bag(tmp_path / "novel.mcap", velocity=False)
    assert read(path).derivatives.startswith("qd and qdd derived from the positions")


def test_noisy_consistent_velocities_are_kept(tmp_path, rng):
    t = np.arange(2000) * 0.001
    q, qd = motion(t)
    q = q + 1e-5 * rng.standard_normal(q.shape)  # encoder noise
    qd = qd + 1e-3 * rng.standard_normal(qd.shape)
    q[:, 1] = 0.3 + 1e-5 * rng.standard_normal(2000)  # a joint at rest
    qd[:, 1] = 0.0
    stamps = T0 + np.arange(2000) * 1_000_000
    messages = [(s, s, joint_state(s, JOINTS, q[k], qd[k])) for k, s in enumerate(stamps)]
    tr = read(write_bag(tmp_path / "noisy.mcap", messages))
    assert tr.derivatives.startswith("qd from the messages")


def test_topic_selection(tmp_path):
    path, *_ = smooth_bag(tmp_path / "e.mcap", extra_topics=[("/other_states", "joint"), ("/chatter", "string")])
    with pytest.raises(TrajectoryError, match=r"several sensor_msgs/msg/JointState topics \(/other_states, /joint_states\)"):
        read(path)
    assert read(path, topic="/joint_states").samples == 400
    with pytest.raises(TrajectoryError, match=r"topic '/chatter' is std_msgs/msg/String, not sensor_msgs/msg/JointState"):
        read(path, topic="/chatter")
    with pytest.raises(TrajectoryError, match=r"no topic '/nope' \(topics: /other_states"):
        read(path, topic="/nope")


def test_no_joint_state_topic(tmp_path):
    path = tmp_path / "s.mcap"
    with path.open("wb") as handle:
        writer = Writer(handle)
        schema = writer.register_msgdef("std_msgs/msg/String", STRING_MSGDEF)
        writer.write_message("/chatter", schema, {"data": "x"}, log_time=T0)
        writer.finish()
    with pytest.raises(TrajectoryError, match=r"no sensor_msgs/msg/JointState topic \(topics: /chatter \(std_msgs/msg/String\)\)"):
        read(path)


@pytest.mark.parametrize("bad, message", [
    ({"position": [0.1, 0.2]}, "3 names but 2 positions"),
    ({"velocity": [0.1]}, "3 names but 1 velocities"),
    ({"position": [0.1, float("nan"), 0.3]}, "position of joint 'j2' is nan at t = 0.05 s"),
])
def test_bad_messages(tmp_path, bad, message):
    t = np.arange(20) * 0.01
    q, _ = motion(t)
    messages = []
    for k in range(20):
        m = joint_state(T0 + k * 10**7, JOINTS, q[k])
        if k == 5:
            m.update(bad)
        messages.append((T0 + k * 10**7, T0 + k * 10**7, m))
    with pytest.raises(TrajectoryError, match=message):
        read(write_bag(tmp_path / "bad.mcap", messages))


def test_timestamps_zero_everywhere(tmp_path):
    messages = [(0, 0, joint_state(0, JOINTS, [0.1 * k, 0, 0])) for k in range(5)]
    with pytest.raises(TrajectoryError, match="timestamps are zero everywhere"):
        read(write_bag(tmp_path / "z.mcap", messages))


def test_not_mcap(tmp_path):
    path = tmp_path / "x.mcap"
    path.write_text("t,j1\n0,1\n")
    with pytest.raises(TrajectoryError, match="not an MCAP file"):
        read(path)


def test_truncated_file_keeps_complete_chunks(tmp_path):
    path, t, q, _ = smooth_bag(tmp_path / "full.mcap", samples=4000, chunk_size=16 * 1024)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    tr = read(cut)
    assert 1000 < tr.samples < 3000
    np.testing.assert_array_equal(tr.q, q[: tr.samples])  # every complete chunk, in order
    note = next(n for n in tr.notes if "cut short" in n)
    assert "complete chunk(s)" in note and "were lost" in note
    lost = int(note.split("the last ")[1].split(" bytes")[0])
    assert 0 < lost < 0.45 * len(data)


def test_unchunked_and_other_compressions(tmp_path):
    t = np.arange(300) * 0.004
    q, qd = motion(t)
    stamps = T0 + np.round(t * 1e9).astype(np.int64)
    payloads = encode(stamps, JOINTS, q, qd)
    for compression, chunked in ((CompressionType.NONE, False), (CompressionType.LZ4, True), (CompressionType.NONE, True)):
        path = tmp_path / f"{compression.name}-{chunked}.mcap"
        with path.open("wb") as handle:
            writer = McapWriter(handle, compression=compression, use_chunking=chunked, chunk_size=4096)
            writer.start(profile="ros2")
            schema = writer.register_schema("sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE_MSGDEF.encode())
            channel = writer.register_channel("/joint_states", "cdr", schema)
            for k, s in enumerate(stamps.tolist()):
                writer.add_message(channel, s, payloads[k].tobytes(), s)
            writer.finish()
        tr = read(path)
        np.testing.assert_array_equal(tr.q, q)
        np.testing.assert_array_equal(tr.qd, qd)


def test_encoder_matches_the_ros2_serializer(tmp_path):
    """Payloads from :func:`encode` are byte-identical to mcap_ros2's, frame id or not."""
    from mcap_ros2._dynamic import serialize_dynamic

    serialize = serialize_dynamic("sensor_msgs/msg/JointState", JOINT_STATE_MSGDEF)["sensor_msgs/msg/JointState"]
    stamps = np.array([T0 + 123, T0 + 10**9 + 7])
    q = np.array([[0.1, -0.2, 0.3], [1.0, 2.0, 3.0]])
    for frame_id, velocity in (("", None), ("base_link", q * 2)):
        rows = encode(stamps, ("a", "bb", "ccc"), q, velocity, frame_id=frame_id)
        for k in range(2):
            ref = serialize(joint_state(stamps[k], ("a", "bb", "ccc"), q[k], () if velocity is None else velocity[k], frame_id))
            assert rows[k].tobytes() == bytes(ref)


def test_writer_output_reads_back_with_the_ros2_reader(tmp_path):
    t = np.arange(30) * 0.005
    q, qd = motion(t)
    tr = make_trajectory(t, q, JOINTS, qd=qd, qdd=np.zeros_like(q), source="test")
    path = tmp_path / "w.mcap"
    write_jointstate_mcap(path, tr, topic="/arm/joint_states")
    with path.open("rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        decoded = list(reader.iter_decoded_messages())
    assert header.profile == "ros2"
    schema, channel = decoded[0].schema, decoded[0].channel
    assert schema.name == "sensor_msgs/msg/JointState" and schema.encoding == "ros2msg"
    assert channel.message_encoding == "cdr" and channel.topic == "/arm/joint_states"
    text = schema.data.decode()
    assert "=" * 80 + "\nMSG: std_msgs/Header\n" in text and "=" * 80 + "\nMSG: builtin_interfaces/Time\n" in text
    assert len(decoded) == 30
    for k, item in enumerate(decoded):
        message = item.decoded_message
        assert tuple(message.name) == JOINTS
        np.testing.assert_array_equal(message.position, q[k])
        np.testing.assert_array_equal(message.velocity, qd[k])
        stamp = message.header.stamp.sec * 10**9 + message.header.stamp.nanosec
        assert stamp == item.message.log_time == 1_767_225_600 * 10**9 + round(t[k] * 1e9)
    assert not list(tmp_path.glob(".*.tmp"))  # no temporary left behind
    assert not list(tmp_path.glob(".*.partial"))  # (the partial-name scheme of io/writers/outputs.py)


def test_two_layouts_of_the_same_joints_interleave_in_time(tmp_path):
    """Messages alternating between two frame ids (two byte layouts) come back in time order."""
    t = np.arange(100) * 0.01
    q, _ = motion(t)
    messages = [(T0 + k * 10**7, T0 + k * 10**7, joint_state(T0 + k * 10**7, JOINTS, q[k], frame_id="ab"[k % 2] * (1 + k % 2)))
                for k in range(100)]
    tr = read(write_bag(tmp_path / "two.mcap", messages))
    np.testing.assert_array_equal(tr.q, q)
    assert not any("out of time order" in n for n in tr.notes)


# -- interleaved topics, corrupt records, CRCs ------------------------------------------


def raw_bag(path, *, others=True, compression=CompressionType.ZSTD, chunk_size=4096, crcs=True, samples=500):
    """/joint_states (3 joints, velocities) alone or interleaved with topics of other sizes, as rosbag2 writes them."""
    rng = np.random.default_rng(7)
    t = np.arange(samples) * 0.002
    q, qd = motion(t)
    stamps = T0 + np.round(t * 1e9).astype(np.int64) + rng.integers(-5000, 5000, samples)
    payloads = encode(stamps, JOINTS, q, qd)
    left = encode(stamps, ("l1", "l2"), q[:, :2], None, frame_id="left_base")
    with path.open("wb") as handle:
        writer = McapWriter(handle, compression=compression, chunk_size=chunk_size, enable_crcs=crcs)
        writer.start(profile="ros2")
        schema = writer.register_schema("sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE_MSGDEF.encode())
        channel = writer.register_channel("/joint_states", "cdr", schema)
        if others:
            tf = writer.register_channel("/tf", "cdr", writer.register_schema("tf2_msgs/msg/TFMessage", "ros2msg", b""))
            arm = writer.register_channel("/left_arm/joint_states", "cdr", schema)
            camera = writer.register_channel("/camera", "cdr", writer.register_schema("sensor_msgs/msg/Image", "ros2msg", b""))
        for k, stamp in enumerate(stamps.tolist()):
            writer.add_message(channel, stamp + 1000, payloads[k].tobytes(), stamp, sequence=k)
            if others:
                writer.add_message(tf, stamp + 2000, rng.bytes(int(rng.choice([40, 104, 168]))), stamp)
                if k % 3 == 0:
                    writer.add_message(arm, stamp + 3000, left[k].tobytes(), stamp)
                if k % 50 == 0:
                    writer.add_message(camera, stamp + 4000, rng.bytes(1500), stamp)
        writer.finish()
    return path, q, qd


def test_an_interleaved_bag_reads_exactly_like_the_topic_alone(tmp_path):
    alone, q, qd = raw_bag(tmp_path / "alone.mcap", others=False)
    mixed, _, _ = raw_bag(tmp_path / "mixed.mcap")
    one, many = read_recording(alone), read_recording(mixed, "/joint_states")
    assert many.messages == one.messages == 500
    for a, b in zip(one.series, many.series, strict=True):
        assert a.names == b.names
        for name in ("header_ns", "log_ns", "position", "velocity"):
            np.testing.assert_array_equal(getattr(b, name), getattr(a, name))
    tr = read(mixed, topic="/joint_states")
    np.testing.assert_array_equal(tr.q, read(alone).q)
    np.testing.assert_array_equal(tr.q, q)
    with pytest.raises(TrajectoryError, match=r"several .*JointState topics \(/joint_states, /left_arm/joint_states\)"):
        read_recording(mixed)
    other = read_recording(mixed, "/left_arm/joint_states")
    assert other.messages == 167 and other.series[0].names == ("l1", "l2")


def chunk_offsets(data):
    """(start, end) of every top-level Chunk record, and the Chunk records."""
    found, position = [], 8
    while position + 9 <= len(data) - 8:
        opcode, length = struct.unpack_from("<BQ", data, position)
        if opcode == Opcode.CHUNK:
            found.append((position, position + 9 + length))
        position += 9 + length
    return found


def test_the_writer_writes_real_crcs(tmp_path):
    t = np.arange(3000) * 0.005
    q, qd = motion(t)
    path = tmp_path / "crc.mcap"
    write_jointstate_mcap(path, make_trajectory(t, q, JOINTS, qd=qd, qdd=np.zeros_like(q)))
    data = path.read_bytes()
    list(StreamReader(io.BytesIO(data), validate_crcs=True).records)  # raises on a wrong CRC
    records = list(StreamReader(io.BytesIO(data), emit_chunks=True).records)
    chunks = [r for r in records if isinstance(r, Chunk)]
    assert chunks and all(c.uncompressed_crc != 0 for c in chunks)
    for chunk in chunks:
        assert zlib.crc32(zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)) \
            == chunk.uncompressed_crc
    data_end = next(r for r in records if isinstance(r, DataEnd))
    start = data.rindex(b"\x0f" + struct.pack("<Q", 4) + struct.pack("<I", data_end.data_section_crc))
    assert data_end.data_section_crc == zlib.crc32(data[:start]) != 0
    assert next(r for r in records if isinstance(r, Footer)).summary_crc != 0


@pytest.mark.parametrize("compression", [CompressionType.ZSTD, CompressionType.NONE])
def test_a_bit_flip_in_a_chunk_is_an_error_with_its_byte_offset(tmp_path, compression):
    path, _, _ = raw_bag(tmp_path / "a.mcap", compression=compression)
    data = bytearray(path.read_bytes())
    start, end = chunk_offsets(data)[2]
    data[end - 40] ^= 0x10  # inside the chunk's (compressed) records
    path.write_bytes(bytes(data))
    with pytest.raises(TrajectoryError, match=rf"corrupt MCAP file: the chunk record at byte {start} is unreadable: its (CRC|data)"):
        read_recording(path, "/joint_states")


def test_absurd_lengths_are_errors_not_memory_errors(tmp_path):
    path, _, _ = raw_bag(tmp_path / "a.mcap", compression=CompressionType.NONE, crcs=False)
    clean = path.read_bytes()
    start, _ = chunk_offsets(clean)[1]
    cases = {
        "top level": (start + 1, "claims 18446744073709551615 bytes"),  # the chunk record's own length
        "uncompressed size": (start + 9 + 16, "claims 18446744073709551615 uncompressed bytes"),
        "record in a chunk": (start + 9 + 8 + 8 + 8 + 4 + 4 + 8 + 1, "past the end of the chunk's records"),
    }
    for at, message in cases.values():
        data = bytearray(clean)
        data[at:at + 8] = b"\xff" * 8
        path.write_bytes(bytes(data))
        with pytest.raises(TrajectoryError, match=rf"corrupt MCAP file: .*byte {start}.*{re.escape(message)}"):
            read_recording(path, "/joint_states")


def test_seeded_mutations_give_an_error_or_the_true_data(tmp_path):
    """Byte flips, overwritten words and cuts (fixed seeds): never another exception; with CRCs, never other numbers."""
    path, q, _ = raw_bag(tmp_path / "a.mcap", samples=300)
    clean = path.read_bytes()
    rng = np.random.default_rng(20261215)
    outcomes = {"error": 0, "same": 0, "cut": 0}
    for trial in range(120):
        data = bytearray(clean)
        kind = trial % 3
        if kind == 0:
            for at in rng.integers(8, len(data) - 8, rng.integers(1, 4)):
                data[at] ^= 1 << int(rng.integers(0, 8))
        elif kind == 1:
            at = int(rng.integers(8, len(data) - 16))
            data[at:at + 8] = rng.bytes(8)
        else:
            data = data[:int(rng.integers(8, len(data)))]
        path.write_bytes(bytes(data))
        try:
            tr = read(path, topic="/joint_states")
        except TrajectoryError:
            outcomes["error"] += 1
            continue
        if kind == 2:
            np.testing.assert_array_equal(tr.q, q[:tr.samples])  # a prefix: the complete chunks
            outcomes["cut"] += 1
        else:
            np.testing.assert_array_equal(tr.q, q)  # a CRC or a structure check caught everything else
            outcomes["same"] += 1
    assert all(outcomes.values())


def test_a_recording_in_degrees_is_refused(tmp_path):
    """Positions far beyond a full turn and the limits of a revolute joint: radians are expected."""
    from inertia_study.io.readers.robots import load_robot
    from inertia_study.io.readers.trajectories import load_trajectory

    robot = load_robot("rl15")
    t = np.arange(200) * 0.01
    q = 0.5 * np.sin(t[:, None] * np.arange(1, 7))
    for scale, ok in ((1.0, True), (np.degrees(1.0), False)):
        path = tmp_path / f"deg{ok}.mcap"
        write_jointstate_mcap(path, make_trajectory(t, q * scale, robot.joint_names))
        if ok:
            np.testing.assert_allclose(load_trajectory(path, robot).q, q, rtol=0, atol=1e-15)
        else:
            with pytest.raises(TrajectoryError, match=r"joint 'A\d' is at .* far beyond a full turn .*positions are radians"):
                load_trajectory(path, robot)


def test_chunks_of_the_topic_alone_and_interleaved_keep_their_order(tmp_path):
    """Big chunks of /joint_states alone (decoded in place) after small interleaved ones (batched): in order."""
    t = np.arange(20000) * 0.001
    q, qd = motion(t)
    stamps = T0 + np.round(t * 1e9).astype(np.int64)
    payloads = encode(stamps, JOINTS, q, qd)
    path = tmp_path / "mixed-runs.mcap"
    with path.open("wb") as handle:
        writer = McapWriter(handle, chunk_size=1 << 20)
        writer.start(profile="ros2")
        schema = writer.register_schema("sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE_MSGDEF.encode())
        channel = writer.register_channel("/joint_states", "cdr", schema)
        tf = writer.register_channel("/tf", "cdr", writer.register_schema("tf2_msgs/msg/TFMessage", "ros2msg", b""))
        for k, stamp in enumerate(stamps.tolist()):
            writer.add_message(channel, stamp, payloads[k].tobytes(), stamp)
            if k < 3000 or k >= 17000:
                writer.add_message(tf, stamp, bytes(17 + k % 5), stamp)
        writer.finish()
    tr = read(path)
    np.testing.assert_array_equal(tr.q, q)
    assert not any("out of time order" in note for note in tr.notes)

"""The compiled JointState decoding (io/codecs/jointstate_decode.py) against the numpy route and the values written.

Bags here interleave /joint_states with topics of other sizes, change layout mid-file (frame
ids of odd lengths, so payloads of odd sizes; a layout without velocities; two layouts
alternating in one chunk), put one topic on two channels, and hold values of every bit
pattern (NaNs included): the compiled route must give the numpy route's arrays byte for
byte, in the same layouts in the same order, and the same error for a bad message.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from mcap.writer import Writer as McapWriter

from inertia_study.errors import TrajectoryError
from inertia_study.io.codecs import jointstate_decode
from inertia_study.io.codecs.jointstate_cdr import encode, parse_layout
from inertia_study.io.codecs.mcap_records import summary_message_counts
from inertia_study.io.readers import jointstate_mcap
from inertia_study.io.readers.jointstate_mcap import _FIELDS, scan

JOINTS = ("j1", "j2", "j3")
T0 = 1_700_000_000 * 10**9  # [ns]
# (frame id, velocities): the layouts of /joint_states; frame ids of 1-3 bytes give payloads of odd sizes
LAYOUTS = {"a": ("base", True), "b": ("b", True), "c": ("cc", False), "d": ("ddd", True)}
# the layout of each /joint_states message, phase by phase: interleaved, alone (runs decoded where
# they lie), two layouts alternating, a shorter layout without velocities, then the first again
PHASES = [("a", 600, True), ("a", 900, False), ("ab", 300, True), ("c", 200, True), ("d", 150, False),
          ("a", 500, True)]


def bit_patterns(rng, shape):
    """float64 values of random bits (NaNs and infinities included)."""
    return rng.integers(0, 2**64, size=shape, dtype=np.uint64, endpoint=False).view(np.float64)


COUNTS: dict[str, int] = {}  # messages per topic in the last bag written


def write_bag(path, *, chunk_size=2048, bad_at=None, bad="count", phases=PHASES, layouts=LAYOUTS):
    """The bag described above; what was written on /joint_states: ``{layout: (stamps, log times, q, qd)}``."""
    rng = np.random.default_rng(3)
    written: dict[str, list] = {name: [] for name in layouts}
    COUNTS.update({"/joint_states": 0, "/tf": 0, "/left_arm/joint_states": 0})
    with path.open("wb") as handle:
        writer = McapWriter(handle, chunk_size=chunk_size)
        writer.start(profile="ros2")
        schema = writer.register_schema("sensor_msgs/msg/JointState", "ros2msg", b"")
        channel = writer.register_channel("/joint_states", "cdr", schema)
        second = writer.register_channel("/joint_states", "cdr", schema)  # the same topic on a second channel
        tf = writer.register_channel("/tf", "cdr", writer.register_schema("tf2_msgs/msg/TFMessage", "ros2msg", b""))
        arm = writer.register_channel("/left_arm/joint_states", "cdr", schema)
        k = 0
        for names, count, interleaved in phases:
            for i in range(count):
                name = names[i % len(names)]
                frame_id, has_velocity = layouts[name]
                stamp = T0 + k * 1_000_000 + int(rng.integers(-5000, 5000))
                log = stamp + 300_000 if k != 777 else 2**63 + 5  # one log time past int64: read as numpy casts it
                q, qd = bit_patterns(rng, (1, 3)), bit_patterns(rng, (1, 3))
                payload = encode(np.array([stamp]), JOINTS, q, qd if has_velocity else None, frame_id=frame_id)[0]
                if k == bad_at:
                    payload = payload.copy()
                    if bad == "count":
                        payload[parse_layout(payload.tobytes()).counts[0][0]] = 2  # 2 positions: the rest then runs past the end
                    else:
                        payload[1] = 0  # not little-endian CDR
                on = second if k % 97 == 5 else channel
                writer.add_message(on, log, payload.tobytes(), stamp, sequence=k)
                COUNTS["/joint_states"] += 1
                written[name].append((stamp, log, q[0], qd[0] if has_velocity else None))
                if interleaved:
                    writer.add_message(tf, stamp, rng.bytes(int(rng.choice([40, 97, 168]))), stamp)
                    COUNTS["/tf"] += 1
                    if k % 3 == 0:
                        COUNTS["/left_arm/joint_states"] += 1
                        writer.add_message(arm, stamp, encode(np.array([stamp]), ("l1",), q[:, :1])[0].tobytes(), stamp)
                k += 1
        writer.finish()
    return path, written


def decoded(path, topic, *, compiled):
    """``{topic: [(names, frame id, {field: array or None}), ...]}`` in layout order, and the scanner."""
    scanner, _ = scan(path, topic, compiled=compiled)
    out = {}
    for name, t in scanner.topics.items():
        out[name] = [(layout.names, layout.frame_id, layout.length,
                      {key: t.parts[i][key].take_optional() for key in _FIELDS}) for i, layout in enumerate(t.layouts)]
    return out


def assert_same(a, b):
    assert a.keys() == b.keys()
    for topic in a:
        assert [x[:3] for x in a[topic]] == [x[:3] for x in b[topic]], topic
        for (_, _, _, fa), (_, _, _, fb) in zip(a[topic], b[topic], strict=True):
            for key in _FIELDS:
                if fa[key] is None or fb[key] is None:
                    assert fa[key] is None and fb[key] is None, key
                    continue
                assert fa[key].dtype == fb[key].dtype and fa[key].shape == fb[key].shape, key
                assert fa[key].tobytes() == fb[key].tobytes(), key  # bit for bit, NaN payloads included


@pytest.fixture
def commits(monkeypatch):
    """How many chunks the compiled route decoded (a count of its committed passes)."""
    count = [0]
    real = jointstate_decode.decode_channel

    def counting(*args, **kwargs):
        found, bad, even = real(*args, **kwargs)
        count[0] += found > 0 and bad == -1
        return found, bad, even

    monkeypatch.setattr(jointstate_decode, "decode_channel", counting)
    return count


@pytest.mark.parametrize("batch", [64, 512, 1 << 16])
@pytest.mark.parametrize("topic", ["/joint_states", None])
def test_the_compiled_route_gives_the_numpy_routes_arrays(tmp_path, monkeypatch, commits, batch, topic):
    """Same layouts, same order, same bytes; batches of 64 and 512 messages (the runs alone decoded where they lie), and the reader's."""
    monkeypatch.setattr(jointstate_mcap, "BATCH", batch)
    path, _ = write_bag(tmp_path / "bag.mcap")
    plain = decoded(path, topic, compiled=False)
    assert commits[0] == 0
    fast = decoded(path, topic, compiled=True)
    assert commits[0] > 20  # the compiled route decoded most chunks
    assert_same(fast, plain)
    assert len(fast["/joint_states"]) == 4  # every layout found
    assert (topic is None) == ("/left_arm/joint_states" in fast and bool(fast["/left_arm/joint_states"]))


def test_the_compiled_route_gives_the_values_written(tmp_path, monkeypatch, commits):
    """Each layout's series holds its messages: stamps, log times (cast as numpy casts), q, qd.

    Compared in stamp order: the messages of the topic's second channel come after the
    first channel's within each chunk (the numpy route's order, which the test above holds).
    """
    monkeypatch.setattr(jointstate_mcap, "BATCH", 128)
    path, written = write_bag(tmp_path / "bag.mcap")
    fast = decoded(path, "/joint_states", compiled=True)
    assert commits[0] > 20
    frames = {frame: name for name, (frame, _) in LAYOUTS.items()}
    for names, frame_id, _, fields in fast["/joint_states"]:
        rows = sorted(written[frames[frame_id]], key=lambda r: r[0])
        order = np.argsort(fields["header_ns"], kind="stable")
        assert names == JOINTS
        np.testing.assert_array_equal(fields["header_ns"][order], [r[0] for r in rows])
        np.testing.assert_array_equal(fields["log_ns"][order], np.array([r[1] for r in rows], np.uint64).astype(np.int64))
        assert fields["position"][order].tobytes() == np.array([r[2] for r in rows]).tobytes()
        if LAYOUTS[frames[frame_id]][1]:
            assert fields["velocity"][order].tobytes() == np.array([r[3] for r in rows]).tobytes()
        else:
            assert fields["velocity"] is None


@pytest.mark.parametrize("bad", ["count", "encapsulation"])
@pytest.mark.parametrize("at", [650, 1850])  # in an interleaved stretch of one layout; among three layouts
def test_a_bad_message_gives_the_numpy_routes_error(tmp_path, monkeypatch, commits, bad, at):
    monkeypatch.setattr(jointstate_mcap, "BATCH", 128)
    path, written = write_bag(tmp_path / "bad.mcap", bad_at=at, bad=bad)
    with pytest.raises(TrajectoryError) as plain:
        scan(path, "/joint_states", compiled=False)
    with pytest.raises(TrajectoryError) as fast:
        scan(path, "/joint_states", compiled=True)
    assert commits[0] > 0
    assert str(fast.value) == str(plain.value)
    assert str(path) in str(fast.value) and "at log time" in str(fast.value)
    assert ("JointState payload cut short" if bad == "count" else "not a little-endian CDR payload") in str(fast.value)


@pytest.mark.parametrize("at", [0, 1])
def test_a_bad_first_message_gives_the_numpy_routes_error(tmp_path, commits, at):
    """The first message of the topic (or the second) does not parse: no layout to start from, the same error."""
    path, _ = write_bag(tmp_path / "bad-first.mcap", bad_at=at)
    with pytest.raises(TrajectoryError) as plain:
        scan(path, "/joint_states", compiled=False)
    with pytest.raises(TrajectoryError) as fast:
        scan(path, "/joint_states", compiled=True)
    assert str(fast.value) == str(plain.value)
    assert "JointState payload cut short" in str(fast.value)


@pytest.mark.parametrize("announced", [0.5, 1.0, 3.0])
def test_wrong_message_counts_in_the_summary_change_nothing(tmp_path, monkeypatch, commits, announced):
    """The summary's count only sizes the first blocks: too few (blocks overflow), exact, too many."""
    monkeypatch.setattr(jointstate_mcap, "BATCH", 128)
    path, _ = write_bag(tmp_path / "bag.mcap", chunk_size=8192)
    plain = decoded(path, "/joint_states", compiled=False)
    counts = summary_message_counts(path.open("rb"), path.stat().st_size)
    assert counts == COUNTS and counts["/joint_states"] == sum(count for _, count, _ in PHASES)
    monkeypatch.setattr(jointstate_mcap, "summary_message_counts",
                        lambda handle, size: {k: int(v * announced) for k, v in counts.items()})
    monkeypatch.setattr(jointstate_mcap, "BLOCK_BYTES", 4096)  # blocks of 4 kB: many fill up mid-chunk
    fast = decoded(path, "/joint_states", compiled=True)
    assert commits[0] > 20
    assert_same(fast, plain)


def test_the_summary_counts_of_a_cut_or_foreign_file_are_empty(tmp_path):
    path, _ = write_bag(tmp_path / "bag.mcap")
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:len(data) - 100])
    assert summary_message_counts(cut.open("rb"), len(data) - 100) == {}
    footer = len(data) - 8 - 29  # the Footer record: opcode, length, summary start, summary offset start, CRC
    for byte in (footer, footer + 1, footer + 9 + 7, footer + 9, footer + 9 + 8 + 8, len(data) - 1000):
        flipped = bytearray(data)
        flipped[byte] ^= 0xFF  # its opcode, length, summary start (past the end; elsewhere), CRC; the summary
        other = tmp_path / "flipped.mcap"
        other.write_bytes(bytes(flipped))
        assert summary_message_counts(other.open("rb"), len(data)) == {}, byte
    assert summary_message_counts(path.open("rb"), len(data)) == COUNTS


def test_outputs_without_room_are_full_not_overrun():
    """decode_channel writes nothing past its outputs: FULL, with the room it had."""
    payload = encode(np.array([T0]), JOINTS, np.zeros((1, 3)), np.zeros((1, 3)), frame_id="base")[0]
    layout = parse_layout(payload.tobytes())
    records = np.zeros((5, 31 + len(payload)), np.uint8)
    records[:, 0] = 5
    records[:, 1:9] = np.frombuffer(np.uint64(22 + len(payload)).tobytes(), np.uint8)
    records[:, 9] = 1
    records[:, 31:] = payload
    buffer = records.reshape(-1)
    starts = np.arange(5, dtype=np.int64) * records.shape[1]
    lengths = np.full(5, 22 + len(payload), np.int64)
    outputs = (np.full(3, -1, np.int64), np.full(3, -1, np.int64), np.full((3, 3), -1.0), np.full((3, 3), -1.0))
    guard = [o.copy() for o in outputs]
    found, bad, _ = jointstate_decode.decode_channel(buffer, starts, lengths, channel=1, layout=layout, channel_at=9,
                                                     log_at=15, payload_at=31, record_header=9,
                                                     outputs=tuple(o[:2] for o in outputs))
    assert (found, bad) == (2, jointstate_decode.FULL)
    for o, g in zip(outputs, guard):
        assert o[2:].tobytes() == g[2:].tobytes()  # the third row untouched
    found, bad, even = jointstate_decode.decode_channel(buffer, starts, lengths, channel=2, layout=layout, channel_at=9,
                                                        log_at=15, payload_at=31, record_header=9, outputs=outputs)
    assert (found, bad) == (0, -1)


def test_layouts_are_found_in_the_order_the_numpy_route_finds_them(tmp_path, monkeypatch, commits):
    """A first layout decoded provisionally, then a chunk with a shorter new layout and one of the first's size.

    The numpy route decodes a batch one record size after the other in the order the sizes
    were first pending: the first layout's size (its records, though decoded by the compiled
    pass, count as pending), so the new layout of that size comes second and the shorter one
    third, not by size nor by first appearance.
    """
    layouts = {"a": ("base", True), "y": ("bas2", True), "x": ("", True)}
    phases = [("a", 300, True), ("xy", 40, True), ("a", 300, True)]
    path, _ = write_bag(tmp_path / "order.mcap", phases=phases, layouts=layouts)
    plain = decoded(path, "/joint_states", compiled=False)
    fast = decoded(path, "/joint_states", compiled=True)
    assert commits[0] > 10
    assert_same(fast, plain)
    sizes = {frame: size for _, frame, size, _ in fast["/joint_states"]}
    assert sizes["bas2"] == sizes["base"] > sizes[""]
    assert [frame for _, frame, _, _ in fast["/joint_states"]] == ["base", "bas2", ""]
    monkeypatch.setattr(jointstate_mcap, "BATCH", 64)  # batches that close before the new layouts: found as they come
    assert_same(decoded(path, "/joint_states", compiled=True), decoded(path, "/joint_states", compiled=False))


@pytest.mark.skipif(not hasattr(os, "fork"), reason="fork")
def test_the_blocks_are_private_to_a_forked_process():
    """The decoded arrays live in anonymous mappings: private ones, copied on write like the heap, not shared."""
    values = jointstate_mcap.mapped((1000, 6), np.float64)
    values[:] = 1.0
    child = os.fork()
    if child == 0:  # pragma: no cover - the child
        values[:] = 2.0
        os._exit(0)
    os.waitpid(child, 0)
    assert np.all(values == 1.0)

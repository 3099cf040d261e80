"""The MCAP recording read back with the real readers: mcap + the ROS 2 decoder, and rerun's importer."""

from __future__ import annotations

import hashlib
import io
import json
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, assert_one_line_error, run
from mcap.reader import make_reader
from mcap.records import Channel as McapChannel
from mcap.records import Chunk, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer
from recording_cases import fill_disk_after, partial_files, record, sinusoids
from rerun.chunk import RrdReader

from inertia_study.analysis.elements import coupling_pairs, element_names, frame_elements, normalised_coupling
from inertia_study.dynamics.inertia import inertia_matrices
from inertia_study.io.codecs.jointstate_cdr import JOINT_STATE_DEFINITION as MESSAGE_DEFINITION
from inertia_study.io.codecs.jointstate_cdr import joint_state_layout
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.writers.foxglove_layout import foxglove_layout, layout_path
from inertia_study.io.writers.recording_mcap import CHUNK_SECONDS, METADATA_NAME
from inertia_study.io.writers.recording_topics import recording_topics
from inertia_study.model.drives import FRAMES

RERUN = [sys.executable, "-m", "rerun"]


def read_mcap(path):
    """``{topic: {"time": (T,), "stamp": (T,), "names": [...], "<field>": (T, m)}}`` and the summary."""
    series: dict[str, dict] = {}
    with open(path, "rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for _schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            entry = series.setdefault(channel.topic, {"time": [], "publish": [], "stamp": [], "sequence": [],
                                                      "names": [], "position": [], "velocity": [], "effort": []})
            entry["time"].append(message.log_time)
            entry["publish"].append(message.publish_time)
            entry["sequence"].append(message.sequence)
            entry["stamp"].append(decoded.header.stamp.sec * 1_000_000_000 + decoded.header.stamp.nanosec)
            entry["names"].append(list(decoded.name))
            for field in ("position", "velocity", "effort"):
                entry[field].append(list(getattr(decoded, field)))
    for entry in series.values():
        for key in ("time", "publish", "stamp", "sequence", "position", "velocity", "effort"):
            entry[key] = np.array(entry[key])
    return series, summary


@pytest.fixture(scope="module", params=["rl15", "puma560"])
def recorded(request, tmp_path_factory):
    """A recording of a YAML robot with drives (puma560: negative gear ratios)."""
    robot, motion, path, _ = record(tmp_path_factory.mktemp(request.param), request.param)
    series, summary = read_mcap(path)
    return robot, motion, path, series, summary


def test_every_frame_element_equals_the_computed_matrices(recorded):
    robot, motion, _, series, _ = recorded
    for frame in FRAMES:
        expected = inertia_matrices(robot, motion.q, frame=frame)
        rows, cols = frame_elements(robot.n, frame)
        stored = series[f"/inertia/{frame}"]["position"]
        assert stored.shape == (motion.samples, len(rows))
        np.testing.assert_allclose(stored, expected[:, rows, cols], rtol=1e-14, atol=0)
    assert (robot.drives.gear_ratio < 0).any() == (robot.name == "puma560")


def test_effective_inertia_is_rotor_plus_rigid_diagonal_over_r_squared(recorded):
    robot, motion, _, series, _ = recorded
    model = robot.model.copy()
    model.armature[:] = 0.0
    data = model.createData()
    rigid = np.array([np.diag(pin.crba(model, data, q)) for q in motion.q])  # an independent route: Pinocchio alone
    expected = robot.drives.rotor_inertia + rigid / robot.drives.gear_ratio**2
    np.testing.assert_allclose(series["/effective_inertia"]["position"], expected, rtol=1e-12)


def test_couplings_equal_the_coupling_module(recorded):
    robot, motion, _, series, _ = recorded
    k = normalised_coupling(inertia_matrices(robot, motion.q, frame="link"))
    rows, cols = coupling_pairs(robot.n)
    np.testing.assert_allclose(series["/coupling"]["position"], k[:, rows, cols], rtol=1e-12, atol=1e-15)
    motor = normalised_coupling(inertia_matrices(robot, motion.q, frame="motor"))[:, rows, cols]
    sign = np.sign(robot.drives.gear_ratio[rows] * robot.drives.gear_ratio[cols])
    np.testing.assert_allclose(series["/coupling"]["position"] * sign, motor, rtol=1e-12, atol=1e-15)


def test_joint_states_and_time_axis(recorded):
    robot, motion, _, series, _ = recorded
    ns = np.rint(motion.t * 1e9).astype(np.int64)
    js = series["/joint_states"]
    np.testing.assert_array_equal(js["position"], motion.q)
    np.testing.assert_array_equal(js["velocity"], motion.qd)
    assert js["effort"].size == 0
    np.testing.assert_array_equal(series["/joint_accelerations"]["position"], motion.qdd)
    assert all(names == list(robot.joint_names) for names in js["names"])
    for entry in series.values():
        np.testing.assert_array_equal(entry["time"], ns)
        np.testing.assert_array_equal(entry["publish"], ns)
        np.testing.assert_array_equal(entry["stamp"], ns)
        np.testing.assert_array_equal(entry["sequence"], np.arange(motion.samples))


def test_the_trajectory_reader_reads_the_joint_states_back(recorded):
    from inertia_study.io.readers.jointstate_mcap import read_recording

    robot, motion, path, _, _ = recorded
    (series,) = read_recording(path, "/joint_states").series
    assert series.names == robot.joint_names
    np.testing.assert_array_equal(series.position, motion.q)
    np.testing.assert_array_equal(series.velocity, motion.qd)
    np.testing.assert_array_equal(series.header_ns, np.rint(motion.t * 1e9))


def test_names_are_in_the_first_message_of_every_chunk(recorded):
    robot, _, path, series, summary = recorded
    starts = sorted(index.message_start_time for index in summary.chunk_indexes)
    for topic in recording_topics(robot):
        entry = series[topic.topic]
        named = entry["time"][[bool(names) for names in entry["names"]]]
        assert all(names in ([], topic.names) for names in entry["names"])
        if topic.topic == "/joint_states":
            assert len(named) == len(entry["time"])
        else:
            np.testing.assert_array_equal(named, starts)
    assert topic.names == element_names(*coupling_pairs(robot.n), prefix="k")


def test_chunks_are_zstd_and_shorter_than_a_second(recorded):
    _, motion, _, _, summary = recorded
    chunks = summary.chunk_indexes
    assert len(chunks) >= int(motion.duration / CHUNK_SECONDS) + 1
    assert {index.compression for index in chunks} == {"zstd"}
    for index in chunks:
        assert index.message_end_time - index.message_start_time < CHUNK_SECONDS * 1e9
    assert summary.statistics.message_count == motion.samples * len(summary.channels)


def test_channels_say_what_they_carry_and_their_units(recorded):
    robot, _, _, _, summary = recorded
    channels = {channel.topic: channel for channel in summary.channels.values()}
    assert set(channels) == {topic.topic for topic in recording_topics(robot)}
    schema = summary.schemas[channels["/joint_states"].schema_id]
    assert schema.name == "sensor_msgs/msg/JointState" and schema.encoding == "ros2msg"
    assert schema.data.decode() == MESSAGE_DEFINITION
    assert {channel.message_encoding for channel in channels.values()} == {"cdr"}
    motor = channels["/inertia/motor"].metadata
    assert json.loads(motor["names"])[:2] == ["h_1_1", "h_1_2"]
    assert set(json.loads(motor["units"])["position"]) == {"kg m^2"}
    assert json.loads(channels["/joint_states"].metadata["units"]) == {"position": ["rad"] * 6, "velocity": ["rad/s"] * 6}
    assert "motor frame" in channels["/inertia/motor"].metadata["description"]


def test_cdr_layout_equals_the_reference_serializer():
    cases = [(["a", "bb", "ccc"], {"position": 3, "velocity": 3}), ([], {"position": 5}), (["x"], {}), (["abcd"] * 2, {"effort": 2})]
    buffer = io.BytesIO()
    writer = Writer(buffer)
    schema = writer.register_msgdef("sensor_msgs/msg/JointState", MESSAGE_DEFINITION)
    for names, lengths in cases:
        message = {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}, "name": names,
                   **{field: [0.0] * lengths.get(field, 0) for field in ("position", "velocity", "effort")}}
        writer.write_message("/js", schema, message, log_time=0)
    writer.finish()
    buffer.seek(0)
    written = [message.data for _, _, message in make_reader(buffer).iter_messages()]
    assert written == [joint_state_layout(names, lengths).template for names, lengths in cases]


def test_rerun_imports_the_mcap_as_named_series(recorded, tmp_path):
    robot, motion, path, series, _ = recorded
    out = tmp_path / "imported.rrd"
    subprocess.run([*RERUN, "mcap", "convert", str(path), "-o", str(out)], check=True, capture_output=True)
    found: dict[str, dict] = {}
    for chunk in RrdReader(out).stream().to_chunks():
        batch = chunk.to_record_batch()
        if "Scalars:scalars" not in batch.schema.names:
            continue
        entry = found.setdefault(chunk.entity_path, {"values": [], "names": []})
        entry["values"] += batch.column("Scalars:scalars").to_pylist()
        entry["names"] += [n for n in batch.column("SeriesLines:names").to_pylist() if n]
    for topic in recording_topics(robot):
        for field in topic.lengths:
            entity = f"{topic.topic}/{field}"
            assert entity in found, sorted(found)
            assert found[entity]["names"][0] == topic.names
            np.testing.assert_array_equal(np.array(found[entity]["values"]), series[topic.topic][field])
    assert len(found["/inertia/paper/position"]["values"]) == motion.samples


def test_metadata_and_attachments_round_trip(tmp_path):
    trajectory = tmp_path / "motion.csv"
    robot, motion, _, _ = record(tmp_path, "ur5", mcap=False)
    header = "t," + ",".join(robot.joint_names)
    np.savetxt(trajectory, np.column_stack([motion.t, motion.q]), delimiter=",", header=header, comments="")
    out = tmp_path / "run.mcap"
    result = run("analyze", "--robot", "ur5", "--trajectory", trajectory, "--mcap", out)
    assert result.exit_code == 0, result.output
    with open(out, "rb") as handle:
        reader = make_reader(handle)
        metadata = {record.name: record.metadata for record in reader.iter_metadata()}
        attachments = {a.name: (a.media_type, a.data) for a in reader.iter_attachments()}
    meta = metadata[METADATA_NAME]
    assert meta["robot"] == "ur5" and meta["tool"] == "inertia-study"
    assert meta["trajectory_sha256"] == hashlib.sha256(trajectory.read_bytes()).hexdigest()
    assert meta["trajectory_source"] == str(trajectory) and meta["trajectory_samples"] == str(motion.samples)
    assert json.loads(meta["joint_names"]) == list(robot.joint_names)
    assert json.loads(meta["gear_ratio"]) == pytest.approx(list(robot.drives.gear_ratio))
    assert set(json.loads(meta["frames"])) == set(FRAMES)
    assert meta["command_line"].startswith("inertia-study analyze --robot ur5 --trajectory ")
    assert f"--mcap {out}" in meta["command_line"]
    assert json.loads(meta["units"])["motor"][0][0] == "kg m^2"
    drives = ROOT / "robots" / "ur5-drives.yaml"
    assert attachments["ur5_robot.urdf"] == ("application/xml", robot.source.read_bytes())
    assert attachments["ur5-drives.yaml"] == ("application/yaml", drives.read_bytes())
    assert json.loads(layout_path(out).read_text()) == foxglove_layout(robot, torques=True)  # analyze records torques


def test_a_motion_program_is_attached(tmp_path):
    from inertia_study.io.writers.recordings import recording_attachments

    program = tmp_path / "cycle.yaml"
    program.write_text("moves: []\n")
    robot = load_robot("rl15")
    names = [name for name, _, _ in recording_attachments(robot, program)]
    assert names == ["rl15.yaml", "cycle.yaml"]
    assert [name for name, _, _ in recording_attachments(robot, tmp_path / "motion.csv")] == ["rl15.yaml"]


def test_foxglove_layout_plots_every_row_of_every_frame():
    robot = load_robot("rl15")
    layout = foxglove_layout(robot, lossless=True)  # the JointState paths of the lossless layout
    tabs = layout["configById"][layout["layout"]]["tabs"]
    assert [tab["title"] for tab in tabs] == ["Overview", "Joints", "Matrix link", "Matrix paper", "Matrix motor"]
    plots = {key: config for key, config in layout["configById"].items() if key.startswith("Plot!")}
    row2 = plots["Plot!motor-row-2"]["paths"]
    # row 2 of a symmetric frame: h_2_1 is stored as h_1_2 (index 1), h_2_2 at index 6
    assert [p["value"] for p in row2[:2]] == ["/inertia/motor.position[1]", "/inertia/motor.position[6]"]
    assert row2[0]["label"] == "h_2_1 [kg m^2]"
    assert len(plots["Plot!paper-row-6"]["paths"]) == robot.n


CHILD = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, {tests!r})
    from pathlib import Path
    from recording_cases import sinusoids
    from inertia_study.io.writers.recording_mcap import McapRecording
    from inertia_study.dynamics.inertia import iter_inertia
    from inertia_study.io.readers.robots import load_robot
    robot = load_robot("rl15")
    motion = sinusoids(robot, rate=1000.0, duration=600.0)
    sink = McapRecording(Path({path!r}), robot, motion, metadata={{"case": "killed"}}, chunk_size=500)
    for number, (samples, H) in enumerate(iter_inertia(robot, motion.q, chunk_size=500)):
        sink(samples, H)
        if number == 5:
            sink._writer.wait()
            print("ready", flush=True)
            time.sleep(0.05)
""")


def test_a_killed_writer_leaves_its_complete_chunks_readable(tmp_path):
    path = tmp_path / "killed.mcap"
    child = subprocess.Popen([sys.executable, "-c", CHILD.format(tests=str(ROOT / "tests"), path=str(path))],
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()
    assert not path.exists()
    (partial,) = partial_files(tmp_path)
    with open(partial, "rb") as handle, pytest.raises(Exception):  # noqa: B017 (no summary: the indexed reader fails)
        make_reader(handle).get_summary()
    decoder = DecoderFactory()
    schemas, channels, position, times = {}, {}, [], []
    with open(partial, "rb") as handle:
        try:
            for item in StreamReader(handle, emit_chunks=True).records:
                if isinstance(item, Chunk):
                    for inner in breakup_chunk(item):
                        channel = channels[inner.channel_id]
                        if channel.topic == "/inertia/link":
                            decode = decoder.decoder_for("cdr", schemas[channel.schema_id])
                            position.append(decode(inner.data).position)
                            times.append(inner.log_time)
                elif isinstance(item, Schema):
                    schemas[item.id] = item
                elif isinstance(item, McapChannel):
                    channels[item.id] = item
        except Exception:  # the record the kill cut short
            pass
    assert len(times) >= 6 * 500  # every chunk written before "ready", at least
    robot = load_robot("rl15")
    motion = sinusoids(robot, rate=1000.0, duration=len(times) / 1000.0)
    expected = inertia_matrices(robot, motion.q, frame="link")
    rows, cols = frame_elements(robot.n, "link")
    np.testing.assert_allclose(np.array(position), expected[:, rows, cols], rtol=1e-14)
    np.testing.assert_array_equal(times, np.rint(motion.t * 1e9))





def analyze(*args):
    return run("analyze", *args)


def test_output_directory_is_a_file(tmp_path):
    (tmp_path / "plain").write_text("a file, not a folder")
    out = tmp_path / "plain" / "run.mcap"
    assert_one_line_error(analyze("--mcap", out), str(out), "plain is a file")


def test_output_directory_not_writable(tmp_path):
    # /proc refuses new files even to root (chmod would not stop root)
    assert_one_line_error(analyze("--mcap", "/proc/run.mcap"), "/proc/run.mcap", "cannot write")


def test_output_equal_to_an_input(tmp_path):
    trajectory = ROOT / "trajectories" / "rl15-demo.csv"
    before = trajectory.read_bytes()
    assert_one_line_error(analyze("--trajectory", trajectory, "--mcap", trajectory, "--force"), "overwrite the input")
    assert_one_line_error(analyze("--rrd", ROOT / "robots" / "rl15.yaml", "--force"), "overwrite the input")
    assert trajectory.read_bytes() == before


def test_existing_output_needs_force(tmp_path):
    out = tmp_path / "run.mcap"
    out.write_bytes(b"keep me")
    assert_one_line_error(analyze("--mcap", out), "already exists", "--force")
    assert out.read_bytes() == b"keep me"
    result = analyze("--mcap", out, "--force")
    assert result.exit_code == 0, result.output
    assert out.read_bytes()[:8] == b"\x89MCAP0\r\n"


@pytest.mark.parametrize("budget", [100, 200_000])
def test_disk_full(tmp_path, monkeypatch, budget):
    fill_disk_after(monkeypatch, budget)
    out = tmp_path / "run.mcap"
    assert_one_line_error(analyze("--mcap", out), str(out), "disk full")
    assert list(tmp_path.iterdir()) == []


def test_spawn_needs_a_recording():
    result = analyze("--spawn")
    assert result.exit_code != 0 and "--spawn" in result.output and "Traceback" not in result.output


def test_a_trajectory_before_t_0_is_shifted_and_the_shift_recorded(tmp_path):
    _, motion, path, _ = record(tmp_path, "rl15", trajectory_of=lambda robot: sinusoids(robot, t0=-0.5))
    series, _ = read_mcap(path)
    with open(path, "rb") as handle:
        (metadata,) = make_reader(handle).iter_metadata()
    assert metadata.metadata["time_offset_s"] == "0.5"
    np.testing.assert_array_equal(series["/joint_states"]["time"], np.rint((motion.t + 0.5) * 1e9))
    assert series["/joint_states"]["time"][0] == 0

"""The default (display) recording layout, read back with the real readers.

The link frame at every sample; every other series the min/max envelope of its full-rate
values (checked against the bucket-by-bucket route of test_envelope.py applied to the matrices
computed here); Float64MultiArray messages with nothing empty; the recording's own time base.
"""

from __future__ import annotations

import json
import subprocess
import sys
from datetime import UTC, datetime

import numpy as np
import pytest
from conftest import run
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from recording_cases import record, sinusoids
from rerun.chunk import RrdReader
from test_envelope import reference

from inertia_study.analysis.elements import coupling_pairs, frame_elements, normalised_coupling
from inertia_study.dynamics.inertia import inertia_matrices
from inertia_study.io.codecs.mcap_records import METADATA_NAME
from inertia_study.io.writers.foxglove_layout import foxglove_layout, layout_path
from inertia_study.io.writers.recording_series import DISPLAY_BUCKET
from inertia_study.io.writers.recording_topics import display_topics
from inertia_study.model.drives import FRAMES

ORIGIN = 1_767_225_600 * 10**9  # 2026-01-01T00:00:00Z [ns]


def fast(robot):
    return sinusoids(robot, rate=1000.0, duration=2.3)  # 23 envelope buckets, several study chunks


def read(path):
    topics, metadata = {}, {}
    with open(path, "rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for _schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            entry = topics.setdefault(channel.topic, {"time": [], "data": []})
            entry["time"].append(message.log_time)
            entry["data"].append(list(decoded.data))
        handle.seek(0)
        metadata = {m.name: m.metadata for m in make_reader(handle).iter_metadata()}
    for entry in topics.values():
        entry["time"], entry["data"] = np.array(entry["time"]), np.array(entry["data"])
    return topics, metadata[METADATA_NAME], summary


@pytest.fixture(scope="module", params=["rl15", "puma560"])
def recorded(request, tmp_path_factory):
    from inertia_study.analysis.statistics import study_inertia
    from inertia_study.io.readers.robots import load_robot
    from inertia_study.io.writers import recording_rrd
    from inertia_study.io.writers.recordings import open_recordings

    folder = tmp_path_factory.mktemp(f"display-{request.param}")
    robot = load_robot(request.param)
    motion = fast(robot)
    mcap, rrd = folder / "run.mcap", folder / "run.rrd"
    every = recording_rrd.DISPLAY_FLUSH_SAMPLES
    if request.param == "puma560":  # the .rrd sent in several parts, as a long trajectory is
        recording_rrd.DISPLAY_FLUSH_SAMPLES = 700
    try:
        with open_recordings(robot, motion, mcap=mcap, rrd=rrd, frame="paper", metadata={"case": "display"},
                             chunk_size=300, time_origin_ns=ORIGIN) as sinks:
            study_inertia(robot, motion, sinks=sinks, chunk_size=300)
    finally:
        recording_rrd.DISPLAY_FLUSH_SAMPLES = every
    return robot, motion, mcap, rrd, read(mcap)


def test_the_link_frame_is_at_every_sample_and_every_frame_follows_from_it(recorded):
    robot, motion, _, _, (topics, metadata, _) = recorded
    rows, cols = frame_elements(robot.n, "link")
    link = topics["/inertia/link"]
    np.testing.assert_array_equal(link["time"], ORIGIN + np.rint(motion.t * 1e9).astype(np.int64))
    H = inertia_matrices(robot, motion.q, frame="link")
    np.testing.assert_allclose(link["data"], H[:, rows, cols], rtol=1e-14, atol=0)
    scale = json.loads(metadata["frame_scale"])
    full = np.empty_like(H)
    full[:, rows, cols] = link["data"]
    full[:, cols, rows] = link["data"]
    for frame in FRAMES:  # lossless for every frame: H times frame_scale
        np.testing.assert_array_equal(full * np.array(scale[frame]), robot.drives.refer(full, frame))
    assert json.loads(metadata["full_rate_topics"]) == ["/inertia/link"]
    assert metadata["recording_layout"] == "display" and "--lossless" in metadata["dropped"]


def test_every_other_topic_is_the_envelope_of_its_full_rate_series(recorded):
    robot, motion, _, _, (topics, metadata, _) = recorded
    bucket = float(metadata["display_bucket_s"])
    assert bucket == DISPLAY_BUCKET
    full = {f"/inertia/{frame}": inertia_matrices(robot, motion.q, frame=frame)[:, rows, cols]
            for frame in FRAMES for rows, cols in [frame_elements(robot.n, frame)]}
    motor = inertia_matrices(robot, motion.q, frame="motor")
    full["/effective_inertia"] = np.diagonal(motor, axis1=1, axis2=2)
    rows, cols = coupling_pairs(robot.n)
    full["/coupling"] = normalised_coupling(inertia_matrices(robot, motion.q, frame="link"))[:, rows, cols]
    for name in ("q", "qd", "qdd"):
        full[f"/joints/{name}"] = getattr(motion, name)
    shown = [topic.topic for topic in display_topics(robot) if not topic.full_rate]
    assert set(shown) == set(json.loads(metadata["decimated_topics"])) == set(full) - {"/inertia/link"}
    for topic in shown:
        times, values = reference(motion.t, full[topic], bucket)
        np.testing.assert_array_equal(topics[topic]["time"], ORIGIN + np.rint(times * 1e9).astype(np.int64))
        np.testing.assert_allclose(topics[topic]["data"], values, rtol=1e-12, atol=1e-15, err_msg=topic)
        assert len(times) < len(motion.t) / 20


def test_messages_are_float64_multiarrays_with_nothing_empty(recorded):
    robot, _, _, _, (topics, _, summary) = recorded
    assert {schema.name for schema in summary.schemas.values()} == {"std_msgs/msg/Float64MultiArray"}
    for topic in display_topics(robot):
        assert topics[topic.topic]["data"].shape[1] == len(topic.names) > 0
        channel = next(c for c in summary.channels.values() if c.topic == topic.topic)
        assert json.loads(channel.metadata["names"]) == topic.names


def test_rerun_imports_every_topic_with_data_on_the_recordings_dates(recorded, tmp_path):
    _, _, mcap, _, (topics, _, _) = recorded
    out = tmp_path / "imported.rrd"
    subprocess.run([sys.executable, "-m", "rerun", "mcap", "convert", str(mcap), "-o", str(out)], check=True,
                   capture_output=True)
    rows: dict[str, int] = {}
    first = None
    for chunk in RrdReader(out).stream().to_chunks():
        batch = chunk.to_record_batch()
        if "Scalars:scalars" in batch.schema.names:
            values = batch.column("Scalars:scalars").to_pylist()
            assert all(values), chunk.entity_path  # no empty arrays
            rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + len(values)
            first = first or batch.column("message_log_time")[0].as_py()
    assert rows == {topic: len(entry["time"]) for topic, entry in topics.items()}
    assert first.year == 2026  # the recording's own time base, not 1970


def test_the_rerun_recording_holds_the_same_envelopes(recorded):
    robot, motion, _, rrd, _ = recorded
    found: dict[str, list] = {}
    for chunk in RrdReader(rrd).stream().to_chunks():
        batch = chunk.to_record_batch()
        if "Scalars:scalars" in batch.schema.names and "trajectory_time" in batch.schema.names:
            found.setdefault(chunk.entity_path, []).extend(
                zip(batch.column("trajectory_time").cast("int64").to_pylist(), batch.column("Scalars:scalars").to_pylist(),
                    strict=True))
    times, q = reference(motion.t, motion.q, DISPLAY_BUCKET)
    stored = sorted(found["/joints/q"])
    np.testing.assert_array_equal([t for t, _ in stored], np.rint(times * 1e9))
    np.testing.assert_array_equal([v for _, v in stored], q)
    paper = inertia_matrices(robot, motion.q, frame="paper")
    row = sorted(found["/matrix/paper/row_2"])
    np.testing.assert_allclose([v for _, v in row], reference(motion.t, paper[:, 1, :], DISPLAY_BUCKET)[1], rtol=1e-12)
    assert "/coupling" in found and not [entity for entity in found if entity.startswith("/largest_couplings")]


def test_display_is_far_smaller_than_lossless(tmp_path):
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
    _, _, display, _ = record(tmp_path / "a", "rl15", trajectory_of=fast, layout="display")
    _, _, lossless, _ = record(tmp_path / "b", "rl15", trajectory_of=fast, layout="lossless")
    assert display.stat().st_size < 0.5 * lossless.stat().st_size


def test_analyze_records_display_by_default_lossless_on_request(tmp_path):
    out, full = tmp_path / "run.mcap", tmp_path / "full.mcap"
    assert run("analyze", "--mcap", out).exit_code == 0
    assert run("analyze", "--mcap", full, "--lossless").exit_code == 0
    _, metadata, summary = read(out)
    assert metadata["recording_layout"] == "display"
    assert datetime.fromisoformat(metadata["time_origin_utc"]).year == datetime.now(UTC).year
    assert abs(summary.statistics.message_start_time - int(metadata["time_origin_ns"])) < 10**9
    with open(full, "rb") as handle:
        names = {schema.name for schema in make_reader(handle).get_summary().schemas.values()}
    assert names == {"sensor_msgs/msg/JointState"}
    layout = json.loads(layout_path(out).read_text())
    assert layout == json.loads(json.dumps(foxglove_layout(layout_robot(), torques=True)))  # analyze records torques
    paths = {p["value"].split(".")[0] for c in layout["configById"].values() for p in c.get("paths", [])}
    assert paths <= {channel.topic for channel in summary.channels.values()}


def layout_robot():
    from inertia_study.io.readers.robots import load_robot

    return load_robot("rl15")


def test_a_recorded_trajectory_keeps_its_own_time_base(tmp_path):
    source, out = tmp_path / "source.mcap", tmp_path / "out.mcap"
    assert run("trajectory", "generate", "trajectories/rl15-workspace.yaml", "-o", source).exit_code == 0
    assert run("analyze", "--trajectory", source, "--mcap", out).exit_code == 0
    with open(source, "rb") as handle:
        first = make_reader(handle).get_summary().statistics.message_start_time
    topics, metadata, _ = read(out)
    assert int(metadata["time_origin_ns"]) == first
    assert topics["/inertia/link"]["time"][0] == first

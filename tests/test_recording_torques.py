"""Torques and drive checks in the recordings (issue 10, part 6), read back with the real readers.

The torque series are checked against :func:`~inertia_study.dynamics.torque.joint_torques`
(whose numbers tests/test_torques.py checks against ``pin.rnea``): every sample in the
lossless MCAP, the bucket-by-bucket envelope of test_envelope.py in the display layout and in
the rerun recording; the operating points are whole samples and hold every axis' peaks;
the limits and the Drives tab are there; the payload and loads are in the metadata.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import run
from recording_cases import CHUNK, sinusoids
from test_envelope import reference
from test_recording_display import read as read_display
from test_recording_rrd import blueprint_tree, read_rrd, series, views_below

from inertia_study.analysis.statistics import study_inertia
from inertia_study.analysis.torques import TorqueSink
from inertia_study.dynamics.torque import PARTS, Loads, joint_torques
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.writers.foxglove_layout import foxglove_layout, layout_path
from inertia_study.io.writers.recording_rrd import (
    ENTITY_LIMITS,
    ENTITY_MOTOR_POWER,
    ENTITY_MOTOR_SPEED,
    ENTITY_OPERATING,
    ENTITY_PARTS,
    ENTITY_TORQUE,
    TAB_NAMES,
    TORQUE_TAB_NAMES,
)
from inertia_study.io.writers.recording_series import DISPLAY_BUCKET, TORQUE_SERIES
from inertia_study.io.writers.recording_topics import TOPIC_MOTOR_POWER, TOPIC_MOTOR_SPEED, TOPIC_TORQUE
from inertia_study.io.writers.recordings import open_recordings, run_metadata

WRENCH = Loads(wrench=np.array([100.0, 100.0, -150.0, 0.0, 0.0, 0.0]))  # RL15 paper, Eq. 1's example force [N]


def full_series(robot, motion, loads=WRENCH) -> dict[str, np.ndarray]:
    """Every series of TORQUE_SERIES at every sample, by the library's whole-trajectory route."""
    found = joint_torques(robot, motion, loads=loads)
    found["power"] = found["motor"] * found["motor_speed"]
    return found


def topic_of(name: str) -> str:
    return {"motor_speed": TOPIC_MOTOR_SPEED, "power": TOPIC_MOTOR_POWER}.get(name, TOPIC_TORQUE.format(name=name))


def record(folder, name: str, layout: str, *, rrd: bool = False):
    robot = load_robot(name)
    motion = sinusoids(robot, rate=1000.0, duration=2.3)
    mcap, rrd_path = folder / f"{layout}.mcap", (folder / f"{layout}.rrd") if rrd else None
    torques = TorqueSink(robot, motion, WRENCH)
    with open_recordings(robot, motion, mcap=mcap, rrd=rrd_path, frame="motor", metadata={"case": layout},
                         chunk_size=CHUNK, layout=layout, torques=torques) as sinks:
        study_inertia(robot, motion, sinks=[torques, *sinks], chunk_size=CHUNK)
    return robot, motion, mcap, rrd_path, torques.result()


def read_lossless(path) -> dict[str, np.ndarray]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    found: dict[str, list] = {}
    with open(path, "rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        for _, channel, _, message in reader.iter_decoded_messages(log_time_order=True):
            found.setdefault(channel.topic, []).append(list(message.position))
    return {topic: np.array(values) for topic, values in found.items()}


@pytest.mark.parametrize("name", ["rl15", "puma560"])
def test_lossless_recording_holds_every_torque_series_at_every_sample(tmp_path, name):
    robot, motion, mcap, _, _ = record(tmp_path, name, "lossless")
    topics = read_lossless(mcap)
    full = full_series(robot, motion)
    for series_name in TORQUE_SERIES:
        np.testing.assert_allclose(topics[topic_of(series_name)], full[series_name], rtol=1e-12, atol=1e-12,
                                   err_msg=series_name)
    parts = sum(topics[TOPIC_TORQUE.format(name=part)] for part in PARTS)
    np.testing.assert_allclose(parts, topics[TOPIC_TORQUE.format(name="link")], rtol=1e-12, atol=1e-9)
    assert np.abs(topics[TOPIC_TORQUE.format(name="external")]).max() > 1.0  # the wrench is in


@pytest.fixture(scope="module", params=["rl15", "puma560"])
def display(request, tmp_path_factory):
    folder = tmp_path_factory.mktemp(f"torques-{request.param}")
    robot, motion, mcap, rrd, stats = record(folder, request.param, "display", rrd=True)
    return robot, motion, read_display(mcap), read_rrd(rrd), rrd, stats


def test_display_mcap_holds_the_envelope_of_every_torque_series(display):
    robot, motion, (topics, metadata, _), _, _, _ = display
    full = full_series(robot, motion)
    decimated = set(json.loads(metadata["decimated_topics"]))
    for series_name in TORQUE_SERIES:
        topic = topic_of(series_name)
        assert topic in decimated
        times, values = reference(motion.t, full[series_name], DISPLAY_BUCKET)
        np.testing.assert_array_equal(topics[topic]["time"] - topics[topic]["time"][0], np.rint((times - times[0]) * 1e9))
        np.testing.assert_allclose(topics[topic]["data"], values, rtol=1e-12, atol=1e-12, err_msg=topic)


def test_rerun_recording_has_the_torques_their_limits_and_the_operating_points(display):
    robot, motion, _, found, _, stats = display
    full = full_series(robot, motion)
    drives = robot.drives
    for i in range(robot.n):
        times, values = reference(motion.t, full["motor"][:, [i]], DISPLAY_BUCKET)
        t, stored = series(found, ENTITY_TORQUE)
        np.testing.assert_array_equal(t, np.rint(times * 1e9))
        np.testing.assert_allclose(stored[:, [i]], values, rtol=1e-12, atol=1e-12)
        parts = series(found, ENTITY_PARTS.format(axis=i + 1))[1]
        expected = reference(motion.t, np.column_stack([full[p][:, i] for p in ("link", *PARTS)]), DISPLAY_BUCKET)[1]
        np.testing.assert_allclose(parts, expected, rtol=1e-12, atol=1e-12)
        limits = [v for v in (drives.max_torque[i], drives.rated_torque[i]) if v == v]
        if limits:
            t, lines = series(found, ENTITY_LIMITS.format(axis=i + 1))
            np.testing.assert_array_equal(lines, [[s * v for v in limits for s in (1, -1)]] * 2)
            assert t[0] == 0 and t[-1] == np.rint(motion.t[-1] * 1e9)
        else:
            assert ENTITY_LIMITS.format(axis=i + 1) not in found
        # the operating points: whole samples (speed and torque of one instant), the peaks among them
        entity = ENTITY_OPERATING.format(axis=i + 1)
        xy = np.array(found[f"{entity}/points"]["Points2D:positions"][1][0])
        w_ref = drives.max_speed[i] if drives.max_speed[i] == drives.max_speed[i] else stats.motor_speed.peak[i]
        tau_ref = drives.max_torque[i] if drives.max_torque[i] == drives.max_torque[i] else stats.motor.peak[i]
        speed, torque = xy[:, 0] * w_ref, -xy[:, 1] * tau_ref
        np.testing.assert_allclose(np.abs(torque).max(), stats.motor.peak[i], rtol=1e-6)  # float32 positions
        np.testing.assert_allclose(np.abs(speed).max(), stats.motor_speed.peak[i], rtol=1e-6)
        now_t, now = series(found, f"{entity}/now", "Points2D:positions")
        sample = np.searchsorted(motion.t, now_t / 1e9 - 1e-12)
        np.testing.assert_allclose(np.array([p[0] for p in now])[:, 0] * w_ref, full["motor_speed"][sample, i],
                                   rtol=1e-6, atol=1e-6 * w_ref)
        np.testing.assert_allclose(-np.array([p[0] for p in now])[:, 1] * tau_ref, full["motor"][sample, i],
                                   rtol=1e-6, atol=1e-6 * tau_ref)
    np.testing.assert_allclose(series(found, ENTITY_MOTOR_SPEED)[1],
                               reference(motion.t, full["motor_speed"], DISPLAY_BUCKET)[1], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(series(found, ENTITY_MOTOR_POWER)[1],
                               reference(motion.t, full["power"], DISPLAY_BUCKET)[1], rtol=1e-12, atol=1e-9)


def test_dashboard_has_the_drives_and_torques_tabs(display):
    robot, _, _, _, path, _ = display
    items, root = blueprint_tree(path)
    _, _, tabs = items[root]
    assert [items[tab][1] for tab in tabs] == [*TAB_NAMES, *TORQUE_TAB_NAMES] == [*TAB_NAMES, "Drives", "Torques"]
    drives, torques = (views_below(items, tab) for tab in tabs[len(TAB_NAMES):])
    kinds = [view[0] for view in drives]
    assert kinds == ["TimeSeries"] * robot.n + ["2D"] * robot.n + ["TimeSeries"] * 2
    assert [view[2] for view in drives[robot.n:2 * robot.n]] == [ENTITY_OPERATING.format(axis=i + 1) for i in range(robot.n)]
    assert [view[2] for view in drives[-2:]] == [ENTITY_MOTOR_SPEED, ENTITY_MOTOR_POWER]
    assert [view[2] for view in torques] == [ENTITY_PARTS.format(axis=i + 1) for i in range(robot.n)]


def test_foxglove_layout_with_torques_plots_recorded_topics_with_the_limits_in_titles():
    robot = load_robot("rl15")
    for lossless in (False, True):
        layout = foxglove_layout(robot, lossless=lossless, torques=True)
        tabs = layout["configById"]["Tab!inertia"]["tabs"]
        assert [tab["title"] for tab in tabs][2:4] == ["Drives", "Torque parts"]
        titles = [c["foxglovePanelTitle"] for key, c in layout["configById"].items() if key.startswith("Plot!motor-torque-")]
        assert len(titles) == robot.n
        assert f"max {robot.drives.max_torque[0]:.4g} N m" in titles[0] and titles[0].endswith("[N m]")
    without = foxglove_layout(robot, torques=False)
    assert [tab["title"] for tab in without["configById"]["Tab!inertia"]["tabs"]][2:3] == ["Matrix link"]


def test_analyze_records_torques_payload_and_loads(tmp_path):
    out, rrd = tmp_path / "run.mcap", tmp_path / "run.rrd"
    result = run("analyze", "--mcap", out, "--rrd", rrd, "--payload", "5@0,0,0.1", "--wrench", "100,100,-150",
                 "--gravity", "0,0,-9.8")
    assert result.exit_code == 0, result.output
    topics, metadata, summary = read_display(out)
    assert {channel.topic for channel in summary.channels.values()} >= {topic_of(name) for name in TORQUE_SERIES}
    payload = json.loads(metadata["payload"])
    assert payload["mass"] == 5.0 and payload["com"] == [0.0, 0.0, 0.1]
    loads = json.loads(metadata["torques"])
    assert loads["gravity_m_s2"] == [0.0, 0.0, -9.8]
    assert loads["wrench"]["force_n"] == [100.0, 100.0, -150.0]
    robot = load_robot("rl15")
    limits = json.loads(metadata["motor_limits"])
    assert limits["max_torque_n_m"] == [float(v) for v in robot.drives.max_torque]
    layout = json.loads(layout_path(out).read_text())
    paths = {p["value"].split(".")[0] for c in layout["configById"].values() for p in c.get("paths", [])}
    assert paths <= {channel.topic for channel in summary.channels.values()}
    assert any(path.startswith("/torque/") for path in paths)
    found = read_rrd(rrd)
    assert ENTITY_TORQUE in found


def test_metadata_without_drive_limits_says_unknown():
    from inertia_study.model.drives import Drives

    robot = load_robot("ur5")
    robot = robot.with_drives(Drives.none(robot.n))  # no drive data: limits unknown
    motion = sinusoids(robot)
    metadata = run_metadata(robot, motion, trajectory_path=None, frame="motor", method="crba", frame_meanings={},
                            command_line="test")
    assert json.loads(metadata["motor_limits"])["max_torque_n_m"] == [None] * robot.n
    assert metadata["payload"] == "none" and "torques" not in metadata

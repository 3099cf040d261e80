"""``trajectory generate | show`` and ``analyze`` on programs and recordings; one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, assert_one_line_error, run
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from inertia_study.io.readers.program_yaml import read_program
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.readers.trajectory_csv import read_csv_trajectory
from inertia_study.trajectory.programs import generate_program
from inertia_study.trajectory.programs.kinematics import Kinematics

PROGRAM = """\
robot: rl15
angle_unit: deg
period: 0.005
start: [0, 0, 30, 0, 60, 0]
moves:
  - ptp: [40, -10, 50, 20, 30, 10]
    profile: scurve
  - lin: {translate: [0, 0, -0.1]}
  - wait: 0.2
  - ptp: [0, 0, 30, 0, 60, 0]
    speed: 0.5
"""




@pytest.fixture(scope="module")
def rl15():
    return load_robot("rl15")


@pytest.fixture
def program(tmp_path):
    path = tmp_path / "prog.yaml"
    path.write_text(PROGRAM)
    return path


def generated(path, robot):
    return generate_program(read_program(path, robot), robot).trajectory


def test_generate_csv_reads_back_exactly(tmp_path, program, rl15):
    out = tmp_path / "prog.csv"
    result = run("trajectory", "generate", program, "-o", out)
    assert result.exit_code == 0, result.output
    assert "leading axis A1, scurve" in result.stdout and f"wrote {out} (" in result.stderr
    expected = generated(program, rl15)
    back = read_csv_trajectory(out, rl15.joint_names)
    for name in ("t", "q", "qd", "qdd"):
        np.testing.assert_array_equal(getattr(back, name), getattr(expected, name))


def test_generate_mcap_reads_back_with_the_ros2_reader_and_ours(tmp_path, program, rl15):
    out = tmp_path / "prog.mcap"
    assert run("trajectory", "generate", program, "-o", out, "--topic", "/rl15/joint_states").exit_code == 0
    expected = generated(program, rl15)
    with out.open("rb") as handle:
        decoded = [m.decoded_message for m in make_reader(handle, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    np.testing.assert_array_equal(np.array([m.position for m in decoded]), expected.q)
    np.testing.assert_array_equal(np.array([m.velocity for m in decoded]), expected.qd)
    result = run("trajectory", "show", out)
    assert result.exit_code == 0, result.output
    assert f"samples     {expected.samples}" in result.stdout
    assert "qd from the messages (consistent with the positions)" in result.stdout


def test_show_program_against_limits(program, rl15):
    result = run("trajectory", "show", program)
    assert result.exit_code == 0, result.output
    expected = generated(program, rl15)
    out = result.stdout
    assert f"samples     {expected.samples}, duration {expected.duration:.6g} s" in out
    assert "period      median 5 ms (min 5, max 5)" in out
    assert "velocities  analytic: exact derivatives" in out
    row = next(line for line in out.splitlines() if line.startswith("1 A1"))
    assert "0 .. 40 deg" in row and "-185 .. 185" in row and "100%" in row  # A1 leads at full speed


def test_analyze_program_equals_analyze_generated_csv(tmp_path, program):
    out = tmp_path / "prog.csv"
    run("trajectory", "generate", program, "-o", out)
    direct = json.loads(run("analyze", "--trajectory", program, "--json").stdout)
    via_csv = json.loads(run("analyze", "--trajectory", out, "--json").stdout)
    assert direct["samples"] == via_csv["samples"] and direct["derivatives"].startswith("analytic")
    np.testing.assert_array_equal(direct["max_abs"], via_csv["max_abs"])


def test_analyze_uses_the_programs_robot():
    result = run("analyze", "--trajectory", ROOT / "trajectories" / "ur5-pick-place.yaml", "--json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["robot"] == "ur5"


def test_analyze_default_is_the_rl15_program():
    out = json.loads(run("analyze", "--json").stdout)
    assert out["trajectory"].endswith("rl15-workspace.yaml") and out["robot"] == "rl15"
    assert 10.0 <= out["duration_s"] <= 20.0


def test_analyze_recording_with_options(tmp_path, program, rl15):
    out = tmp_path / "prog.mcap"
    run("trajectory", "generate", program, "-o", out)
    result = run("analyze", "--trajectory", out, "--topic", "/joint_states", "--time", "log",
                 "--start", "0.5", "--end", "1.5", "--resample", "0.01", "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["samples"] == 101 and summary["duration_s"] == pytest.approx(1.0)
    assert any("resampled" in n for n in summary["trajectory_notes"])
    result = run("analyze", "--trajectory", out, "--fix", "A6=0.5", "--json")
    assert result.exit_code == 0 and "--fix overrides recorded joint(s) A6" in result.stderr


def test_truncated_recording_says_what_was_lost(tmp_path, program, rl15):
    from mcap_ros2.writer import Writer
    from test_jointstate_mcap import JOINT_STATE_MSGDEF

    motion = generated(program, rl15)
    path = tmp_path / "full.mcap"
    with path.open("wb") as handle:
        writer = Writer(handle, chunk_size=16 * 1024)  # many chunks, as a long recording has
        schema = writer.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_MSGDEF)
        for k, t in enumerate(motion.t):
            stamp = 10**18 + int(round(t * 1e9))
            writer.write_message("/joint_states", schema, {
                "header": {"stamp": {"sec": stamp // 10**9, "nanosec": stamp % 10**9}, "frame_id": ""},
                "name": list(rl15.joint_names), "position": motion.q[k].tolist(), "velocity": [], "effort": []},
                log_time=stamp)
        writer.finish()
    data = path.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    result = run("trajectory", "show", tmp_path / "cut.mcap")
    assert result.exit_code == 0, result.output
    assert "warning" not in result.stdout and "file cut short (or corrupt) after byte" in result.stdout
    assert "complete chunk(s); the last" in result.stdout and "were lost" in result.stdout
    result = run("analyze", "--trajectory", tmp_path / "cut.mcap")
    assert result.exit_code == 0 and "were lost" in result.stderr
    (tmp_path / "stub.mcap").write_bytes(data[:200])  # nothing complete: the error says why
    assert_one_line_error(run("analyze", "--trajectory", tmp_path / "stub.mcap"), "no sensor_msgs/msg/JointState topic",
                   "file cut short")


# --- bad input: one line, exit != 0, no traceback -------------------------------------------

BAD_PROGRAMS = [
    ("  - circ: [1, 2]\n", "prog.yaml:6: move 1: unknown move type 'circ'"),
    ("  - ptp: [0, 0, 30, 0, 60, 0]\n    spede: 1\n", "prog.yaml:7: unknown field 'spede' in a ptp move"),
    ("  - ptp: [0, 0, 30, 0, 60, 500]\n", "prog.yaml:6: joint 'A6' target 500 deg is outside its limits [-350, 350] deg"),
    ("  - ptp: {position: [2.5, 0, 2.5]}\n", "prog.yaml:6: move 1 (ptp to a pose of 'tool'): pose unreachable"),
    ("  - ptp: [0, 0, 30, 0, 60, 0]\n    speed: 0\n", "prog.yaml:7: speed must be a fraction in (0, 1], found 0"),
    ("  - ptp: [0, 0, 30, 0, 60, 0]\n    speed: 1.2\n", "prog.yaml:7: speed must be a fraction in (0, 1], found 1.2"),
    ("  - lin: {translate: [0, 0, 0.1]}\n    accel: -1\n", "prog.yaml:7: accel must be a fraction in (0, 1]"),
    ("  - lin: {translate: [0, 0, 0.1]}\n    frame: flange\n", "frame 'flange' is not in the model (frames:"),
]


@pytest.mark.parametrize("moves, message", BAD_PROGRAMS)
def test_bad_programs(tmp_path, moves, message):
    path = tmp_path / "prog.yaml"
    path.write_text("robot: rl15\nangle_unit: deg\nperiod: 0.005\nstart: [0, 0, 30, 0, 60, 0]\nmoves:\n" + moves)
    for command in (["trajectory", "generate", path, "-o", tmp_path / "x.csv"], ["analyze", "--trajectory", path]):
        assert_one_line_error(run(*command), message)
    assert not (tmp_path / "x.csv").exists()


def test_lin_through_a_singularity(tmp_path, rl15):
    pose = Kinematics(rl15.model, "tool").pose(np.radians([0, 0, 45, 0, -20, 0]))
    rpy = np.degrees(pin.rpy.matrixToRpy(pose.rotation)).tolist()
    path = tmp_path / "sing.yaml"
    path.write_text(f"robot: rl15\nstart: [0, 0, 45, 0, 10, 0]\nmoves:\n  - lin: {{position: {pose.translation.tolist()}, rpy: {rpy}}}\n")
    assert_one_line_error(run("trajectory", "generate", path, "-o", tmp_path / "x.mcap"), "sing.yaml:4: move 1 (lin) at sample",
                   "singularity")
    assert not list(tmp_path.glob("*.mcap")) and not list(tmp_path.glob(".*"))


@pytest.mark.parametrize("period", ["0", "-1"])
def test_bad_period(tmp_path, period):
    path = tmp_path / "p.yaml"
    path.write_text(f"robot: rl15\nperiod: {period}\nstart: [0, 0, 30, 0, 60, 0]\nmoves:\n  - wait: 1\n")
    assert_one_line_error(run("trajectory", "show", path), "p.yaml:2: period must be > 0")


def test_bad_outputs(tmp_path, program):
    assert_one_line_error(run("trajectory", "generate", program, "-o", tmp_path / "x.txt"), "unsupported output format '.txt'")
    (tmp_path / "plain").write_text("a file, not a folder")
    assert_one_line_error(run("trajectory", "generate", program, "-o", tmp_path / "plain" / "x.csv"), "plain is a file")
    assert_one_line_error(run("trajectory", "generate", tmp_path / "none.yaml", "-o", tmp_path / "x.csv"), "no such program file")


def bag(tmp_path, name, write):
    from mcap_ros2.writer import Writer

    path = tmp_path / name
    with path.open("wb") as handle:
        writer = Writer(handle)
        write(writer)
        writer.finish()
    return path


def joint_schema(writer):
    from test_jointstate_mcap import JOINT_STATE_MSGDEF

    return writer.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_MSGDEF)


def states(writer, schema, messages, topic="/joint_states"):
    names = ["A1", "A2", "A3", "A4", "A5", "A6"]
    for stamp, position in messages:
        message = {"header": {"stamp": {"sec": stamp // 10**9, "nanosec": stamp % 10**9}, "frame_id": ""},
                   "name": names, "position": position, "velocity": [], "effort": []}
        writer.write_message(topic, schema, message, log_time=stamp)


def test_bad_recordings(tmp_path):
    T0 = 1_700_000_000 * 10**9
    good = [[0.0, 0.0, 0.5, 0.0, 0.5, 0.0]]

    def string_only(w):
        s = w.register_msgdef("std_msgs/msg/String", "string data\n")
        w.write_message("/chatter", s, {"data": "x"}, log_time=T0)

    assert_one_line_error(run("trajectory", "show", bag(tmp_path, "s.mcap", string_only)), "no sensor_msgs/msg/JointState topic")

    def both(w):
        string_only(w)
        states(w, joint_schema(w), [(T0 + k * 10**7, good[0]) for k in range(5)])

    path = bag(tmp_path, "b.mcap", both)
    assert_one_line_error(run("trajectory", "show", path, "--topic", "/chatter"), "is std_msgs/msg/String, not sensor_msgs/msg/JointState")
    assert run("trajectory", "show", path).exit_code == 0
    lengths = bag(tmp_path, "l.mcap", lambda w: states(w, joint_schema(w), [(T0, [0.0] * 5), (T0 + 10**7, [0.0] * 5)]))
    assert_one_line_error(run("analyze", "--trajectory", lengths), "6 names but 5 positions")
    nan = bag(tmp_path, "n.mcap", lambda w: states(w, joint_schema(w), [(T0, good[0]), (T0 + 10**7, [float("nan")] + good[0][1:])]))
    assert_one_line_error(run("analyze", "--trajectory", nan), "position of joint 'A1' is nan at t = 0.01 s")
    zero = bag(tmp_path, "z.mcap", lambda w: states(w, joint_schema(w), [(0, good[0]), (0, good[0])]))
    assert_one_line_error(run("analyze", "--trajectory", zero), "timestamps are zero everywhere")
    text = tmp_path / "t.mcap"
    text.write_text("hello")
    assert_one_line_error(run("analyze", "--trajectory", text), "not an MCAP file")
    assert_one_line_error(run("analyze", "--trajectory", path, "--fix", "A7=1"), "--fix: joint 'A7' is not in the model")


def test_recording_options_are_refused_elsewhere(program):
    assert_one_line_error(run("analyze", "--trajectory", program, "--topic", "/x"), "--topic apply to .mcap recordings only")
    result = run("analyze", "--trajectory", program, "--fix", "A1")
    assert result.exit_code != 0 and "expected JOINT=VALUE" in result.output and "Traceback" not in result.output
    result = run("trajectory", "show", program, "--time", "wall")
    assert result.exit_code != 0 and "'wall' is not one of auto, header, log" in result.output


def test_window_on_a_program(program):
    result = run("trajectory", "show", program, "--start", "0.5", "--end", "1.0")
    assert result.exit_code == 0, result.output
    assert "samples     101, duration 0.5 s (t = 0.5 .. 1 s)" in result.stdout


def test_generated_mcap_names_its_robot(tmp_path):
    """A generated recording carries its robot: show and analyze need no --robot."""
    out = tmp_path / "ur5.mcap"
    assert run("trajectory", "generate", ROOT / "trajectories" / "ur5-pick-place.yaml", "-o", out).exit_code == 0
    shown = run("trajectory", "show", out)
    assert shown.exit_code == 0, shown.output
    assert "robot       ur5" in shown.stdout
    analyzed = run("analyze", "--trajectory", out, "--json")
    assert analyzed.exit_code == 0 and json.loads(analyzed.stdout)["robot"] == "ur5"

"""The command line: outputs against direct computation, and one-line errors for bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import ROOT, assert_one_line_error, run

from inertia_study.dynamics.inertia import inertia_matrices
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.readers.trajectory_csv import read_csv_trajectory

DEMO = ROOT / "trajectories" / "rl15-demo.csv"


@pytest.fixture(scope="module")
def demo_h():
    robot = load_robot("rl15")
    trajectory = read_csv_trajectory(DEMO, robot.joint_names)
    return robot, inertia_matrices(robot, trajectory.q, frame="link")


def test_analyze_default_prints_table_1():
    result = run("analyze")
    assert result.exit_code == 0, result.output
    assert "Maximum absolute value of each element [kg m^2]" in result.stdout
    assert "frame       paper" in result.stdout
    for axis in ("1 A1", "6 A6"):
        assert axis in result.stdout


@pytest.mark.parametrize("frame", ["link", "paper", "motor"])
def test_analyze_json_matches_direct_computation(frame, demo_h):
    robot, H = demo_h
    result = run("analyze", "--robot", "rl15", "--trajectory", DEMO, "--frame", frame, "--json")
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    r = robot.drives.gear_ratio
    Hf = {"link": H, "paper": H / r[:, None], "motor": H / np.outer(r, r)}[frame]
    assert out["robot"] == "rl15" and out["frame"] == frame and out["joint_names"] == list(robot.joint_names)
    assert out["samples"] == 2401 and out["duration_s"] == pytest.approx(12.0)
    np.testing.assert_allclose(out["max_abs"], np.abs(Hf).max(axis=0), rtol=1e-14)
    np.testing.assert_allclose(out["min"], Hf.min(axis=0), rtol=1e-14)
    np.testing.assert_allclose(out["max"], Hf.max(axis=0), rtol=1e-14)
    np.testing.assert_allclose(out["mean"], Hf.mean(axis=0), rtol=1e-11, atol=1e-15)
    np.testing.assert_allclose(out["std"], Hf.std(axis=0), rtol=1e-7, atol=1e-12 * np.abs(Hf).max())
    diagonal = np.diagonal(Hf, axis1=1, axis2=2)
    np.testing.assert_allclose(out["diagonal"]["ratio"], diagonal.max(0) / diagonal.min(0), rtol=1e-14)
    assert np.array(out["units"]).shape == (6, 6)


def test_analyze_symmetric_frame_prints_upper_triangle():
    lines = run("analyze", "--frame", "motor").stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("Maximum absolute"))
    row6 = lines[start + 8].split()
    assert row6[0] == "6" and len(row6) == 2  # only the diagonal on the last row


def test_analyze_without_drives_says_so(tmp_path):
    text = (ROOT / "robots" / "rl15.yaml").read_text()
    text = "\n".join(line for line in text.splitlines() if "drive:" not in line and "max_torque, max_speed_rpm published" not in line)
    path = tmp_path / "bare.yaml"
    path.write_text(text)
    result = run("analyze", "--robot", path, "--trajectory", DEMO)
    assert result.exit_code == 0, result.output
    assert "none given: r = 1 and J_m = 0" in result.stdout


def test_analyze_writes_output_file(tmp_path):
    out = tmp_path / "table.json"
    result = run("analyze", "--json", "-o", out)
    assert result.exit_code == 0 and result.stdout == ""
    assert json.loads(out.read_text())["frame"] == "paper"


def test_robots_and_robot_json():
    result = run("robots")
    assert result.exit_code == 0
    assert "rl15" in result.stdout and "puma560" in result.stdout and "ur5" in result.stdout
    result = run("robot", "ur5", "--json")
    out = json.loads(result.stdout)
    assert out["joint_names"][0] == "shoulder_pan_joint" and len(out["joint_names"]) == 6
    assert out["drives"]["elbow_joint"]["gear_ratio"] == 101
    assert set(out["limits"]["elbow_joint"]) == {"lower", "upper", "velocity"}
    assert run("robot", "rl15").exit_code == 0


def csv_with(tmp_path, a2_value: float) -> str:
    path = tmp_path / "limits.csv"
    rows = "\n".join(f"{k * 0.005},0,{a2_value},0.5,0,0.5,0" for k in range(10))
    path.write_text("t,A1,A2,A3,A4,A5,A6\n" + rows + "\n")
    return path


def test_limits_warning_and_strict(tmp_path):
    path = csv_with(tmp_path, np.radians(130))  # A2 upper limit is 125 deg
    result = run("analyze", "--trajectory", path)
    assert result.exit_code == 0
    assert "warning:" in result.stderr and "joint 'A2' leaves its limits at sample 0" in result.stderr
    assert_one_line_error(run("analyze", "--trajectory", path, "--strict-limits"), "joint 'A2' leaves its limits")


def test_bad_inputs(tmp_path, write):
    assert_one_line_error(run("analyze", "--robot", "rl51"), "unknown robot 'rl51'", "rl15")
    assert_one_line_error(run("analyze", "--trajectory", tmp_path / "none.csv"), "none.csv: no such file")
    bad = write("bad.csv", "t,A1,A2,A3,A4,A5\n0,0,0,0,0,0\n1,0,0,0,0,0\n")
    assert_one_line_error(run("analyze", "--trajectory", bad), "missing joint column(s): A6")
    drives = write("drives.yaml", "drives:\n  A7: {gear_ratio: 10}\n")
    assert_one_line_error(run("analyze", "--drives", drives), "drives.yaml:2:", "'A7'")
    broken = write("broken.yaml", "name: [\n")
    assert_one_line_error(run("analyze", "--robot", broken), "broken.yaml:", "invalid YAML")
    (tmp_path / "plain").write_text("a file, not a folder")
    assert_one_line_error(run("analyze", "-o", tmp_path / "plain" / "out.txt"), "plain is a file")


def test_bad_option_values():
    result = run("analyze", "--frame", "joint")
    assert result.exit_code != 0 and "'joint' is not one of link, paper, motor" in result.output
    assert "Traceback" not in result.output


def test_output_file_gets_the_usual_mode(tmp_path):
    import os
    import stat

    out = tmp_path / "table.txt"
    assert run("analyze", "-o", out).exit_code == 0
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~mask


def test_json_output_has_no_nan_or_infinity():
    """A max/min ratio of a zero diagonal is ``null``, so every ``--json`` parses as strict JSON."""
    from inertia_study.cli.analyze import json_ready

    out = json_ready({"diagonal": {"ratio": [2.0, float("nan"), float("inf")]}, "rows": [(1.0, -float("inf"))], "n": 3})
    assert out == {"diagonal": {"ratio": [2.0, None, None]}, "rows": [[1.0, None]], "n": 3}
    result = run("analyze", "--json")
    assert result.exit_code == 0
    json.loads(result.stdout, parse_constant=lambda name: pytest.fail(f"{name} in --json"))

"""Limits before work: inputs that ask for too much are refused up front, in one line, naming the limit."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from conftest import ROOT, assert_one_line_error, run

DEMO = ROOT / "trajectories" / "rl15-demo.csv"
START = "start: [0, 0, 0, 0, 0, 0]\n"


def quick(result, seconds: float = 20.0):
    assert time.perf_counter() - quick.started < seconds
    return result


@pytest.fixture(autouse=True)
def clock():
    quick.started = time.perf_counter()


@pytest.mark.parametrize("program, fragment", [
    ("robot: rl15\n" + START + "moves:\n  - ptp: [10, 0, 0, 0, 0, 0]\n  - wait: 100000000000000000000\n",
     "p.yaml:5: move 2 (wait) ends at t = 1e+20 s: at a period of 0.005 s the trajectory would have 2e+22 samples"),
    ("robot: rl15\nperiod: 1e-300\n" + START + "moves:\n  - ptp: [10, 0, 0, 0, 0, 0]\n",
     "move 1 (ptp) ends at t = 0.358057 s: at a period of 1e-300 s the trajectory would have 3.58e+299 samples"),
    ("robot: rl15\nperiod: 1e-9\n" + START + "moves:\n  - ptp: [10, 0, 0, 0, 0, 0]\n", "358057438 samples"),
])
@pytest.mark.parametrize("command", [["analyze", "--trajectory"], ["trajectory", "show"], ["export", "--trajectory"]])
def test_programs_that_would_sample_too_much_are_refused_up_front(write, program, fragment, command):
    path = write("p.yaml", program)
    args = [*command, path] + (["-o", path.with_suffix(".json")] if command[0] == "export" else [])
    line = assert_one_line_error(quick(run(*args)), fragment)
    assert "more than the limit of 10000000 (set INERTIA_STUDY_MAX_SAMPLES to allow more)" in line


def test_the_sample_limit_is_configurable(write, monkeypatch):
    path = write("p.yaml", "robot: rl15\n" + START + "moves:\n  - wait: 1.0\n")
    assert run("analyze", "--trajectory", path).exit_code == 0
    monkeypatch.setenv("INERTIA_STUDY_MAX_SAMPLES", "100")
    assert_one_line_error(run("analyze", "--trajectory", path), "201 samples, more than the limit of 100")
    monkeypatch.setenv("INERTIA_STUDY_MAX_SAMPLES", "-3")
    assert_one_line_error(run("analyze", "--trajectory", path), "INERTIA_STUDY_MAX_SAMPLES='-3': must be a positive integer")


def test_resampling_a_recording_finely_is_refused(tmp_path):
    out = tmp_path / "w.mcap"
    assert run("trajectory", "generate", ROOT / "trajectories" / "rl15-workspace.yaml", "-o", out).exit_code == 0
    assert_one_line_error(quick(run("analyze", "--trajectory", out, "--resample", "1e-12")),
                          "w.mcap (/joint_states): resampling", "every --resample 1e-12 s would make", "samples, more than")


def scaled_demo(tmp_path, factor: float, columns: int = 7):
    lines = []
    for line in DEMO.read_text().splitlines():
        if line.startswith("#"):
            continue
        parts = line.split(",")[:columns]
        if line[0].isdigit():
            parts[0] = repr(float(parts[0]) * factor)
        lines.append(",".join(parts))
    path = tmp_path / "scaled.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("factor", [1e-300, 1e-100, 1e-12])
def test_a_tiny_period_is_one_line_for_every_command(tmp_path, factor):
    csv = scaled_demo(tmp_path, factor)
    for args in (["analyze", "--trajectory", csv], ["export", "--trajectory", csv, "-o", tmp_path / "m.json"]):
        result = run(*args)
        assert_one_line_error(result, "scaled.csv:3 (column 't'): a time step of", "below the least step of 1e-09 s")
    assert not (tmp_path / "m.json").exists()


def test_export_on_a_fine_but_legal_period_writes_finite_json(tmp_path):
    csv = scaled_demo(tmp_path, 1e-6)  # 5 ns steps: fast motion, finite numbers
    out = tmp_path / "m.json"
    result = run("export", "--trajectory", csv, "-o", out)
    if result.exit_code == 0:
        json.loads(out.read_text(), parse_constant=lambda name: pytest.fail(f"{name} in MODEL.json"))
    else:
        assert_one_line_error(result)


def test_values_no_motion_has_are_refused(tmp_path):
    rows = DEMO.read_text().splitlines()
    rows[3] = ",".join(["0.005", "1e200"] + rows[3].split(",")[2:])
    (tmp_path / "big.csv").write_text("\n".join(rows) + "\n")
    assert_one_line_error(run("analyze", "--trajectory", tmp_path / "big.csv"),
                          "big.csv:4 (column 'A1'): value 1e200 is beyond the limit of 1e+12")


@pytest.mark.parametrize("drive, fragment", [
    ("{gear_ratio: 1e-300, rotor_inertia: 1e-4}", "drive of joint 'A2': gear_ratio 1e-300 is out of range"),
    ("{gear_ratio: -1e9}", "is out of range: |r| must be between 1e-06 and 1e+06"),
    ("{gear_ratio: -1e300}", "'gear_ratio' is -1e+300: beyond 1e+12"),
    ("{gear_ratio: 1e6, rotor_inertia: 1e3}", "rotor_inertia 1000.0 kg m^2 times gear_ratio^2 is 1e+15"),
])
def test_gear_ratios_that_overflow_the_motor_frame_are_refused(write, drive, fragment):
    drives = write("d.yaml", f"drives:\n  A2: {drive}\n")
    assert_one_line_error(run("analyze", "--drives", drives, "--frame", "motor"), "d.yaml:2:", fragment)


def chain_yaml(joints: int) -> str:
    lines = ["convention: standard_dh", "angle_unit: deg", "joints:"]
    for i in range(joints):
        lines += [f"  - name: j{i + 1}", "    type: revolute", f"    dh: {{a: 0.1, alpha: {90 if i % 2 else -90}, d: 0.05}}",
                  "    limits: {lower: -170, upper: 170, velocity: 90}",
                  "    link: {mass: 1.0, com: [-0.05, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}"]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("method", ["symbolic", "symbolic-numpy", "symbolic-c"])
def test_a_30_joint_robot_is_refused_by_the_closed_form(write, method):
    robot = write("chain30.yaml", chain_yaml(30))
    still = write("still.yaml", "start: [" + ", ".join(["0"] * 30) + "]\nmoves:\n  - wait: 0.05\n")
    line = assert_one_line_error(quick(run("analyze", "--robot", robot, "--trajectory", still, "--method", method), 10.0),
                                 f"method {method!r} derives H by computer algebra", "the model has 30 joints")
    assert "more than the limit of 7 (set INERTIA_STUDY_MAX_SYMBOLIC_JOINTS" in line and "choose another --method" in line
    result = run("analyze", "--robot", robot, "--trajectory", still, "--json")
    assert result.exit_code == 0 and np.isfinite(json.loads(result.stdout)["max_abs"]).all()


def test_methods_with_too_many_samples_is_refused():
    assert_one_line_error(quick(run("methods", "--samples", "1000000000000")), "1000000000000 samples, more than the limit")


def test_option_values_beyond_any_machine_are_one_line(tmp_path):
    assert_one_line_error(run("export", "--trajectory", DEMO, "-o", tmp_path / "m.json", "--bandwidth-hz", "1e300"),
                          "bandwidth must be > 0 rad/s (and at most 1e+12)")
    out = tmp_path / "w.mcap"
    assert run("trajectory", "generate", ROOT / "trajectories" / "rl15-workspace.yaml", "-o", out).exit_code == 0
    assert_one_line_error(run("analyze", "--trajectory", out, "--resample", "1e300"), "keeps 1 sample")

"""No command replaces its own inputs, a device or an existing file without --force; stale partials are named."""

from __future__ import annotations

import os
import shutil

import pytest
from conftest import ROOT, assert_one_line_error, run

DEMO = ROOT / "trajectories" / "rl15-demo.csv"
PROGRAM = ROOT / "trajectories" / "rl15-workspace.yaml"


@pytest.fixture
def inputs(tmp_path):
    """Copies of a robot, a drives overlay, a CSV trajectory and a program, in ``tmp_path``."""
    for source in (ROOT / "robots" / "rl15.yaml", DEMO, PROGRAM):
        shutil.copy(source, tmp_path)
    (tmp_path / "d.yaml").write_text("drives:\n  A1: {gear_ratio: 100, rotor_inertia: 1e-4}\n")
    return tmp_path


def unchanged(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


@pytest.mark.parametrize("args", [
    ["analyze", "--trajectory", "{t}", "-o", "{t}"],
    ["analyze", "--trajectory", "{t}", "-o", "{t}", "--force"],
    ["analyze", "--trajectory", "{t}", "--drives", "{d}", "-o", "{d}", "--force"],
    ["analyze", "--robot", "{r}", "--trajectory", "{t}", "-o", "{r}", "--force"],
    ["analyze", "--trajectory", "{t}", "--mcap", "{t}", "--force"],
    ["export", "--robot", "{r}", "--trajectory", "{t}", "-o", "{r}", "--force"],
    ["export", "--trajectory", "{t}", "--drives", "{d}", "-o", "{d}", "--force"],
    ["trajectory", "generate", "{p}", "-o", "{pcsv}", "--force"],
    ["trajectory", "generate", "{p}", "--robot", "{r}", "--drives", "{d}", "-o", "{dcsv}", "--force"],
    ["analyze", "--trajectory", "{t}", "-o", "{link}", "--force"],
    ["analyze", "--trajectory", "{t}", "-o", "{hard}", "--force"],
])
def test_no_command_writes_over_one_of_its_inputs(inputs, args):
    (inputs / "link.csv").symlink_to(inputs / "rl15-demo.csv")
    os.link(inputs / "rl15-demo.csv", inputs / "hard.csv")
    (inputs / "p.csv").symlink_to(inputs / "rl15-workspace.yaml")  # generate -o p.csv: the program itself
    (inputs / "dd.csv").symlink_to(inputs / "d.yaml")
    names = {"t": inputs / "rl15-demo.csv", "d": inputs / "d.yaml", "r": inputs / "rl15.yaml",
             "p": inputs / "rl15-workspace.yaml", "link": inputs / "link.csv", "hard": inputs / "hard.csv",
             "pcsv": inputs / "p.csv", "dcsv": inputs / "dd.csv"}
    before = unchanged(inputs)
    assert_one_line_error(run(*[a.format(**names) for a in args]), "output would overwrite the input file")
    assert unchanged(inputs) == before


def test_a_program_s_robot_file_is_an_input(inputs):
    robot = inputs / "rl15.yaml"
    (inputs / "p.yaml").write_text(PROGRAM.read_text().replace("robot: rl15", f"robot: {robot.name}", 1))
    assert "robot: rl15.yaml" in (inputs / "p.yaml").read_text()
    before = robot.read_bytes()
    assert_one_line_error(run("analyze", "--trajectory", inputs / "p.yaml", "-o", robot, "--force"),
                          "output would overwrite the input file")
    assert robot.read_bytes() == before


@pytest.mark.parametrize("command", [
    ["trajectory", "generate", PROGRAM, "-o", "{out}.csv"],
    ["trajectory", "generate", PROGRAM, "-o", "{out}.mcap"],
    ["analyze", "--trajectory", DEMO, "-o", "{out}.txt"],
    ["analyze", "--trajectory", DEMO, "--mcap", "{out}.mcap"],
    ["analyze", "--trajectory", DEMO, "--rrd", "{out}.rrd"],
    ["export", "--trajectory", DEMO, "-o", "{out}.json"],
])
def test_one_overwrite_rule_for_every_output(tmp_path, command):
    args = [str(a).format(out=tmp_path / "out") for a in command]
    target = next(a for a in args if a.startswith(str(tmp_path)))
    with open(target, "wb") as handle:
        handle.write(b"keep me")
    assert_one_line_error(run(*args), "already exists", "--force")
    assert open(target, "rb").read() == b"keep me"
    if "generate" in args or "-o" in args and args[0] == "analyze":  # the quick ones: --force replaces it
        result = run(*args, "--force")
        assert result.exit_code == 0, result.output
        assert open(target, "rb").read() != b"keep me"


@pytest.mark.parametrize("target", ["/dev/full", "/dev/null", "{tmp}/null", "{tmp}/full", "{tmp}/fifo"])
def test_devices_pipes_and_links_to_them_are_refused(tmp_path, target):
    (tmp_path / "null").symlink_to("/dev/null")
    (tmp_path / "full").symlink_to("/dev/full")
    os.mkfifo(tmp_path / "fifo")
    path = target.format(tmp=tmp_path)
    (tmp_path / "dev.csv").symlink_to(path)  # generate picks the format from the suffix
    for args in (["analyze", "--trajectory", DEMO, "-o", path, "--force"],
                 ["analyze", "--trajectory", DEMO, "--mcap", path, "--force"],
                 ["trajectory", "generate", PROGRAM, "-o", tmp_path / "dev.csv", "--force"]):
        assert_one_line_error(run(*args), "not a regular file")
    assert (tmp_path / "null").is_symlink() and (tmp_path / "full").is_symlink()


def test_a_report_folder_holding_an_input_is_not_replaced(tmp_path):
    report = tmp_path / "rep"
    report.mkdir()
    (report / "report.md").write_text("an earlier report")
    shutil.copy(DEMO, report / "t.csv")
    assert_one_line_error(run("report", "--trajectory", report / "t.csv", "-o", report, "--force"),
                          "would delete the input file")
    assert (report / "t.csv").read_bytes() == DEMO.read_bytes()


def test_stale_partials_beside_an_output_are_named(tmp_path):
    (tmp_path / ".run.mcap.k2x8_q1a.partial").write_bytes(b"\x89MCAP0\r\n" + b"x" * 2000)
    result = run("analyze", "--trajectory", DEMO, "-o", tmp_path / "out.txt")
    assert result.exit_code == 0, result.output
    warning = [line for line in result.stderr.splitlines() if "partial file(s) left by interrupted runs" in line]
    assert len(warning) == 1 and ".run.mcap.k2x8_q1a.partial (2.0 kB)" in warning[0]
    assert "inertia-study recover FILE" in warning[0]

"""The edges a new user trips on (issue 12): recorded arms, robot inference, outputs, the command line.

Each test is one item of the issue, tried the way a user would.
"""

from __future__ import annotations

import io
import json
import time

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, assert_one_line_error, run
from recording_cases import sinusoids

from inertia_study.cli.console import PLAIN_DELAY, PLAIN_INTERVAL, Progress, human_size
from inertia_study.dynamics.backends import make_backend
from inertia_study.errors import UnsupportedModel
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.readers.trajectory_robot import csv_robot, match_joint_names
from inertia_study.io.writers.jointstate_mcap import write_jointstate_mcap
from inertia_study.io.writers.trajectory_csv import write_csv_trajectory
from inertia_study.model.pinocchio_model import BASE_AXES
from inertia_study.trajectory.trajectory import limit_excursions

DEMO = ROOT / "trajectories" / "rl15-demo.csv"


def short_demo(path, rows: int = 120):
    """The first ``rows`` samples of the RL15 demo CSV (0.6 s), for commands that run the whole study."""
    lines = DEMO.read_text().splitlines()
    path.write_text("\n".join(lines[: rows + 2]) + "\n")
    return path


def crba(robot, q):
    out = np.empty((len(q), robot.n, robot.n))
    make_backend(robot.model, "crba").compute(q, out)
    return out


# Recorded arms: --base, loading without meshes, limits


def test_example_robots_load_without_their_loaders_meshes(monkeypatch):
    from example_robot_data.utils import RobotLoader

    def refuse(*args, **kwargs):
        raise AssertionError("the example-robot-data loader ran: it builds the meshes")

    monkeypatch.setattr(RobotLoader, "__init__", refuse)
    start = time.perf_counter()
    for name in ("so101", "so100", "ur5", "solo12", "panda"):
        assert load_robot(name).n > 0
    assert time.perf_counter() - start < 10  # each well under a second; meshes took 11-56 s for so101


def test_the_mesh_free_model_is_the_loaders_model():
    import example_robot_data

    ours = load_robot("ur5")
    theirs = example_robot_data.load("ur5").model  # the independent route: the loader itself (meshes too)
    assert ours.joint_names == tuple(theirs.names[1:])
    q = np.random.default_rng(3).uniform(-np.pi, np.pi, (20, ours.n))
    expected = np.stack([pin.crba(theirs, theirs.createData(), x) - np.diag(theirs.armature) for x in q])
    np.testing.assert_allclose(crba(ours, q), expected, rtol=1e-12, atol=1e-15)


def test_table_top_arms_are_fixed_and_float_on_request():
    fixed = load_robot("so101")
    assert fixed.base_dofs == 0 and fixed.n == 6 and not set(BASE_AXES) & set(fixed.joint_names)
    floating = load_robot("so101", base="floating")
    assert floating.base_dofs == 6 and floating.joint_names[:6] == BASE_AXES and floating.n == 12
    assert load_robot("solo12").base_dofs == 6 and load_robot("solo12", base="fixed").n == 12
    # with the base at rest at the origin, the joint block of the floating H is the fixed arm's H
    q = np.random.default_rng(5).uniform(-1, 1, (10, 6))
    H_floating = crba(floating, np.hstack([np.zeros((10, 6)), q]))
    np.testing.assert_allclose(H_floating[:, 6:, 6:], crba(fixed, q), rtol=1e-12, atol=1e-15)
    with pytest.raises(UnsupportedModel, match="base='floating' needs a URDF"):
        load_robot("rl15", base="floating")
    with pytest.raises(UnsupportedModel, match="base must be one of auto, fixed, floating"):
        load_robot("so101", base="wobbly")


@pytest.fixture
def so101_bag(tmp_path):
    """A ROS 2 recording of a table-top SO-101: its six joints, no base axes, no robot metadata."""
    arm = load_robot("so101")
    path = tmp_path / "so101.mcap"
    write_jointstate_mcap(path, sinusoids(arm, rate=50.0, duration=2.0))
    return path


def test_a_recording_of_a_table_top_arm_analyses_fixed_base(so101_bag):
    result = run("trajectory", "show", so101_bag, "--robot", "so101")
    assert result.exit_code == 0, result.output
    assert "robot       so101 (6 axes)" in result.stdout
    error = assert_one_line_error(run("trajectory", "show", so101_bag, "--robot", "so101", "--base", "floating"),
                                  "base_x", "never appear", "--base fixed", "--fix JOINT=VALUE")
    assert "{" not in error
    assert_one_line_error(run("analyze", "--trajectory", so101_bag, "--robot", "so101", "--base", "sideways"),
                          "--base must be one of auto, fixed, floating")


def test_a_recording_with_base_axes_analyses_floating(tmp_path):
    arm = load_robot("so101", base="floating")
    path = tmp_path / "moving.mcap"
    write_jointstate_mcap(path, sinusoids(arm, rate=50.0, duration=1.0), robot="so101")
    result = run("trajectory", "show", path)
    assert result.exit_code == 0, result.output
    assert "robot       so101 (12 axes)" in result.stdout


def test_limit_excursions_count_the_samples_and_the_largest_excess():
    q = np.array([[0.0, 0.0], [1.2, 0.0], [1.5, -0.1], [0.9, 0.0], [1.1, 0.0]])
    found = limit_excursions(q, np.array([-1.0, -0.05]), np.array([1.0, 1.0]))
    assert [(e.axis, e.first, e.samples, e.worst) for e in found] == [(0, 1, 3, 2), (1, 2, 1, 2)]
    assert found[0].excess == pytest.approx(0.5) and found[0].bound == 1.0 and found[0].value == 1.5
    assert found[1].excess == pytest.approx(0.05) and found[1].bound == -0.05


def test_the_limits_warning_says_how_many_samples_and_how_far(tmp_path):
    rows = ["t,A1,A2,A3,A4,A5,A6"] + [f"{k * 0.005},0,-0.349,{2.2 if k in (3, 4, 7) else 0.5},0,0.5,0" for k in range(10)]
    path = tmp_path / "out.csv"
    path.write_text("\n".join(rows) + "\n")
    result = run("analyze", "--trajectory", path, "--robot", "rl15")
    assert result.exit_code == 0, result.output
    warning = next(line for line in result.stderr.splitlines() if "leaves its limits" in line)
    assert "joint 'A3' leaves its limits at sample 3 (t = 0.015 s)" in warning
    assert "3 of 10 samples outside, by at most" in warning and " deg" in warning


# Installs and paths: outputs in new folders, the robot of a trajectory file


@pytest.mark.slow
def test_every_output_creates_its_folders_and_says_what_it_wrote(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    csv = short_demo(tmp_path / "short.csv")
    result = run("report", "--trajectory", csv, "-o", "out/rl15")  # the README's example, on a fresh clone
    assert result.exit_code == 0, result.output
    assert (tmp_path / "out" / "rl15" / "report.md").is_file()
    files = sum(1 for path in (tmp_path / "out" / "rl15").rglob("*") if path.is_file())
    assert files >= 7 and result.stderr.strip().splitlines()[-1].startswith(f"wrote out/rl15/ ({files} files, ")
    from inertia_study.version import __version__

    md = (tmp_path / "out" / "rl15" / "report.md").read_text()
    assert f"Made by inertia-study {__version__}: inertia-study report --output out/rl15 --trajectory " in md
    run_info = json.loads((tmp_path / "out" / "rl15" / "summary.json").read_text())["run"]
    assert run_info["tool_version"] == __version__ and "--frame paper" in run_info["command_line"]
    for args, made in [
        (["analyze", "--trajectory", csv, "-o", "a/b/table.txt"], ["a/b/table.txt"]),
        (["analyze", "--trajectory", csv, "--mcap", "m/run.mcap", "--rrd", "r/run.rrd"],
         ["m/run.mcap", "m/run.layout.json", "r/run.rrd"]),
        (["export", "--trajectory", csv, "-o", "e/MODEL.json"], ["e/MODEL.json"]),
        (["trajectory", "generate", ROOT / "trajectories" / "ur5-pick-place.yaml", "-o", "g/ur5.csv"], ["g/ur5.csv"]),
    ]:
        result = run(*args)
        assert result.exit_code == 0, result.output
        for name in made:
            size = (tmp_path / name).stat().st_size
            assert f"wrote {name} ({human_size(size)})" in result.stderr, result.stderr
    quiet = run("analyze", "--trajectory", csv, "-o", "q/table.txt", "--quiet")
    assert quiet.exit_code == 0 and "wrote" not in quiet.stderr and (tmp_path / "q" / "table.txt").is_file()


def test_human_sizes():
    assert [human_size(n) for n in (0, 999, 1000, 1234567, 5.9e9)] == ["0 B", "999 B", "1 kB", "1.23 MB", "5.9 GB"]


def test_trajectory_show_finds_the_robot_of_a_generated_csv(tmp_path):
    out = tmp_path / "ur5.csv"
    assert run("trajectory", "generate", ROOT / "trajectories" / "ur5-pick-place.yaml", "-o", out).exit_code == 0
    assert csv_robot(out) == "ur5"
    shown = run("trajectory", "show", out)  # the user guide's own sequence
    assert shown.exit_code == 0, shown.output
    assert "robot       ur5 (6 axes)" in shown.stdout and "assumed" not in shown.stderr
    bare = tmp_path / "bare.csv"  # the same columns, no comment: the column names decide
    bare.write_text("".join(line for line in out.read_text().splitlines(True) if not line.startswith("#")))
    shown = run("trajectory", "show", bare)
    assert shown.exit_code == 0, shown.output
    assert "robot       ur5 (6 axes)" in shown.stdout and "also match" in shown.stderr and "ur10" in shown.stderr


def test_an_unknown_csv_says_which_robot_was_assumed(tmp_path):
    path = tmp_path / "mystery.csv"
    path.write_text("t,left,right\n0,0,0\n0.01,0.1,0.1\n0.02,0.2,0.2\n")
    assert_one_line_error(run("trajectory", "show", path), "unknown column 'left'", "no --robot given: assumed rl15")
    program = tmp_path / "anonymous.yaml"
    workspace = (ROOT / "trajectories" / "rl15-workspace.yaml").read_text()
    program.write_text(workspace.replace("robot: rl15\n", ""))
    result = run("trajectory", "show", program)
    assert result.exit_code == 0 and "warning: no --robot given: assumed rl15" in result.stderr, result.output


def test_joint_names_matching_two_robots_equally_is_an_error(so101_bag):
    assert_one_line_error(run("trajectory", "show", so101_bag), "match several robots: so100, so101", "--robot")


def test_joint_name_matching():
    known = {"arm": ("a", "b"), "arm_limited": ("a", "b"), "wrist": ("c",), "big": ("a", "b", "c")}
    assert match_joint_names(("a", "b", "c", "extra"), known, set()) == ("big",)
    assert match_joint_names(("b", "a"), known, {"arm_limited"}) == ("arm_limited", "arm")
    assert match_joint_names(("a", "b"), known, set()) == ("arm", "arm_limited")
    assert match_joint_names((*BASE_AXES, "c"), known, set()) == ("wrist",)
    assert match_joint_names(("z",), known, set()) == ()


# Long runs and the command line


def test_version_and_quiet_anywhere():
    from inertia_study.version import __version__

    for args in (["--version"], ["-V"]):
        result = run(*args)
        assert result.exit_code == 0 and result.stdout.strip() == f"inertia-study {__version__}"


@pytest.mark.parametrize("args, fragments", [
    (["analyze", "--frame", "joint"], ["--frame", "'joint' is not one of link, paper, motor", "analyze --help"]),
    (["analyze", "--fram", "link"], ["no such option: --fram", "--frame"]),
    (["methods", "--samples", "many"], ["--samples", "integer"]),
    (["robot"], ["missing argument", "robot --help"]),
    (["nonsense"], ["no such command 'nonsense'"]),
    (["op-counts", "--max-joints", "0"], ["--max-joints", "greater than or equal to 1"]),
])
def test_usage_errors_are_one_line(args, fragments):
    result = run(*args)
    assert result.exit_code == 2
    assert_one_line_error(result, *fragments)


def test_robots_and_trajectory_show_as_json(tmp_path):
    listing = run("robots", "--json")
    assert listing.exit_code == 0, listing.output
    robots = {r["name"]: r for r in json.loads(listing.stdout)["robots"]}
    assert robots["rl15"]["dof"] == 6 and robots["rl15"]["joint_names"][0] == "A1"
    assert robots["ur5"]["drives_source"].endswith("ur5-drives.yaml") and robots["so101"]["dof"] is None
    shown = run("trajectory", "show", DEMO, "--json")
    assert shown.exit_code == 0, shown.output
    data = json.loads(shown.stdout)
    assert data["robot"] == "rl15" and data["samples"] == 2401
    assert data["period_s"]["median"] == pytest.approx(0.005)
    axis = data["axes"][1]
    assert axis["name"] == "A2" and axis["unit"] == "rad" and axis["lower"] < axis["q_min"] <= axis["q_max"] < axis["upper"]


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_plain_progress_lines_only_for_long_stages():
    stream, clock = io.StringIO(), FakeClock()
    progress = Progress("plain", stream=stream, clock=clock)
    with progress.stage("quick", total=100) as advance:
        advance(100)
    assert stream.getvalue() == ""  # a short stage says nothing
    with progress.stage("inertia matrices", total=1000) as advance:
        for _ in range(10):
            clock.now += PLAIN_DELAY / 2
            advance(100)
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("inertia matrices: 200 of 1000 samples (20%), 100 samples/s, ETA 8 s")
    assert len(lines) == 2 + int((10 * PLAIN_DELAY / 2 - PLAIN_DELAY) // PLAIN_INTERVAL)
    assert lines[-1].startswith("inertia matrices: done in")


def test_rich_progress_and_quiet():
    stream = io.StringIO()
    with Progress("rich", stream=stream).stage("inertia matrices", total=10) as advance:
        advance(10)
    with Progress("off", stream=stream).stage("nothing", total=10) as advance:
        advance(10)
    assert "nothing" not in stream.getvalue()


def test_view_without_a_display_fails_and_binds_to_localhost(tmp_path, monkeypatch):
    from inertia_study.io import viewer

    recording = tmp_path / "run.rrd"
    recording.write_bytes(b"not opened")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(viewer.sys, "platform", "linux")
    assert_one_line_error(run("view", recording), "cannot open the rerun viewer", "no display")
    command = viewer.viewer_command(recording)
    assert command[command.index("--bind") + 1] == "127.0.0.1"


def test_a_viewer_that_dies_at_once_is_reported(tmp_path, monkeypatch):
    import sys

    from inertia_study.io import viewer

    monkeypatch.setenv("DISPLAY", ":0")
    recording = tmp_path / "run.rrd"
    recording.write_bytes(b"x")
    dies = [sys.executable, "-c", "import sys; print('\\x1b[31mError: no X server\\x1b[0m', file=sys.stderr); sys.exit(3)"]
    monkeypatch.setattr(viewer, "viewer_command", lambda path: dies)
    assert_one_line_error(run("view", recording), "exited at once (status 3): Error: no X server")
    lives = [sys.executable, "-c", "import time; time.sleep(30)"]
    monkeypatch.setattr(viewer, "viewer_command", lambda path: lives)
    process = viewer.open_viewer(recording, wait=0.2)
    assert process.poll() is None
    process.kill()
    process.wait()


# Report figures and op-counts


def rendered(fig):
    fig.canvas.draw()
    return fig.canvas.get_renderer()


def test_time_series_titles_and_both_paper_elements():
    from inertia_study.io.writers.report_plots import time_series_figure

    t = np.linspace(0, 1, 50)
    low = np.column_stack([np.sin(t), np.cos(t), t, 2 * t])
    partner = {3: (3 * t, 3 * t, "h_a32")}
    fig = time_series_figure(t, low, low, ["h_a11", "h_a22", "h_a33", "h_a23"], ["kg m^2"] * 4, partner=partner,
                             title="Over time: rl15, paper frame, trajectory demo.csv")
    assert fig._suptitle.get_text() == "Over time: rl15, paper frame, trajectory demo.csv"
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert [line.get_label() for line in axes[3].get_lines()] == ["h_a23", "h_a32"]
    assert axes[3].get_title() == "h_a23, h_a32"
    np.testing.assert_allclose(axes[3].get_lines()[1].get_ydata(), 3 * t)
    # every column ends with a labelled time axis, also above a hidden panel
    assert {ax.get_xlabel() for ax in axes[-3:]} == {"t [s]"}


def test_the_coupling_note_is_inside_the_figure_and_below_the_axes():
    from inertia_study.io.writers.report_plots import coupling_heatmap_figure

    k = np.full((3, 3), 0.2)
    fig = coupling_heatmap_figure(k, k / 10, np.eye(3, dtype=bool) == 0, ["1", "2", "3"], title="Couplings: rl15")
    renderer = rendered(fig)
    note = next(t for t in fig.texts if t.get_text() == "hatched: droppable pair")
    box, whole = note.get_window_extent(renderer), fig.bbox
    assert box.x0 >= whole.x0 and box.x1 <= whole.x1 and box.y0 >= whole.y0 and box.y1 <= whole.y1
    assert all(box.y1 <= ax.get_tightbbox(renderer).y0 + 1 for ax in fig.axes[:2])


def test_zero_model_errors_are_marked_and_the_x_axis_is_named():
    from inertia_study.io.writers.report_plots import model_errors_figure

    errors = {"full": np.zeros(3), "diagonal": np.array([4.0, 0.0, 9.0]), "constant": np.array([5.0, 6.0, np.nan])}
    fig = model_errors_figure(errors, ["1", "2", "3"], 0.05, "max", title="errors: rl15")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "axis" and ax.get_title() == "errors: rl15"
    assert sum(t.get_text() == "0" for t in ax.texts) == 4  # three of the full model, one of the diagonal


def test_pole_markers_sit_inside_their_panels():
    from inertia_study.io.writers.report_plots import pole_spread_figure

    poles = np.array([-44 + 45j, -44 - 45j])
    marks = [{"min": poles * 1.02, "nominal": poles, "max": poles * 0.98}]
    fig = pole_spread_figure([np.stack([poles * s for s in np.linspace(0.98, 1.02, 5)])], marks, ["1 A1"], title="poles")
    ax = fig.axes[0]
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    every = np.concatenate([m for m in marks[0].values()])
    span = max(np.ptp(every.real), np.ptp(every.imag))
    assert x0 < every.real.min() - 0.05 * span and x1 > 0 and y0 < every.imag.min() - 0.05 * span
    assert y1 > every.imag.max() + 0.05 * span


def test_published_formulas_outside_their_range_are_marked():
    from inertia_study.dynamics.complexity import PUBLISHED, generic_counts

    assert PUBLISHED["mata"].products(1) < 0 and not PUBLISHED["mata"].applies(1) and PUBLISHED["mata"].applies(2)
    rows = generic_counts(2, symbolic_joints=0)
    assert rows[0].outside == {"Mata paper", "CP paper"} and rows[1].outside == frozenset()
    assert "Mata paper" not in rows[0].values
    printed = run("op-counts", "--max-joints", "3", "--symbolic-joints", "0")
    assert printed.exit_code == 0, printed.output
    first = next(line for line in printed.stdout.splitlines() if line.startswith("1 "))
    assert "n/a" in first and not any(cell.startswith("-") and cell != "-" for cell in first.split())
    assert "n/a = outside the published formula's range" in printed.stdout


def test_the_robot_comment_reads_back_and_the_csv_reader_skips_it(tmp_path):
    from inertia_study.io.readers.trajectory_csv import read_csv_trajectory

    arm = load_robot("so101")
    motion = sinusoids(arm, rate=100.0, duration=0.5)
    path = tmp_path / "arm.csv"
    write_csv_trajectory(path, motion, robot="so101")
    assert path.read_text().startswith("# robot: so101\nt,")
    assert csv_robot(path) == "so101"
    np.testing.assert_array_equal(read_csv_trajectory(path, arm.joint_names).q, motion.q)
    result = run("trajectory", "show", path)  # two robots share the joint names: the comment decides
    assert result.exit_code == 0 and "robot       so101" in result.stdout, result.output

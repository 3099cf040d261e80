"""``export``, ``report`` and ``model`` on the command line: outputs read back, one-line errors."""

from __future__ import annotations

import base64
import io
import json
import re

import numpy as np
import pytest
from conftest import ROOT, assert_one_line_error, run, two_link_yaml
from test_coupling import TWO_LINK

import inertia_study
from inertia_study.analysis.coupling.study import study_coupling
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.readers.trajectory_csv import read_csv_trajectory

DEMO = ROOT / "trajectories" / "rl15-demo.csv"


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "report"
    result = run("report", "--robot", "rl15", "--trajectory", DEMO, "-o", out, "--json")
    assert result.exit_code == 0, result.output
    return out, json.loads(result.stdout)


def test_report_writes_markdown_html_figures_and_summary(report_dir):
    import matplotlib.image

    out, summary = report_dir
    assert sorted(p.name for p in out.iterdir()) == ["figures", "report.html", "report.md", "summary.json"]
    assert json.loads((out / "summary.json").read_text()) == summary
    md = (out / "report.md").read_text()
    for heading in ("## Table 1", "## Effective inertia", "## Couplings", "## Simplified models", "## Pole spread",
                    "## Closed loop"):
        assert heading in md
    for name in ("time-series", "couplings", "model-errors", "pole-spread", "closed-loop"):
        image = matplotlib.image.imread(out / "figures" / f"{name}.png")  # the real reader
        assert image.ndim == 3 and image.shape[0] > 100
        assert f"](figures/{name}.png)" in md
    page = (out / "report.html").read_text()
    uris = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(uris) == 5 and 'src="figures/' not in page  # self-contained
    assert matplotlib.image.imread(io.BytesIO(base64.b64decode(uris[0])), format="png").ndim == 3
    assert md.count("\n| 1 A1 |") == 4  # one row per axis in the variation, pole, torque and drive-check tables


def test_report_summary_matches_the_library(report_dir):
    _, summary = report_dir
    robot = load_robot("rl15")
    study = study_coupling(robot, read_csv_trajectory(DEMO, robot.joint_names))
    drives = robot.drives
    paper = study.elements.referred(drives, "paper")
    assert summary["frame"] == "paper" and summary["joint_names"] == list(robot.joint_names)
    np.testing.assert_allclose(summary["elements"]["paper"]["max_abs"], paper.max_abs, rtol=1e-15)
    np.testing.assert_allclose(summary["elements"]["motor"]["range"],
                               study.elements.referred(drives, "motor").max - study.elements.referred(drives, "motor").min,
                               rtol=1e-15)
    np.testing.assert_allclose(summary["coupling"]["k_max_abs"], study.coupling.k.max_abs, rtol=1e-15)
    assert summary["coupling"]["droppable"] == study.flags.droppable.tolist()
    assert summary["recommended"] == study.recommended
    assert summary["diagonal"]["variation"][0] == "significantly"
    models = {m["name"]: m for m in summary["models"]}
    np.testing.assert_allclose(models["diagonal"]["max_percent"],
                               100 * study.errors["diagonal"].max / study.reference.values, rtol=1e-15)
    assert models["full"]["meets_budget"] and models["full"]["max_percent"] == [0.0] * 6
    closed = summary["closed_loop"]  # the report's closed-loop section, the same object simulate --json prints
    assert [m["name"] for m in closed["models"]] == [m.name for m in study.models]
    assert closed["recommended"] in models and closed["control_period"] == 0.001
    assert closed["models"][0]["tool_error_mm"]["max"] < closed["models"][3]["tool_error_mm"]["max"]


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A two-link arm with drives on a short CSV motion: a report that renders fast."""
    folder = tmp_path_factory.mktemp("small")
    (folder / "arm.yaml").write_text(TWO_LINK)  # drives on both axes
    t = np.arange(200) * 0.01
    rows = "\n".join(f"{x:.3f},{0.8 * np.sin(2 * x):.9f},{0.5 * np.cos(3 * x):.9f}" for x in t)
    (folder / "motion.csv").write_text("t,shoulder,elbow\n" + rows + "\n")
    return ["--robot", folder / "arm.yaml", "--trajectory", folder / "motion.csv"]


def test_report_replaces_an_earlier_report_but_not_other_folders(small, tmp_path):
    out = tmp_path / "rep"
    assert run("report", *small, "-o", out).exit_code == 0
    assert_one_line_error(run("report", *small, "-o", out, "--frame", "motor"), "a report already exists", "--force")
    result = run("report", *small, "-o", out, "--frame", "motor", "--force")
    assert result.exit_code == 0, result.output
    assert "motor frame" in (out / "report.md").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]  # no temporary folder left
    other = tmp_path / "data"
    other.mkdir()
    (other / "keep.txt").write_text("mine")
    assert_one_line_error(run("report", *small, "-o", other, "--force"), "not an inertia-study report")
    assert (other / "keep.txt").read_text() == "mine"


def test_failed_report_leaves_nothing(small, tmp_path, monkeypatch):
    from pathlib import Path

    written = []
    real = Path.write_bytes

    def fail_on_third(self, data):
        written.append(self)
        if len(written) == 3:
            raise OSError(28, "No space left on device")
        return real(self, data)

    monkeypatch.setattr(Path, "write_bytes", fail_on_third)
    out = tmp_path / "rep"
    assert_one_line_error(run("report", *small, "-o", out), "No space left on device")
    assert not out.exists() and list(tmp_path.iterdir()) == []
    assert len(written) == 3


def test_export_then_load_and_show(tmp_path):
    out = tmp_path / "MODEL.json"
    result = run("export", "--robot", "rl15", "--trajectory", DEMO, "-o", out, "--bandwidth-hz", "5", "--at", "1.0",
                 "--at", "6.5", "--control-period", "0.002", "--model", "masked")
    assert result.exit_code == 0, result.output
    assert f"wrote {out} (" in result.stderr
    model = inertia_study.load_model(out)
    assert [p.t for p in model.points] == pytest.approx([1.0, 6.5])
    assert model.dt == 0.002 and model.axes[0].sampled["min"].dt == 0.002
    assert model.export.models["exported"] == "masked"
    np.testing.assert_allclose(model.axes[2].continuous_poles["nominal"].imag.max(), 2 * np.pi * 5 * np.sqrt(1 - 0.7**2),
                               rtol=1e-7)
    shown = run("model", out, "--json")
    assert shown.exit_code == 0, shown.output
    overview = json.loads(shown.stdout)
    assert overview["model"] == "masked" and len(overview["axes"]) == 6
    assert overview["axes"][0]["kp"] == pytest.approx(model.axes[0].gains.kp, rel=1e-15)
    assert run("model", out).exit_code == 0


@pytest.mark.parametrize("args, fragment", [
    (["--torque-share", "0"], "torque-share threshold must be in (0, 1]"),
    (["--torque-share", "1.5"], "torque-share threshold must be in (0, 1]"),
    (["--coupling", "-0.1"], "coupling threshold must be in (0, 1]"),
    (["--budget", "0"], "error budget must be > 0"),
    (["--budget", "-0.05"], "error budget must be > 0"),
    (["--blocks", "1-3/4-5"], "does not cover axes [6]"),
    (["--blocks", "1-4/3-6"], "more than one block"),
    (["--nominal", "median"], "nominal must be one of mean, max, min"),
    (["--bandwidth-hz", "0"], "bandwidth must be > 0"),
    (["--damping", "0"], "damping must be > 0"),
    (["--at", "99"], "--at 99.0 s lies outside the trajectory"),
    (["--control-period", "0"], "--control-period must be > 0"),
    (["--control-period", "0.01"], "not below the Nyquist frequency"),
    (["--filter-ratio", "0"], "--filter-ratio must be > 0"),
    (["--model", "tiny"], "model must be 'recommended' or one of full, masked"),
    (["--reference", "peak"], "reference must be one of rated, max, inertial"),
])
def test_bad_options_give_one_line(tmp_path, args, fragment):
    assert_one_line_error(run("export", "-o", tmp_path / "m.json", *args), fragment)
    assert not (tmp_path / "m.json").exists()


def test_deprecated_dt_still_sets_the_control_period(tmp_path):
    result = run("export", "-o", tmp_path / "m.json", "--dt", "0.002")
    assert result.exit_code == 0, result.output
    assert "--dt is deprecated: use --control-period" in result.stderr
    assert json.loads((tmp_path / "m.json").read_text())["dt"] == 0.002


def test_report_without_a_sampled_controller_skips_the_closed_loop(small, tmp_path):
    out = tmp_path / "rep"
    result = run("report", *small, "-o", out, "--bandwidth-hz", "100")  # filter pole above 1 kHz's Nyquist frequency
    assert result.exit_code == 0, result.output
    assert "warning: no closed-loop section: axis shoulder: the derivative filter pole" in result.stderr
    assert "## Closed loop" not in (out / "report.md").read_text()
    assert run("report", *small, "-o", out, "--no-simulate", "--force").exit_code == 0
    assert "## Closed loop" not in (out / "report.md").read_text()


def test_bad_report_options_give_one_line(tmp_path):
    assert_one_line_error(run("report", "-o", tmp_path / "r", "--budget", "0"), "error budget must be > 0")
    assert not (tmp_path / "r").exists()


def test_export_motor_frame_without_drive_data(tmp_path):
    robot = tmp_path / "bare.yaml"
    robot.write_text(two_link_yaml())
    csv = tmp_path / "motion.csv"
    t = np.arange(50) * 0.01
    rows = "\n".join(f"{x:.3f},{0.5 * np.sin(x):.6f},{0.3 * np.cos(2 * x):.6f}" for x in t)
    csv.write_text("t,shoulder,elbow\n" + rows + "\n")
    result = run("export", "--robot", robot, "--trajectory", csv, "-o", tmp_path / "m.json")
    assert_one_line_error(result, "no drive data (gear_ratio, rotor_inertia) for joints shoulder, elbow", "--frame link")
    assert not (tmp_path / "m.json").exists()
    ok = run("export", "--robot", robot, "--trajectory", csv, "-o", tmp_path / "m.json", "--frame", "link")
    assert ok.exit_code == 0, ok.output


def test_model_command_refuses_foreign_or_edited_files(tmp_path):
    good = tmp_path / "MODEL.json"
    assert run("export", "-o", good).exit_code == 0
    data = json.loads(good.read_text())
    data["version"] = 7
    bad = tmp_path / "v7.json"
    bad.write_text(json.dumps(data))
    assert_one_line_error(run("model", bad), "version 7 is not supported", str(bad))
    data = json.loads(good.read_text())
    data["elements"]["max"][1][1] = data["elements"]["min"][1][1] / 2
    bad.write_text(json.dumps(data))
    assert_one_line_error(run("model", bad), str(bad))
    assert_one_line_error(run("model", tmp_path / "missing.json"), "cannot read")


def test_missing_torque_ratings_and_drive_data_are_said(tmp_path):
    t = np.arange(100) * 0.01
    q = 0.4 * np.sin(np.outer(t, [1, 2, 3, 4, 5, 6]))
    csv = tmp_path / "puma.csv"
    csv.write_text("t," + ",".join(f"joint{i}" for i in range(1, 7)) + "\n"
                   + "\n".join(",".join(f"{x:.9f}" for x in (ti, *qi)) for ti, qi in zip(t, q, strict=True)) + "\n")
    result = run("export", "--robot", "puma560", "--trajectory", csv, "-o", tmp_path / "m.json")
    assert result.exit_code == 0, result.output
    assert "no rated motor torque for joint1, joint2" in result.stderr  # Corke's data set has none
    assert json.loads((tmp_path / "m.json").read_text())["reference_torque"]["basis"] == ["inertial"] * 6
    bare = tmp_path / "bare.yaml"
    bare.write_text(two_link_yaml())
    motion = tmp_path / "two.csv"
    motion.write_text("t,shoulder,elbow\n" + "\n".join(f"{x:.2f},{np.sin(x):.9f},{np.cos(x):.9f}" for x in t) + "\n")
    result = run("report", "--robot", bare, "--trajectory", motion, "-o", tmp_path / "rep", "--json")
    assert result.exit_code == 0, result.output
    assert "has no drive data" in result.stderr
    assert json.loads(result.stdout)["controller"]["frame"] == "link"


def test_report_takes_the_programs_robot(tmp_path):
    """Like analyze, report and export use the robot a program names when --robot is absent."""
    result = run("export", "-o", tmp_path / "ur5.json", "--trajectory", ROOT / "trajectories" / "ur5-pick-place.yaml")
    assert result.exit_code == 0, result.output
    assert json.loads((tmp_path / "ur5.json").read_text())["joint_names"][0] == "shoulder_pan_joint"

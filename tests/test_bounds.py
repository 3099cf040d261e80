"""Workspace bounds (analysis/bounds.py, ``inertia-study bounds``) against independent routes.

A closed form (the planar two-link arm), H re-evaluated at every reported configuration,
trajectories that must stay inside, the frames as constant scalings, and the structure check
against robots built to break it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, assert_one_line_error, run, two_link_yaml

from inertia_study.analysis.bounds import BoundsError, Extremes, workspace_bounds, workspace_box
from inertia_study.analysis.elements import coupling_matrix
from inertia_study.analysis.statistics import study_inertia
from inertia_study.dynamics.inertia import inertia_function, inertia_matrices
from inertia_study.io.readers.robot_yaml import load_robot_yaml
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.readers.trajectories import load_trajectory
from inertia_study.model.drives import FRAMES

TWO_LINK = {"l1": 0.7, "m1": 3.0, "m2": 2.0, "lc1": 0.35, "lc2": 0.2, "i1": 0.12, "i2": 0.05}
DRIVES = ("{gear_ratio: 50, rotor_inertia: 2.0e-4}", "{gear_ratio: -30, rotor_inertia: 1.0e-4}")


@pytest.fixture(scope="module")
def rl15_bounds():
    robot = load_robot("rl15")
    return robot, workspace_bounds(robot)


@pytest.fixture(scope="module")
def puma_bounds():
    robot = load_robot("puma560")  # signed gear ratios: joints 1 and 3 negative
    return robot, workspace_bounds(robot, samples=2**15)


def two_link(tmp_path: Path, drives=("", ""), limits: str | None = None):
    text = two_link_yaml(**TWO_LINK, drives=drives)
    if limits:
        text = text.replace("  - name: elbow\n    type: revolute\n", f"  - name: elbow\n    type: revolute\n    limits: {limits}\n")
    path = tmp_path / "two.yaml"
    path.write_text(text)
    return load_robot_yaml(path)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_two_link_h11_extremes_in_closed_form(tmp_path, seed):
    """h11 = m1 lc1^2 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos q2) + i1 + i2 (+ J_m r^2): largest at q2 = 0, least at q2 = +-pi."""
    p = TWO_LINK
    robot = two_link(tmp_path, drives=DRIVES)
    rotor = robot.drives.reflected_inertia
    bounds = workspace_bounds(robot, samples=16, starts=2, seed=seed)  # a coarse sample: refinement must do the rest
    assert bounds.held.tolist() == [True, False]  # H does not depend on the shoulder angle
    base = p["m1"] * p["lc1"] ** 2 + p["m2"] * (p["l1"] ** 2 + p["lc2"] ** 2) + p["i1"] + p["i2"] + rotor[0]
    swing = 2 * p["m2"] * p["l1"] * p["lc2"]
    h = bounds.inertia
    assert h.max[0, 0] == pytest.approx(base + swing, rel=1e-12)
    assert h.min[0, 0] == pytest.approx(base - swing, rel=1e-12)
    assert h.argmax[0, 0, 1] == pytest.approx(0.0, abs=1e-5)
    assert abs(h.argmin[0, 0, 1]) == pytest.approx(np.pi, abs=1e-12)  # on the box's edge
    h12 = p["m2"] * p["lc2"] ** 2 + p["i2"]
    assert h.max[0, 1] == pytest.approx(h12 + swing / 2, rel=1e-12) and h.min[0, 1] == pytest.approx(h12 - swing / 2, rel=1e-12)
    assert h.min[1, 1] == pytest.approx(h12 + rotor[1], rel=1e-13) and h.max[1, 1] == pytest.approx(h12 + rotor[1], rel=1e-13)
    # the effective inertia of motor 1 is J_m + h11_rigid / r^2 (docs/conventions.md)
    effective = bounds.effective_inertia(robot.drives)
    assert effective["max"][0] == pytest.approx(2.0e-4 + (base - rotor[0] + swing) / 50**2, rel=1e-12)


def test_two_link_limits_bound_the_search(tmp_path):
    """With the elbow limited to [0.5, 2] rad, h11 peaks at 0.5 and is least at 2 (cos falls on [0, pi])."""
    robot = two_link(tmp_path, limits="{lower: 0.5, upper: 2.0}")
    bounds = workspace_bounds(robot, samples=64)
    H = inertia_matrices(robot, np.array([[0.0, 0.5], [0.0, 2.0]]))
    assert bounds.inertia.max[0, 0] == pytest.approx(H[0, 0, 0], rel=1e-14)
    assert bounds.inertia.min[0, 0] == pytest.approx(H[1, 0, 0], rel=1e-14)
    assert bounds.lower[1] == 0.5 and bounds.upper[1] == 2.0
    assert bounds.lower[0] == pytest.approx(-np.pi) and bounds.upper[0] == pytest.approx(np.pi)  # no limits: [-pi, pi]


def test_every_extreme_is_reached_where_it_says(rl15_bounds):
    """H re-evaluated at argmin/argmax gives min/max (the bounds are values H takes in the box)."""
    robot, bounds = rl15_bounds
    n = robot.n
    for extremes in (bounds.inertia, bounds.coupling):
        for q, values in ((extremes.argmin, extremes.min), (extremes.argmax, extremes.max)):
            q = q.reshape(n * n, n)
            finite = np.isfinite(q).all(axis=1)
            assert ((q[finite] >= bounds.lower - 1e-15) & (q[finite] <= bounds.upper + 1e-15)).all()
            H = inertia_matrices(robot, np.nan_to_num(q))
            got = (H if extremes is bounds.inertia else np.abs(coupling_matrix(H))).reshape(n * n, n, n)
            k = np.arange(n * n)
            expected = values.reshape(-1)
            np.testing.assert_allclose(got[k, k // n, k % n][finite], expected[finite], rtol=1e-12,
                                       atol=1e-13 * np.nanmax(np.abs(expected)))


def test_structure_is_verified_not_assumed(tmp_path, rl15_bounds):
    robot, bounds = rl15_bounds
    assert [robot.joint_names[k] for k in np.flatnonzero(bounds.held)] == ["A1", "A6"]  # symmetric flange body
    text = (ROOT / "robots" / "rl15.yaml").read_text().replace("inertia: {xx: 0.16, yy: 0.16, zz: 0.273}",
                                                                "inertia: {xx: 0.16, yy: 0.21, zz: 0.273}")
    path = tmp_path / "rl15-asymmetric.yaml"
    path.write_text(text)
    asymmetric = load_robot_yaml(path)
    box = workspace_box(asymmetric, inertia_function(asymmetric), np.random.default_rng(0))
    assert box.held.tolist() == [True, False, False, False, False, False]  # H now depends on A6


@pytest.mark.parametrize("trajectory", ["rl15-demo.csv", "rl15-workspace.yaml"])
def test_trajectory_statistics_lie_inside_the_bounds(rl15_bounds, trajectory):
    robot, bounds = rl15_bounds
    motion = load_trajectory(ROOT / "trajectories" / trajectory, robot, None)
    assert_inside(robot, bounds, motion)


def test_trajectory_inside_the_bounds_with_negative_gear_ratios(puma_bounds):
    robot, bounds = puma_bounds
    assert (robot.drives.gear_ratio < 0).any()
    assert_inside(robot, bounds, load_trajectory(ROOT / "trajectories" / "puma560-square.yaml", robot, None))


def assert_inside(robot, bounds, motion):
    link = study_inertia(robot, motion)
    for frame in FRAMES:
        stats, inside = link.referred(robot.drives, frame), bounds.referred(robot.drives, frame).inertia
        tol = 1e-12 * np.abs(inside.max_abs).max()
        assert (inside.min <= stats.min + tol).all(), frame
        assert (stats.max <= inside.max + tol).all(), frame
        assert (stats.max_abs <= inside.max_abs + tol).all(), frame
    k = np.abs(coupling_matrix(inertia_matrices(robot, motion.q)))
    pairs = np.triu_indices(robot.n, k=1)
    assert (bounds.coupling.min[pairs] <= k.min(axis=0)[pairs] + 1e-12).all()
    assert (k.max(axis=0)[pairs] <= bounds.coupling.max[pairs] + 1e-12).all()


def test_frames_are_constant_scalings(puma_bounds):
    robot, bounds = puma_bounds
    link = bounds.inertia
    for frame in FRAMES:
        scale = robot.drives.scale(frame)
        referred = bounds.referred(robot.drives, frame).inertia
        assert (referred.min <= referred.max).all()
        np.testing.assert_allclose(np.sort(np.stack([referred.min, referred.max]), axis=0),
                                   np.sort(np.stack([link.min * scale, link.max * scale]), axis=0), rtol=1e-15)
        np.testing.assert_allclose(referred.max_abs, link.max_abs * np.abs(scale), rtol=1e-15)
        H = inertia_matrices(robot, referred.argmax.reshape(-1, robot.n)).reshape(robot.n, robot.n, robot.n, robot.n)
        i, j = np.indices((robot.n, robot.n))
        np.testing.assert_allclose(H[i, j, i, j] * scale, referred.max, rtol=1e-11, atol=1e-13 * referred.max_abs.max())


def test_refinement_beats_sampling_alone(rl15_bounds):
    """Refined extremes are never inside the sampled ones, and 2^18 samples leave little to gain."""
    _, bounds = rl15_bounds
    h = bounds.inertia
    assert (h.max >= h.sampled_max).all() and (h.min <= h.sampled_min).all()
    gap = np.nan_to_num(h.gap())
    assert 0 <= gap.min() and gap.max() < 0.02


def test_prismatic_axis_without_limits_is_refused_when_H_depends_on_it(write):
    # the shoulder's DH twist turns the slide across the shoulder axis, so h11 grows with the slide
    text = two_link_yaml(**TWO_LINK).replace("dh: {a: 0.7, alpha: 0, d: 0}", "dh: {a: 0.7, alpha: 1.5707963, d: 0}")
    text = text.replace("  - name: elbow\n    type: revolute\n", "  - name: elbow\n    type: prismatic\n")
    robot = load_robot_yaml(write("slide.yaml", text))
    with pytest.raises(BoundsError, match="prismatic axes elbow, which have no position limits") as err:
        workspace_bounds(robot, samples=8)
    assert isinstance(err.value, ValueError)


@pytest.mark.parametrize(("kwargs", "name"), [({"samples": 0}, "samples"), ({"starts": -1}, "starts")])
def test_bad_counts_name_the_parameter(kwargs, name):
    with pytest.raises(BoundsError, match=f"^{name} must be") as err:
        workspace_bounds(load_robot("rl15"), **kwargs)
    assert err.value.parameters == (name,)


def test_extremes_scaling_swaps_min_and_max_for_a_negative_scale():
    q = np.arange(8.0).reshape(1, 1, 8)
    one = np.ones((1, 1), dtype=int)
    e = Extremes(min=np.array([[-1.0]]), max=np.array([[3.0]]), argmin=q[..., :4], argmax=q[..., 4:],
                 sampled_min=np.array([[-0.5]]), sampled_max=np.array([[2.5]]), starts_min=one, starts_max=2 * one,
                 agreeing_min=one, agreeing_max=2 * one)
    s = e.scaled(np.array([[-2.0]]))
    assert s.min[0, 0] == -6.0 and s.max[0, 0] == 2.0 and s.sampled_min[0, 0] == -5.0 and s.sampled_max[0, 0] == 1.0
    assert s.argmin[0, 0].tolist() == [4, 5, 6, 7] and s.argmax[0, 0].tolist() == [0, 1, 2, 3]
    assert s.starts_min[0, 0] == 2 and s.max_abs[0, 0] == 6.0 and s.argmax_abs[0, 0].tolist() == [4, 5, 6, 7]


def test_cli_json_has_the_interface_names(rl15_bounds):
    robot, bounds = rl15_bounds
    result = run("bounds", "--robot", "rl15", "--frame", "motor", "--json")
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    n = robot.n
    for key in ("max_abs", "min", "max"):
        assert np.array(out[key]).shape == (n, n)
    assert np.array(out["argmax"]).shape == (n, n, n)
    motor = bounds.referred(robot.drives, "motor").inertia  # same default samples and seed: the same numbers
    np.testing.assert_allclose(out["max_abs"], motor.max_abs, rtol=1e-15)
    np.testing.assert_allclose(out["min"], motor.min, rtol=1e-15)
    np.testing.assert_allclose(out["argmax"], motor.argmax, rtol=1e-15)
    np.testing.assert_allclose(out["effective_inertia"]["max"], np.diag(motor.max), rtol=1e-15)
    assert out["held"] == ["A1", "A6"] and out["frame"] == "motor" and len(out["coupling"]) == n * (n - 1) // 2


def test_cli_table_and_errors():
    result = run("bounds", "--samples", "1024", "--starts", "1")
    assert result.exit_code == 0, result.output
    for text in ("Maximum absolute value of each element over the joint limits [kg m^2]", "H does not depend on A1, A6",
                 "Effective inertia of each motor", "Normalised coupling", "Tightness", "h_2_1"):
        assert text in result.stdout
    assert_one_line_error(run("bounds", "--robot", "nosuch"), "unknown robot 'nosuch'")
    assert run("bounds", "--frame", "joint").exit_code != 0


def test_report_section(tmp_path):
    robot = two_link(tmp_path, drives=DRIVES)
    t = np.arange(200) * 0.01
    rows = "\n".join(f"{x:.3f},{0.8 * np.sin(2 * x):.9f},{0.5 * np.cos(3 * x):.9f}" for x in t)
    (tmp_path / "motion.csv").write_text("t,shoulder,elbow\n" + rows + "\n")
    out = tmp_path / "report"
    result = run("report", "--robot", tmp_path / "two.yaml", "--trajectory", tmp_path / "motion.csv", "-o", out,
                 "--bounds", "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    b = summary["bounds"]
    assert b["frame"] == "paper" and b["held"] == ["shoulder"]
    bounds = workspace_bounds(robot)  # the same defaults
    np.testing.assert_allclose(b["max_abs"], bounds.referred(robot.drives, "paper").inertia.max_abs, rtol=1e-15)
    workspace = np.diag(np.array(b["max"]))
    assert (np.array(summary["diagonal"]["max"]) <= workspace + 1e-12 * np.abs(workspace)).all()  # r_2 < 0: h_a22 < 0
    text = (out / "report.md").read_text()
    assert "## Bounds over the workspace" in text and "| axis | trajectory min | trajectory max | workspace min" in text


def test_bounds_with_a_payload_are_those_of_the_robot_carrying_it():
    from inertia_study.analysis.bounds import workspace_bounds
    from inertia_study.io.readers.robots import load_robot
    from inertia_study.model.payload import parse_payload, with_payload

    result = run("bounds", "--json", "--samples", "1024", "--starts", "0", "--frame", "motor", "--payload", "15@0,0,0.1")
    assert result.exit_code == 0, result.output
    got = json.loads(result.stdout)
    robot = with_payload(load_robot("rl15"), parse_payload("15@0,0,0.1"))
    expected = workspace_bounds(robot, samples=1024, starts=0, seed=0).referred(robot.drives, "motor").inertia
    np.testing.assert_allclose(got["max"], expected.max, rtol=1e-12)
    empty = json.loads(run("bounds", "--json", "--samples", "1024", "--starts", "0", "--frame", "motor").stdout)
    assert got["max"][1][1] > empty["max"][1][1]  # 15 kg at the tool raises axis 2's largest inertia

"""Motion programs against analytic expectations: profiles, synchronised PTP, LIN geometry,
exact derivatives against numerical ones, and the shipped programs."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT

from inertia_study.errors import MotionError, ProgramError
from inertia_study.io.readers.program_yaml import read_program
from inertia_study.io.readers.robots import load_robot
from inertia_study.trajectory.programs import generate_program
from inertia_study.trajectory.programs.kinematics import Kinematics
from inertia_study.trajectory.programs.profiles import scurve, trapezoid

SHIPPED = sorted((ROOT / "trajectories").glob("*.yaml"))


@pytest.fixture(scope="module")
def rl15():
    return load_robot("rl15")


def program(tmp_path, robot, text: str, name: str = "p.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return generate_program(read_program(path, robot), robot)


def dense(profile, h=1e-5):
    t = np.arange(0.0, profile.duration + h, h)
    return (t, *profile.evaluate(t))


def assert_continuous(tr, h: float) -> None:
    """q and qd continuous: no step beyond what the sampled velocity and acceleration allow
    (Taylor: |dq| <= h |qd| + h^2/2 sup|qdd|; sup|qdd| may exceed the sampled maximum a little
    between samples, hence the factor 1.5)."""
    qd_max, qdd_max = np.abs(tr.qd).max(0), np.abs(tr.qdd).max(0)
    assert np.all(np.abs(np.diff(tr.q, axis=0)) <= h * qd_max + 0.75 * h * h * qdd_max + 1e-12)
    assert np.all(np.abs(np.diff(tr.qd, axis=0)) <= 1.5 * h * qdd_max + 1e-12)


# --- profiles -------------------------------------------------------------------------------

@pytest.mark.parametrize("V, A", [(0.8, 2.0), (2.0, 1.5)])  # cruise reached / triangle
def test_trapezoid_duration_peak_and_consistency(V, A):
    profile = trapezoid(V, A)
    t, s, sd, sdd = dense(profile)
    if V * V < A:  # classical closed forms: T = 1/V + V/A, peak = V
        assert profile.duration == pytest.approx(1 / V + V / A, rel=1e-14)
        assert sd.max() == pytest.approx(V, rel=1e-12)
    else:  # triangle: T = 2 / sqrt(A), peak sqrt(A)
        assert profile.duration == pytest.approx(2 / math.sqrt(A), rel=1e-14)
        assert profile.evaluate(np.array([profile.duration / 2]))[1][0] == pytest.approx(math.sqrt(A), rel=1e-14)
        assert sd.max() <= math.sqrt(A) * (1 + 1e-14)
    assert profile.evaluate(np.array([profile.duration]))[0][0] == pytest.approx(1.0, abs=1e-15)
    assert np.abs(sdd).max() <= A * (1 + 1e-12)
    # s' integrates to s (trapezoid rule on a 10 us grid: error O(h^2 A))
    np.testing.assert_allclose(np.concatenate([[0], np.cumsum(0.5 * (sd[1:] + sd[:-1]) * np.diff(t))]), s, atol=1e-9)


@pytest.mark.parametrize("V, A, J", [(0.5, 1.0, 10.0), (2.0, 1.0, 10.0), (2.0, 10.0, 10.0)])
def test_scurve_limits_continuity_and_duration(V, A, J):
    profile = scurve(V, A, J)
    t, s, sd, sdd = dense(profile)
    assert s[-1] == pytest.approx(1.0, abs=1e-12) and sd[-1] == pytest.approx(0.0, abs=1e-12)
    assert sd.max() <= V * (1 + 1e-12) and np.abs(sdd).max() <= A * (1 + 1e-12)
    jerk = np.diff(sdd) / np.diff(t)
    assert np.abs(jerk).max() <= J * (1 + 1e-6)  # acceleration continuous, jerk bounded
    np.testing.assert_allclose(np.concatenate([[0], np.cumsum(0.5 * (sd[1:] + sd[:-1]) * np.diff(t))]), s, atol=1e-9)
    np.testing.assert_allclose(np.concatenate([[0], np.cumsum(0.5 * (sdd[1:] + sdd[:-1]) * np.diff(t))]), sd, atol=1e-9)
    if V == 0.5:  # both limits reached: T = D/V + V/A + A/J (Biagiotti and Melchiorri, Eq. 3.29)
        assert profile.duration == pytest.approx(1 / V + V / A + A / J, rel=1e-13)
        assert sd.max() == pytest.approx(V, rel=1e-9) and np.abs(sdd).max() == pytest.approx(A, rel=1e-9)
    if A == 10.0:  # neither reached: T = 4 T_j with T_j = (D / 2J)^(1/3)
        assert profile.duration == pytest.approx(4 * (1 / (2 * J)) ** (1 / 3), rel=1e-13)


# --- synchronised PTP -----------------------------------------------------------------------

def test_ptp_axes_start_and_end_together_at_the_leading_axis_limit(tmp_path, rl15):
    result = program(tmp_path, rl15, """\
        robot: rl15
        start: [0, 0, 30, 0, 60, 0]
        moves:
          - ptp: [90, -20, 50, 30, 20, -45]
            speed: 0.7
            accel: 0.5
        """)
    tr = result.trajectory
    q0, q1 = np.radians([0, 0, 30, 0, 60, 0]), np.radians([90, -20, 50, 30, 20, -45])
    move = result.moves[0]
    v_limit = 0.7 * np.radians(156)  # A1 leads: 90 deg at 156 deg/s
    assert move.detail.startswith("leading axis A1")
    moving = np.abs(tr.qd) > 1e-12
    starts = [np.flatnonzero(moving[:, i])[0] for i in range(6)]
    ends = [np.flatnonzero(moving[:, i])[-1] for i in range(6)]
    assert len(set(starts)) == 1 and len(set(ends)) == 1  # synchronised
    after = tr.t >= move.duration
    np.testing.assert_allclose(tr.q[after], np.tile(q1, (after.sum(), 1)), atol=1e-15)
    # one straight line in joint space: (q - q0) / (q1 - q0) equal on every axis
    fraction = (tr.q - q0) / (q1 - q0)
    np.testing.assert_allclose(fraction, np.tile(fraction[:, :1], (1, 6)), atol=1e-14)
    assert np.abs(tr.qd[:, 0]).max() == pytest.approx(v_limit, rel=1e-12)  # cruise at 70% of the limit
    limits = read_program(tmp_path / "p.yaml", rl15).limits
    assert np.all(np.abs(tr.qd).max(0) <= 0.7 * limits.velocity * (1 + 1e-12))
    assert np.all(np.abs(tr.qdd).max(0) <= 0.5 * limits.acceleration * (1 + 1e-12))
    # trapezoid time: |dq| / v + v / a for the leading axis when it is also the acceleration bound
    a = 0.5 * limits.acceleration[0]
    assert move.duration == pytest.approx(np.radians(90) / v_limit + v_limit / a, rel=1e-12)


@pytest.mark.parametrize("profile", ["trapezoid", "scurve"])
def test_ptp_derivatives_equal_numerical_ones_within_the_discretisation_error(tmp_path, rl15, profile):
    result = program(tmp_path, rl15, f"""\
        robot: rl15
        period: 0.002
        profile: {profile}
        start: [0, 0, 30, 0, 60, 0]
        moves:
          - ptp: [60, -10, 60, 20, 40, 30]
          - ptp: [-20, 10, 40, -30, 70, 0]
        """)
    tr = result.trajectory
    h = 0.002
    central = (tr.q[2:] - tr.q[:-2]) / (2 * h)
    second = (tr.q[2:] - 2 * tr.q[1:-1] + tr.q[:-2]) / h**2
    qdd_max = np.abs(tr.qdd).max(0)
    if profile == "scurve":  # q''' bounded by |dq| J: errors <= h^2/6 |q'''| and h/3 |q'''|
        jerk = np.abs(np.diff(tr.qdd, axis=0)).max(0) / h  # an upper estimate of |q'''|
        assert np.all(np.abs(central - tr.qd[1:-1]).max(0) <= h**2 / 6 * jerk * 1.01 + 1e-12)
        assert np.all(np.abs(second - tr.qdd[1:-1]).max(0) <= h / 3 * jerk * 1.01 + 1e-9)
    else:  # qd Lipschitz with constant max|qdd|: error <= h/2 max|qdd|; exact inside a phase
        error = np.abs(central - tr.qd[1:-1])
        assert np.all(error.max(0) <= h / 2 * qdd_max + 1e-12)
        assert np.median(error) < 1e-9
    assert_continuous(tr, h)


def test_ptp_to_a_pose_reaches_it(tmp_path, rl15):
    result = program(tmp_path, rl15, """\
        robot: rl15
        start: [0, 0, 30, 0, 60, 0]
        moves:
          - ptp: {position: [0.7, 0.3, 0.8], rpy: [-180, -20, 30]}
        """)
    pose = Kinematics(rl15.model, "tool").pose(result.trajectory.q[-1])
    np.testing.assert_allclose(pose.translation, [0.7, 0.3, 0.8], atol=1e-10)
    target = pin.rpy.rpyToMatrix(*np.radians([-180, -20, 30]))
    assert np.linalg.norm(pin.log3(pose.rotation.T @ target)) < 1e-10


# --- LIN ------------------------------------------------------------------------------------

LIN_PROGRAM = """\
    robot: rl15
    period: {period}
    start: [10, -5, 50, 10, 40, 20]
    cartesian: {{velocity: 0.4, acceleration: 2.0, angular_velocity: 60, angular_acceleration: 300}}
    moves:
      - lin: {{position: [0.75, -0.3, 0.55], rpy: [-170, 15, -30]}}
        profile: {profile}
    """


def test_lin_is_straight_with_slerp_orientation(tmp_path, rl15):
    result = program(tmp_path, rl15, LIN_PROGRAM.format(period=0.005, profile="trapezoid"))
    kin = Kinematics(rl15.model, "tool")
    q = result.trajectory.q
    start, end = kin.pose(q[0]), kin.pose(q[-1])
    np.testing.assert_allclose(end.translation, [0.75, -0.3, 0.55], atol=1e-11)
    p0, p1 = start.translation, end.translation
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    q0, q1 = pin.Quaternion(start.rotation), pin.Quaternion(end.rotation)
    for qk in q[::7]:
        pose = kin.pose(qk)
        offset = pose.translation - p0
        off_line = offset - (offset @ axis) * axis
        assert np.linalg.norm(off_line) < 1e-9  # straight to 1e-9 m
        s = (offset @ axis) / np.linalg.norm(p1 - p0)
        slerp = q0.slerp(s, q1).toRotationMatrix()  # Pinocchio's own slerp
        assert np.linalg.norm(pin.log3(pose.rotation.T @ slerp)) < 1e-9
    # the tool's top speed along the line is the programmed 0.4 m/s (cruise reached)
    positions = np.array([kin.pose(qk).translation for qk in q])
    speed = np.linalg.norm(np.diff(positions, axis=0), axis=1) / 0.005
    assert speed.max() == pytest.approx(0.4, rel=1e-3)


def test_lin_derivatives_converge_to_numerical_ones_at_second_order(tmp_path, rl15):
    errors = []
    for h in (0.004, 0.002):
        tr = program(tmp_path, rl15, LIN_PROGRAM.format(period=h, profile="scurve")).trajectory
        central = (tr.q[2:] - tr.q[:-2]) / (2 * h)
        second = (tr.q[2:] - 2 * tr.q[1:-1] + tr.q[:-2]) / h**2
        errors.append((np.abs(central - tr.qd[1:-1]).max(), np.abs(second - tr.qdd[1:-1]).max()))
        assert errors[-1][0] < 1e-3 * np.abs(tr.qd).max()
    (v4, a4), (v2, a2) = errors
    assert v4 / v2 > 3.0  # halving h divides the velocity error by ~4: O(h^2) truncation only
    assert a4 / a2 > 1.5  # and the acceleration error at least by ~2


def test_lin_on_a_redundant_arm_keeps_positions_and_velocities_consistent(tmp_path):
    panda = load_robot("panda")
    result = program(tmp_path, panda, """\
        robot: panda
        frame: panda_hand_tcp
        start: [0, -45, 0, -135, 0, 90, 45, 0.04, 0.04]
        moves:
          - lin: {position: [0.45, 0.2, 0.35], rpy: [180, 0, 30]}
            profile: scurve
        """)
    tr = result.trajectory
    central = (tr.q[2:] - tr.q[:-2]) / 0.01
    assert np.abs(central - tr.qd[1:-1]).max() < 1e-3 * np.abs(tr.qd).max()
    np.testing.assert_allclose(Kinematics(panda.model, "panda_hand_tcp").pose(tr.q[-1]).translation,
                               [0.45, 0.2, 0.35], atol=1e-10)


# --- failures that name the move and sample ------------------------------------------------

def singular_target(robot):
    """The flange pose with the wrist stretched (A5 = 0): a wrist singularity."""
    pose = Kinematics(robot.model, "tool").pose(np.radians([0, 0, 45, 0, 0, 0]))
    return pose.translation.tolist(), np.degrees(pin.rpy.matrixToRpy(pose.rotation)).tolist()


def test_lin_into_a_singularity_names_the_sample(tmp_path, rl15):
    position, rpy = singular_target(rl15)
    with pytest.raises(MotionError, match=r"p.yaml:4: move 1 \(lin\) at sample \d+ .*singularity") as err:
        program(tmp_path, rl15, f"""\
            robot: rl15
            start: [0, 0, 45, 0, 10, 0]
            moves:
              - lin: {{position: {position}, rpy: {rpy}}}
            """)
    assert err.value.move == 1 and err.value.sample is not None


def test_lin_leaving_the_joint_range_names_the_joint(tmp_path, rl15):
    with pytest.raises(MotionError, match="joint 'A3' position .* beyond its limit 64 deg"):
        program(tmp_path, rl15, """\
            robot: rl15
            start: [0, 0, 50, 0, 40, 0]
            moves:
              - lin: {translate: [-0.2, 0, -0.1]}
            """)


def test_unreachable_pose_and_configuration_jump(tmp_path, rl15):
    with pytest.raises(MotionError, match="pose unreachable"):
        program(tmp_path, rl15, """\
            robot: rl15
            start: [0, 0, 30, 0, 60, 0]
            moves:
              - ptp: {position: [3.0, 0, 0.5]}
            """)
    flipped = Kinematics(rl15.model, "tool").pose(np.radians([0, 0, 30, 0, -40, 0]))  # wrist flipped
    text = f"""\
        robot: rl15
        start: [0, 0, 30, 0, 40, 0]
        moves:
          - ptp: {{position: {flipped.translation.tolist()}, rpy: {np.degrees(pin.rpy.matrixToRpy(flipped.rotation)).tolist()}}}
            seed: [0, 0, 30, 0, -30, 0]
        """
    with pytest.raises(MotionError, match="another configuration"):
        program(tmp_path, rl15, text)
    result = program(tmp_path, rl15, textwrap.dedent(text).replace("seed:", "config: any\n    seed:"))
    assert result.trajectory.q[-1][4] == pytest.approx(np.radians(-40), abs=1e-9)


@pytest.mark.parametrize("body, message", [
    ("  - circ: [1, 2]\n", ":4: move 1: unknown move type 'circ' (moves: ptp, lin, wait)"),
    ("  - ptp: [0, 0, 30, 0, 60, 0]\n    sped: 0.5\n", ":5: unknown field 'sped' in a ptp move"),
    ("  - ptp: [0, 130, 30, 0, 60, 0]\n", ":4: joint 'A2' target 130 deg is outside its limits [-65, 125] deg"),
    ("  - ptp: [0, 0, 30, 0, 60, 0]\n    speed: 0\n", ":5: speed must be a fraction in (0, 1], found 0"),
    ("  - ptp: [0, 0, 30, 0, 60, 0]\n    accel: 1.5\n", ":5: accel must be a fraction in (0, 1], found 1.5"),
    ("  - ptp: [0, 0, 30]\n", ":4: ptp must list 6 joint values"),
    ("  - ptp: {A7: 3}\n", "joint 'A7' is not in the model"),
    ("  - lin: {position: [1, 0, 1], quaternion: [0, 0, 0, 2]}\n", "quaternion [x, y, z, w] must have norm 1"),
    ("  - wait: -1\n", ":4: wait must be a duration >= 0"),
])
def test_bad_moves_name_the_line(tmp_path, rl15, body, message):
    path = tmp_path / "bad.yaml"
    path.write_text("robot: rl15\nstart: [0, 0, 30, 0, 60, 0]\nmoves:\n" + body)
    with pytest.raises((ProgramError, KeyError)) as err:
        read_program(path, rl15)
    assert message in str(err.value)


@pytest.mark.parametrize("period", ["0", "-0.005"])
def test_period_must_be_positive(tmp_path, rl15, period):
    path = tmp_path / "bad.yaml"
    path.write_text(f"robot: rl15\nperiod: {period}\nstart: [0, 0, 30, 0, 60, 0]\nmoves:\n  - wait: 1\n")
    with pytest.raises(ProgramError, match=r"bad.yaml:2: period must be > 0"):
        read_program(path, rl15)


def test_robot_without_speed_limits_needs_them_in_the_program(tmp_path):
    puma = load_robot("puma560")
    path = tmp_path / "p.yaml"
    path.write_text("robot: puma560\nstart: [0, 45, -180, 0, 45, 0]\nmoves:\n  - wait: 1\n")
    with pytest.raises(ProgramError, match="no velocity limit for joint.*joint1"):
        read_program(path, puma)


# --- the shipped programs -------------------------------------------------------------------

@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_programs_run_continuously_within_limits(path):
    from inertia_study.io.readers.program_yaml import program_robot

    robot = load_robot(program_robot(path))
    prog = read_program(path, robot)
    tr = generate_program(prog, robot).trajectory
    assert "exercises" in path.read_text().lower()  # each says what it exercises
    assert np.all(np.diff(tr.t) == pytest.approx(prog.period))
    assert np.all((tr.q >= robot.lower - 1e-9) & (tr.q <= robot.upper + 1e-9))
    assert_continuous(tr, prog.period)
    np.testing.assert_allclose(tr.qd[[0, -1]], 0.0, atol=1e-12)  # from rest to rest
    assert np.all(np.abs(tr.qd).max(0) <= prog.limits.velocity * (1 + 1e-9))
    if robot.name == "rl15":
        assert 10.0 <= tr.duration <= 20.0

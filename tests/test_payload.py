"""Payloads (model/payload.py): the robot carrying one equals the description edited by hand.

Independent routes: the RL15 YAML with its last link's mass, centre of mass and inertia about
the link frame combined by hand (parallel-axis theorem in numpy), and the UR5 URDF with a
fixed child link holding the payload (which Pinocchio's URDF reader merges itself).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from inertia_study.dynamics.inertia import inertia_matrices
from inertia_study.dynamics.torque import Loads, joint_torques
from inertia_study.errors import InertiaStudyError
from inertia_study.io.readers.robot_files import load_robot_file
from inertia_study.io.readers.robot_yaml import load_robot_yaml
from inertia_study.io.readers.robots import load_robot, robots_dir, shipped_drives
from inertia_study.model.frames import FrameNotFound
from inertia_study.model.payload import (
    Payload,
    PayloadError,
    SweepError,
    parse_payload,
    parse_sweep,
    with_payload,
)
from inertia_study.trajectory.trajectory import Trajectory

MASS, COM, MOMENTS = 15.0, [0.02, -0.01, 0.1], [0.06, 0.05, 0.03]


@pytest.fixture(scope="module")
def ur5():
    return load_robot("ur5")


def trajectory_for(robot, rng, samples: int = 30) -> Trajectory:
    lower = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    return Trajectory(t=np.arange(samples) * 0.01, q=rng.uniform(lower, upper, (samples, robot.n)),
                      qd=rng.normal(size=(samples, robot.n)), qdd=rng.normal(size=(samples, robot.n)),
                      joint_names=robot.joint_names)


def assert_same_dynamics(a, b, rng) -> None:
    trajectory = trajectory_for(a, rng)
    Ha, Hb = inertia_matrices(a, trajectory.q), inertia_matrices(b, trajectory.q)
    np.testing.assert_allclose(Ha, Hb, rtol=0, atol=1e-10 * np.abs(Hb).max())
    loads = Loads(wrench=np.array([100.0, 100.0, -150.0]))
    ta, tb = joint_torques(a, trajectory, loads=loads), joint_torques(b, trajectory, loads=loads)
    for key in ("link", "motor", "gravity", "coriolis", "external"):
        np.testing.assert_allclose(ta[key], tb[key], rtol=0, atol=1e-10 * np.abs(tb[key]).max(), err_msg=key)


def test_rl15_payload_equals_the_last_link_edited_by_hand(tmp_path, rng):
    text = (robots_dir() / "rl15.yaml").read_text()
    m6, c6, I6 = 11.0, np.array([0.0, 0.0, -0.03]), np.diag([0.16, 0.16, 0.273])  # link 6 in rl15.yaml, about frame 6
    cp = np.array(COM)
    mass = m6 + MASS
    com = (m6 * c6 + MASS * cp) / mass
    inertia = I6 + np.diag(MOMENTS) + MASS * (cp @ cp * np.eye(3) - np.outer(cp, cp))  # about frame 6
    def num(x) -> str:
        return f"{float(x):.17e}"  # a dot and a signed exponent: a float in YAML 1.1 too

    block = (f"mass: {num(mass)}\n      com: [{', '.join(num(x) for x in com)}]\n      inertia: "
             f"{{xx: {num(inertia[0, 0])}, yy: {num(inertia[1, 1])}, zz: {num(inertia[2, 2])}, xy: {num(inertia[0, 1])}, "
             f"xz: {num(inertia[0, 2])}, yz: {num(inertia[1, 2])}}}")
    edited, count = re.subn(r"mass: 11 .*?\n(.*\n)*?      inertia: \{xx: 0\.16, yy: 0\.16, zz: 0\.273\}", block, text)
    assert count == 1
    path = tmp_path / "rl15-payload.yaml"
    path.write_text(edited)
    by_hand = load_robot_yaml(path)
    robot = load_robot("rl15")
    carrying = with_payload(robot, Payload(MASS, COM, MOMENTS))
    assert_same_dynamics(carrying, by_hand, rng)
    assert robot.model.inertias[6].mass == pytest.approx(m6)  # the robot passed in is unchanged
    assert carrying.model.inertias[6].mass == pytest.approx(mass)


@pytest.mark.parametrize("frame", [None, "tool0"])
def test_ur5_payload_equals_a_fixed_link_in_the_urdf(tmp_path, rng, frame, ur5):
    robot = ur5
    parent = frame or "wrist_3_link"
    ixx, iyy, izz = MOMENTS
    body = (f'<link name="payload"><inertial><origin xyz="{COM[0]!r} {COM[1]!r} {COM[2]!r}" rpy="0 0 0"/>'
            f'<mass value="{MASS!r}"/><inertia ixx="{ixx!r}" ixy="0" ixz="0" iyy="{iyy!r}" iyz="0" izz="{izz!r}"/>'
            f'</inertial></link><joint name="payload_fixed" type="fixed"><parent link="{parent}"/>'
            '<child link="payload"/><origin xyz="0 0 0" rpy="0 0 0"/></joint></robot>')
    text = robot.source.read_text()
    path = tmp_path / "ur5-payload.urdf"
    path.write_text(text[:text.rindex("</robot>")] + body + "\n")
    by_hand = load_robot_file(path).with_drives(robot.drives)
    assert_same_dynamics(load_robot_file(robot.source).with_drives(robot.drives), robot, rng)  # same model both ways
    assert_same_dynamics(with_payload(robot, Payload(MASS, COM, MOMENTS), frame), by_hand, rng)
    assert shipped_drives("ur5") is not None and robot.drives.known.all()


def test_text_form_and_sweeps():
    p = parse_payload("15@0,0,0.1,0.05,0.05,0.02")
    assert p.mass == 15 and p.com.tolist() == [0, 0, 0.1] and np.diag(p.inertia).tolist() == [0.05, 0.05, 0.02]
    assert parse_payload("2.5").com.tolist() == [0, 0, 0] and not parse_payload("2.5@1,2,3").inertia.any()
    assert parse_sweep("0:15:2.5") == (0.0, 2.5, 5.0, 7.5, 10.0, 12.5, 15.0)
    assert parse_sweep("0:15:15") == (0.0, 15.0) and parse_sweep("0, 15") == (0.0, 15.0)
    assert parse_sweep("0:1:0.1")[3] == 0.3
    half = p.with_mass(7.5)
    assert half.mass == 7.5 and np.allclose(half.inertia, p.inertia / 2) and half.com.tolist() == p.com.tolist()


@pytest.mark.parametrize("text, fragment", [
    ("-1", "mass must be a finite number >= 0"),
    ("nan@0,0,0", "mass must be a finite number >= 0"),
    ("1@0,0,0,1,1,3", "triangle inequality"),
    ("1@0,0,0,-1,1,1", "moments >= 0"),
    ("1@0,0", "3 coordinates"),
    ("1@0,0,0,1", "3 coordinates"),
    ("heavy", "expected MASS[@X,Y,Z[,IXX,IYY,IZZ]]"),
])
def test_bad_payloads(text, fragment):
    with pytest.raises(PayloadError) as err:
        parse_payload(text)
    assert fragment in str(err.value) and str(err.value).startswith("payload: ")
    assert isinstance(err.value, InertiaStudyError) and isinstance(err.value, ValueError)


@pytest.mark.parametrize("text", ["5:0:1", "", " , ", "0:1:0", "0:1", "a:b:c", "-1,2"])
def test_bad_sweeps(text):
    with pytest.raises(SweepError, match="payload_sweep"):
        parse_sweep(text)


def test_unknown_or_base_frame(ur5):
    robot = ur5
    with pytest.raises(FrameNotFound, match="payload frame 'flange' is not a frame of the model"):
        with_payload(robot, Payload(1.0), "flange")
    with pytest.raises(PayloadError, match="fixed to the base"):
        with_payload(robot, Payload(1.0), "base_link")

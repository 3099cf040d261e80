"""Operational-space inertia (analysis/cartesian.py, ``analyze --cartesian``) against independent routes.

Pinocchio's own routines (``computeMinverse``; ``computeDelassusMatrix`` of a 6D constraint at
the tool, ``J M^-1 J^T`` in the tool's axes), with the rotors as Pinocchio's armature, and a
closed form for a planar two-link arm on a vertical slide.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, assert_one_line_error, run

from inertia_study.analysis.cartesian import (
    OperationalSpaceAccumulator,
    invert_where,
    operational_space_inertia,
)
from inertia_study.analysis.statistics import study_inertia
from inertia_study.dynamics.inertia import inertia_matrices
from inertia_study.io.readers.robot_yaml import load_robot_yaml
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.readers.trajectories import load_trajectory
from inertia_study.model.pinocchio_model import last_body_frame
from inertia_study.trajectory.trajectory import Trajectory

DEMO = ROOT / "trajectories" / "rl15-demo.csv"


def random_q(robot, rng, samples):
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    return rng.uniform(lo, hi, size=(samples, robot.n))


def with_armature(robot):
    model = robot.model.copy()
    model.armature[:] = robot.drives.reflected_inertia  # Pinocchio adds armature to M: the rotors, once
    return model


@pytest.mark.parametrize("name", ["rl15", "puma560", "ur5"])
def test_lambda_equals_pinocchio_minverse_and_delassus(name, rng):
    robot = load_robot(name)
    q = random_q(robot, rng, 20)
    accumulator = OperationalSpaceAccumulator(robot, q)
    J = accumulator.jacobians(q)
    A, condition = operational_space_inertia(inertia_matrices(robot, q), J)
    ok = condition <= 1e8
    Lambda = invert_where(A, condition)
    model = with_armature(robot)
    data = model.createData()
    fid = model.getFrameId(accumulator.tool_frame)
    frame = model.frames[fid]
    constraint = pin.RigidConstraintModel(pin.ContactType.CONTACT_6D, model, frame.parentJoint, frame.placement, pin.LOCAL)
    models, datas = pin.StdVec_RigidConstraintModel(), pin.StdVec_RigidConstraintData()
    models.append(constraint)
    datas.append(constraint.createData())
    pin.initConstraintDynamics(model, data, models, datas)
    for k, qk in enumerate(q[ok]):
        Jk = pin.computeFrameJacobian(model, data, qk, fid, pin.LOCAL_WORLD_ALIGNED)
        reference = np.linalg.inv(Jk @ pin.computeMinverse(model, data, qk) @ Jk.T)
        scale = np.abs(reference).max()
        np.testing.assert_allclose(Lambda[k], reference, rtol=0, atol=1e-10 * scale * max(1.0, condition[ok][k] / 1e3))
        delassus = pin.computeDelassusMatrix(model, data, qk, models, datas, 0.0)  # J M^-1 J^T in the tool's axes
        pin.framesForwardKinematics(model, data, qk)
        X = np.kron(np.eye(2), data.oMf[fid].rotation)
        np.testing.assert_allclose(X @ np.linalg.inv(delassus) @ X.T, Lambda[k], rtol=0,
                                   atol=1e-10 * scale * max(1.0, condition[ok][k] / 1e3))
    assert ok.sum() >= 15  # random configurations are rarely near a singularity


SLIDE_ARM = """
name: slide-arm
convention: standard_dh
angle_unit: rad
gravity: [0, 0, -9.81]
joints:
  - name: slide
    type: prismatic
    dh: {a: 0, alpha: 0, d: 0}
    limits: {lower: -0.5, upper: 0.5}
    link: {mass: 4.0, com: [0, 0, 0], inertia: {xx: 0.02, yy: 0.02, zz: 0.02}}
  - name: shoulder
    type: revolute
    dh: {a: 0.7, alpha: 0, d: 0}
    link: {mass: 3.0, com: [-0.35, 0, 0], inertia: {xx: 0.01, yy: 0.12, zz: 0.12}}
  - name: elbow
    type: revolute
    dh: {a: 0.5, alpha: 0, d: 0}
    link: {mass: 2.0, com: [-0.3, 0, 0], inertia: {xx: 0.01, yy: 0.05, zz: 0.05}}
"""


def test_planar_two_link_on_a_slide_in_closed_form(write, rng):
    """Lambda_v = diag(J2^-T H2 J2^-1, m_total): the slide carries every mass, the arm moves in the plane.

    H2 and J2 of the planar two-link arm (e.g. Spong, Hutchinson, Vidyasagar 7.4 and 4.6);
    the 6 x 6 Lambda does not exist (three axes), so no sample enters it.
    """
    robot = load_robot_yaml(write("slide.yaml", SLIDE_ARM))
    l1, l2, lc1, lc2, m0, m1, m2, i1, i2 = 0.7, 0.5, 0.35, 0.2, 4.0, 3.0, 2.0, 0.12, 0.05
    q = random_q(robot, rng, 50)
    q = q[np.abs(np.sin(q[:, 2])) > 0.1]  # away from the elbow singularity
    trajectory = Trajectory(t=np.arange(len(q)) * 0.01, q=q, qd=np.zeros_like(q), qdd=np.zeros_like(q), joint_names=robot.joint_names, source="random")
    accumulator = OperationalSpaceAccumulator(robot, q)
    assert accumulator.tool_frame == "link3" == last_body_frame(robot.model)
    A, condition = operational_space_inertia(inertia_matrices(robot, q), accumulator.jacobians(q)[:, :3])
    Lambda = invert_where(A, condition)
    a, b = q[:, 1], q[:, 2]
    c2 = np.cos(b)
    h11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + i1 + i2
    h12 = m2 * (lc2**2 + l1 * lc2 * c2) + i2
    h22 = np.full_like(c2, m2 * lc2**2 + i2)
    H2 = np.stack([np.stack([h11, h12], -1), np.stack([h12, h22], -1)], -2)
    J2 = np.stack([np.stack([-l1 * np.sin(a) - l2 * np.sin(a + b), -l2 * np.sin(a + b)], -1),
                   np.stack([l1 * np.cos(a) + l2 * np.cos(a + b), l2 * np.cos(a + b)], -1)], -2)
    J2inv = np.linalg.inv(J2)
    expected = np.zeros((len(q), 3, 3))
    expected[:, :2, :2] = np.swapaxes(J2inv, 1, 2) @ H2 @ J2inv
    expected[:, 2, 2] = m0 + m1 + m2
    np.testing.assert_allclose(Lambda, expected, rtol=0, atol=1e-10 * np.abs(expected).max())
    study_inertia(robot, trajectory, sinks=[accumulator])
    result = accumulator.result()
    assert result.full is None and result.full_samples == 0 and result.condition_max == np.inf
    assert result.translational_samples == len(q)
    np.testing.assert_allclose(result.translational.max, expected.max(axis=0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(result.translational.min, expected.min(axis=0), rtol=1e-12, atol=1e-12)


def test_chunks_and_statistics(rng):
    robot = load_robot("rl15")
    trajectory = load_trajectory(DEMO, robot, None)
    accumulator = OperationalSpaceAccumulator(robot, trajectory.q)
    study_inertia(robot, trajectory, sinks=[accumulator], chunk_size=500)  # several chunks
    result = accumulator.result()
    J = accumulator.jacobians(trajectory.q)
    A, condition = operational_space_inertia(inertia_matrices(robot, trajectory.q), J)
    Lambda = invert_where(A, condition)
    assert result.full_samples == len(Lambda) == trajectory.samples
    np.testing.assert_allclose(result.full.max_abs, np.abs(Lambda).max(axis=0), rtol=1e-13)
    np.testing.assert_allclose(result.full.mean, Lambda.mean(axis=0), rtol=1e-10, atol=1e-10 * np.abs(Lambda).max())
    assert result.condition_max == pytest.approx(condition.max(), rel=1e-12)
    np.testing.assert_allclose(result.full.min, result.full.min.T, rtol=1e-12, atol=1e-12 * np.abs(Lambda).max())


def test_singular_samples_are_left_out(rng):
    """The RL15 wrist is singular at q5 = 0 (axes 4 and 6 aligned): the 6 x 6 Lambda skips it, Lambda_v does not."""
    robot = load_robot("rl15")
    q = random_q(robot, rng, 40)
    q[::4, 4] = 0.0
    trajectory = Trajectory(t=np.arange(len(q)) * 0.01, q=q, qd=np.zeros_like(q), qdd=np.zeros_like(q), joint_names=robot.joint_names, source="random")
    accumulator = OperationalSpaceAccumulator(robot, q)
    study_inertia(robot, trajectory, sinks=[accumulator])
    result = accumulator.result()
    assert result.full_samples == 30 and result.condition_max > 1e8
    assert result.translational_samples == 40 and result.translational_condition_max < 1e4


def test_cli_cartesian_json_and_text():
    result = run("analyze", "--trajectory", DEMO, "--cartesian", "--json")
    assert result.exit_code == 0, result.output
    c = json.loads(result.stdout)["cartesian"]
    assert c["tool_frame"] == "link6" and c["samples"] == 2401 and c["samples_used"] == 2401
    for key in ("max_abs", "min", "max"):
        assert np.array(c[key]).shape == (6, 6) and np.array(c["translational"][key]).shape == (3, 3)
    assert c["condition_max"] > 1 and c["units"][0][0] == "kg" and c["units"][3][3] == "kg m^2"
    text = run("analyze", "--trajectory", DEMO, "--cartesian", "--tool-frame", "link5")
    assert text.exit_code == 0, text.output
    assert "Operational-space inertia at the tool frame 'link5'" in text.stdout and "L_z_z" in text.stdout
    # frame 5 does not turn with axis 6 (the wrist centre): no 6 x 6 Lambda, the translational block exists
    assert "6 x 6: 0 of 2401 samples" in text.stdout and "singular at every sample" in text.stdout
    assert "cartesian" not in json.loads(run("analyze", "--trajectory", DEMO, "--json").stdout)


def test_cli_cartesian_errors():
    error = assert_one_line_error(run("analyze", "--trajectory", DEMO, "--cartesian", "--tool-frame", "flange"),
                                  "frame 'flange' is not in the model")
    assert "link6" in error
    assert run("analyze", "--trajectory", DEMO, "--tool-frame", "link6").exit_code != 0  # needs --cartesian

"""H(q) against independent routes: Pinocchio CRBA and RNEA, kinetic energy, a closed form."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from conftest import two_link_yaml

from inertia_study.dynamics.backends import BACKENDS, make_backend
from inertia_study.dynamics.inertia import inertia_matrices, iter_inertia
from inertia_study.errors import UnsupportedModel
from inertia_study.io.readers.robot_yaml import load_robot_yaml
from inertia_study.io.readers.robots import load_robot
from inertia_study.model.drives import Drives
from inertia_study.model.pinocchio_model import pinocchio_configuration

ROBOTS = ["rl15", "puma560", "ur5", "panda"]


def random_q(robot, rng, samples=200):
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    return rng.uniform(lo, hi, size=(samples, robot.n))


def pin_crba(model, q):
    data = model.createData()
    return np.array([pin.crba(model, data, qk) for qk in pinocchio_configuration(model, q)])


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return load_robot(request.param)


@pytest.mark.parametrize("method", list(BACKENDS))
def test_backend_equals_pinocchio_crba(robot, method, rng):
    q = random_q(robot, rng)
    out = np.empty((len(q), robot.n, robot.n))
    try:
        backend = make_backend(robot.model, method)
    except UnsupportedModel as err:
        # the path methods take serial chains only (the Panda's fingers branch); the closed forms refuse to derive
        # more than MAX_SYMBOLIC_JOINTS joints (the Panda has 9) unless a derivation is already cached
        assert robot.name == "panda"
        assert "serial chains only" in str(err) or (method.startswith("symbolic") and "more than the limit" in str(err))
        return
    backend.compute(q, out)
    ref = pin_crba(robot.model, q)
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_symmetric_positive_definite(robot, rng):
    H = inertia_matrices(robot, random_q(robot, rng))
    np.testing.assert_allclose(H, H.transpose(0, 2, 1), rtol=0, atol=1e-13 * np.abs(H).max())
    assert np.linalg.eigvalsh(H).min() > 0


def test_rnea_columns_with_armature(robot, rng):
    """H e_j = RNEA(q, 0, e_j) with zero gravity; Pinocchio's RNEA adds the armature itself."""
    q = random_q(robot, rng, samples=20)
    H = inertia_matrices(robot, q)  # rotors added by inertia_study
    model = robot.model.copy()
    model.gravity.linear[:] = 0.0
    model.armature[:] = robot.drives.reflected_inertia
    data = model.createData()
    zero = np.zeros(model.nv)
    for k, qk in enumerate(pinocchio_configuration(model, q)):
        columns = np.column_stack([pin.rnea(model, data, qk, zero, e) for e in np.eye(model.nv)])
        np.testing.assert_allclose(H[k], columns, rtol=1e-12, atol=1e-12 * np.abs(columns).max())


def test_kinetic_energy(robot, rng):
    q = random_q(robot, rng, samples=30)
    qd = rng.normal(size=q.shape)
    rigid = robot.with_drives(type(robot.drives).none(robot.n))
    H = inertia_matrices(rigid, q)
    model = robot.model
    data = model.createData()
    for k, qk in enumerate(pinocchio_configuration(model, q)):
        expected = pin.computeKineticEnergy(model, data, qk, qd[k])
        assert 0.5 * qd[k] @ H[k] @ qd[k] == pytest.approx(expected, rel=1e-12)


def test_rotor_inertia_added_exactly_once(robot, rng):
    q = random_q(robot, rng, samples=10)
    rigid = inertia_matrices(robot.with_drives(type(robot.drives).none(robot.n)), q)
    full = inertia_matrices(robot, q)
    expected = np.diag(robot.drives.rotor_inertia * robot.drives.gear_ratio**2)
    np.testing.assert_allclose(full - rigid, np.broadcast_to(expected, full.shape), rtol=1e-12, atol=1e-12)


def test_frames_consistent(robot, rng):
    q = random_q(robot, rng, samples=50)
    r = robot.drives.gear_ratio
    R = np.diag(r)
    H = inertia_matrices(robot, q, frame="link")
    paper = inertia_matrices(robot, q, frame="paper")
    motor = inertia_matrices(robot, q, frame="motor")
    np.testing.assert_allclose(R @ motor @ R, H, rtol=1e-13)
    np.testing.assert_allclose(R @ paper, H, rtol=1e-13)
    np.testing.assert_allclose(motor, motor.transpose(0, 2, 1), rtol=1e-13)
    # the motor-side effective inertia: J_m + H_rigid,ii / r^2 (J_m once, not twice)
    rigid = inertia_matrices(robot.with_drives(type(robot.drives).none(robot.n)), q)
    effective = robot.drives.rotor_inertia + np.diagonal(rigid, axis1=1, axis2=2) / r**2
    np.testing.assert_allclose(np.diagonal(motor, axis1=1, axis2=2), effective, rtol=1e-13)


def test_negative_gear_ratio_flips_signs():
    """Puma 560 joints 1 and 3 have negative ratios: paper rows and motor rows/columns flip."""
    r = np.array([-62.6111, 107.815, -53.7063])
    drives = dataclasses.replace(Drives.none(3), gear_ratio=r)
    H = np.array([[[2.0, 0.3, -0.1], [0.3, 1.5, 0.2], [-0.1, 0.2, 0.8]]])
    paper = drives.refer(H, "paper")
    motor = drives.refer(H, "motor")
    assert paper[0, 0, 1] == pytest.approx(0.3 / -62.6111) and paper[0, 1, 0] == pytest.approx(0.3 / 107.815)
    assert motor[0, 0, 2] == pytest.approx(-0.1 / (62.6111 * 53.7063))  # (-)(-) = +
    assert motor[0, 0, 1] < 0 and np.all(np.diagonal(motor[0]) > 0)
    np.testing.assert_allclose(drives.scale("motor"), 1 / np.outer(r, r))


def test_two_link_closed_form(write, rng):
    """Planar two-link arm: h11, h12, h22 in closed form (e.g. Spong, Hutchinson, Vidyasagar 7.4)."""
    l1, m1, m2, lc1, lc2, i1, i2 = 0.7, 3.0, 2.0, 0.35, 0.2, 0.12, 0.05
    robot = load_robot_yaml(write("two.yaml", two_link_yaml(l1=l1, m1=m1, m2=m2, lc1=lc1, lc2=lc2, i1=i1, i2=i2)))
    q = rng.uniform(-np.pi, np.pi, size=(100, 2))
    H = inertia_matrices(robot, q)
    c2 = np.cos(q[:, 1])
    h11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + i1 + i2
    h12 = m2 * (lc2**2 + l1 * lc2 * c2) + i2
    h22 = np.full_like(c2, m2 * lc2**2 + i2)
    tol = {"rtol": 1e-13, "atol": 1e-14 * h11.max()}  # h12 crosses zero
    np.testing.assert_allclose(H[:, 0, 0], h11, **tol)
    np.testing.assert_allclose(H[:, 0, 1], h12, **tol)
    np.testing.assert_allclose(H[:, 1, 0], h12, **tol)
    np.testing.assert_allclose(H[:, 1, 1], h22, **tol)


def test_chunks_do_not_change_results(rng):
    robot = load_robot("rl15")
    q = random_q(robot, rng, samples=1000)
    whole = inertia_matrices(robot, q)
    pieces = np.concatenate([H.copy() for _, H in iter_inertia(robot, q, chunk_size=77)])
    np.testing.assert_array_equal(pieces, whole)

"""Floating-base robots (Khalil, section 7): base axes, partitions A11, A12, A22."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from typer.testing import CliRunner

from inertia_study.analysis.floating import composite_inertia, partitions
from inertia_study.cli import app
from inertia_study.dynamics.backends import make_backend
from inertia_study.io.readers.robots import load_robot
from inertia_study.model.pinocchio_model import BASE_AXES, pinocchio_configuration, rotation_vector_quaternion
from inertia_study.model.random_robot import random_robot, random_tree_model

FLOATING = ["crba-batched", "composite-link"]


@pytest.fixture(scope="module")
def solo():
    return load_robot("solo12")


def coordinates(robot, samples: int, seed: int) -> np.ndarray:
    """Base pose anywhere, joints within their limits (or +-pi)."""
    rng = np.random.default_rng(seed)
    lower = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    return rng.uniform(lower, upper, (samples, robot.n))


def crba(robot, q):
    out = np.empty((len(q), robot.n, robot.n))
    make_backend(robot.model, "crba").compute(q, out)
    return out


def test_free_flyer_root_becomes_six_base_axes(solo):
    assert solo.base_dofs == 6 and solo.n == 18
    assert solo.joint_names[:6] == BASE_AXES and solo.joint_names[6] == "FL_HAA"
    assert solo.joint_types[:6] == ("prismatic",) * 3 + ("revolute",) * 3
    assert np.all(np.isinf(solo.lower[:6])) and np.isfinite(solo.lower[6:]).all()
    assert load_robot("ur5").base_dofs == 0


@pytest.mark.parametrize("method", FLOATING)
def test_backends_match_crba_of_the_same_model(solo, method):
    robots = [solo] + [random_robot(random_tree_model(n, seed=n, floating=True)) for n in (1, 4, 10)]
    for robot in robots:
        q = coordinates(robot, 50, seed=robot.n)
        ref = crba(robot, q)
        out = np.full_like(ref, np.nan)
        make_backend(robot.model, method).compute(q, out)
        np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_a11_is_the_composite_inertia_summed_body_by_body(solo):
    q = coordinates(solo, 20, seed=3)
    H = np.empty((20, 18, 18))
    make_backend(solo.model, "composite-link").compute(q, H)
    A11 = partitions(H)["A11"]
    np.testing.assert_allclose(A11, composite_inertia(solo.model, q), rtol=1e-12, atol=1e-14)
    mass = sum(solo.model.inertias[j].mass for j in range(1, solo.model.njoints))
    np.testing.assert_allclose(A11[:, :3, :3], np.broadcast_to(mass * np.eye(3), (20, 3, 3)), rtol=1e-13, atol=1e-15)


def test_h_does_not_depend_on_the_base_pose(solo):
    q = coordinates(solo, 10, seed=4)
    moved = q.copy()
    moved[:, :6] = np.random.default_rng(5).uniform(-3, 3, (10, 6))
    np.testing.assert_allclose(crba(solo, moved), crba(solo, q), rtol=1e-13, atol=1e-15)


def test_kinetic_energy_with_a_moving_base(solo):
    """0.5 v^T H v equals Pinocchio's kinetic energy (from velocities, not from CRBA)."""
    q = coordinates(solo, 10, seed=6)
    v = np.random.default_rng(7).normal(size=(10, 18))
    H = np.empty((10, 18, 18))
    make_backend(solo.model, "crba-batched").compute(q, H)
    data = solo.model.createData()
    for k, qk in enumerate(pinocchio_configuration(solo.model, q)):
        energy = pin.computeKineticEnergy(solo.model, data, qk, v[k])
        assert 0.5 * v[k] @ H[k] @ v[k] == pytest.approx(energy, rel=1e-12)


def test_rotation_vector_is_pinocchios_exponential():
    r = np.random.default_rng(8).normal(size=(20, 3))
    r[0] = 0.0
    r[1] = [1e-10, 0, 0]
    quaternions = rotation_vector_quaternion(r)
    for rk, qk in zip(r, quaternions, strict=True):
        np.testing.assert_allclose(pin.Quaternion(qk[3], *qk[:3]).matrix(), pin.exp3(rk), atol=1e-14)


@pytest.mark.parametrize("method", ["inverse-path", "symbolic"])
def test_fixed_base_methods_refuse_a_floating_base(solo, method):
    from inertia_study.errors import UnsupportedModel

    with pytest.raises(UnsupportedModel, match="floating base|fixed-base"):
        make_backend(solo.model, method)


def write_trajectory(path, robot, samples: int = 40) -> np.ndarray:
    q = coordinates(robot, samples, seed=9)
    t = np.arange(samples) * 0.01
    np.savetxt(path, np.column_stack([t, q]), delimiter=",", header=",".join(["t", *robot.joint_names]), comments="")
    return q


def test_analyze_reports_the_partitions(solo, tmp_path):
    path = tmp_path / "solo.csv"
    q = write_trajectory(path, solo)
    result = CliRunner().invoke(app, ["analyze", "--robot", "solo12", "--trajectory", str(path), "--frame", "link", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["base_dofs"] == 6 and report["joint_names"][:6] == list(BASE_AXES)
    parts = report["partitions"]
    assert parts["A11"]["rows"] == list(BASE_AXES) and len(parts["A12"]["columns"]) == 12
    direct = composite_inertia(solo.model, q)
    np.testing.assert_allclose(parts["A11"]["max_abs"], np.abs(direct).max(axis=0), rtol=1e-12, atol=1e-14)
    mass = sum(solo.model.inertias[j].mass for j in range(1, solo.model.njoints))
    assert parts["total_mass"] == pytest.approx(mass, rel=1e-13)
    H = crba(solo, q)
    np.testing.assert_allclose(parts["A12"]["max_abs"], np.abs(H[:, :6, 6:]).max(axis=0), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(parts["A22"]["mean"], H[:, 6:, 6:].mean(axis=0), rtol=1e-10, atol=1e-14)
    text = CliRunner().invoke(app, ["analyze", "--robot", "solo12", "--trajectory", str(path)])
    assert text.exit_code == 0 and "A11, the composite inertia of the whole robot at the base" in text.stdout


def test_analyze_with_a_fixed_base_method_is_one_clear_line(solo, tmp_path):
    path = tmp_path / "solo.csv"
    write_trajectory(path, solo, samples=5)
    result = CliRunner().invoke(app, ["analyze", "--robot", "solo12", "--trajectory", str(path), "--method", "central-path"])
    assert result.exit_code == 1
    assert result.stderr.startswith("ERROR: method 'central-path' handles fixed-base robots only")
    assert len(result.stderr.strip().splitlines()) == 1


def test_counted_floating_runs_are_the_kernels(solo):
    """The op-counting runs of both floating-base kernels produce their H."""
    from inertia_study.dynamics.complexity import count_backend

    q = coordinates(solo, 1, seed=11)
    for method in FLOATING:
        H = np.empty((1, 18, 18))
        make_backend(solo.model, method).compute(q, H)
        ops = count_backend(method, solo.model, q[0])
        np.testing.assert_allclose(ops.H, H[0], rtol=1e-13, atol=1e-15)
        assert ops.total.mul > 0

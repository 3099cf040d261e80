"""Joint torques (dynamics/torque.py) against Pinocchio's own algorithms, part by part.

Independent routes: ``pin.rnea`` of a copy of the model with ``armature = J_m r^2`` (the rotors
on the link side), ``pin.computeGeneralizedGravity``, the frame Jacobian ``J^T k_e`` of
``pin.getFrameJacobian`` (LOCAL_WORLD_ALIGNED: world axes, at the frame's origin), ``pin.crba``
for the inertial split, and friction written out by hand from the motor-side coefficients.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from inertia_study.dynamics.torque import (
    PARTS,
    LoadError,
    Loads,
    TorqueModel,
    iter_torques,
    joint_torques,
    parse_gravity,
    parse_wrench,
)
from inertia_study.errors import InertiaStudyError, UnsupportedModel
from inertia_study.io.readers.robots import load_robot
from inertia_study.model.frames import FrameNotFound, find_frame, tool_frame_name
from inertia_study.model.pinocchio_model import pinocchio_configuration
from inertia_study.trajectory.trajectory import Trajectory

ROBOTS = ["rl15", "puma560", "ur5", "panda"]
RTOL = 1e-10
WRENCH = np.array([100.0, 100.0, -150.0, 4.0, -3.0, 2.0])  # RL15 paper's f, plus a moment
V_EPS = 0.05  # wide, so that tanh is exercised away from +-1


@pytest.fixture(scope="module")
def robots():
    return {name: load_robot(name) for name in ROBOTS}


def with_friction(robot, rng):
    """The robot with random friction and efficiency on every axis (drive data known or not)."""
    n = robot.n
    drives = dataclasses.replace(robot.drives, viscous=rng.uniform(1e-4, 2e-3, n), coulomb=rng.uniform(0.01, 0.3, n),
                                 efficiency=rng.uniform(0.6, 1.0, n))
    return robot.with_drives(drives)


def random_trajectory(robot, rng, samples: int = 40) -> Trajectory:
    lower = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    q = rng.uniform(lower, upper, (samples, robot.n))
    qd = rng.normal(scale=1.0, size=(samples, robot.n))
    qd[:5] *= 0.01  # near standstill: the smooth sign matters
    qdd = rng.normal(scale=3.0, size=(samples, robot.n))
    return Trajectory(t=np.arange(samples) * 0.01, q=q, qd=qd, qdd=qdd, joint_names=robot.joint_names)


def pinocchio_with_rotors(robot):
    model = pin.Model(robot.model)
    model.armature[:] = robot.drives.rotor_inertia * robot.drives.gear_ratio ** 2
    return model, model.createData()


def friction_by_hand(robot, qd):
    """Motor side ``b w_m + c sign_eps(w_m)``, times r: ``b r^2 qd + |r| c tanh(qd / v_eps)``."""
    d = robot.drives
    r = d.gear_ratio
    return d.viscous * r * r * qd + np.abs(r) * d.coulomb * np.tanh(qd / V_EPS)


@pytest.mark.parametrize("name", ROBOTS)
def test_torques_equal_rnea_with_rotors_friction_and_wrench(robots, name, rng):
    robot = with_friction(robots[name], rng)
    trajectory = random_trajectory(robot, rng)
    loads = Loads(wrench=WRENCH, coulomb_speed=V_EPS)
    out = joint_torques(robot, trajectory, loads=loads)
    model, data = pinocchio_with_rotors(robot)
    frame = model.getFrameId(tool_frame_name(model))
    Q = pinocchio_configuration(model, trajectory.q)
    for k in range(trajectory.samples):
        q, qd, qdd = Q[k], trajectory.qd[k], trajectory.qdd[k]
        rigid = pin.rnea(model, data, q, qd, qdd).copy()
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        external = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED).T @ WRENCH
        expected = rigid + external + friction_by_hand(robot, qd)
        scale = np.abs(expected).max()
        np.testing.assert_allclose(out["link"][k], expected, rtol=0, atol=RTOL * scale)
        gravity = pin.computeGeneralizedGravity(model, data, q)
        np.testing.assert_allclose(out["gravity"][k], gravity, rtol=0, atol=RTOL * np.abs(gravity).max())
        bias = pin.rnea(model, data, q, qd, np.zeros(robot.n))  # C qd + g: the reference cancels g, so scale by it
        np.testing.assert_allclose(out["coriolis"][k], bias - gravity, rtol=0, atol=RTOL * np.abs(bias).max())
        np.testing.assert_allclose(out["external"][k], external, rtol=0, atol=RTOL * np.abs(external).max())
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        own = np.diag(M) * qdd
        np.testing.assert_allclose(out["inertial_diagonal"][k], own, rtol=0, atol=RTOL * np.abs(own).max())
        np.testing.assert_allclose(out["inertial_coupling"][k], M @ qdd - own, rtol=0, atol=RTOL * np.abs(M @ qdd).max())
    np.testing.assert_allclose(sum(out[p] for p in PARTS), out["link"], rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("name", ["rl15", "ur5"])
def test_gravity_alone_is_pinocchios_generalized_gravity_for_any_direction(robots, name, rng):
    robot = robots[name]
    q = random_trajectory(robot, rng, samples=20).q
    still = Trajectory(t=np.arange(20) * 0.01, q=q, qd=np.zeros_like(q), qdd=np.zeros_like(q), joint_names=robot.joint_names)
    g = np.array([1.5, -2.0, -9.0])
    out = joint_torques(robot, still, loads=Loads(gravity=g))
    model, data = pinocchio_with_rotors(robot)
    model.gravity.linear = g
    expected = np.array([pin.computeGeneralizedGravity(model, data, x) for x in pinocchio_configuration(model, q)])
    np.testing.assert_allclose(out["link"], expected, rtol=0, atol=RTOL * np.abs(expected).max())
    for part in ("inertial_diagonal", "inertial_coupling", "coriolis", "friction", "external"):
        assert not out[part].any(), part


def test_wrench_in_a_named_frame_acts_at_its_origin(robots, rng):
    robot = robots["ur5"]
    trajectory = random_trajectory(robot, rng, samples=10)
    out = joint_torques(robot, trajectory, loads=Loads(wrench=WRENCH[:3], wrench_frame="forearm_link"))
    model, data = pinocchio_with_rotors(robot)
    frame = model.getFrameId("forearm_link")
    for k, q in enumerate(pinocchio_configuration(model, trajectory.q)):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(out["external"][k], J[:3].T @ WRENCH[:3], rtol=0, atol=1e-10 * 300)
    assert not out["external"][:, 3:].any()  # the wrist joints do not carry the forearm


def test_chunks_do_not_change_the_result(robots, rng):
    robot = with_friction(robots["puma560"], rng)
    trajectory = random_trajectory(robot, rng, samples=50)
    whole = joint_torques(robot, trajectory, loads=Loads(wrench=WRENCH))
    pieces = np.empty_like(whole["motor"])
    for samples, chunk in iter_torques(robot, trajectory, loads=Loads(wrench=WRENCH), chunk_size=7):
        pieces[samples] = chunk.motor
    np.testing.assert_array_equal(pieces, whole["motor"])


def test_motor_side_is_the_link_side_through_the_referral_module(robots, rng):
    """Lossless: ``tau_m = tau / r`` exactly as Drives.motor_torque gives it; with losses the
    load's share crosses the gearbox (power times eta one way or the other), the rotor's and
    the motor friction's do not."""
    robot = with_friction(robots["puma560"], rng)
    trajectory = random_trajectory(robot, rng)
    lossless = robot.with_drives(dataclasses.replace(robot.drives, efficiency=np.ones(robot.n)))
    out = joint_torques(lossless, trajectory, loads=Loads(coulomb_speed=V_EPS))
    np.testing.assert_allclose(out["motor"], lossless.drives.motor_torque(out["link"]), rtol=1e-13, atol=1e-15)
    np.testing.assert_array_equal(out["motor_speed"], lossless.drives.motor_speed(trajectory.qd))
    lossy = joint_torques(robot, trajectory, loads=Loads(coulomb_speed=V_EPS))
    d = robot.drives
    motor_side = d.rotor_inertia * d.gear_ratio ** 2 * trajectory.qdd + friction_by_hand(robot, trajectory.qd)
    load = lossy["link"] - motor_side
    power = load * trajectory.qd
    tau_gear = np.where(power >= 0, load / (d.gear_ratio * d.efficiency), load * d.efficiency / d.gear_ratio)
    np.testing.assert_allclose(lossy["motor"], tau_gear + motor_side / d.gear_ratio, rtol=1e-12, atol=1e-14)
    motoring = power > 0  # the motor's power at the gearbox, eta times the load's, or the other way round
    w = d.gear_ratio * trajectory.qd
    np.testing.assert_allclose((tau_gear * w * d.efficiency)[motoring], power[motoring], rtol=1e-12)
    np.testing.assert_allclose((tau_gear * w)[~motoring], (power * d.efficiency)[~motoring], rtol=1e-12, atol=1e-14)


def test_default_frames_are_the_last_joints_body(robots):
    assert tool_frame_name(robots["ur5"].model) == "wrist_3_link"
    assert tool_frame_name(robots["rl15"].model) == "link6"
    assert tool_frame_name(robots["panda"].model) == "panda_rightfinger"  # the model's last joint is a finger
    with pytest.raises(FrameNotFound, match=r"wrench frame 'flange' is not a frame of the model \(frames: .*tool"):
        find_frame(robots["rl15"].model, "flange", what="wrench frame")


def test_bad_loads_are_typed_errors():
    for text in ("1,2", "1,2,3,4", "1,2,3,4,5,6,7", "a,b,c", "1,2,nan"):
        with pytest.raises(LoadError, match="wrench"):
            parse_wrench(text)
    assert parse_wrench("1,2,3").tolist() == [1, 2, 3, 0, 0, 0]
    with pytest.raises(LoadError, match="gravity"):
        parse_gravity("0,-9.81")
    with pytest.raises(LoadError, match="wrench_frame"):
        Loads(wrench_frame="tool")
    with pytest.raises(LoadError, match="coulomb_speed") as err:
        Loads(coulomb_speed=0.0)
    assert isinstance(err.value, InertiaStudyError) and isinstance(err.value, ValueError)


def test_floating_base_is_refused():
    solo = load_robot("solo12")
    q = np.zeros((3, solo.n))
    with pytest.raises(UnsupportedModel, match="floating base"):
        joint_torques(solo, Trajectory(t=np.arange(3.0), q=q, qd=q, qdd=q, joint_names=solo.joint_names))


@pytest.mark.parametrize("seed", [3, 8])
def test_random_trees_with_unaligned_and_prismatic_joints(seed, rng):
    """Branches, prismatic joints and axes off the frame's x, y, z: every kind of joint the kernel knows."""
    from inertia_study.model.random_robot import random_robot, random_tree_model

    robot = random_robot(random_tree_model(9, seed=seed, prismatic=0.4, branching=0.5))
    trajectory = random_trajectory(robot, rng, samples=12)
    depth = [0] * robot.model.njoints
    for j in range(1, robot.model.njoints):
        depth[j] = depth[robot.model.parents[j]] + 1
    deepest = int(np.argmax(depth))  # the wrench at the end of the longest branch, named by its joint
    out = joint_torques(robot, trajectory, loads=Loads(wrench=WRENCH, wrench_frame=robot.model.names[deepest]))
    model, data = pinocchio_with_rotors(robot)
    fid = model.addFrame(pin.Frame("at-joint", deepest, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    data = model.createData()
    assert depth[deepest] >= 3
    for k, q in enumerate(pinocchio_configuration(model, trajectory.q)):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        expected = (pin.rnea(model, data, q, trajectory.qd[k], trajectory.qdd[k])
                    + pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED).T @ WRENCH)
        np.testing.assert_allclose(out["link"][k], expected, rtol=0, atol=RTOL * np.abs(expected).max())


@pytest.mark.parametrize("name", ["ur5", "rl15", "tree"])
def test_one_pass_kernel_equals_the_separate_routes(robots, name, rng):
    """H and the torques from the one compiled pass are the numbers of iter_inertia then the RNEA kernel."""
    from inertia_study.analysis.statistics import study_inertia
    from inertia_study.analysis.torques import TorqueSink
    from inertia_study.dynamics.inertia import iter_inertia
    from inertia_study.model.random_robot import random_robot, random_tree_model

    robot = (random_robot(random_tree_model(9, seed=8, prismatic=0.4, branching=0.5)) if name == "tree"
             else with_friction(robots[name], rng))
    trajectory = random_trajectory(robot, rng, samples=700)  # chunks of 300: several blocks of 256, a short last one
    loads = Loads(wrench=WRENCH, wrench_frame=robot.model.names[robot.model.njoints - 1])
    separate, fused = TorqueModel(robot, loads), TorqueModel(robot, loads)
    for samples, H in iter_inertia(robot, trajectory.q, chunk_size=300):
        expected = separate.compute(samples, H, trajectory)
        H_fused = np.full_like(H, np.nan)
        found = fused.compute_with_inertia(samples, H_fused, trajectory)
        np.testing.assert_array_equal(H_fused, H)
        for part in PARTS:
            np.testing.assert_array_equal(found.parts[part], expected.parts[part])
        for series in ("link", "motor", "motor_speed"):
            np.testing.assert_array_equal(getattr(found, series), getattr(expected, series))
    # the study takes the torque sink's one pass, and gets the same statistics as without it
    seen = []
    sink = TorqueSink(robot, trajectory, loads)
    with_sink = study_inertia(robot, trajectory, chunk_size=300, sinks=[sink, lambda s, H: seen.append(H.copy())])
    alone = study_inertia(robot, trajectory, chunk_size=300)
    assert len(seen) == 3
    for field in ("min", "max", "mean", "std", "max_abs", "argmax_abs"):
        np.testing.assert_array_equal(getattr(with_sink, field), getattr(alone, field))
    expected = study_torques_separately(robot, trajectory, loads)
    np.testing.assert_array_equal(sink.result().link.rms, expected.link.rms)
    np.testing.assert_array_equal(sink.result().motor.peak, expected.motor.peak)


def study_torques_separately(robot, trajectory, loads):
    """The torque statistics through iter_inertia and TorqueSink.__call__ (no one-pass kernel)."""
    from inertia_study.analysis.torques import TorqueSink
    from inertia_study.dynamics.inertia import iter_inertia

    sink = TorqueSink(robot, trajectory, loads)
    for samples, H in iter_inertia(robot, trajectory.q, chunk_size=300):
        sink(samples, H)
    return sink.result()


@pytest.mark.parametrize("n", [6, 2, 1])
def test_torque_accumulator_folds_every_series_as_the_series_accumulator_does(n, rng):
    """One compiled pass over the ten series (:func:`_add_many`) against one accumulator per series (numpy-checked in
    test_coupling_kernels): the same peaks, samples of the peaks and sums of squares, bit for bit, ties included."""
    from types import SimpleNamespace

    from inertia_study.analysis.torques import SeriesAccumulator, TorqueAccumulator
    from inertia_study.dynamics.torque import PARTS, TorqueChunk

    fused = TorqueAccumulator(SimpleNamespace(robot=SimpleNamespace(n=n)))  # add() needs the axis count only
    names = ["link", "motor", *PARTS, "motor_speed", "power"]
    separate = {name: SeriesAccumulator(n) for name in names}
    start = 0
    for k in (700, 1, 4096):
        series = {name: np.round(rng.normal(size=(k, n)), 1) for name in names}  # rounded: ties in |x|
        chunk = TorqueChunk(parts={name: series[name] for name in PARTS}, link=series["link"], motor=series["motor"],
                            motor_speed=series["motor_speed"], power=series["power"])
        samples = slice(start, start + k)
        fused.add(samples, chunk)
        for name in names:
            separate[name].add(samples, series[name])
        start += k
    got = fused.series()
    for name, key in zip(names, ["link", "motor", *(f"part:{p}" for p in PARTS), "speed", "power"], strict=True):
        a, b = got[key], separate[name]
        assert a.count == b.count == start
        assert np.array_equal(a.peak, b.peak) and np.array_equal(a.argmax, b.argmax), name
        assert a.sumsq.tobytes() == b.sumsq.tobytes(), name

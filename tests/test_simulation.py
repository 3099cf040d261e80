"""The closed-loop simulator against independent routes: Pinocchio, python-control, physics, limits.

Part 4 of issue 11: energy balance with the controller off, one decoupled axis against the
python-control closed loop, the full model's tracking error vanishing with the control
period, and the simplified models' closed-loop errors ordered as the report says.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, assert_one_line_error, run
from test_coupling import GANTRY_DRIVES, GANTRY_URDF, TWO_LINK, sine_trajectory

from inertia_study.analysis.coupling.study import study_coupling
from inertia_study.control.discrete import (
    DiscreteController,
    controller_matrices,
    discrete_controller,
    tustin,
)
from inertia_study.control.export import build_export
from inertia_study.control.simulation import rigid
from inertia_study.control.simulation.closed_loop import robot_plant, simulate
from inertia_study.control.simulation.python_loop import pinocchio_with_rotors, simulate_python
from inertia_study.control.simulation.reference import Reference, interpolate, reference_on_grid
from inertia_study.control.simulation.study import (
    SimulationOptions,
    closed_loop_summary,
    link_gains,
    simulate_study,
)
from inertia_study.control.tuning import TuningError, tune
from inertia_study.errors import InertiaStudyError
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.readers.trajectory_csv import read_csv_trajectory

ct = pytest.importorskip("control")
DEMO = ROOT / "trajectories" / "rl15-demo.csv"

TURNTABLE = """
name: turntable
convention: standard_dh
angle_unit: rad
gravity: [0, 0, -9.81]
joints:
  - name: spin
    type: revolute
    dh: {a: 0.3, alpha: 0, d: 0}
    link: {mass: 5.0, com: [-0.15, 0, 0], inertia: {xx: 0.01, yy: 0.05, zz: 0.05}}
    drive: {gear_ratio: 50, rotor_inertia: 2.0e-4, rated_torque: 2.0, viscous: 2.0e-3}
"""


@pytest.fixture(scope="module")
def rl15():
    return load_robot("rl15")


@pytest.fixture(scope="module")
def rl15_demo(rl15):
    """The coupling study and closed loop of the RL15 demo (12 s at 1 kHz, five models)."""
    study = study_coupling(rl15, read_csv_trajectory(DEMO, rl15.joint_names))
    return study, simulate_study(study)


@pytest.mark.parametrize("name", ["rl15", "ur5", "puma560", "gantry"])
def test_kernels_match_pinocchio(name, tmp_path):
    if name == "gantry":  # prismatic axes, drives on ball screws
        (tmp_path / "gantry.urdf").write_text(GANTRY_URDF)
        (tmp_path / "drives.yaml").write_text(GANTRY_DRIVES)
        robot = load_robot(str(tmp_path / "gantry.urdf"), drives=tmp_path / "drives.yaml")
    else:
        robot = load_robot(name)
    model = rigid.rigid_model(robot)
    pinocchio = robot.model.copy()
    pinocchio.armature[:] = robot.drives.reflected_inertia
    data = pinocchio.createData()
    rng = np.random.default_rng(11)
    frame = pinocchio.getFrameId(model.tool_name)
    for _ in range(10):
        q, qd, tau = rng.normal(size=(3, robot.n))
        qdd = pin.aba(pinocchio, data, q, qd, tau)
        np.testing.assert_allclose(rigid.forward_dynamics(model, q, qd, tau), qdd, rtol=1e-10, atol=1e-10 * np.abs(qdd).max())
        torque = pin.rnea(pinocchio, data, q, qd, qdd)
        np.testing.assert_allclose(rigid.inverse_dynamics(model, q[None], qd[None], qdd[None])[0], tau, rtol=1e-9,
                                   atol=1e-10 * np.abs(torque).max())
        pin.framesForwardKinematics(pinocchio, data, q)
        np.testing.assert_allclose(rigid.tool_path(model, q[None])[0], data.oMf[frame].translation, atol=1e-13)


def test_floating_base_is_refused():
    with pytest.raises(InertiaStudyError, match="floating base"):
        rigid.rigid_model(load_robot("solo12"))


def test_reference_reproduces_the_samples_and_is_consistent(rl15):
    motion = sine_trajectory(rl15, samples=81)
    q, qd, qdd = interpolate(motion, motion.t)
    np.testing.assert_allclose(q, motion.q, atol=1e-14)
    np.testing.assert_allclose(qd, motion.qd, atol=1e-12)
    np.testing.assert_allclose(qdd, motion.qdd, atol=1e-10)
    ref = reference_on_grid(motion, 1e-4)
    assert ref.periods == 4000 and ref.t[-1] == pytest.approx(motion.t[-1])
    # qd is the derivative of q, qdd of qd, between the samples too (central differences, O(T^2))
    np.testing.assert_allclose(np.gradient(ref.q, ref.t, axis=0)[1:-1], ref.qd[1:-1], atol=1e-5)
    np.testing.assert_allclose(np.gradient(ref.qd, ref.t, axis=0)[1:-1], ref.qdd[1:-1], atol=1e-3)


def test_tustin_matches_python_control():
    gains = tune(3e-3, 1e-3, bandwidth=60.0, damping=0.7, controller="pid", integral_ratio=0.5)
    A, B, C, D = controller_matrices(gains, "pid")
    dt = 1e-3
    mine = ct.ss(*tustin(A, B, C, D, dt), dt)
    theirs = ct.sample_system(ct.ss(A, B, C, D), dt, "tustin")
    z = np.exp(1j * np.logspace(-1, np.log10(3000), 30) * dt)
    np.testing.assert_allclose([mine(x) for x in z], [theirs(x) for x in z], rtol=1e-10)
    # the continuous realisation is C(s) = kp + kd s / (tf s + 1) + ki / s
    s = 1j * 40.0
    np.testing.assert_allclose(ct.ss(A, B, C, D)(s), gains.kp + gains.kd * s / (gains.tf * s + 1) + gains.ki / s, rtol=1e-12)


def test_energy_is_conserved_with_the_controller_off(rl15):
    """No controller, no friction, no feedforward: kinetic + potential energy stay constant over the demo's 12 s."""
    plant = robot_plant(rl15, friction=False, saturation=False)
    T, K = 1e-3, 12000
    t = T * np.arange(K + 1)
    q0 = np.array([0.3, -0.4, 0.6, 0.2, 0.9, -0.5])
    qd0 = np.array([0.5, -0.3, 0.4, 1.0, -0.8, 1.2])
    reference = Reference(t, np.zeros((K + 1, 6)), np.zeros((K + 1, 6)), np.zeros((K + 1, 6)), T)
    result = simulate(plant, DiscreteController.off(6, T), reference, np.zeros((K, 6)), initial=(q0, qd0))
    assert result.diverged is None and len(result.t) == K + 1
    model = pinocchio_with_rotors(rl15, plant)
    data = model.createData()
    energy = []
    for q, qd in zip(result.q[::20], result.qd[::20], strict=True):
        M = pin.crba(model, data, q)
        energy.append(0.5 * qd @ M @ qd + pin.computePotentialEnergy(model, data, q))
    energy = np.array(energy)
    kinetic_scale = np.ptp(energy - energy[0]) + 0.5 * qd0 @ pin.crba(model, data, q0) @ qd0
    assert np.abs(result.q).max() > 1.0  # it really moved (fell and swung)
    assert np.abs(energy - energy[0]).max() < 1e-6 * kinetic_scale  # RK4 at 1 ms: drift below 1 ppm


def test_compiled_loop_matches_the_python_loop_over_pinocchio(rl15):
    """Controller, delay, saturation and friction period by period against pin.aba in plain Python."""
    drives = dataclasses.replace(rl15.drives, viscous=np.full(6, 2e-3), coulomb=np.full(6, 0.05),
                                 max_torque=np.array([17.8, 38.6, 17.8, 0.2, 3.47, 3.47]))
    robot = rl15.with_drives(drives)
    motion = sine_trajectory(robot, samples=61, amplitude=0.5)
    study = study_coupling(robot, motion)
    options = SimulationOptions()
    cl = simulate_study(study, options)
    plant = robot_plant(robot)
    controller = discrete_controller(link_gains(robot, cl.frame, cl.spec.gains), "pd", 1e-3)
    ff = np.array([r.run.tau for r in cl.runs if r.name == "diagonal"][0])  # any bounded torque sequence
    inertia = np.diag(study.elements.min).copy()
    compiled = simulate(plant, controller, cl.reference, ff, inertia=inertia)
    plain = simulate_python(robot, plant, controller, cl.reference, ff, periods=150, inertia=inertia)
    np.testing.assert_allclose(compiled.q[:151], plain.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.tau[:150], plain.tau, rtol=1e-9, atol=1e-9)  # gains amplify the 1e-12 rad
    assert plain.saturated[:, 3].any()  # axis 4's motor saturates
    np.testing.assert_array_equal(compiled.saturated[:150], plain.saturated)


def test_one_decoupled_axis_follows_the_python_control_closed_loop(tmp_path):
    """A vertical-axis turntable: the simulator's step response is the sampled ct.interconnect loop's."""
    path = tmp_path / "turntable.yaml"
    path.write_text(TURNTABLE)
    robot = load_robot(str(path))
    study = study_coupling(robot, sine_trajectory(robot, samples=100))
    from inertia_study.control.model import build_control_model

    model = build_control_model(build_export(study, at=[0.1], control_period=1e-3, bandwidth_hz=8.0))
    loop = model.closed_loop(0, discrete=True)
    K, T = 600, model.dt
    t = T * np.arange(K + 1)
    expected = np.ravel(ct.step_response(loop, T=t).outputs)  # motor angle per unit motor-angle step
    step = 0.01  # [rad] at the joint
    reference = Reference(t, np.full((K + 1, 1), step), np.zeros((K + 1, 1)), np.zeros((K + 1, 1)), T)
    controller = discrete_controller(link_gains(robot, "motor", tuple(a.gains for a in model.axes)), "pd", T)
    result = simulate(robot_plant(robot), controller, reference, np.zeros((K, 1)), initial=(np.zeros(1), np.zeros(1)))
    np.testing.assert_allclose(result.q[:, 0] / step, expected, rtol=0, atol=1e-9)
    assert expected.max() > 1.0 and abs(expected[-1] - 1.0) < 1e-3  # a real step response: overshoot, settles


def test_full_model_tracking_error_vanishes_with_the_control_period(rl15):
    """Feedforward from the full model: the error is the discretisation's, O(T^2)."""
    study = study_coupling(rl15, sine_trajectory(rl15, samples=201, amplitude=0.5))
    errors = [simulate_study(study, SimulationOptions(control_period=T)).run("full").max_error.max()
              for T in (2e-3, 1e-3, 5e-4)]
    assert errors[0] / errors[1] > 3.0 and errors[1] / errors[2] > 3.0
    assert errors[2] < 1e-7  # [rad]


def test_demo_models_are_ordered_as_the_report_says(rl15_demo):
    study, cl = rl15_demo
    summary = closed_loop_summary(cl, study.robot.joint_names)
    tool = {r.name: r.tool_max for r in cl.runs}
    from inertia_study.control.simulation.study import contains

    for a in study.models:  # a model that keeps more terms is never worse, or the summary says so
        for b in study.models:
            if contains(a, b) and tool[a.name] > tool[b.name]:
                assert any(c["larger"] == a.name and c["smaller"] == b.name for c in summary["containments"])
    assert summary["monotone"]
    assert tool["full"] < 1e-6 < tool["masked"] < tool["diagonal"]  # [m]
    recommended = next(m for m in summary["models"] if m["name"] == summary["recommended"])
    assert recommended["within_budget"] == summary["recommended_within_budget"]
    assert recommended["tool_error_mm"]["max"] <= summary["tool_budget_mm"] or not summary["recommended_within_budget"]
    assert summary["statement"].startswith("dropping couplings 1-2")
    assert all(s == 0 for m in summary["models"] for s in m["saturated_s"])
    json.dumps(summary, allow_nan=False)


def test_an_axis_that_never_leaves_saturation_is_a_warning(rl15):
    drives = dataclasses.replace(rl15.drives, max_torque=np.array([17.8, 0.5, 17.8, 3.47, 3.47, 3.47]))
    robot = rl15.with_drives(drives)
    study = study_coupling(robot, sine_trajectory(robot, samples=101, amplitude=0.3))
    cl = simulate_study(study)
    for r in cl.runs:  # a weak axis 2 cannot hold the arm against gravity
        assert any("axis A2 saturates at t = 0 s and never leaves saturation" in w for w in r.warnings), r.warnings
        assert r.saturated_s[1] == pytest.approx(0.5, abs=2e-3)
    assert not cl.within_budget and cl.recommended == "full"


@pytest.mark.parametrize("period, fragment", [
    (0.0, "control_period must be > 0 s"), (-1e-3, "control_period must be > 0 s"),
    (5.0, "control_period 5 s is longer than the trajectory"),
    (0.05, "not below the Nyquist frequency"),
])
def test_bad_control_periods(rl15, period, fragment):
    study = study_coupling(rl15, sine_trajectory(rl15, samples=101))
    with pytest.raises(InertiaStudyError, match=fragment) as err:
        simulate_study(study, SimulationOptions(control_period=period))
    assert "control_period" in err.value.parameters and "--" not in str(err.value)


def test_bandwidth_above_nyquist_is_refused():
    from inertia_study.control.tuning import check_sampling

    with pytest.raises(TuningError, match=r"bandwidth 3142 rad/s \(500 Hz\) is not below the Nyquist frequency 3142"):
        check_sampling(2 * np.pi * 500, 1e-3)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sim")
    (folder / "arm.yaml").write_text(TWO_LINK)
    t = np.arange(201) * 0.005
    rows = "\n".join(f"{x:.3f},{0.8 * np.sin(2 * x):.9f},{0.5 * np.cos(3 * x):.9f}" for x in t)
    (folder / "motion.csv").write_text("t,shoulder,elbow\n" + rows + "\n")
    return ["--robot", folder / "arm.yaml", "--trajectory", folder / "motion.csv"]


def test_simulate_json_has_the_interface_keys(small):
    result = run("simulate", *small, "--json")
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    names = [m["name"] for m in out["models"]]
    assert names == ["full", "masked", "block", "diagonal", "constant"] and out["recommended"] in names
    for m in out["models"]:
        assert len(m["max_error"]) == len(m["rms_error"]) == len(m["saturated_s"]) == 2
        assert set(m["tool_error_mm"]) == {"max", "rms"} and m["tool_error_mm"]["max"] >= m["tool_error_mm"]["rms"]
    text = run("simulate", *small)
    assert text.exit_code == 0 and "recommended in closed loop" in text.stdout


@pytest.mark.parametrize("args, fragment", [
    (["--control-period", "0"], "--control-period must be > 0 s"),
    (["--control-period", "-0.001"], "--control-period must be > 0 s"),
    (["--control-period", "3"], "--control-period 3 s is longer than the trajectory"),
    (["--bandwidth-hz", "400"], "is not below the Nyquist frequency"),
    (["--compensation", "most"], "--compensation must be one of full, gravity, none"),
    (["--tool-budget-mm", "0"], "--tool-budget-mm must be > 0 mm"),
])
def test_simulate_bad_input_is_one_line(small, args, fragment):
    assert_one_line_error(run("simulate", *small, *args), fragment)

"""Tuning, MODEL.json round trips and the python-control objects of load_model."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import ROOT

import inertia_study
from inertia_study.analysis.coupling.study import study_coupling
from inertia_study.control.export import MissingDriveData, build_export
from inertia_study.control.tuning import TuningError, closed_loop_poles, requested_poles, tune
from inertia_study.dynamics.inertia import inertia_matrices
from inertia_study.io.model_json import (
    ModelFormatError,
    model_from_dict,
    model_to_dict,
    read_model,
    write_model,
)
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.readers.trajectory_csv import read_csv_trajectory

ct = pytest.importorskip("control")
DEMO = ROOT / "trajectories" / "rl15-demo.csv"
W = np.logspace(-1, 3, 40)  # [rad/s]


@pytest.fixture(scope="module")
def rl15_study():
    robot = load_robot("rl15")
    motion = read_csv_trajectory(DEMO, robot.joint_names)
    return study_coupling(robot, motion)


@pytest.fixture(scope="module")
def exported(rl15_study, tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "MODEL.json"
    write_model(path, build_export(rl15_study, bandwidth_hz=8.0, damping=0.8))
    return path


def response(system, w):
    return np.array([system(1j * x) for x in w])


@pytest.mark.parametrize("J, B, w, zeta", [(2e-3, 0.0, 60.0, 0.7), (5e-4, 1e-3, 150.0, 1.0), (1.0, 2.0, 10.0, 0.3)])
def test_pd_gains_place_the_poles(J, B, w, zeta):
    gains = tune(J, B, bandwidth=w, damping=zeta)  # proper: derivative filter, its pole at -10 w
    want = requested_poles(w, zeta, "pd")
    assert len(want) == 3 and want[0] == pytest.approx(-10 * w)
    np.testing.assert_allclose(closed_loop_poles(J, B, gains, "pd"), want, rtol=1e-7)
    G = ct.tf([1.0], [J, B, 0.0])
    C = ct.tf([gains.kp * gains.tf + gains.kd, gains.kp], [gains.tf, 1.0])  # kp + kd s / (tf s + 1)
    np.testing.assert_allclose(np.sort_complex(ct.poles(ct.feedback(C * G, 1))), want, rtol=1e-7)
    # independent route: the closed loop's state matrix on (angle, rate, filter state xf), e = -angle
    kp, kd, tf = gains.kp, gains.kd, gains.tf
    A = np.array([[0.0, 1.0, 0.0],
                  [-(kp + kd / tf) / J, -B / J, -kd / tf / J],  # u = kp e + kd (e - xf) / tf
                  [-1.0 / tf, 0.0, -1.0 / tf]])  # tf xf' = e - xf
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A)), want, rtol=1e-7)
    # the ideal PD (filter_ratio = inf): Ackermann's formula on (angle, rate), u = -K x, gives K = (kp, kd)
    ideal = tune(J, B, bandwidth=w, damping=zeta, filter_ratio=np.inf)
    A = np.array([[0.0, 1.0], [0.0, -B / J]])
    K = ct.acker(A, np.array([[0.0], [1.0 / J]]), requested_poles(w, zeta, "pd", filter_ratio=np.inf))
    np.testing.assert_allclose(np.ravel(K), [ideal.kp, ideal.kd], rtol=1e-9)
    assert ideal.tf == 0.0
    # a filter far above the pair gives back the ideal gains
    far = tune(J, B, bandwidth=w, damping=zeta, filter_ratio=1e6)
    np.testing.assert_allclose([far.kp, far.kd], [ideal.kp, ideal.kd], rtol=1e-5)


def test_pid_gains_place_the_poles():
    J, B, w, zeta, a = 3e-3, 1e-3, 40.0, 0.6, 0.5
    gains = tune(J, B, bandwidth=w, damping=zeta, controller="pid", integral_ratio=a)
    want = requested_poles(w, zeta, "pid", a)
    assert len(want) == 4
    G = ct.tf([1.0], [J, B, 0.0])
    kp, kd, ki, tf = gains.kp, gains.kd, gains.ki, gains.tf
    C = ct.tf([kp * tf + kd, kp + ki * tf, ki], [tf, 1.0, 0.0])
    np.testing.assert_allclose(np.sort_complex(ct.poles(ct.feedback(C * G, 1))), want, rtol=1e-7)
    assert gains.kind == "pid"


@pytest.mark.parametrize("kwargs", [dict(bandwidth=0.0, damping=0.7), dict(bandwidth=10.0, damping=-1.0),
                                    dict(bandwidth=10.0, damping=0.7, controller="lqr"),
                                    dict(bandwidth=10.0, damping=0.7, filter_ratio=0.0)])
def test_bad_tuning_requests(kwargs):
    with pytest.raises(TuningError):
        tune(1.0, 0.0, **kwargs)


def test_loaded_plants_equal_those_built_directly(rl15_study, exported):
    model = inertia_study.load_model(exported)
    robot = rl15_study.robot
    stats = rl15_study.elements.referred(robot.drives, "motor")
    # the motor-frame diagonal is J_m + H_rigid,ii / r^2: check it against the rigid model
    H = inertia_matrices(robot, rl15_study.trajectory.q, method="crba")
    rigid = np.diagonal(H, axis1=1, axis2=2) - robot.drives.reflected_inertia
    J_motor = robot.drives.rotor_inertia + rigid / robot.drives.gear_ratio**2
    np.testing.assert_allclose(np.diag(stats.min), J_motor.min(axis=0), rtol=1e-10)
    for i, axis in enumerate(model.axes):
        J = {"min": stats.min[i, i], "max": stats.max[i, i], "nominal": stats.mean[i, i]}
        for bound in ("min", "nominal", "max"):
            G = ct.tf([1.0], [J[bound], robot.drives.viscous[i], 0.0])
            np.testing.assert_allclose(response(axis.plant[bound], W), response(G, W), rtol=1e-12)
            dt = model.dt
            Gd = ct.sample_system(G, dt, "zoh")
            z = np.exp(1j * W[W < np.pi / dt] * dt)
            np.testing.assert_allclose([axis.sampled[bound](x) for x in z], [Gd(x) for x in z], rtol=1e-9)
            assert axis.plant[bound].input_labels == [f"tau_{axis.name}"]
            assert axis.plant[bound].output_labels == [f"theta_{axis.name}"]
        assert axis.sampled["min"].dt == pytest.approx(0.001, rel=1e-9)  # the control period, not the trajectory's
        gains = tune(J["nominal"], robot.drives.viscous[i], bandwidth=2 * np.pi * 8, damping=0.8)
        np.testing.assert_allclose([axis.gains.kp, axis.gains.kd, axis.gains.tf], [gains.kp, gains.kd, gains.tf],
                                   rtol=1e-12)
        np.testing.assert_allclose(axis.continuous_poles["nominal"], requested_poles(2 * np.pi * 8, 0.8, "pd"), rtol=1e-7)
        np.testing.assert_allclose(axis.continuous_poles["max"], closed_loop_poles(J["max"], 0.0, gains, "pd"), rtol=1e-7)
        # a filtered PD (phase lead) on a double integrator never crosses -180 deg: infinite gain margin
        assert np.isinf(axis.continuous_margins["min"].gain_margin)
        # sampling, hold and one period of delay cost phase, about 1.5 w T at the crossover, and give a finite gain margin
        for bound in ("min", "nominal", "max"):
            sampled, continuous = axis.margins[bound], axis.continuous_margins[bound]
            lag = np.degrees(1.5 * continuous.gain_crossover * model.dt)
            assert sampled.phase_margin == pytest.approx(continuous.phase_margin - lag, abs=0.25 * lag)
            assert 1 < sampled.gain_margin < np.inf
        # the smaller inertia gives the faster loop
        assert axis.bandwidth["min"] >= axis.bandwidth["max"] * (1 - 1e-9)


def test_coupled_state_space_matches_direct_frequency_response(rl15_study, exported):
    model = inertia_study.load_model(exported)
    robot = rl15_study.robot
    point = model.points[0]
    M = inertia_matrices(robot, rl15_study.trajectory.q[[point.index]], frame="motor", method="crba")[0]
    np.testing.assert_allclose(point.inertia, M, rtol=1e-10, atol=1e-15)
    B = np.diag(robot.drives.viscous)
    for w in (0.5, 20.0, 400.0):  # theta = (-w^2 M + j w B)^-1 tau
        direct = np.linalg.inv(-(w**2) * M + 1j * w * B)
        np.testing.assert_allclose(point.system(1j * w), direct, rtol=1e-8)
    system = model.coupled(0)
    assert system.input_labels == [f"tau_{j}" for j in robot.joint_names]
    assert system.output_labels == [f"theta_{j}" for j in robot.joint_names]
    masked = model.coupled(0, masked=True)
    Mm = M * model.export.mask
    np.testing.assert_allclose(masked(1j * 20.0), np.linalg.inv(-400.0 * Mm + 20j * B), rtol=1e-8)
    assert model.coupled(0, sampled=True).dt == pytest.approx(model.dt)
    reasons = " ".join(p.reason for p in model.points)
    assert "max |k_" in reasons and "min h_11" in reasons and "max h_33" in reasons
    assert "h_55" not in reasons and "h_66" not in reasons  # constant inertias have no extreme sample


def test_round_trip_keeps_every_number(rl15_study, exported):
    data = read_model(exported)
    again = model_from_dict(json.loads(json.dumps(model_to_dict(data))))
    for key in data.elements:
        np.testing.assert_array_equal(again.elements[key], data.elements[key])
    np.testing.assert_array_equal(again.mask, data.mask)
    assert again.samples[0].index == data.samples[0].index
    mask = rl15_study.model(rl15_study.recommended).mask
    np.testing.assert_array_equal(data.mask, mask)
    assert np.isnan(data.elements["nominal"][~mask]).all()
    stats = rl15_study.elements.referred(rl15_study.robot.drives, "motor")
    np.testing.assert_allclose(data.elements["max"][mask], stats.max[mask], rtol=1e-15)
    assert data.source["samples"] == 2401 and data.thresholds["error_budget"] == 0.05


def test_retuning_at_load(exported):
    model = inertia_study.load_model(exported, bandwidth_hz=30.0 / (2 * np.pi), damping=1.0, controller="pid")
    assert model.kind == "pid" and model.bandwidth == pytest.approx(30.0)
    for axis in model.axes:
        # a triple pole: rounding moves the roots by about (machine eps)^(1/3) relative
        np.testing.assert_allclose(axis.continuous_poles["nominal"], requested_poles(30.0, 1.0, "pid"), rtol=1e-4, atol=1e-6)
    with pytest.warns(DeprecationWarning, match="bandwidth_hz"):  # the old keyword [rad/s] still works
        old = inertia_study.load_model(exported, bandwidth=30.0, damping=1.0, controller="pid")
    np.testing.assert_allclose([a.gains.kp for a in old.axes], [a.gains.kp for a in model.axes], rtol=1e-12)


def test_motor_frame_needs_drive_data(tmp_path):
    from conftest import two_link_yaml
    from test_coupling import sine_trajectory

    path = tmp_path / "bare.yaml"
    path.write_text(two_link_yaml())
    robot = load_robot(str(path))
    study = study_coupling(robot, sine_trajectory(robot, samples=100))
    with pytest.raises(MissingDriveData, match="shoulder, elbow"):
        build_export(study, frame="motor")
    data = build_export(study, frame="link")  # joint torque to joint angle needs none
    write_model(tmp_path / "m.json", data)
    model = inertia_study.load_model(tmp_path / "m.json")
    H = inertia_matrices(robot, study.trajectory.q, method="crba")
    np.testing.assert_allclose(model.axes[0].inertia["max"], H[:, 0, 0].max(), rtol=1e-12)
    assert study.reference.basis == ("inertial", "inertial")


def edit(path, tmp_path, change):
    data = json.loads(path.read_text())
    change(data)
    out = tmp_path / "edited.json"
    out.write_text(json.dumps(data))
    return out


def _set(keys, value):
    def change(data):
        target = data
        for key in keys[:-1]:
            target = target[key]
        target[keys[-1]] = value(target[keys[-1]]) if callable(value) else value

    return change


@pytest.mark.parametrize("change, message", [
    (_set(["version"], 1), "version 1 is not supported"),
    (_set(["format"], "something"), "not an inertia-study model"),
    (_set(["mask", 0, 5], lambda v: not v), "mask must be symmetric"),
    (_set(["elements", "nominal", 0, 0], 99.0), "not within [min"),
    (_set(["controller", "gains", 1, "kp"], lambda v: 2 * v), "controller gains of axis 'A2'"),
    (_set(["elements", "min", 0, 0], 1e-9), "below the rotor inertia"),
    (_set(["samples", 0, "inertia", 0, 1], lambda v: v + 1e-3), "not symmetric"),
    (_set(["drives", "gear_ratio"], [1.0, 2.0]), "gear_ratio must have 6 entries"),
    (_set(["dt"], -1.0), "dt must be > 0"),
    (lambda data: data.pop("mask"), "missing field 'mask'"),
    (_set(["elements", "max"], "big"), "elements.max must be a list of lists"),
])
def test_edited_or_foreign_models_are_refused(exported, tmp_path, change, message):
    path = edit(exported, tmp_path, change)
    with pytest.raises(ModelFormatError) as err:
        read_model(path)
    assert message in str(err.value) and str(path) in str(err.value)


def test_dropped_element_given_a_number_is_refused(exported, tmp_path):
    data = read_model(exported)
    i, j = np.argwhere(~data.mask)[0]
    path = edit(exported, tmp_path, _set(["elements", "mean", int(i), int(j)], 0.5))
    with pytest.raises(ModelFormatError, match="exactly where the mask keeps"):
        read_model(path)


def test_not_json(tmp_path):
    path = tmp_path / "MODEL.json"
    path.write_text("{not json")
    with pytest.raises(ModelFormatError, match="invalid JSON"):
        read_model(path)


def test_sections_read_back_as_dataclasses(exported):
    data = read_model(exported)
    again = model_from_dict(json.loads(json.dumps(model_to_dict(data))))
    assert again.thresholds == data.thresholds and again.source == data.source
    assert again.models.exported == data.models.exported == data.models.recommended
    assert data.source.samples == 2401 and data.thresholds.variation.somewhat == 1.1
    full = again.models.errors["full"]
    np.testing.assert_array_equal(full.max_percent, data.models.errors["full"].max_percent)
    assert full.kept_pairs == 15 and full.pd_failures == 0
    assert json.loads(exported.read_text())["models"] == model_to_dict(data)["models"]


def test_gear_ratio_reaches_the_control_model(rl15_study, exported, tmp_path):
    model = inertia_study.load_model(exported)
    np.testing.assert_array_equal([a.gear_ratio for a in model.axes], rl15_study.robot.drives.gear_ratio)
    doubled = edit(exported, tmp_path, _set(["drives", "gear_ratio"], lambda r: [2 * x for x in r]))
    assert inertia_study.load_model(doubled).axis("A1").gear_ratio == 2 * model.axis("A1").gear_ratio


def test_dt_is_the_control_period_and_names_its_parameter(rl15_study, exported, tmp_path):
    assert read_model(exported).dt == 0.001 and read_model(exported).dt_source == "default control period"
    path = tmp_path / "dt.json"
    write_model(path, build_export(rl15_study, control_period=0.002))
    assert json.loads(path.read_text())["dt_source"] == "control_period"
    with pytest.warns(DeprecationWarning, match="control_period"):  # the old keyword still works
        assert build_export(rl15_study, dt=0.002).dt == 0.002


def test_export_errors_name_parameters_not_flags(rl15_study):
    from inertia_study.cli import FLAGS
    from inertia_study.control.export import ExportError

    for kwargs, parameter in ((dict(control_period=0.0), "control_period"), (dict(at=[99.0]), "at"),
                              (dict(mask="tiny"), "mask")):
        with pytest.raises(ExportError) as err:
            build_export(rl15_study, **kwargs)
        assert err.value.parameters == (parameter,) and "--" not in str(err.value)
        assert str(err.value).startswith(parameter) and err.value.spelled(FLAGS).startswith(FLAGS[parameter])


def test_named_mimo_systems_against_an_independent_state_space(exported):
    """plant, controller and closed_loop (ct.interconnect) at an operating point, continuous and sampled."""
    from scipy.linalg import expm

    from inertia_study.control.discrete import tustin

    model = inertia_study.load_model(exported)
    names = model.joint_names
    n, dt = len(names), model.dt
    M = model.points[1].inertia
    B = np.diag(model.export.viscous)
    Minv = np.linalg.inv(M)
    g = [a.gains for a in model.axes]
    Kp, Kd, Tf = (np.diag([getattr(x, k) for x in g]) for k in ("kp", "kd", "tf"))
    Id, Z = np.eye(n), np.zeros((n, n))
    P, C, T = model.plant(1), model.controller(), model.closed_loop(1)
    assert P.input_labels == [f"tau_{j}" for j in names] and P.output_labels == [f"theta_{j}" for j in names]
    assert C.input_labels == [f"e_{j}" for j in names] and C.output_labels == [f"tau_{j}" for j in names]
    assert T.input_labels == [f"theta_ref_{j}" for j in names] and T.output_labels == [f"theta_{j}" for j in names]
    for system in (P, C, T, model.closed_loop(1, discrete=True)):
        assert ct.ss(system).nstates == system.nstates  # each converts to a plain StateSpace
    np.testing.assert_allclose(np.sort(ct.poles(C).real), np.sort(-1.0 / np.diag(Tf)), rtol=1e-12)
    # continuous: states (theta, omega, xf), u = Kp e + Kd (e - xf) / Tf, Tf xf' = e - xf, e = -theta
    Tfi = np.linalg.inv(Tf)
    A = np.block([[Z, Id, Z], [-Minv @ (Kp + Kd @ Tfi), -Minv @ B, -Minv @ Kd @ Tfi], [-Tfi, Z, -Tfi]])
    np.testing.assert_allclose(np.sort_complex(ct.poles(T)), np.sort_complex(np.linalg.eigvals(A)), rtol=1e-8)
    np.testing.assert_allclose(ct.dcgain(T), Id, atol=1e-9)  # type-1 loops: no steady-state error
    # what the issue saw fail: the plain python-control feedback of P C (proper now) gives the same loop
    np.testing.assert_allclose(np.sort_complex(ct.poles(ct.feedback(P * C, Id))), np.sort_complex(ct.poles(T)), rtol=1e-8)
    a1 = model.axis("A1")
    loop = ct.feedback(a1.plant["min"] * a1.controller, 1)
    np.testing.assert_allclose(np.sort_complex(ct.poles(loop)), a1.continuous_poles["min"], rtol=1e-8)
    assert a1.closed_loop["min"].input_labels == ["theta_ref_A1"] and a1.sampled_loop["max"].output_labels == ["theta_A1"]
    # sampled: plant by zero-order hold (matrix exponential), controller by Tustin, one period of delay
    Ap = np.block([[Z, Id], [Z, -Minv @ B]])
    Bp = np.vstack([Z, Minv])
    E = expm(np.block([[Ap, Bp], [np.zeros((n, 3 * n))]]) * dt)
    Adp, Bdp, Cp = E[:2 * n, :2 * n], E[:2 * n, 2 * n:], np.hstack([Id, Z])
    Ac, Bc, Cc, Dc = tustin(-Tfi, Tfi, -Kd @ Tfi, Kp + Kd @ Tfi, dt)
    Ad = np.block([[Adp, np.zeros((2 * n, n)), Bdp], [-Bc @ Cp, Ac, Z], [-Dc @ Cp, Cc, Z]])
    Td = model.closed_loop(1, discrete=True)
    assert Td.dt == dt
    np.testing.assert_allclose(np.sort_complex(ct.poles(Td)), np.sort_complex(np.linalg.eigvals(Ad)), rtol=1e-7, atol=1e-9)
    assert np.abs(ct.poles(Td)).max() < 1  # stable with the delay


def test_axes_and_points_by_name_or_index_and_short_reprs(exported):
    from inertia_study.control.model import IndexOutOfRange
    from inertia_study.errors import JointNotFound

    model = inertia_study.load_model(exported)
    assert model.axis("A1") is model.axis(0) is model.axes[0]
    assert model.point(1) is model.points[1]
    with pytest.raises(KeyError, match=r"joint 'A7' is not in the model \(joints: A1, A2, A3, A4, A5, A6\)"):
        model.axis("A7")
    with pytest.raises(JointNotFound):
        model.axis("a1")
    with pytest.raises(IndexError, match="axis index 6 is outside 0 .. 5"):
        model.axis(6)
    with pytest.raises(IndexOutOfRange, match="operating point 9 is not an index 0 .. 4"):
        model.plant(9)
    for thing in (model, model.axes[0], model.points[0]):
        assert len(repr(thing)) < 250 and "\n" not in repr(thing)
    assert repr(model).startswith("ControlModel(rl15: 6 axes A1 .. A6, motor frame, pd at 8 Hz")

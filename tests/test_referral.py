"""The referral module (model/drives.py): every link <-> motor conversion against its physics.

Independent routes: power is the same on both sides of a lossless gearbox
(``tau . qd = tau_m . w_m``), kinetic energy likewise (``qd^T H qd = w_m^T H_motor w_m``), and
each frame is H scaled by R (``H_paper = R^-1 H``, ``H_motor = R^-1 H R^-1``) as matrix products.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from inertia_study.errors import InertiaStudyError
from inertia_study.model.drives import FRAMES, Drives, Frame, UnknownFrame

PACKAGE = Path(__file__).resolve().parent.parent / "inertia_study"


@pytest.fixture
def drives(rng):
    # signed ratios as on a Puma 560 (Armstrong, Khatib, Burdick 1986, via Corke): joints 1 and 3 negative
    r = np.array([-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686])
    base = Drives.none(6)
    return dataclasses.replace(base, gear_ratio=r, rotor_inertia=rng.uniform(1e-5, 3e-4, 6),
                               viscous=rng.uniform(1e-4, 3e-3, 6), known=np.ones(6, bool))


@pytest.fixture
def H(rng):
    A = rng.normal(size=(5, 6, 6))
    return A @ A.transpose(0, 2, 1) + 6 * np.eye(6)


def test_frames_are_matrix_products(drives, H):
    R_inv = np.diag(1.0 / drives.gear_ratio)
    np.testing.assert_allclose(drives.refer(H, "paper"), R_inv @ H, rtol=1e-14)
    np.testing.assert_allclose(drives.refer(H, Frame.MOTOR), R_inv @ H @ R_inv, rtol=1e-14)
    assert drives.refer(H, "link") is H


def test_power_and_energy_are_the_same_on_both_sides(drives, H, rng):
    qd, tau = rng.normal(size=(5, 6)), rng.normal(size=(5, 6))
    w_m, tau_m = drives.motor_speed(qd), drives.motor_torque(tau)
    np.testing.assert_allclose((tau_m * w_m).sum(axis=1), (tau * qd).sum(axis=1), rtol=1e-13)
    motor = drives.refer(H, "motor")
    np.testing.assert_allclose(np.einsum("ti,tij,tj->t", w_m, motor, w_m),
                               np.einsum("ti,tij,tj->t", qd, H, qd), rtol=1e-12)
    np.testing.assert_allclose(drives.joint_speed(w_m), qd, rtol=1e-15)
    np.testing.assert_allclose(drives.link_torque(tau_m), tau, rtol=1e-15)


def test_viscous_friction_refers_like_the_diagonal_of_H(drives):
    link = drives.viscous_in("link")
    np.testing.assert_allclose(link, drives.viscous * drives.gear_ratio**2, rtol=1e-15)
    for frame in FRAMES:
        np.testing.assert_allclose(drives.viscous_in(frame), np.diag(drives.scale(frame)) * link, rtol=1e-14)
    assert np.array_equal(drives.viscous_in("motor"), drives.viscous)  # exact, not via r^2 / r^2


def test_coefficients_refer_back_to_the_link_side(drives, H):
    """``to_link`` undoes each frame's diagonal: inertia, viscous friction and controller gains alike."""
    for frame in FRAMES:
        np.testing.assert_allclose(drives.to_link(np.diagonal(drives.refer(H, frame), axis1=1, axis2=2), frame),
                                   np.diagonal(H, axis1=1, axis2=2), rtol=1e-14)
        np.testing.assert_allclose(drives.to_link(drives.viscous_in(frame), frame), drives.viscous_in("link"), rtol=1e-14)
    # a motor-side stiffness k acting on the motor angle r q gives the joint torque r k r q (power balance)
    k, q = 3.0, 0.01
    motor_torque = k * drives.motor_speed(np.full(6, q))  # motor angle, scaled like a speed
    np.testing.assert_allclose(drives.link_torque(motor_torque), drives.to_link(np.full(6, k), "motor") * q, rtol=1e-14)


def test_reflected_inertia_is_the_link_side_rotor(drives):
    motor_diag = np.diag(drives.refer(np.diag(drives.reflected_inertia), "motor"))
    np.testing.assert_allclose(motor_diag, drives.rotor_inertia, rtol=1e-14)


def test_frame_words_and_errors():
    assert [f.value for f in Frame] == list(FRAMES) == ["link", "paper", "motor"]
    assert Frame.parse("motor") is Frame.MOTOR and f"{Frame.PAPER}" == "paper"
    assert Frame.LINK.symmetric and Frame.MOTOR.symmetric and not Frame.PAPER.symmetric
    with pytest.raises(UnknownFrame, match="unknown frame 'joint' .choose from link, paper, motor.") as err:
        Drives.none(2).scale("joint")
    assert isinstance(err.value, InertiaStudyError) and isinstance(err.value, ValueError)
    assert err.value.parameter == "frame"


def test_gear_ratios_are_applied_in_the_referral_module_only():
    """grep: ``gear_ratio`` in arithmetic outside model/drives.py (readers, writers of the field excepted)."""
    arithmetic = re.compile(r"gear_ratio\s*(\*\*|[*/])|[*/]\s*(\w+\.)*gear_ratio\b")
    found = [f"{path.relative_to(PACKAGE)}:{number}"
             for path in PACKAGE.rglob("*.py") if path.name != "drives.py"
             for number, line in enumerate(path.read_text().splitlines(), 1) if arithmetic.search(line)]
    assert found == []


def test_gearbox_efficiency_loses_power_in_the_direction_it_flows(drives, rng):
    """Motoring: the motor supplies the load's power over eta; braking: it receives eta times it."""
    eta = rng.uniform(0.5, 1.0, 6)
    lossy = dataclasses.replace(drives, efficiency=eta)
    tau, qd = rng.normal(size=(200, 6)), rng.normal(size=(200, 6))
    tau_m, w_m = lossy.gearbox_input_torque(tau, qd), lossy.motor_speed(qd)
    load_power, motor_power = tau * qd, tau_m * w_m
    motoring = load_power >= 0
    np.testing.assert_allclose(motor_power[motoring], (load_power / np.broadcast_to(eta, tau.shape))[motoring], rtol=1e-13)
    np.testing.assert_allclose(motor_power[~motoring], (load_power * eta)[~motoring], rtol=1e-13)
    assert motoring.any() and (~motoring).any()
    np.testing.assert_allclose(drives.gearbox_input_torque(tau, qd), drives.motor_torque(tau), rtol=1e-15)  # eta = 1
    np.testing.assert_allclose(lossy.motor_side_torque(tau, 2 * tau, qd),
                               lossy.gearbox_input_torque(tau, qd) + lossy.motor_torque(2 * tau), rtol=1e-15)


def test_friction_is_referred_like_a_motor_torque(drives, rng):
    coulomb = dataclasses.replace(drives, coulomb=rng.uniform(0.01, 0.5, 6))
    qd = rng.normal(scale=0.01, size=(50, 6))
    r = coulomb.gear_ratio
    motor_side = coulomb.viscous * (r * qd) + coulomb.coulomb * np.tanh(r * qd / (np.abs(r) * 0.02))  # sign of w_m
    np.testing.assert_allclose(coulomb.friction_torque(qd, coulomb_speed=0.02), r * motor_side, rtol=1e-13)
    np.testing.assert_allclose(Drives.none(6).friction_torque(qd, coulomb_speed=0.02), 0.0)


def test_efficiency_outside_zero_one_is_refused(drives):
    from inertia_study.model.drives import EfficiencyError

    for bad in (0.0, 1.2, np.nan, -0.5):
        with pytest.raises(EfficiencyError, match=r"gearbox efficiency must lie in \(0, 1\]"):
            dataclasses.replace(drives, efficiency=np.full(6, bad))
    assert Drives.none(3).efficiency.tolist() == [1.0, 1.0, 1.0]
    assert dataclasses.replace(drives, efficiency=None).efficiency.tolist() == [1.0] * 6


def test_conversions_into_a_given_array_are_the_same_numbers(drives, rng):
    qd, tau = rng.normal(size=(5, 6)), rng.normal(size=(5, 6))
    speed, torque = np.empty((5, 6)), np.empty((5, 6))
    assert drives.motor_speed(qd, out=speed) is speed
    assert drives.motor_torque(tau, out=torque) is torque
    np.testing.assert_array_equal(speed, qd * drives.gear_ratio)
    np.testing.assert_array_equal(torque, tau / drives.gear_ratio)

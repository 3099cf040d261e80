"""Coupling metrics, flags and simplified models against direct and analytic computations."""

from __future__ import annotations

import re

import numpy as np
import pytest
from conftest import ROOT, two_link_yaml

from inertia_study.analysis.coupling.metrics import (
    CouplingAccumulator,
    CouplingThresholds,
    ThresholdError,
    VariationThresholds,
    reference_torque,
)
from inertia_study.analysis.coupling.series import EnvelopeRecorder
from inertia_study.analysis.coupling.simplify import (
    ModelErrorAccumulator,
    PartitionError,
    SimplifiedModel,
    check_budget,
    choose_blocks,
    coupling_blocks,
    dropped_bound,
    parse_partition,
    recommend,
)
from inertia_study.analysis.coupling.study import CouplingOptions, study_coupling
from inertia_study.analysis.elements import normalised_coupling
from inertia_study.dynamics.inertia import inertia_matrices
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.readers.trajectory_csv import read_csv_trajectory
from inertia_study.trajectory.trajectory import make_trajectory

DEMO = ROOT / "trajectories" / "rl15-demo.csv"

# planar two-link arm (conftest.two_link_yaml geometry) with a drive on both axes
L1, L2, M1, M2, LC1, LC2, I1, I2 = 0.7, 0.5, 3.0, 2.0, 0.35, 0.2, 0.12, 0.05
R1, R2, JM1, JM2, TAU1, TAU2 = 50.0, -30.0, 2e-4, 1e-4, 0.8, 0.4
TWO_LINK = two_link_yaml(
    l1=L1, l2=L2, m1=M1, m2=M2, lc1=LC1, lc2=LC2, i1=I1, i2=I2,
    drives=(
        f"{{gear_ratio: {R1}, rotor_inertia: {JM1}, rated_torque: {TAU1}, viscous: 1.0e-3}}",
        f"{{gear_ratio: {R2}, rotor_inertia: {JM2}, rated_torque: {TAU2}}}",
    ),
)

GANTRY_URDF = """<?xml version="1.0"?>
<robot name="gantry">
  <link name="base"/>
  <link name="cx"><inertial><origin xyz="0.1 0.2 0"/><mass value="30"/>
    <inertia ixx="1" iyy="2" izz="1.5" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="cy"><inertial><origin xyz="0 0.1 0.3"/><mass value="12"/>
    <inertia ixx="0.5" iyy="0.4" izz="0.3" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="cz"><inertial><origin xyz="0.05 0 0.1"/><mass value="4"/>
    <inertia ixx="0.1" iyy="0.1" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="x" type="prismatic"><parent link="base"/><child link="cx"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="100" velocity="1"/></joint>
  <joint name="y" type="prismatic"><parent link="cx"/><child link="cy"/><origin xyz="0 0 0.5"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="100" velocity="1"/></joint>
  <joint name="z" type="prismatic"><parent link="cy"/><child link="cz"/><origin xyz="0.2 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="100" velocity="1"/></joint>
</robot>
"""
GANTRY_DRIVES = """source: test gantry, ball screws (gear ratio = 2 pi / lead, rad per metre)
drives:
  x: {gear_ratio: 314.16, rotor_inertia: 1.0e-4, rated_torque: 2.0, viscous: 1.0e-3}
  y: {gear_ratio: 628.32, rotor_inertia: 5.0e-5, rated_torque: 1.0, viscous: 5.0e-4}
  z: {gear_ratio: 1256.6, rotor_inertia: 2.0e-5, rated_torque: 0.5}
"""


def sine_trajectory(robot, *, samples=600, period=0.005, seed=1, amplitude=0.8):
    """Sums of sines per joint with exact derivatives; stays inside +-amplitude."""
    rng = np.random.default_rng(seed)
    t = np.arange(samples) * period
    w = rng.uniform(1.0, 6.0, robot.n)
    phase = rng.uniform(0, 2 * np.pi, robot.n)
    a = amplitude * rng.uniform(0.3, 1.0, robot.n)
    arg = w * t[:, None] + phase
    return make_trajectory(t, a * np.sin(arg), robot.joint_names, qd=a * w * np.cos(arg), qdd=-a * w**2 * np.sin(arg),
                           source="sines")


@pytest.fixture(scope="module")
def two_link(tmp_path_factory):
    path = tmp_path_factory.mktemp("two") / "two-link.yaml"
    path.write_text(TWO_LINK)
    return load_robot(str(path))


@pytest.fixture(scope="module")
def gantry(tmp_path_factory):
    folder = tmp_path_factory.mktemp("gantry")
    (folder / "gantry.urdf").write_text(GANTRY_URDF)
    (folder / "gantry-drives.yaml").write_text(GANTRY_DRIVES)
    return load_robot(str(folder / "gantry.urdf"), drives=folder / "gantry-drives.yaml")


@pytest.fixture(scope="module")
def rl15_demo():
    robot = load_robot("rl15")
    return robot, read_csv_trajectory(DEMO, robot.joint_names)


def two_link_h(q2):
    """Closed form (Spong, Robot Modeling and Control, Sec. 7.4) plus the reflected rotors."""
    c2 = np.cos(q2)
    h11 = M1 * LC1**2 + I1 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2) + I2 + JM1 * R1**2
    h12 = M2 * (LC2**2 + L1 * LC2 * c2) + I2
    h22 = np.full_like(c2, M2 * LC2**2 + I2 + JM2 * R2**2)
    return h11, h12, h22


def rms(x, axis=0):
    return np.sqrt(np.mean(np.square(x), axis=axis))


def test_two_link_metrics_match_closed_form(two_link):
    motion = sine_trajectory(two_link, samples=800, seed=3, amplitude=2.5)
    study = study_coupling(two_link, motion, options=CouplingOptions(thresholds=CouplingThresholds(0.5, 0.9)))
    h11, h12, h22 = two_link_h(motion.q[:, 1])
    a1, a2 = motion.qdd[:, 0], motion.qdd[:, 1]
    k = h12 / np.sqrt(h11 * h22)
    c = study.coupling
    np.testing.assert_allclose(c.k.max_abs[0, 1], np.abs(k).max(), rtol=1e-12)
    np.testing.assert_allclose([c.k.min[0, 1], c.k.max[0, 1]], [k.min(), k.max()], rtol=1e-12)
    np.testing.assert_allclose(c.torque_max, [[np.abs(h11 * a1).max(), np.abs(h12 * a2).max()],
                                              [np.abs(h12 * a1).max(), np.abs(h22 * a2).max()]], rtol=1e-12)
    np.testing.assert_allclose(c.torque_rms[0, 1], rms(h12 * a2), rtol=1e-10)
    np.testing.assert_allclose(c.own_ratio()["rms"][0, 1], rms(h12 * a2) / rms(h11 * a1), rtol=1e-10)
    np.testing.assert_allclose(c.own_ratio()["max"][1, 0], np.abs(h12 * a1).max() / np.abs(h22 * a2).max(), rtol=1e-12)
    ref = np.array([abs(R1) * TAU1, abs(R2) * TAU2])  # link side: |r| times the motor's rated torque
    np.testing.assert_allclose(study.reference.values, ref, rtol=1e-15)
    assert study.reference.basis == ("rated", "rated")
    share = np.array([np.abs(h12 * a2).max() / ref[0], np.abs(h12 * a1).max() / ref[1]])
    np.testing.assert_allclose(study.flags.share[0, 1], share.max(), rtol=1e-12)
    assert study.flags.droppable[0, 1] == (share.max() <= 0.5 and np.abs(k).max() <= 0.9)
    np.testing.assert_allclose(c.inertial_max, [np.abs(h11 * a1 + h12 * a2).max(), np.abs(h12 * a1 + h22 * a2).max()],
                               rtol=1e-12)
    # model errors: the diagonal model misses exactly the coupling torques
    diag = study.errors["diagonal"]
    np.testing.assert_allclose(diag.max, [np.abs(h12 * a2).max(), np.abs(h12 * a1).max()], rtol=1e-12)
    np.testing.assert_allclose(diag.rms, [rms(h12 * a2), rms(h12 * a1)], rtol=1e-10)
    J = np.array([h11.mean(), h22.mean()])
    const = np.column_stack([J[0] * a1 - h11 * a1 - h12 * a2, J[1] * a2 - h12 * a1 - h22 * a2])
    np.testing.assert_allclose(study.errors["constant"].max, np.abs(const).max(axis=0), rtol=1e-10)
    np.testing.assert_allclose(study.errors["constant"].rms, rms(const), rtol=1e-10)
    np.testing.assert_allclose(study.ratio, [h11.max() / h11.min(), 1.0], rtol=1e-12)


def test_normalised_coupling_is_frame_invariant_up_to_sign(rng):
    robot = load_robot("puma560")  # gear ratios of joints 1 and 3 are negative
    q = rng.uniform(robot.lower, robot.upper, (50, robot.n))
    H = inertia_matrices(robot, q, method="crba")
    r = robot.drives.gear_ratio
    k_link = normalised_coupling(H)
    np.testing.assert_allclose(k_link, H / np.sqrt(np.einsum("tii,tjj->tij", H, H)), rtol=1e-13)
    for frame, sign in (("motor", np.sign(np.outer(r, r))), ("paper", np.sign(r)[:, None] * np.ones(robot.n))):
        k = normalised_coupling(robot.drives.refer(H, frame))
        np.testing.assert_allclose(np.abs(k), np.abs(k_link), rtol=1e-12, atol=1e-15)
        off = ~np.eye(robot.n, dtype=bool)
        np.testing.assert_allclose(k[:, off], (sign * k_link)[:, off], rtol=1e-12, atol=1e-15)
    assert (np.abs(k_link[:, ~np.eye(robot.n, dtype=bool)]) < 1).all()  # H positive definite


def test_k_statistics_in_each_frame_match_direct(rng):
    robot = load_robot("puma560")
    motion = sine_trajectory(robot, samples=300, seed=5, amplitude=0.7)
    study = study_coupling(robot, motion)
    H = inertia_matrices(robot, motion.q, method="crba")
    for frame in ("link", "paper", "motor"):
        k = normalised_coupling(robot.drives.refer(H, frame))
        got = study.coupling.k_in_frame(robot.drives, frame)
        off = ~np.eye(robot.n, dtype=bool)
        np.testing.assert_allclose(got["max_abs"][off], np.abs(k).max(axis=0)[off], rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(got["min"][off], k.min(axis=0)[off], rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(got["max"][off], k.max(axis=0)[off], rtol=1e-9, atol=1e-15)


def test_gantry_is_exactly_decoupled(gantry):
    motion = sine_trajectory(gantry, samples=400, seed=2, amplitude=0.9)
    study = study_coupling(gantry, motion)
    off = ~np.eye(3, dtype=bool)
    assert (study.coupling.k.max_abs[off] == 0).all()
    assert (study.coupling.torque_max[off] == 0).all()
    assert study.flags.droppable[off].all()
    for name in ("masked", "block", "diagonal"):
        assert (study.errors[name].max == 0).all() and study.errors[name].pd_failures == 0, name
    np.testing.assert_allclose(study.errors["constant"].max, 0, atol=1e-12)  # H is constant: prismatic axes
    assert study.model("block").blocks == ((0,), (1,), (2,))
    assert study.recommended == "constant"
    assert study.variation == ("negligibly",) * 3
    masses = np.array([46.0, 16.0, 4.0])  # each axis carries its carriage and those after it
    np.testing.assert_allclose(study.nominal_diagonal(), masses + gantry.drives.reflected_inertia, rtol=1e-12)


def test_model_errors_equal_direct_computation(rl15_demo):
    robot, motion = rl15_demo
    options = CouplingOptions(blocks=((0, 1, 2), (3, 4, 5)), nominal="max")
    study = study_coupling(robot, motion, options=options)
    H = inertia_matrices(robot, motion.q, method="crba")  # the other backend: an independent route
    tau = np.einsum("tij,tj->ti", H, motion.qdd)
    arm = np.zeros((6, 6), dtype=bool)
    arm[:3, :3] = arm[3:, 3:] = True
    masks = {"full": np.ones((6, 6), bool), "masked": study.flags.mask, "block": arm, "diagonal": np.eye(6, dtype=bool)}
    for name, mask in masks.items():
        e = np.einsum("tij,tj->ti", H * mask, motion.qdd) - tau
        got = study.errors[name]
        np.testing.assert_allclose(got.max, np.abs(e).max(axis=0), rtol=1e-9, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(got.rms, rms(e), rtol=1e-9, atol=1e-9, err_msg=name)
        assert got.pd_failures == int((np.linalg.eigvalsh(H * mask)[:, 0] <= 0).sum())
    J = np.diagonal(H, axis1=1, axis2=2).max(axis=0)
    e = J * motion.qdd - tau
    np.testing.assert_allclose(study.errors["constant"].max, np.abs(e).max(axis=0), rtol=1e-9)
    ref = study.reference.values
    for model in study.models:  # the recommendation is the simplest model within the budget
        passes = study.errors[model.name].max.max() >= 0 and (study.errors[model.name].max / ref <= 0.05).all()
        if passes:
            assert model.simplicity >= study.model(study.recommended).simplicity


def test_streaming_does_not_depend_on_chunk_size(rl15_demo):
    robot, motion = rl15_demo
    whole = study_coupling(robot, motion)
    pieces = study_coupling(robot, motion, chunk_size=97)
    np.testing.assert_allclose(pieces.coupling.k.max_abs, whole.coupling.k.max_abs, rtol=1e-14)
    np.testing.assert_array_equal(pieces.coupling.torque.argmax_abs, whole.coupling.torque.argmax_abs)
    np.testing.assert_allclose(pieces.coupling.torque_rms, whole.coupling.torque_rms, rtol=1e-10)
    np.testing.assert_array_equal(pieces.coupling.diagonal_argmin, whole.coupling.diagonal_argmin)
    for name in whole.errors:
        np.testing.assert_allclose(pieces.errors[name].max, whole.errors[name].max, rtol=1e-14)
        np.testing.assert_allclose(pieces.errors[name].rms, whole.errors[name].rms, rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(pieces.envelope.high, whole.envelope.high, rtol=1e-14)


def test_dropped_terms_stay_within_their_triangle_bound(rl15_demo):
    robot, motion = rl15_demo
    study = study_coupling(robot, motion)
    share = study.coupling.share(study.reference.values)["max"]
    for name in ("masked", "block", "diagonal"):
        model = study.model(name)
        bound = dropped_bound(model.mask, share) * study.reference.values
        assert (study.errors[name].max <= bound * (1 + 1e-12)).all(), name
    # default torque threshold x (n - 1) pairs = default budget: the masked model always fits
    assert (study.errors["masked"].max / study.reference.values <= 0.01 * 5 + 1e-12).all()


def test_positive_definiteness_failures_are_counted():
    # H = [[1, c, c], [c, 1, c], [c, c, 1]] is PD for c < 1; dropping (1, 3) leaves the
    # tridiagonal [[1, c, 0], [c, 1, c], [0, c, 1]] with smallest eigenvalue 1 - sqrt(2) c.
    c = np.linspace(0.0, 0.95, 200)
    H = np.ones((200, 3, 3)) * c[:, None, None]
    H[:, np.arange(3), np.arange(3)] = 1.0
    mask = np.ones((3, 3), dtype=bool)
    mask[0, 2] = mask[2, 0] = False
    models = [SimplifiedModel("full", "full", np.ones((3, 3), bool)), SimplifiedModel("drop13", "drop13", mask)]
    qdd = np.ones((200, 3))
    acc = ModelErrorAccumulator(models, qdd)
    acc.add(slice(0, 120), H[:120].copy())
    acc.add(slice(120, 200), H[120:].copy())
    result = acc.result()
    assert result["full"].pd_failures == 0
    assert result["drop13"].pd_failures == int((c > 1 / np.sqrt(2)).sum())
    assert result["drop13"].first_failure == int(np.argmax(c > 1 / np.sqrt(2)))
    np.testing.assert_allclose(result["drop13"].max, [c.max(), 0.0, c.max()], rtol=1e-14)  # e = -c qdd on rows 1, 3


def test_recommend_takes_the_simplest_passing_model(rl15_demo):
    robot, motion = rl15_demo
    study = study_coupling(robot, motion)
    ref = study.reference.values
    assert recommend(study.models, study.errors, ref, 1.0) == "constant"  # a 100 % budget: anything passes
    assert recommend(study.models, study.errors, ref, 1e-12) == "full"
    assert study.recommended == recommend(study.models, study.errors, ref, 0.05)


def test_variation_wording():
    words = VariationThresholds().classify(np.array([1.0, 1.0999, 1.1, 1.4999, 1.5, 3.0]))
    assert words == ("negligibly", "negligibly", "somewhat", "somewhat", "significantly", "significantly")
    with pytest.raises(ThresholdError):
        VariationThresholds(somewhat=1.0)
    with pytest.raises(ThresholdError):
        VariationThresholds(somewhat=1.5, significantly=1.2)


@pytest.mark.parametrize("value", [0.0, -0.1, 1.5, float("nan"), float("inf")])
def test_thresholds_outside_zero_one_are_refused(value):
    with pytest.raises(ThresholdError, match=r"in \(0, 1\]"):
        CouplingThresholds(torque_share=value)
    with pytest.raises(ThresholdError, match=r"in \(0, 1\]"):
        CouplingThresholds(coupling=value)
    assert CouplingThresholds(torque_share=1.0, coupling=1.0).coupling == 1.0


@pytest.mark.parametrize("value", [0.0, -0.05, float("nan")])
def test_error_budget_must_be_positive(value):
    with pytest.raises(ThresholdError, match="error budget"):
        check_budget(value)
    with pytest.raises(ThresholdError):
        CouplingOptions(budget=value)


def test_partitions():
    assert parse_partition("1-3/4-6", 6) == ((0, 1, 2), (3, 4, 5))
    assert parse_partition("2,1/3", 3) == ((0, 1), (2,))
    for text, message in (("1-3/4-5", "does not cover axes [6]"), ("1-3/3-6", "more than one block"),
                          ("1-7", "axes [7]"), ("1-3/x", "cannot read"), ("3-1/4-6", "backwards")):
        with pytest.raises(PartitionError, match=re.escape(message)):
            parse_partition(text, 6)
    strong = np.zeros((4, 4), dtype=bool)
    strong[0, 2] = strong[2, 0] = True
    assert coupling_blocks(strong) == ((0, 2), (1,), (3,))
    share = np.zeros((4, 4))
    assert choose_blocks(strong, share, 0.05) == ((0, 2), (1,), (3,))  # strong pairs stay together
    share[1, 3] = 0.2  # axis 2 feels axis 4: merge them; axis 1-2 weak coupling stays dropped
    share[0, 1] = 0.03
    assert choose_blocks(strong, share, 0.05) == ((0, 2), (1, 3))
    share[0, 1] = 0.06  # now over budget too: merge blocks {1, 3} and {2, 4}
    assert choose_blocks(strong, share, 0.05) == ((0, 1, 2, 3),)
    with pytest.raises(PartitionError):
        study_coupling(load_robot("puma560"), sine_trajectory(load_robot("puma560"), samples=10),
                       options=CouplingOptions(blocks=((0, 1), (2, 3))))


def test_reference_falls_back_to_the_peak_inertial_torque():
    robot = load_robot("puma560")  # Corke's data set has no motor torque ratings
    peak = np.arange(1.0, 7.0)
    ref = reference_torque(robot.drives, peak)
    assert ref.basis == ("inertial",) * 6 and not ref.motor_side
    np.testing.assert_array_equal(ref.values, peak)
    with pytest.raises(ThresholdError):
        reference_torque(robot.drives, peak, kind="nominal")


def test_envelope_holds_the_extremes_of_each_bucket(rng):
    t = np.arange(1003) * 0.01
    H = rng.normal(size=(1003, 2, 2))
    recorder = EnvelopeRecorder([(0, 0), (0, 1)], t, points=100)
    for start in range(0, 1003, 64):
        recorder.add(slice(start, min(start + 64, 1003)), H[start:start + 64])
    env = recorder.result()
    assert env.bucket == 11 and len(env.t) == 92
    for b in (0, 45, 91):
        block = H[b * 11:(b + 1) * 11]
        np.testing.assert_array_equal(env.low[b], [block[:, 0, 0].min(), block[:, 0, 1].min()])
        np.testing.assert_array_equal(env.high[b], [block[:, 0, 0].max(), block[:, 0, 1].max()])
        np.testing.assert_allclose(env.t[b], t[b * 11:(b + 1) * 11].mean(), rtol=1e-14)
    full = EnvelopeRecorder([(1, 1)], t, points=5000)
    full.add(slice(0, 1003), H)
    np.testing.assert_array_equal(full.result().high[:, 0], H[:, 1, 1])


def test_coupling_accumulator_is_a_study_sink(rl15_demo):
    from inertia_study.analysis.statistics import study_inertia

    robot, motion = rl15_demo
    sink = CouplingAccumulator(motion.qdd)
    stats = study_inertia(robot, motion, sinks=[sink.add])
    H = inertia_matrices(robot, motion.q, method="crba")
    diagonal = np.diagonal(H, axis1=1, axis2=2)
    at = sink.result().diagonal_argmin  # the two backends differ by rounding: compare values, not indices
    np.testing.assert_allclose(diagonal[at, np.arange(6)], diagonal.min(axis=0), rtol=1e-12)
    np.testing.assert_allclose(np.diag(stats.min), diagonal.min(axis=0), rtol=1e-12)


def test_compiled_definiteness_test_agrees_with_eigenvalues(rng):
    from inertia_study.analysis.coupling.definite import positive_definite

    A = rng.normal(size=(3000, 5, 5))
    H = A @ A.transpose(0, 2, 1) + rng.uniform(-3.0, 1.0, (3000, 1, 1)) * np.eye(5)
    want = np.linalg.eigvalsh(H)[:, 0] > 0
    assert 0.1 < want.mean() < 0.9  # both kinds present
    np.testing.assert_array_equal(positive_definite(H), want)
    D = np.zeros((4, 3, 3))
    D[:, np.arange(3), np.arange(3)] = [[1, 2, 3], [1, 0, 3], [1, -1, 3], [1, np.nan, 3]]
    np.testing.assert_array_equal(positive_definite(D), [True, False, False, False])
    np.testing.assert_array_equal(positive_definite(D, diagonal=True), [True, False, False, False])

"""``analyze`` and ``report`` with torques, drive checks and payloads, end to end.

Every number of the drive check is recomputed here by another route: link torques by
``pin.rnea`` (armature = J_m r^2) plus friction by hand, motor torques and speeds by hand from
the drive data, the inertia ratio from ``pin.crba`` of the rigid model.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, assert_one_line_error, run

from inertia_study.io.readers.robots import load_robot
from inertia_study.io.readers.trajectories import load_trajectory
from inertia_study.model.pinocchio_model import pinocchio_configuration

DEMO = ROOT / "trajectories" / "rl15-demo.csv"
ETA = np.array([0.9, 0.85, 0.9, 0.8, 0.8, 0.75])
VISCOUS = np.array([2e-3, 3e-3, 2e-3, 4e-4, 4e-4, 3e-4])
COULOMB = np.array([0.3, 0.5, 0.3, 0.05, 0.05, 0.04])
RPM = 60 / (2 * np.pi)


@pytest.fixture(scope="module")
def lossy_rl15(tmp_path_factory):
    """rl15.yaml with gearbox efficiencies and motor friction added to every drive block."""
    text = (ROOT / "robots" / "rl15.yaml").read_text()
    blocks = iter(range(6))

    def add(match: re.Match) -> str:
        i = next(blocks)
        return f"{match.group(1)}, efficiency: {ETA[i]}, viscous: {VISCOUS[i]:.1e}, coulomb: {COULOMB[i]}}}"

    text, count = re.subn(r"(drive: \{gear_ratio: [^}]*)\}", add, text)
    assert count == 6
    path = tmp_path_factory.mktemp("robots") / "rl15-lossy.yaml"
    path.write_text(text)
    return path


def independent_figures(robot, trajectory, v_eps=1e-3) -> dict[str, np.ndarray]:
    d = robot.drives
    r, eta = d.gear_ratio, d.efficiency
    model = pin.Model(robot.model)
    model.armature[:] = d.rotor_inertia * r * r
    data, rigid, rigid_data = model.createData(), pin.Model(robot.model), None
    rigid.armature[:] = 0.0
    rigid_data = rigid.createData()
    Q = pinocchio_configuration(model, trajectory.q)
    tau = np.array([pin.rnea(model, data, q, v, a) for q, v, a in zip(Q, trajectory.qd, trajectory.qdd, strict=True)])
    friction = d.viscous * r * r * trajectory.qd + np.abs(r) * d.coulomb * np.tanh(trajectory.qd / v_eps)
    tau += friction
    before_gearbox = d.rotor_inertia * r * r * trajectory.qdd + friction
    load = tau - before_gearbox
    motoring = load * trajectory.qd >= 0
    tau_m = np.where(motoring, load / (r * eta), load * eta / r) + before_gearbox / r
    w_m = r * trajectory.qd
    H_rigid = np.array([np.diag(pin.crba(rigid, rigid_data, q)) for q in Q])
    return {
        "link_peak": np.abs(tau).max(axis=0), "link_rms": np.sqrt((tau ** 2).mean(axis=0)),
        "peak": np.abs(tau_m).max(axis=0), "rms": np.sqrt((tau_m ** 2).mean(axis=0)),
        "speed_rpm": np.abs(w_m).max(axis=0) * RPM, "power": np.abs(tau_m * w_m).max(axis=0),
        "ratio": (H_rigid / (r * r)).max(axis=0) / d.rotor_inertia,
        "gravity_peak": np.abs([pin.computeGeneralizedGravity(model, data, q) for q in Q]).max(axis=0),
    }


def test_every_drive_check_number_by_an_independent_route(lossy_rl15):
    result = run("analyze", "--robot", lossy_rl15, "--trajectory", DEMO, "--json")
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    robot = load_robot(str(lossy_rl15))
    assert robot.drives.efficiency.tolist() == ETA.tolist()
    expected = independent_figures(robot, load_trajectory(DEMO, robot))
    checks, torque = out["drive_check"], out["torque"]
    assert [c["axis"] for c in checks] == [1, 2, 3, 4, 5, 6] and [c["joint"] for c in checks] == list(robot.joint_names)

    def column(key):
        return np.array([c[key] for c in checks], dtype=float)

    rtol = 1e-10
    np.testing.assert_allclose(column("peak_motor_torque"), expected["peak"], rtol=rtol)
    np.testing.assert_allclose(column("rms_motor_torque"), expected["rms"], rtol=rtol)
    np.testing.assert_allclose(column("peak_motor_speed_rpm"), expected["speed_rpm"], rtol=1e-12)
    np.testing.assert_allclose(column("peak_power"), expected["power"], rtol=rtol)
    np.testing.assert_allclose(column("inertia_ratio"), expected["ratio"], rtol=1e-10)
    np.testing.assert_allclose(torque["link"]["peak"], expected["link_peak"], rtol=rtol)
    np.testing.assert_allclose(torque["link"]["rms"], expected["link_rms"], rtol=rtol)
    np.testing.assert_allclose(torque["motor"]["peak"], expected["peak"], rtol=rtol)
    np.testing.assert_allclose(torque["parts"]["gravity"]["peak"], expected["gravity_peak"], rtol=rtol, atol=1e-9)
    # the limits and margins as the file gives them (rl15.yaml: axes 1, 3: 17.8 N m at 3150 rpm, ...)
    assert column("max_torque").tolist() == [17.8, 38.6, 17.8, 3.47, 3.47, 3.47]
    assert column("rated_torque").tolist() == [7.0, 15.0, 7.0, 1.3, 1.3, 1.3]
    np.testing.assert_allclose(column("max_speed_rpm"), [3150, 2800, 3150, 3400, 3400, 3400], rtol=1e-13)
    for c, peak, rms, speed, ratio in zip(checks, expected["peak"], expected["rms"], expected["speed_rpm"],
                                          expected["ratio"], strict=True):
        assert c["margins"]["peak_torque"] == pytest.approx(1 - peak / c["max_torque"], rel=1e-9)
        assert c["margins"]["rms_torque"] == pytest.approx(1 - rms / c["rated_torque"], rel=1e-9)
        assert c["margins"]["speed"] == pytest.approx(1 - speed / c["max_speed_rpm"], rel=1e-9, abs=1e-12)
        assert c["margins"]["inertia_ratio"] == pytest.approx(1 - ratio / 10.0, rel=1e-9)
        flags = [peak <= c["max_torque"], rms <= c["rated_torque"], speed <= c["max_speed_rpm"], ratio <= 10.0]
        assert c["checks"] == dict(zip(("peak_torque", "rms_torque", "speed", "inertia_ratio"), flags, strict=True))
        assert c["ok"] is all(flags) and c["not_checked"] == []


def test_missing_data_is_not_checked_and_says_so():
    result = run("analyze", "--robot", "puma560", "--trajectory", ROOT / "trajectories" / "puma560-square.yaml", "--json")
    assert result.exit_code == 0, result.output
    check = json.loads(result.stdout)["drive_check"][3]
    assert check["max_torque"] is None and check["rated_torque"] is None and check["max_speed_rpm"] is None
    assert check["ok"] is None and check["checks"]["inertia_ratio"] is True
    assert "no rated torque for axis 4 joint4" in check["not_checked"]
    text = run("analyze", "--robot", "puma560", "--trajectory", ROOT / "trajectories" / "puma560-square.yaml")
    assert "not checked: no max torque for axis 1 joint1; no rated torque for axis 1 joint1" in text.stdout


def test_json_interface_and_payload_sweep():
    result = run("analyze", "--trajectory", DEMO, "--json", "--payload", "15@0,0,0.1", "--payload-sweep", "0,15",
                 "--wrench", "100,100,-150")
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert set(out["torque"]) >= {"link", "motor", "parts"}
    assert set(out["torque"]["parts"]) == {"inertial_diagonal", "inertial_coupling", "coriolis", "gravity", "friction",
                                           "external"}
    assert all(len(out["torque"][side][key]) == 6 for side in ("link", "motor") for key in ("peak", "rms"))
    keys = {"axis", "peak_motor_torque", "max_torque", "rms_motor_torque", "rated_torque", "peak_motor_speed_rpm",
            "max_speed_rpm", "inertia_ratio", "ok"}
    assert len(out["drive_check"]) == 6 and all(keys <= set(c) for c in out["drive_check"])
    assert out["payload"]["mass"] == 15 and out["payload"]["frame"] == "link6"
    assert out["torque"]["wrench"] == {"force": [100, 100, -150], "moment": [0, 0, 0], "frame": "link6", "axes": "world"}
    sweep = out["payload_sweep"]
    assert sweep["masses"] == [0, 15]
    assert sweep["points"][1]["drive_check"] == out["drive_check"]  # the 15 kg point is the --payload run
    plain = json.loads(run("analyze", "--trajectory", DEMO, "--json", "--wrench", "100,100,-150").stdout)
    assert sweep["points"][0]["drive_check"] == plain["drive_check"] and plain["payload"] is None
    assert sweep["points"][0]["diagonal"] == plain["diagonal"]


@pytest.mark.slow  # three coupling studies and the report's figures: about 9 s here
def test_report_has_torques_required_shares_and_the_sweep(tmp_path):
    folder = tmp_path / "rl15"
    result = run("report", "-o", folder, "--trajectory", DEMO, "--payload-sweep", "0:15:15", "--json")
    assert result.exit_code == 0, result.output
    s = json.loads(result.stdout)
    assert s["payload"] is None and len(s["drive_check"]) == 6
    assert [p["mass"] for p in s["payload_sweep"]["points"]] == [0, 15]
    assert s["payload_sweep"]["points"][0]["drive_check"] == s["drive_check"]
    # the coupling torque against the total torque the axis needs: max_t |H_ij qdd_j| / max_t |tau_i| by pin.crba
    robot = load_robot("rl15")
    trajectory = load_trajectory(DEMO, robot)
    model = pin.Model(robot.model)
    model.armature[:] = robot.drives.rotor_inertia * robot.drives.gear_ratio ** 2
    data = model.createData()
    Q = pinocchio_configuration(model, trajectory.q)
    coupling = np.zeros((6, 6))
    for q, a in zip(Q, trajectory.qdd, strict=True):
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        coupling = np.maximum(coupling, np.abs(M * a[None, :]))
    total = np.array(s["torque"]["link"]["peak"])
    np.testing.assert_allclose(s["coupling"]["share_required_max"], coupling / total[:, None], rtol=1e-9, atol=1e-12)
    text = (folder / "report.md").read_text()
    assert "## Joint torques and drive check" in text and "## Payload sweep" in text and "| 0 kg | 15 kg |" in text


def test_export_takes_a_payload(tmp_path):
    plain, heavy = tmp_path / "plain.json", tmp_path / "heavy.json"
    assert run("export", "-o", plain, "--trajectory", DEMO).exit_code == 0
    result = run("export", "-o", heavy, "--trajectory", DEMO, "--payload", "15@0,0,0.1")
    assert result.exit_code == 0, result.output
    nominal = [np.diag(json.loads(p.read_text())["elements"]["max"]) for p in (plain, heavy)]
    assert np.all(nominal[1][:5] > nominal[0][:5])  # axis 6 turns the payload about its centre of mass
    # the payload is in the file's source, and read back with it
    from inertia_study.io.model_json import read_model

    assert json.loads(plain.read_text())["source"]["payload"] is None
    carried = read_model(heavy).source.payload
    assert carried["mass"] == 15 and carried["com"] == [0.0, 0.0, 0.1] and carried["frame"] == "link6"


@pytest.mark.parametrize("args, fragment", [
    (["--payload", "-2"], "--payload: mass must be a finite number >= 0"),
    (["--payload", "nan"], "--payload: mass must be a finite number >= 0"),
    (["--payload", "1@0,0,0,1,1,3"], "triangle inequality"),
    (["--payload", "1", "--payload-frame", "flange"], "payload frame 'flange' is not a frame of the model"),
    (["--wrench", "1,2,3", "--wrench-frame", "flange"], "wrench frame 'flange' is not a frame of the model"),
    (["--wrench", "1,2,3,4"], "--wrench: expected FX,FY,FZ[,MX,MY,MZ]"),
    (["--gravity", "0,-9.81"], "--gravity: expected GX,GY,GZ"),
    (["--payload-sweep", "15:0:5"], "--payload-sweep: no masses"),
    (["--payload-sweep", ""], "--payload-sweep: no masses"),
    (["--payload-frame", "link6"], "--payload-frame names where a payload goes"),
    (["--coulomb-speed", "0"], "--coulomb-speed must be > 0"),
])
def test_bad_input_is_one_error_line(args, fragment):
    result = run("analyze", "--trajectory", DEMO, *args)
    assert result.exit_code == 1
    assert_one_line_error(result, fragment)


def test_efficiency_outside_zero_one_is_one_error_line(tmp_path):
    path = tmp_path / "ur5-bad.yaml"
    path.write_text("drives:\n  elbow_joint: {gear_ratio: 101, efficiency: 1.5}\n")
    result = run("analyze", "--robot", "ur5", "--drives", path, "--trajectory", ROOT / "trajectories" / "ur5-pick-place.yaml")
    assert result.exit_code == 1
    assert_one_line_error(result, "ur5-bad.yaml:2", "efficiency of joint 'elbow_joint' must lie in (0, 1], found 1.5")
    for report in ("report", "export"):
        bad = run(report, "-o", tmp_path / report, "--trajectory", DEMO, "--payload", "-1")
        assert bad.exit_code == 1
        assert_one_line_error(bad, "--payload: mass must be")


def test_floating_base_torques_are_refused_in_one_line(tmp_path):
    solo = load_robot("solo12")
    path = tmp_path / "solo.csv"
    q = np.zeros((5, solo.n))
    np.savetxt(path, np.column_stack([np.arange(5) * 0.01, q]), delimiter=",",
               header=",".join(["t", *solo.joint_names]), comments="")
    result = run("analyze", "--robot", "solo12", "--trajectory", path, "--gravity", "0,0,-9.81")
    assert result.exit_code == 1
    assert_one_line_error(result, "has a floating base", "joint torques are not computed")

"""Robot descriptions: YAML against independently written URDF, published data, bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from conftest import ROOT

from inertia_study.dynamics.inertia import inertia_matrices
from inertia_study.errors import DescriptionError, JointNotFound, RobotNotFound
from inertia_study.io.readers.robot_yaml import load_robot_yaml
from inertia_study.io.readers.robots import load_robot

RL15 = ROOT / "robots" / "rl15.yaml"


def dh_matrix(convention: str, a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """The textbook 4x4 DH transform, written out element by element."""
    ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
    if convention == "standard_dh":  # Rz(theta) Tz(d) Tx(a) Rx(alpha)
        return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])
    # modified (Craig 3.6): Rx(alpha) Tx(a) Rz(theta) Tz(d)
    return np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1]])


def urdf_from_description(path: Path) -> str:
    """A URDF of the same robot, from the raw YAML, without the loader's code.

    Link frames are URDF links; fixed joints carry the DH offsets, so Pinocchio's URDF parser
    (not ours) composes the placements and merges the bodies.
    """
    data = yaml.safe_load(path.read_text())
    to_rad = math.pi / 180 if data["angle_unit"] == "deg" else 1.0
    convention = data["convention"]
    parts = ['<robot name="check">', '<link name="f0"/>']
    for i, joint in enumerate(data["joints"], start=1):
        dh = joint["dh"]
        a, alpha, d, theta = dh["a"], dh["alpha"] * to_rad, dh["d"], dh.get("theta", 0) * to_rad
        kind = "revolute" if joint["type"] == "revolute" else "prismatic"
        if convention == "standard_dh":
            pre = ('0 0 0', '0 0 0')
            joint_origin = (f"0 0 {d}", f"0 0 {theta}")
            post = (f"{a} 0 0", f"{alpha} 0 0")
        else:
            pre = (f"{a} 0 0", f"{alpha} 0 0")
            joint_origin = (f"0 0 {d}", f"0 0 {theta}")
            post = ("0 0 0", "0 0 0")
        parts += [
            f'<link name="p{i}"/><joint name="pre{i}" type="fixed"><parent link="f{i - 1}"/><child link="p{i}"/>'
            f'<origin xyz="{pre[0]}" rpy="{pre[1]}"/></joint>',
            f'<link name="j{i}"/><joint name="{joint["name"]}" type="{kind}"><parent link="p{i}"/><child link="j{i}"/>'
            f'<origin xyz="{joint_origin[0]}" rpy="{joint_origin[1]}"/><axis xyz="0 0 1"/>'
            '<limit lower="-10" upper="10" effort="1" velocity="1"/></joint>',
            f'<joint name="post{i}" type="fixed"><parent link="j{i}"/><child link="f{i}"/>'
            f'<origin xyz="{post[0]}" rpy="{post[1]}"/></joint>',
        ]
        link = joint["link"]
        m, c = float(link["mass"]), np.array(link.get("com", [0, 0, 0]), dtype=float)
        t = link["inertia"]
        tensor = np.array([[t["xx"], t.get("xy", 0), t.get("xz", 0)], [t.get("xy", 0), t["yy"], t.get("yz", 0)],
                           [t.get("xz", 0), t.get("yz", 0), t["zz"]]], dtype=float)
        if link.get("inertia_about", "com") == "frame":
            tensor = tensor - m * (c @ c * np.eye(3) - np.outer(c, c))
        c, tensor = c.tolist(), tensor.tolist()  # plain floats: repr gives all 17 digits
        parts.append(
            f'<link name="f{i}"><inertial><origin xyz="{c[0]!r} {c[1]!r} {c[2]!r}" rpy="0 0 0"/><mass value="{m!r}"/>'
            f'<inertia ixx="{tensor[0][0]!r}" ixy="{tensor[0][1]!r}" ixz="{tensor[0][2]!r}" iyy="{tensor[1][1]!r}" '
            f'iyz="{tensor[1][2]!r}" izz="{tensor[2][2]!r}"/></inertial></link>'
        )
    parts.append("</robot>")
    return "\n".join(parts)


MODIFIED_ARM = """
name: modified-dh-arm
convention: modified_dh
angle_unit: deg
joints:
  - {name: j1, type: revolute, dh: {a: 0, alpha: 0, d: 0.3, theta: 10},
     link: {mass: 5, com: [0.02, 0.01, 0.1], inertia: {xx: 0.2, yy: 0.25, zz: 0.1, xy: 0.01}}}
  - {name: j2, type: revolute, dh: {a: 0.1, alpha: -90, d: 0, theta: -90},
     link: {mass: 4, com: [0.2, 0, 0.03], inertia: {xx: 0.05, yy: 0.3, zz: 0.3, yz: -0.01}}}
  - {name: j3, type: prismatic, dh: {a: 0.4, alpha: 90, d: 0.1, theta: 30},
     link: {mass: 2, com: [0, 0.05, -0.1], inertia: {xx: 0.04, yy: 0.04, zz: 0.01}}}
  - {name: j4, type: revolute, dh: {a: 0, alpha: -90, d: 0.2, theta: 0},
     link: {mass: 1, com: [0, 0, 0.05], inertia: {xx: 0.01, yy: 0.012, zz: 0.008}, inertia_about: frame}}
"""


@pytest.mark.parametrize("name", ["rl15", "puma560", "modified"])
def test_yaml_equals_independent_urdf(name, tmp_path, rng):
    path = ROOT / "robots" / f"{name}.yaml"
    if name == "modified":
        path = tmp_path / "modified.yaml"
        path.write_text(MODIFIED_ARM)
    robot = load_robot_yaml(path)
    urdf = tmp_path / "check.urdf"
    urdf.write_text(urdf_from_description(path))
    reference = load_robot(str(urdf))
    assert reference.joint_names == robot.joint_names
    q = rng.uniform(-2, 2, size=(50, robot.n))
    rigid = robot.with_drives(type(robot.drives).none(robot.n))
    H = inertia_matrices(rigid, q)
    H_ref = inertia_matrices(reference, q)
    np.testing.assert_allclose(H, H_ref, rtol=1e-12, atol=1e-12 * np.abs(H_ref).max())


@pytest.mark.parametrize("name", ["rl15", "puma560"])
def test_tool_pose_equals_dh_product(name, rng):
    path = ROOT / "robots" / f"{name}.yaml"
    robot = load_robot_yaml(path)
    data_yaml = yaml.safe_load(path.read_text())
    model, data = robot.model, robot.model.createData()
    for q in rng.uniform(-2, 2, size=(10, robot.n)):
        T = np.eye(4)
        for qi, joint in zip(q, data_yaml["joints"]):
            dh = joint["dh"]
            T = T @ dh_matrix("standard_dh", dh["a"], math.radians(dh["alpha"]), dh["d"], math.radians(dh.get("theta", 0)) + qi)
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(data.oMf[model.getFrameId("tool")].homogeneous, T, atol=1e-14)


def test_rl15_published_values():
    """Masses and moments about the link frames from Vidakovic, Kvrgic, Stepanic (2021), section
    'Description of 6DoF robot RL15'; motor limits from the same section."""
    robot = load_robot("rl15")
    model = robot.model
    masses = [model.inertias[j].mass for j in range(1, 7)]
    np.testing.assert_allclose(masses, [252, 86.2, 81, 45, 4.5, 11], rtol=1e-15)
    published = {  # link: {axis index: moment about the link-frame axis [kg m^2]}
        1: {1: 19.0}, 2: {0: 1.157, 1: 21.185, 2: 21.75}, 3: {0: 45.0, 1: 45.1, 2: 0.478},
        4: {0: 2.691, 1: 0.23, 2: 2.7}, 5: {0: 0.014, 1: 0.008, 2: 0.011}, 6: {2: 0.273},
    }
    for link, moments in published.items():
        frame = model.frames[model.getFrameId(f"link{link}")]
        about_frame = model.inertias[frame.parentJoint].se3Action(frame.placement.inverse())
        rotational = about_frame.matrix()[3:, 3:]
        for axis, value in moments.items():
            assert rotational[axis, axis] == pytest.approx(value, rel=1e-12)
    np.testing.assert_allclose(robot.drives.max_torque, [17.8, 38.6, 17.8, 3.47, 3.47, 3.47])
    np.testing.assert_allclose(robot.drives.max_speed * 60 / (2 * np.pi), [3150, 2800, 3150, 3400, 3400, 3400])


def test_puma560_corke_values():
    """Corke's mdl_puma560: signed gear ratios G and motor inertias Jm (Armstrong et al. 1986)."""
    robot = load_robot("puma560")
    np.testing.assert_allclose(robot.drives.gear_ratio, [-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686])
    np.testing.assert_allclose(robot.drives.rotor_inertia, [200e-6] * 3 + [33e-6] * 3)
    assert robot.model.inertias[2].mass == 17.4
    assert any("triangle inequality" in note for note in robot.notes)  # link 3's published tensor


def test_drives_overlay_for_example_robot():
    robot = load_robot("ur5")
    assert robot.drives.known.all() and robot.drives.source.endswith("ur5-drives.yaml")
    np.testing.assert_allclose(robot.drives.gear_ratio, 101)


def mutate(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


BAD_DESCRIPTIONS = [  # (text to replace, replacement, expected message, text on the reported line)
    ("mass: 252 ", "mass: -252 ", "mass of the link of joint 'A1' must be >= 0", "mass: -252"),
    ("{xx: 1.157, yy: 21.185, zz: 21.75}", "{xx: 1.157, yy: -21.185, zz: 21.75}", "not positive definite", "yy: -21.185"),
    ("gear_ratio: 121,", "gear_ratio: 0,", "gear_ratio of joint 'A1' must not be 0", "gear_ratio: 0,"),
    ("gear_ratio: 108,", "gear_ratio: .nan,", "'gear_ratio' must be finite", "gear_ratio: .nan"),
    ("rotor_inertia: 3.0e-3", "rotor_inertia: -3.0e-3", "rotor_inertia of joint 'A2' must be >= 0", "rotor_inertia: -3.0e-3"),
    ("convention: standard_dh\n", "", "missing field 'convention'", None),
    ("dh: {a: 0.68, alpha: 0, d: 0.0, theta: -90}", "dh: {a: 0.68, alpha: 0, theta: -90}", "missing field 'd'", "dh: {a: 0.68"),
    ("type: revolute\n    dh: {a: 0.26", "type: hinge\n    dh: {a: 0.26", "type of joint 'A1' must be 'revolute' or 'prismatic'", "type: hinge"),
    ("      mass: 4.5 ", "      mas: 4.5 ", "unknown field 'mas'", "mas: 4.5"),
    ("  - name: A2\n", "  - 7\n  - name: A2\n", "joint 2 must be a mapping", None),
]


@pytest.mark.parametrize(("old", "new", "message", "line_text"), BAD_DESCRIPTIONS)
def test_bad_description(old, new, message, line_text, tmp_path):
    path = tmp_path / "bad.yaml"
    text = mutate(RL15.read_text(), old, new)
    path.write_text(text)
    with pytest.raises(DescriptionError) as err:
        load_robot_yaml(path)
    assert message in str(err.value)
    assert str(path) in str(err.value)
    if line_text is not None:
        line = text[: text.index(line_text)].count("\n") + 1
        assert f"{path}:{line}:" in str(err.value)


def test_invalid_yaml_syntax(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("name: x\njoints: [\n  - {name: a\n")
    with pytest.raises(DescriptionError, match=r"broken.yaml:\d+: invalid YAML"):
        load_robot_yaml(path)


def test_invalid_urdf(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text("<robot name='x'><link name='a'></robot")
    with pytest.raises(DescriptionError, match=r"broken.urdf:\d+: invalid URDF"):
        load_robot(str(path))


def test_unknown_robot_lists_close_matches():
    with pytest.raises(RobotNotFound) as err:
        load_robot("rl51")
    assert "rl15" in str(err.value)
    with pytest.raises(RobotNotFound, match="ur5"):
        load_robot("ur55")


def test_drives_overlay_unknown_joint(write):
    path = write("drives.yaml", "drives:\n  shoulder_pan_joint: {gear_ratio: 100}\n  knee: {gear_ratio: 50}\n")
    with pytest.raises(JointNotFound) as err:
        load_robot("ur5", drives=path)
    assert "drives.yaml:3:" in str(err.value) and "'knee'" in str(err.value) and "shoulder_pan_joint" in str(err.value)


def test_urdf_with_unparsable_inertial_is_refused(tmp_path):
    """urdfdom would print an error and drop the inertial; we refuse the file."""
    path = tmp_path / "arm.urdf"
    path.write_text(
        '<robot name="arm">\n<link name="base"/>\n<link name="l1">\n<inertial><mass value="1.0"/>\n'
        '<inertia ixx="0.1" ixy="0" ixz="0" iyy="zero" iyz="0" izz="0.1"/></inertial>\n</link>\n'
        '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>\n</robot>\n'
    )
    with pytest.raises(DescriptionError) as err:
        load_robot(str(path))
    assert f"{path}:5: invalid URDF in link 'l1'" in str(err.value) and "iyy" in str(err.value)


def test_urdf_negative_mass(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(
        '<robot name="arm"><link name="base"/><link name="l1"><inertial><mass value="-2"/>'
        '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>'
        '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    with pytest.raises(DescriptionError, match="negative mass"):
        load_robot(str(path))

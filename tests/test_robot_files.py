"""URDF and MJCF files: degenerate or malformed models are one located line, and Pinocchio's own output stays quiet."""

from __future__ import annotations

import pytest
from conftest import assert_one_line_error, run

LINK = ('<link name="{name}"><inertial><mass value="{mass}"/><origin xyz="0.2 0 0"/>'
        '<inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial></link>')
JOINT = ('<joint name="{name}" type="{kind}">{extra}<parent link="{parent}"/><child link="{child}"/>'
         '<origin xyz="0.4 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>')


def urdf(*, mass=1.0, inertia=0.01, kind="revolute", extra="", parent="l1", robot='<robot name="two">') -> str:
    return "\n".join([
        robot, '<link name="base"/>',
        LINK.format(name="l1", mass=mass, i=inertia), LINK.format(name="l2", mass=mass, i=inertia),
        JOINT.format(name="j1", kind=kind, extra="", parent="base", child="l1"),
        JOINT.format(name="j2", kind=kind, extra=extra, parent=parent, child="l2"),
        "</robot>",
    ]) + "\n"


MJCF = """<mujoco model="two">
  <worldbody>
    <body name="l1">
      <joint name="j1" type="{kind}" axis="0 0 1"/>
      <inertial pos="0.2 0 0" mass="{mass}" diaginertia="{inertia}"/>
      <body name="l2" pos="0.4 0 0">
        {extra}
        <joint name="j2" type="hinge" axis="0 0 1"/>
        <inertial pos="0.2 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def mjcf(*, kind="hinge", mass="1", inertia="0.01 0.01 0.01", extra="") -> str:
    return MJCF.format(kind=kind, mass=mass, inertia=inertia, extra=extra)


def test_a_valid_urdf_and_mjcf_are_read(write):
    for name, text in (("ok.urdf", urdf()), ("ok.xml", mjcf())):
        result = run("robot", write(name, text), "--json")
        assert result.exit_code == 0, result.output


@pytest.mark.parametrize("name, text, fragments", [
    ("zero.urdf", urdf(mass=0, inertia=0), ["zero.urdf: every joint moves no mass", "H has a zero row"]),
    ("fixed.urdf", urdf(kind="fixed"), ["fixed.urdf: the model has no movable joint"]),
    ("one.urdf", '<robot name="x"><link name="a"/></robot>', ["the model has no movable joint"]),
    ("mimic.urdf", urdf(extra='<mimic joint="j1" multiplier="2"/>'),
     ["mimic.urdf:6: invalid URDF in joint 'j2': mimics joint 'j1'", "mimic joints are not supported"]),
    ("parent.urdf", urdf(parent="nolink"), ["parent.urdf: invalid URDF: Failed to build tree: parent link [nolink]"]),
    ("type.urdf", urdf(kind="bogus"), ["type.urdf: invalid URDF: Joint [j1] has no known type [bogus]"]),
    ("noname.urdf", urdf(robot="<robot>"), ["noname.urdf: invalid URDF: No name given for the robot."]),
    ("empty.urdf", "", ["empty.urdf:1: invalid URDF: no element found"]),
    ("zero.xml", mjcf(mass="0", inertia="0 0 0").replace('mass="1" diaginertia="0.01 0.01 0.01"', 'mass="0" diaginertia="0 0 0"'),
     ["zero.xml: every joint moves no mass"]),
    ("neg.xml", mjcf(mass="-1"), ["neg.xml:5: invalid MJCF in body 'l1': <inertial mass='-1'> must not be negative"]),
    ("geom.xml", mjcf(extra='<geom type="sphere" size="0.1" mass="-2"/>'), ["geom.xml:7: invalid MJCF in body 'l2'", "<geom mass='-2'>"]),
    ("count.xml", mjcf(inertia="0.01 0.01"), ["count.xml:5: invalid MJCF in body 'l1': <inertial diaginertia='0.01 0.01'> must be 3"]),
    ("nan.xml", mjcf(mass="nan"), ["nan.xml:5:", "<inertial mass='nan'> must be 1 finite number(s)"]),
    ("kind.xml", mjcf(kind="bogus"), ["kind.xml:4: invalid MJCF in joint 'j1': <joint type='bogus'>"]),
    ("include.xml", mjcf(extra='<include file="missing.xml"/>'), ["include.xml:7: invalid MJCF in body 'l2'",
                                                                 "<include file='missing.xml'>: no such file"]),
    ("broken.xml", mjcf().replace("</worldbody>", ""), ["broken.xml:13: invalid MJCF: mismatched tag"]),
    ("lol.xml", '<?xml version="1.0"?><!DOCTYPE m [<!ENTITY a "aaaaaaaaaa">' + "".join(
        f'<!ENTITY {chr(98 + k)} "' + f"&{chr(97 + k)};" * 10 + '">' for k in range(8)) + ']><mujoco>&i;</mujoco>',
     ["lol.xml:1: invalid MJCF"]),
])
def test_degenerate_and_malformed_models_are_one_line(write, capfd, name, text, fragments):
    path = write(name, text)
    for command in (["robot", path], ["analyze", "--robot", path]):
        assert_one_line_error(run(*command), *fragments)
        printed = capfd.readouterr()
        assert "Error:" not in printed.err and "at line" not in printed.err  # nothing of Pinocchio's own


def test_an_existing_include_is_refused_rather_than_dropped(write, tmp_path):
    (tmp_path / "part.xml").write_text("<mujoco/>")
    assert_one_line_error(run("robot", write("inc.xml", mjcf(extra='<include file="part.xml"/>'))),
                          "included files are not read by Pinocchio's MJCF parser")


def test_the_joint_limit_is_checked_before_pinocchio_builds_the_model(write, monkeypatch):
    monkeypatch.setenv("INERTIA_STUDY_MAX_JOINTS", "1")
    assert_one_line_error(run("robot", write("two.urdf", urdf())), "two.urdf:6: the model has at least 2 joints",
                          "more than the limit of 1 (set INERTIA_STUDY_MAX_JOINTS")
    assert_one_line_error(run("robot", write("two.xml", mjcf())), "two.xml:8: the model has at least 2 joints")
    assert_one_line_error(run("robot", "rl15"), "the robot has 6 joints, more than the limit of 1")


def test_two_mjcf_joints_of_one_name_are_refused(write):
    text = mjcf().replace('<joint name="j2"', '<joint name="j1"')
    assert_one_line_error(run("robot", write("same.xml", text)), "same.xml:8: invalid MJCF in joint 'j1'",
                          "a second joint named 'j1' (the first is on line 4)")

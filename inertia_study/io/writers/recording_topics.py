"""The topics of the MCAP recording: what each carries, the names of its series, their units.

Every topic is a ROS 2 ``sensor_msgs/msg/JointState``, one message per trajectory sample:

* ``/joint_states``: ``position`` = q [rad or m], ``velocity`` = qd [rad/s or m/s]; a true
  joint state (names in every message), readable by any JointState reader.
* ``/joint_accelerations``: ``position`` = qdd [rad/s^2 or m/s^2].
* ``/inertia/link``, ``/inertia/paper``, ``/inertia/motor``: the unique elements of each
  frame (:mod:`inertia_study.analysis.elements`), ``name`` = ``h_1_1, h_1_2, ...``.
* ``/effective_inertia``: motor-side effective inertia per axis, ``name`` = joint names.
* ``/coupling``: ``k_i_j = h_ij / sqrt(h_ii h_jj)`` of the link-side H [-].
* with torques: ``/torque/motor`` (the motor torque, efficiency applied [N m]),
  ``/torque/link`` (the torque each drive applies to its link) and its parts
  ``/torque/<part>`` (:data:`~inertia_study.dynamics.torque.PARTS`, link side),
  ``/motor/speed`` [rad/s] and ``/motor/power`` (``tau_m w_m`` [W]), ``name`` = joint names.

JointState serves as a vector of named float64 on purpose: it is the only standard ROS 2
message with a name per value that rerun's importer turns into named series
(``<topic>/position``); Foxglove plots ``<topic>.position[k]``. On every topic but
``/joint_states`` the ``name`` array is filled in the first message of each MCAP chunk (at
least once per second of trajectory) and left empty in the others, as the message
definition allows ("all arrays should have the same size, or be empty"): it halves the file
and the compression work, and rerun keeps the names. Each channel's metadata lists the names
and units as JSON.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from inertia_study.analysis.elements import coupling_pairs, element_names, frame_elements
from inertia_study.io.codecs.jointstate_cdr import JointStateLayout, joint_state_layout
from inertia_study.model.drives import FRAMES
from inertia_study.model.robot import Robot
from inertia_study.model.units import element_units, motor_speed_units, torque_units

TOPIC_JOINT_STATES = "/joint_states"
TOPIC_JOINT_ACCELERATIONS = "/joint_accelerations"
TOPIC_INERTIA = "/inertia/{frame}"
TOPIC_EFFECTIVE_INERTIA = "/effective_inertia"
TOPIC_COUPLING = "/coupling"
TOPIC_TORQUE = "/torque/{name}"
TOPIC_MOTOR_SPEED = "/motor/speed"
TOPIC_MOTOR_POWER = "/motor/power"


def torque_series(robot: Robot) -> list[tuple[str, str, list[str], str]]:
    """``(series, topic, units, description)`` of each torque series, in the order of ``TORQUE_SERIES``."""
    from inertia_study.dynamics.torque import PART_MEANING, PARTS

    link = torque_units(robot, "link")
    found = [("motor", TOPIC_TORQUE.format(name="motor"), torque_units(robot, "motor"),
              "motor torque tau_m of each axis (gearbox efficiency applied), motor side"),
             ("link", TOPIC_TORQUE.format(name="link"), link,
              "joint torque tau of each axis: the torque its drive applies to its link, link side")]
    found += [(part, TOPIC_TORQUE.format(name=part), link, f"joint torque part {part}: {PART_MEANING[part]}, link side")
              for part in PARTS]
    found += [("motor_speed", TOPIC_MOTOR_SPEED, motor_speed_units(robot), "motor speed w_m = r qd of each axis"),
              ("power", TOPIC_MOTOR_POWER, ["W"] * robot.n,
               "mechanical power at the motor shaft tau_m w_m (positive while the motor drives)")]
    return found


@dataclass(frozen=True)
class Topic:
    """One recorded topic: a JointState used as a vector of named float64 series.

    Attributes:
        topic: the MCAP channel topic.
        names: the series names (the message's ``name`` field).
        lengths: values per JointState array field (``position``, ``velocity``).
        units: the unit of each series, per field.
        description: what the values are (stored in the channel metadata).
        names_every_message: names in every message, or only in the first of each chunk.
        named: the message layout with the names; ``unnamed`` the one without (the same
            layout when ``names_every_message``).

    """

    topic: str
    names: list[str]
    lengths: dict[str, int]
    units: dict[str, list[str]]
    description: str
    names_every_message: bool = False
    named: JointStateLayout = field(init=False, repr=False, compare=False)
    unnamed: JointStateLayout = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        named = joint_state_layout(self.names, self.lengths)
        object.__setattr__(self, "named", named)
        object.__setattr__(self, "unnamed", named if self.names_every_message else joint_state_layout([], self.lengths))

    def channel_metadata(self) -> dict[str, str]:
        """Channel metadata (values ``str``): the description, names and units."""
        return {"description": self.description, "names": json.dumps(self.names), "units": json.dumps(self.units)}


def joint_units(robot: Robot, order: int) -> list[str]:
    """Units of the ``order``-th time derivative of each joint coordinate."""
    suffix = ["", "/s", "/s^2"][order]
    return [("rad" if kind == "revolute" else "m") + suffix for kind in robot.joint_types]


def recording_topics(robot: Robot, *, torques: bool = False) -> list[Topic]:
    """Every topic of the recording of ``robot`` (with ``torques``: the torque series), in the order of their messages per sample."""
    joints, n = list(robot.joint_names), robot.n
    topics = [
        Topic(TOPIC_JOINT_STATES, joints, {"position": n, "velocity": n},
              {"position": joint_units(robot, 0), "velocity": joint_units(robot, 1)},
              "joint positions q (position) and velocities qd (velocity) of the trajectory", names_every_message=True),
        Topic(TOPIC_JOINT_ACCELERATIONS, joints, {"position": n}, {"position": joint_units(robot, 2)},
              "joint accelerations qdd of the trajectory, in the position field"),
    ]
    for frame in FRAMES:
        rows, cols = frame_elements(n, frame)
        units = element_units(robot, frame)
        kind = "all elements, row by row" if frame == "paper" else "upper triangle of a symmetric matrix, row by row"
        topics.append(Topic(
            TOPIC_INERTIA.format(frame=frame), element_names(rows, cols), {"position": len(rows)},
            {"position": [units[i][j] for i, j in zip(rows.tolist(), cols.tolist(), strict=True)]},
            f"inertia-matrix elements h_i_j in the {frame} frame (row i, column j, 1-based; {kind})",
        ))
    motor = element_units(robot, "motor")
    topics.append(Topic(TOPIC_EFFECTIVE_INERTIA, joints, {"position": n}, {"position": [motor[i][i] for i in range(n)]},
                        "motor-side effective inertia J_m,i + H_rigid,ii / r_i^2 of each axis"))
    pairs = element_names(*coupling_pairs(n), prefix="k")
    topics.append(Topic(TOPIC_COUPLING, pairs, {"position": len(pairs)}, {"position": ["1"] * len(pairs)},
                        "normalised coupling k_i_j = h_ij / sqrt(h_ii h_jj) of the link-side H "
                        "(the motor frame gives the same up to the sign of r_i r_j)"))
    if torques:
        topics += [Topic(topic, joints, {"position": n}, {"position": units}, description)
                   for _, topic, units, description in torque_series(robot)]
    return topics


TOPIC_JOINTS = "/joints/{name}"


@dataclass(frozen=True)
class ArrayTopic:
    """One topic of the ``display`` layout: a ``std_msgs/msg/Float64MultiArray`` of named values.

    Attributes:
        topic: the MCAP channel topic.
        names: the name of each value (in the channel metadata; the message has none).
        units: the unit of each value.
        description: what the values are.
        full_rate: every trajectory sample (True), or the display envelope's points.
        label: the message's one dimension label.

    """

    topic: str
    names: list[str]
    units: list[str]
    description: str
    full_rate: bool
    label: str

    @property
    def layout(self):
        """The message layout (:func:`~inertia_study.io.codecs.multiarray_cdr.multiarray_layout`)."""
        from inertia_study.io.codecs.multiarray_cdr import multiarray_layout

        return multiarray_layout(len(self.names), self.label)

    def channel_metadata(self) -> dict[str, str]:
        """Channel metadata (values ``str``): description, names, units and rate."""
        rate = "every trajectory sample" if self.full_rate else "min/max envelope for display (docs/recordings.md)"
        return {"description": self.description, "names": json.dumps(self.names), "units": json.dumps(self.units),
                "rate": rate}


def display_topics(robot: Robot, *, torques: bool = False) -> list[ArrayTopic]:
    """The topics of the ``display`` layout: the link frame at full rate first, then the envelopes (``torques``: with the torque series)."""
    joints, n = list(robot.joint_names), robot.n
    topics = []
    for frame in FRAMES:
        rows, cols = frame_elements(n, frame)
        units = element_units(robot, frame)
        kind = "all elements, row by row" if frame == "paper" else "upper triangle of a symmetric matrix, row by row"
        topics.append(ArrayTopic(
            TOPIC_INERTIA.format(frame=frame), element_names(rows, cols),
            [units[i][j] for i, j in zip(rows.tolist(), cols.tolist(), strict=True)],
            f"inertia-matrix elements h_i_j in the {frame} frame (row i, column j, 1-based; {kind})",
            full_rate=frame == "link", label="element",
        ))
    for order, name in enumerate(("q", "qd", "qdd")):
        topics.append(ArrayTopic(TOPIC_JOINTS.format(name=name), joints, joint_units(robot, order),
                                 f"joint {['positions', 'velocities', 'accelerations'][order]} {name} of the trajectory",
                                 full_rate=False, label="joint"))
    motor = element_units(robot, "motor")
    topics.append(ArrayTopic(TOPIC_EFFECTIVE_INERTIA, joints, [motor[i][i] for i in range(n)],
                             "motor-side effective inertia J_m,i + H_rigid,ii / r_i^2 of each axis",
                             full_rate=False, label="axis"))
    pairs = element_names(*coupling_pairs(n), prefix="k")
    topics.append(ArrayTopic(TOPIC_COUPLING, pairs, ["1"] * len(pairs),
                             "normalised coupling k_i_j = h_ij / sqrt(h_ii h_jj) of the link-side H "
                             "(the motor frame gives the same up to the sign of r_i r_j)", full_rate=False, label="pair"))
    if torques:
        topics += [ArrayTopic(topic, joints, units, description, full_rate=False, label="axis")
                   for _, topic, units, description in torque_series(robot)]
    topics.sort(key=lambda topic: not topic.full_rate)
    return topics

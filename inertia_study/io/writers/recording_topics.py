"""The topics of the MCAP recording: what each carries, the names of its series, their units.

Every topic is a ROS 2 ``sensor_msgs/msg/JointState``, one message per trajectory sample:

* ``/joint_states``: ``position`` = q [rad or m], ``velocity`` = qd [rad/s or m/s]; a true
  joint state (names in every message), readable by any JointState reader.
* ``/joint_accelerations``: ``position`` = qdd [rad/s^2 or m/s^2].
* ``/inertia/link``, ``/inertia/paper``, ``/inertia/motor``: the unique elements of each
  frame (:mod:`inertia_study.analysis.elements`), ``name`` = ``h_1_1, h_1_2, ...``.
* ``/effective_inertia``: motor-side effective inertia per axis, ``name`` = joint names.
* ``/coupling``: ``k_i_j = h_ij / sqrt(h_ii h_jj)`` of the link-side H [-].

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
from inertia_study.model.units import element_units

TOPIC_JOINT_STATES = "/joint_states"
TOPIC_JOINT_ACCELERATIONS = "/joint_accelerations"
TOPIC_INERTIA = "/inertia/{frame}"
TOPIC_EFFECTIVE_INERTIA = "/effective_inertia"
TOPIC_COUPLING = "/coupling"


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


def recording_topics(robot: Robot) -> list[Topic]:
    """Every topic of the recording of ``robot``, in the order of their messages per sample."""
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
    return topics

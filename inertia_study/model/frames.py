"""Named frames of a robot's model: finding one, and the tool frame used when none is named.

A frame is a Pinocchio frame: a placement (rotation, origin) fixed in the body of its parent
joint. The **tool frame** is the frame of the body the model's last joint carries: for a URDF
the last joint's child link (``wrist_3_link`` on the UR5), for a YAML description the last DH
link frame (``link6``); for a robot whose last joint carries no named body, the joint's own
frame. Payloads and external wrenches go there unless another frame is named.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from inertia_study.errors import InertiaStudyError

if TYPE_CHECKING:
    import pinocchio as pin

LISTED = 40  # frames named in an error message at most


class FrameNotFound(InertiaStudyError, KeyError):
    """A frame name the model lacks; the message lists the frames it has."""

    def __init__(self, name: str, frames: list[str], what: str) -> None:
        self.name = name
        self.frames = frames
        listed = ", ".join(frames[:LISTED]) + (f", ... ({len(frames)} in all)" if len(frames) > LISTED else "")
        super().__init__(f"{what} {name!r} is not a frame of the model (frames: {listed})")

    def __str__(self) -> str:  # KeyError would quote the message
        return self.spelled()


@dataclass(frozen=True)
class FramePlacement:
    """Where a frame sits: its parent joint and its placement in that joint's frame.

    Attributes:
        name: the frame's name.
        joint: Pinocchio joint index of the parent joint (0 is the universe).
        rotation: ``(3, 3)`` frame axes in the joint frame.
        translation: ``(3,)`` frame origin in the joint frame [m].

    """

    name: str
    joint: int
    rotation: np.ndarray
    translation: np.ndarray


def frame_names(model: pin.Model) -> list[str]:
    """Every frame of the model except the universe, in model order."""
    return [frame.name for frame in model.frames][1:]


def tool_frame_name(model: pin.Model) -> str:
    """The frame of the body the last joint carries (see the module docstring)."""
    last = model.njoints - 1
    attached = [frame for frame in model.frames if frame.parentJoint == last]
    for wanted in ("BODY", "OP_FRAME"):
        for frame in attached:
            if str(frame.type).endswith(wanted):
                return frame.name
    return model.names[last]


def find_frame(model: pin.Model, name: str | None, *, what: str = "frame") -> FramePlacement:
    """The placement of frame ``name`` (the tool frame when ``None``); :class:`FrameNotFound` otherwise.

    A joint's name also names its frame (the joint frame, after the joint's motion).
    """
    name = tool_frame_name(model) if name is None else name
    names = [frame.name for frame in model.frames]
    if name not in names and name in list(model.names)[1:]:
        return FramePlacement(name=name, joint=int(model.getJointId(name)), rotation=np.eye(3), translation=np.zeros(3))
    if name not in names or name == "universe":
        raise FrameNotFound(name, frame_names(model), what)
    frame = model.frames[names.index(name)]
    placement = frame.placement
    return FramePlacement(name=name, joint=int(frame.parentJoint), rotation=np.array(placement.rotation),
                          translation=np.array(placement.translation))

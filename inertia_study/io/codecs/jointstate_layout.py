"""``sensor_msgs/msg/JointState`` in ROS 2 CDR, laid out once so numpy can fill many at a time.

With fixed names and fixed array lengths every message has the same size and its values sit
at fixed byte offsets. :func:`joint_state_layout` encodes one message (little-endian CDR,
XCDR1 as ROS 2 writes it: the 4-byte encapsulation header, then each primitive aligned to its
own size counted from the end of that header) and returns the bytes with the offsets of the
stamp and of the first double of each array.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from inertia_study.io.codecs.jointstate_cdr import JOINT_STATE, JOINT_STATE_DEFINITION

SCHEMA_NAME = JOINT_STATE
MESSAGE_DEFINITION = JOINT_STATE_DEFINITION  # one definition for the reader and both writers
ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"
ARRAYS = ("position", "velocity", "effort")


@dataclass(frozen=True)
class JointStateLayout:
    """One encoded message and where its variable parts are.

    Attributes:
        template: the payload bytes (encapsulation header included), values zero.
        sec, nanosec: byte offsets of the header stamp fields.
        arrays: byte offset of the first float64 of each non-empty array, by field name.
        lengths: number of values of each array, by field name.

    """

    template: bytes
    sec: int
    nanosec: int
    arrays: dict[str, int]
    lengths: dict[str, int]


class _CdrWriter:
    """Minimal little-endian CDR writer that remembers offsets."""

    def __init__(self) -> None:
        self.data = bytearray(ENCAPSULATION_CDR_LE)

    def align(self, size: int) -> None:
        self.data += b"\0" * (-(len(self.data) - 4) % size)

    def uint32(self, value: int) -> int:
        self.align(4)
        at = len(self.data)
        self.data += struct.pack("<I", value)
        return at

    def string(self, value: str) -> None:
        raw = value.encode()
        self.uint32(len(raw) + 1)
        self.data += raw + b"\0"

    def float64s(self, count: int) -> int:
        if count:
            self.align(8)
        at = len(self.data)
        self.data += b"\0" * (8 * count)
        return at


def joint_state_layout(names: list[str], lengths: dict[str, int], *, frame_id: str = "") -> JointStateLayout:
    """The layout of a JointState with ``names`` and ``lengths[field]`` values per array.

    Args:
        names: the ``name`` list, fixed for every message.
        lengths: values in ``position``, ``velocity`` and ``effort`` (missing means 0).
        frame_id: the header's frame id.

    """
    writer = _CdrWriter()
    sec = writer.uint32(0)
    nanosec = writer.uint32(0)
    writer.string(frame_id)
    writer.uint32(len(names))
    for name in names:
        writer.string(name)
    arrays: dict[str, int] = {}
    for field in ARRAYS:
        count = lengths.get(field, 0)
        writer.uint32(count)
        at = writer.float64s(count)
        if count:
            arrays[field] = at
    return JointStateLayout(
        template=bytes(writer.data),
        sec=sec,
        nanosec=nanosec,
        arrays=arrays,
        lengths={field: lengths.get(field, 0) for field in ARRAYS},
    )

"""``std_msgs/msg/Float64MultiArray`` in ROS 2 CDR, for writing whole chunks with numpy.

A payload (little-endian CDR, primitives aligned to their size from the end of the 4-byte
encapsulation header) is::

    uint32 dim count, then per dimension: string label, uint32 size, uint32 stride
    uint32 data_offset
    float64[] data                     uint32 count, align 8, doubles

The recordings write one dimension (``label``, ``size = stride = m``) and ``m`` doubles; the
names of the ``m`` values are in the channel metadata. Both viewers plot it: Foxglove by
message path (``/topic.data[k]``), rerun's MCAP importer as one scalar series per entry, with
no empty fields beside it (a JointState used as a vector leaves ``velocity`` and ``effort``
empty, which rerun shows as empty panels).

:func:`multiarray_layout` encodes one message with zero values and says where the values
are, in the form :func:`inertia_study.io.codecs.mcap_records.sample_records` lays out.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

FLOAT64_MULTIARRAY = "std_msgs/msg/Float64MultiArray"
CDR_LE = b"\x00\x01\x00\x00"
SEPARATOR = "=" * 80
FLOAT64_MULTIARRAY_DEFINITION = "\n".join([
    "# An array of float64 with its layout (ROS 2 std_msgs/msg/Float64MultiArray).",
    "std_msgs/MultiArrayLayout layout",
    "float64[] data",
    SEPARATOR,
    "MSG: std_msgs/MultiArrayLayout",
    "std_msgs/MultiArrayDimension[] dim",
    "uint32 data_offset",
    SEPARATOR,
    "MSG: std_msgs/MultiArrayDimension",
    "string label",
    "uint32 size",
    "uint32 stride",
    "",
])


@dataclass(frozen=True)
class MultiArrayLayout:
    """One encoded message (values zero) and where its values are, for writing.

    The attributes follow :class:`inertia_study.io.codecs.jointstate_cdr.JointStateLayout`;
    the message has no header stamp (``sec`` and ``nanosec`` are ``None``).

    Attributes:
        template: the payload bytes, values zero.
        arrays: ``{"data": byte offset of the first double}``.
        lengths: ``{"data": m}``.

    """

    template: bytes
    arrays: dict[str, int]
    lengths: dict[str, int]
    sec: None = None
    nanosec: None = None


def _pad(data: bytearray, size: int) -> None:
    data += bytes((-(len(data) - 4)) % size)


def multiarray_layout(m: int, label: str) -> MultiArrayLayout:
    """The layout of a Float64MultiArray of ``m`` values, one dimension called ``label``."""
    data = bytearray(CDR_LE)
    data += struct.pack("<I", 1)
    raw = label.encode("utf-8") + b"\x00"
    data += struct.pack("<I", len(raw)) + raw
    _pad(data, 4)
    data += struct.pack("<III", m, m, 0)  # size, stride, data_offset
    data += struct.pack("<I", m)
    if m:
        _pad(data, 8)
    at = len(data)
    data += bytes(8 * m)
    return MultiArrayLayout(template=bytes(data), arrays={"data": at} if m else {}, lengths={"data": m})

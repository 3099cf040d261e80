"""``sensor_msgs/msg/JointState`` in ROS 2 CDR, encoded and decoded with numpy: the one codec.

A JointState payload (little-endian CDR, XCDR1 as ROS 2 writes it: the 4-byte encapsulation
header :data:`CDR_LE`, then each primitive aligned to its own size counted from the end of
that header) is::

    int32 sec, uint32 nanosec          header.stamp
    string frame_id                    header.frame_id (uint32 length with NUL, bytes, NUL)
    string[] name                      uint32 count, then strings (each aligned to 4)
    float64[] position                 uint32 count, align 8 (if any element), doubles
    float64[] velocity                 same
    float64[] effort                   same

Once the names (and frame id) of a message are known, every other message with the same
bytes there has the same layout, so a batch of them decodes with fixed offsets: a gather of
bytes and a ``view`` as numbers, vectorised over messages. :func:`parse_layout` reads one
payload in Python; :func:`decode` then reads all messages sharing its layout.

Writing is the same in reverse: :func:`joint_state_layout` encodes one message with zero
values and says where the stamp and the arrays are, and whole chunks of messages are filled
at those offsets: :func:`encode` (one row of bytes per message) or the MCAP record rows of
:mod:`inertia_study.io.codecs.mcap_records`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from inertia_study.errors import TrajectoryError

JOINT_STATE = "sensor_msgs/msg/JointState"
CDR_LE = b"\x00\x01\x00\x00"  # the encapsulation header: plain CDR, little-endian
ARRAYS = ("position", "velocity", "effort")
NS = 1_000_000_000
SEPARATOR = "=" * 80
JOINT_STATE_DEFINITION = "\n".join([
    "# The state of a set of torque controlled joints (ROS 2 sensor_msgs/msg/JointState).",
    "std_msgs/Header header",
    "",
    "string[] name",
    "float64[] position",
    "float64[] velocity",
    "float64[] effort",
    SEPARATOR,
    "MSG: std_msgs/Header",
    "builtin_interfaces/Time stamp",
    "string frame_id",
    SEPARATOR,
    "MSG: builtin_interfaces/Time",
    "int32 sec",
    "uint32 nanosec",
    "",
])


@dataclass(frozen=True)
class Layout:
    """Byte layout of JointState payloads that share names, frame id and array sizes.

    Attributes:
        names: the joint names of the message.
        frame_id: ``header.frame_id``.
        length: payload size [bytes].
        key: payload bytes ``[0:4]`` and ``[12:names_end]`` (encapsulation, frame id,
            names): equal for every message of the layout.
        names_end: end of the names block.
        counts: ``((offset, count), ...)`` of the position, velocity and effort sequence
            lengths, checked for every message.
        position: offset of the first position double.
        velocity: offset of the first velocity double, ``None`` when there are none.

    """

    names: tuple[str, ...]
    frame_id: str
    length: int
    key: bytes
    names_end: int
    counts: tuple[tuple[int, int], ...]
    position: int
    velocity: int | None

    @property
    def has_velocity(self) -> bool:
        """Whether the messages carry one velocity per joint."""
        return self.velocity is not None


def _align(offset: int, size: int) -> int:
    """``offset`` rounded up so that ``offset - 4`` is a multiple of ``size``."""
    return offset + (-(offset - 4)) % size


class _Cursor:
    """Sequential reads of one payload, for :func:`parse_layout`."""

    def __init__(self, payload: bytes) -> None:
        self.data, self.offset = payload, 12

    def uint32(self) -> int:
        self.offset = _align(self.offset, 4)
        (value,) = struct.unpack_from("<I", self.data, self.offset)
        self.offset += 4
        return value

    def string(self) -> str:
        size = self.uint32()
        raw = bytes(self.data[self.offset:self.offset + size])
        self.offset += size
        return raw.rstrip(b"\x00").decode("utf-8", errors="replace")

    def doubles(self) -> tuple[int, int | None, int]:
        """``(count, offset of the first double or None, count offset)`` of a float64[]."""
        self.offset = _align(self.offset, 4)
        where = self.offset
        count = self.uint32()
        if count == 0:
            return 0, None, where
        self.offset = _align(self.offset, 8)
        first = self.offset
        self.offset += 8 * count
        return count, first, where


def parse_layout(payload: bytes, context: str = "") -> Layout:
    """The layout of one JointState payload.

    Raises:
        TrajectoryError: not little-endian CDR, cut short, or arrays whose sizes do not
            match the names (``context`` says which message).

    """
    if bytes(payload[:4]) != CDR_LE:
        raise TrajectoryError(f"{context}not a little-endian CDR payload (encapsulation {bytes(payload[:4]).hex()})")
    try:
        cursor = _Cursor(payload)
        frame_id = cursor.string()
        names = tuple(cursor.string() for _ in range(cursor.uint32()))
        names_end = cursor.offset
        (n_pos, pos, pos_at), (n_vel, vel, vel_at), (n_eff, _, eff_at) = (cursor.doubles() for _ in range(3))
    except struct.error:
        raise TrajectoryError(f"{context}JointState payload cut short ({len(payload)} bytes)") from None
    if cursor.offset > len(payload):
        raise TrajectoryError(f"{context}JointState payload cut short ({len(payload)} bytes, needs {cursor.offset})")
    if n_pos != len(names):
        raise TrajectoryError(f"{context}the message has {len(names)} names but {n_pos} positions")
    if n_vel not in (0, len(names)):
        raise TrajectoryError(f"{context}the message has {len(names)} names but {n_vel} velocities")
    return Layout(
        names=names,
        frame_id=frame_id,
        length=len(payload),
        key=bytes(payload[:4]) + bytes(payload[12:names_end]),
        names_end=names_end,
        counts=((pos_at, n_pos), (vel_at, n_vel), (eff_at, n_eff)),
        position=pos if pos is not None else names_end,
        velocity=vel,
    )


def spacing(offsets: np.ndarray) -> int | None:
    """The step between ``offsets`` when they are equally spaced and increasing (at least two), else None."""
    if len(offsets) < 2:
        return None
    step = int(offsets[1] - offsets[0])
    if step > 0 and offsets[-1] - offsets[0] == step * (len(offsets) - 1) and np.all(np.diff(offsets) == step):
        return step
    return None


def byte_rows(buffer: np.ndarray, offsets: np.ndarray, start: int, size: int, *, step: int | None = None) -> tuple[
        np.ndarray, bool]:
    """The ``size`` bytes at ``offsets + start`` of ``buffer``: ``(m, size)`` uint8, and whether it is a view.

    Equally spaced offsets (consecutive records of one size, the usual case; ``step`` says
    so when the caller knows it) give a read-only strided view of the buffer; others (records
    of several sizes interleaved) a copy, taken from a view of every ``size``-byte window
    of the buffer as one opaque item: one row copy per offset. Raises IndexError past the end.
    """
    m = len(offsets)
    if size == 0:
        return np.zeros((m, 0), np.uint8), False
    if step is None and m > 1:
        step = spacing(offsets)
    if step is not None and m > 1:
        first = int(offsets[0]) + start
        if first >= 0 and first + step * (m - 1) + size <= len(buffer):
            rows = np.ndarray(shape=(m, size), dtype=np.uint8, buffer=buffer, offset=first, strides=(step, 1))
            rows.flags.writeable = False
            return rows, True
    return windows(buffer, start, size)[offsets].view(np.uint8).reshape(m, size), False


def windows(buffer: np.ndarray, start: int, size: int) -> np.ndarray:
    """Every ``size``-byte window of ``buffer[start:]`` as one opaque item ``(len - start - size + 1,)``, a view."""
    n = max(len(buffer) - start - size + 1, 0)
    if n == 0:
        return np.empty(0, np.dtype((np.void, size)))
    return np.ndarray(shape=(n,), dtype=np.dtype((np.void, size)), buffer=buffer, offset=start, strides=(1,))


def gather(buffer: np.ndarray, offsets: np.ndarray, start: int, count: int, dtype: str, *, view: bool = False,
           step: int | None = None) -> np.ndarray:
    """``count`` values of ``dtype`` at ``offsets + start`` of a byte ``buffer``: ``(m, count)``.

    The bytes come from :func:`byte_rows` and are read as numbers through a typed view
    (numpy reads unaligned numbers), copied once, never byte by byte; one value per offset
    through a one-dimensional view (numpy's loops then run along the offsets, not along each
    row's few bytes). With ``view``, equally spaced offsets give the read-only strided view
    instead of a copy: for comparisons, not for keeping. ``step``: the offsets are known to
    be equally spaced by it.
    """
    rows, is_view = byte_rows(buffer, offsets, start, np.dtype(dtype).itemsize * count, step=step)
    values = rows.view(dtype)
    if not is_view or view:
        return values
    if count == 1:
        return values[:, 0].copy()[:, None]
    return values.copy()


def same_bytes(buffer: np.ndarray, offsets: np.ndarray, start: int, expected: bytes, *,
               step: int | None = None) -> np.ndarray:
    """Whether the bytes at ``offsets + start`` of ``buffer`` equal ``expected``: ``(m,)``.

    Up to eight bytes are one number per offset; more are compared eight bytes at a time
    (then the rest), row by row only when some differ.
    """
    size = len(expected)
    if size in (1, 2, 4, 8):
        dtype = f"<u{size}"
        return gather(buffer, offsets, start, 1, dtype, view=True, step=step)[:, 0] == np.frombuffer(expected, dtype)[0]
    rows, _ = byte_rows(buffer, offsets, start, size, step=step)
    words = size // 8
    key = np.frombuffer(expected, np.uint8)
    parts = [rows[:, 8 * words:] == key[8 * words:]]
    if words:
        parts.append(rows[:, :8 * words].view("<u8") == key[:8 * words].view("<u8"))
    if all(part.all() for part in parts):
        return np.ones(len(offsets), dtype=bool)
    return np.logical_and.reduce([part.all(axis=1) for part in parts])


def matches(buffer: np.ndarray, offsets: np.ndarray, layout: Layout, *, step: int | None = None) -> np.ndarray:
    """Which payloads at ``offsets`` (all of ``layout.length`` bytes) share ``layout``: ``(m,)``."""
    ok = same_bytes(buffer, offsets, 0, layout.key[:4], step=step)
    if layout.names_end > 12:
        ok &= same_bytes(buffer, offsets, 12, layout.key[4:], step=step)
    for at, count in layout.counts:
        ok &= gather(buffer, offsets, at, 1, "<u4", step=step)[:, 0] == count
    return ok


def decode(buffer: np.ndarray, offsets: np.ndarray, layout: Layout, *, step: int | None = None) -> tuple[
        np.ndarray, np.ndarray, np.ndarray | None]:
    """Decode the payloads at ``offsets`` in ``buffer`` that share ``layout`` (``step``: see :func:`gather`).

    Returns:
        header stamps [ns] ``(m,)``, positions ``(m, k)``, velocities ``(m, k)`` or ``None``.

    """
    k = len(layout.names)
    sec = gather(buffer, offsets, 4, 1, "<i4", step=step)[:, 0].astype(np.int64)
    nanosec = gather(buffer, offsets, 8, 1, "<u4", step=step)[:, 0].astype(np.int64)
    position = gather(buffer, offsets, layout.position, k, "<f8", step=step)
    velocity = gather(buffer, offsets, layout.velocity, k, "<f8", step=step) if layout.velocity is not None else None
    return sec * NS + nanosec, position, velocity


@dataclass(frozen=True)
class JointStateLayout:
    """One encoded message (values zero) and where its variable parts are, for writing.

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
        self.data = bytearray(CDR_LE)

    def align(self, size: int) -> None:
        self.data += bytes(_align(len(self.data), size) - len(self.data))

    def uint32(self, value: int) -> int:
        self.align(4)
        at = len(self.data)
        self.data += struct.pack("<I", value)
        return at

    def string(self, value: str) -> None:
        raw = value.encode("utf-8") + b"\x00"
        self.uint32(len(raw))
        self.data += raw

    def float64s(self, count: int) -> int:
        if count:
            self.align(8)
        at = len(self.data)
        self.data += bytes(8 * count)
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
    for name in ARRAYS:
        count = lengths.get(name, 0)
        writer.uint32(count)
        at = writer.float64s(count)
        if count:
            arrays[name] = at
    return JointStateLayout(template=bytes(writer.data), sec=sec, nanosec=nanosec, arrays=arrays,
                            lengths={name: lengths.get(name, 0) for name in ARRAYS})


def encode(
    stamps: np.ndarray,
    names: tuple[str, ...],
    position: np.ndarray,
    velocity: np.ndarray | None = None,
    *,
    frame_id: str = "",
) -> np.ndarray:
    """JointState payloads ``(T, L)`` uint8, one row of bytes per message.

    Header stamps ``stamps`` [ns] ``(T,)``, positions and velocities ``(T, n)``, no efforts.
    """
    values = {"position": position, "velocity": velocity}
    layout = joint_state_layout(list(names), {k: 0 if v is None else v.shape[1] for k, v in values.items()},
                                frame_id=frame_id)
    out = np.tile(np.frombuffer(layout.template, np.uint8), (len(stamps), 1))
    sec, nanosec = np.divmod(np.asarray(stamps, np.int64), NS)
    out[:, layout.sec:layout.sec + 4] = sec.astype("<i4")[:, None].view(np.uint8)
    out[:, layout.nanosec:layout.nanosec + 4] = nanosec.astype("<u4")[:, None].view(np.uint8)
    for name, at in layout.arrays.items():
        out[:, at:at + 8 * layout.lengths[name]] = np.ascontiguousarray(values[name], "<f8").view(np.uint8)
    return out

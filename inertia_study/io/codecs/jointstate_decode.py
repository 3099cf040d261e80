"""Compiled decoding of one channel's JointState Message records of a chunk, straight into the output blocks.

The numpy route (:func:`.jointstate_cdr.matches` and :func:`.jointstate_cdr.decode`) reads
records of one channel with gathers: on a bag where the JointState topic is interleaved with
other topics every gather is a copy, and the records are first copied out as rows grouped by
size (one Python step per size and per batch). Here one compiled pass (numba, ``nogil``,
cached on disk) walks a chunk's message records, keeps those of one channel, checks each
against one known :class:`.jointstate_cdr.Layout` (payload length, encapsulation, frame id and
names bytes, the three sequence lengths: what :func:`.jointstate_cdr.matches` checks) and
writes its header stamp, log time, positions and velocities into the output arrays: no
temporaries, no copies of records. It writes only when every record of the channel matches;
otherwise it says which did not, and the caller decodes the chunk the numpy way (new layouts,
several layouts in one chunk, a bad message and its error stay that route's).

The values are copied as bytes (8-byte unaligned loads), so they are bit for bit what the
numpy route's typed views give. The byte offsets (where a Message record keeps its channel
id and log time, where its payload starts) come from :mod:`.mcap_records` and the layout from
:mod:`.jointstate_cdr`; this module only loops. It imports numba, so it is imported only when
the reader walks compiled.
"""

from __future__ import annotations

import sys
from functools import lru_cache

import numpy as np
from numba import njit
from numba.extending import intrinsic

from inertia_study.io.codecs.jointstate_cdr import NS, Layout

FULL = -2  # what :func:`decode_channel` says when the outputs have no room for one more record

if sys.byteorder != "little":  # pragma: no cover - every supported platform is little-endian
    raise ImportError("jointstate_decode loads native bytes; MCAP and CDR are little-endian")


@intrinsic
def _load(typingctx, buffer, offset, like):
    """The value of ``like``'s type stored at ``buffer[offset:]`` (a 1-D ``uint8`` array; no alignment needed)."""
    signature = like(buffer, offset, like)

    def codegen(context, builder, sig, args):
        array = context.make_array(sig.args[0])(context, builder, args[0])
        where = builder.gep(array.data, [args[1]])
        loaded = builder.load(builder.bitcast(where, context.get_value_type(sig.return_type).as_pointer()))
        loaded.align = 1
        return loaded

    return signature, codegen


@njit(cache=True, nogil=True, inline="always")
def _same(buffer, at, key, begin, end):
    """Whether ``buffer[at:at + end - begin] == key[begin:end]`` (eight bytes at a time)."""
    j = begin
    while j + 8 <= end:
        if _load(buffer, at + j - begin, np.uint64(0)) != _load(key, j, np.uint64(0)):
            return False
        j += 8
    while j < end:
        if buffer[at + j - begin] != key[j]:
            return False
        j += 1
    return True


@njit(cache=True, nogil=True)
def _decode(buffer, starts, lengths, channel, channel_at, log_at, payload_at, body, key, count_at, counts,
            position_at, velocity_at, header_out, log_out, position_out, velocity_out, capacity):
    """See :func:`decode_channel`; ``position_out``/``velocity_out`` flat ``uint64`` views of the float64 blocks.

    ``capacity``: the records every output has room for.
    """
    k = counts[0]
    found = 0
    bad = -1
    first = np.int64(0)
    step = np.int64(0)
    previous = np.int64(0)
    first_length = np.int64(0)
    even = True
    for r in range(starts.shape[0]):
        at = starts[r]
        if _load(buffer, at + channel_at, np.uint16(0)) != channel:
            continue
        if found == 0:
            first, first_length = at, lengths[r]
        elif found == 1:
            step = at - first
        elif at - previous != step:
            even = False
        if lengths[r] != first_length:
            even = False
        previous = at
        if bad < 0:
            payload = at + payload_at
            if found == capacity:
                return found, FULL, even
            ok = lengths[r] == body
            ok = ok and _same(buffer, payload, key, 0, 4) and _same(buffer, payload + 12, key, 4, key.shape[0])
            for c in range(counts.shape[0]):
                ok = ok and _load(buffer, payload + count_at[c], np.uint32(0)) == counts[c]
            if not ok:
                bad = r
            else:
                sec = np.int64(_load(buffer, payload + 4, np.int32(0)))
                nanosec = np.int64(_load(buffer, payload + 8, np.uint32(0)))
                header_out[found] = sec * NS + nanosec
                log_out[found] = _load(buffer, at + log_at, np.int64(0))
                for j in range(k):
                    position_out[found * k + j] = _load(buffer, payload + position_at + 8 * j, np.uint64(0))
                if velocity_at >= 0:
                    for j in range(k):
                        velocity_out[found * k + j] = _load(buffer, payload + velocity_at + 8 * j, np.uint64(0))
        found += 1
    return found, bad, even


def decode_channel(buffer: np.ndarray, starts: np.ndarray, lengths: np.ndarray, *, channel: int, layout: Layout,
                   channel_at: int, log_at: int, payload_at: int, record_header: int,
                   outputs: tuple[np.ndarray, ...]) -> tuple[int, int, bool]:
    """Decode the Message records of ``channel`` among those at ``starts`` of ``buffer`` (a chunk's records).

    Args:
        buffer: the chunk's records (uint8).
        starts: byte offset of each Message record ``(m,)``, ascending.
        lengths: each one's record length field (body bytes) ``(m,)``.
        channel: the channel id kept.
        layout: the layout every kept record must have.
        channel_at: where a Message record keeps its channel id (u16) [bytes from the record's start].
        log_at: where it keeps its log time (u64) [bytes].
        payload_at: where its payload starts [bytes].
        record_header: bytes of a record's opcode and length (a payload of ``layout.length``
            bytes is then a length field of ``payload_at - record_header + layout.length``).
        outputs: ``(header_ns, log_ns, position, velocity)`` to write into: int64 ``(c,)``,
            int64 ``(c,)``, float64 ``(c, k)`` and ``(c, k)`` (anything, ``(0, k)``, for a
            layout without velocities), C-contiguous; the least ``c`` is how many records fit.

    Returns:
        ``(found, bad, even)``: how many records the channel has; the index in ``starts`` of
        the first that does not match ``layout``, -1 when every one matched and was written
        to rows ``0:found``, or :data:`FULL` when the outputs had room for fewer (``found``
        is then that room: nothing is to be kept); whether they all have one length and
        follow each other at one step.

    """
    header_ns, log_ns, position, velocity = outputs
    k = len(layout.names)
    shapes = [(header_ns, ()), (log_ns, ()), (position, (k,))] + ([(velocity, (k,))] if layout.velocity is not None else [])
    for array, shape in shapes:
        if array.dtype.itemsize != 8 or array.shape[1:] != shape or not array.flags.c_contiguous:
            raise ValueError(f"outputs of 8-byte values, C-contiguous, shaped (c, *{shape}), expected: {array.shape}")
    capacity = min(len(array) for array, _ in shapes)
    key, count_at, counts = _constants(layout)
    found, bad, even = _decode(
        buffer, starts, lengths, np.uint16(channel), channel_at, log_at, payload_at,
        payload_at - record_header + layout.length, key, count_at, counts, layout.position,
        -1 if layout.velocity is None else layout.velocity, header_ns, log_ns,
        position.reshape(-1).view(np.uint64), velocity.reshape(-1).view(np.uint64), capacity)
    return int(found), int(bad), bool(even)


@lru_cache(maxsize=64)
def _constants(layout: Layout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The bytes a layout fixes, the offsets of its sequence lengths and their values, as arrays (once per layout)."""
    return (np.frombuffer(layout.key, np.uint8), np.array([at for at, _ in layout.counts], np.int64),
            np.array([count for _, count in layout.counts], np.uint32))

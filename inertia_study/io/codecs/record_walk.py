"""Compiled loops over length-prefixed records (an MCAP chunk's), for :mod:`.mcap_records`.

A chunk holds records back to back, each a ``u8`` opcode, a ``u64`` little-endian body
length and the body, so where record ``k + 1`` starts is known only once record ``k``'s
length is read: a sequential walk. In Python that is one step per record, which dominated
reading a bag whose JointState topic is interleaved with other topics (record sizes
alternate, so no run of equal sizes can be taken at once). Here the walk is compiled by
numba (cached on disk after the first run) and returns the whole table of records in two
passes over the lengths, tens of millions of records a second.

The record format's numbers (header size, which opcode is a message and its least body
size) belong to :mod:`.mcap_records`, which passes them in; this module only loops. It
imports numba, so it is imported only when a chunk needs it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

COMPLETE = 0  # every byte belongs to a record
OVERRUN = 1  # a record's length runs past the end of the data
SHORT = 2  # a record of the checked opcode with a body shorter than its least size
TRAILING = 3  # fewer bytes than a record header left at the end


@njit(cache=True, nogil=True, inline="always")
def _length(buffer: np.ndarray, position: int, header: int) -> np.int64:
    """The little-endian length field after the opcode at ``position`` (negative when past int64)."""
    value = np.int64(0)
    for k in range(header - 1):
        value |= np.int64(buffer[position + 1 + k]) << np.int64(8 * k)
    return value


@njit(cache=True, nogil=True)
def _walk(buffer: np.ndarray, header: int, opcode: int, least: int) -> tuple[int, int, int]:
    """``(records, status, offset)``: how many whole records, why the walk ended and where."""
    size = buffer.shape[0]
    position = 0
    count = 0
    while position + header <= size:
        length = _length(buffer, position, header)
        if length < 0 or length > size - position - header:
            return count, OVERRUN, position
        if buffer[position] == opcode and length < least:
            return count, SHORT, position
        count += 1
        position += header + int(length)
    return count, (COMPLETE if position == size else TRAILING), position


@njit(cache=True, nogil=True)
def _table(buffer: np.ndarray, count: int, header: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    opcodes = np.empty(count, np.uint8)
    starts = np.empty(count, np.int64)
    lengths = np.empty(count, np.int64)
    position = 0
    for k in range(count):
        length = _length(buffer, position, header)
        opcodes[k] = buffer[position]
        starts[k] = position
        lengths[k] = length
        position += header + int(length)
    return opcodes, starts, lengths


def record_table(buffer: np.ndarray, *, header: int, opcode: int, least: int) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, int, int]:
    """Every whole record of ``buffer`` (uint8): records of ``header`` bytes (opcode, length) and a body.

    Args:
        buffer: the records, back to back.
        header: bytes of a record header (1 opcode byte, then the little-endian length).
        opcode: records with this opcode need a body of at least ``least`` bytes.
        least: that least body size.

    Returns:
        ``(opcodes, starts, lengths, status, offset)``: per whole record its opcode, the byte
        offset of its header and its length field (body bytes), ``(k,)`` each; then
        :data:`COMPLETE`, or why the walk stopped (:data:`OVERRUN`, :data:`SHORT`,
        :data:`TRAILING`) and the byte offset where it did.

    """
    count, status, offset = _walk(buffer, header, opcode, least)
    opcodes, starts, lengths = _table(buffer, count, header)
    return opcodes, starts, lengths, int(status), int(offset)



@njit(cache=True, nogil=True)
def _merged(offsets: np.ndarray, parts: np.ndarray) -> np.ndarray:
    """``offsets`` sorted: a merge of its ``parts`` (``parts[k]:parts[k + 1]``) when each is ascending, else a sort.

    A chunk's MessageIndex records list one channel's offsets each, usually ascending.
    """
    k = parts.shape[0] - 1
    for p in range(k):
        for i in range(parts[p] + 1, parts[p + 1]):
            if offsets[i] < offsets[i - 1]:
                return np.sort(offsets)
    out = np.empty_like(offsets)
    heads = parts[:-1].copy()
    for i in range(out.shape[0]):
        best = -1
        for p in range(k):
            if heads[p] < parts[p + 1] and (best < 0 or offsets[heads[p]] < offsets[heads[best]]):
                best = p
        out[i] = offsets[heads[best]]
        heads[best] += 1
    return out


@njit(cache=True, nogil=True)
def _indexed(buffer: np.ndarray, offsets: np.ndarray, parts: np.ndarray, header: int, opcode: int, least: int):
    """Sorted ``offsets`` (uint64) as records: ``(usable, starts, opcodes, lengths, gaps)``; see :func:`indexed_table`."""
    size = buffer.shape[0]
    starts = _merged(offsets, parts)
    m = starts.shape[0]
    opcodes = np.empty(m, np.uint8)
    lengths = np.empty(m, np.int64)
    table = starts.astype(np.int64)
    if m == 0 or size < header or starts[m - 1] > np.uint64(size - header):
        return False, table, opcodes, lengths, np.zeros(0, np.int64)
    gaps = 0
    bound = 0  # where the previous record ends (the chunk's start for the first)
    for k in range(m):
        at = table[k]
        length = _length(buffer, at, header)
        if length < 0 or length > size:
            return False, table, opcodes, lengths, np.zeros(0, np.int64)
        opcodes[k] = buffer[at]
        if opcodes[k] == opcode and length < least:
            return False, table, opcodes, lengths, np.zeros(0, np.int64)
        lengths[k] = length
        if bound > at:
            return False, table, opcodes, lengths, np.zeros(0, np.int64)  # overlapping records
        gaps += bound != at
        bound = at + header + length
    if bound > size:
        return False, table, opcodes, lengths, np.zeros(0, np.int64)
    gaps += bound != size
    where = np.empty(gaps, np.int64)
    g, bound = 0, 0
    for k in range(m + 1):
        nxt = table[k] if k < m else size
        if bound != nxt:
            where[g] = k
            g += 1
        if k < m:
            bound = table[k] + header + lengths[k]
    return True, table, opcodes, lengths, where


def indexed_table(buffer: np.ndarray, found: list[np.ndarray], *, header: int, opcode: int, least: int) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The records that start at the offsets ``found`` (uint64 arrays, any order) of ``buffer``, checked in one compiled pass.

    Returns ``(starts, opcodes, lengths, gaps)`` sorted by start, ``gaps`` the indices ``k``
    before which bytes lie that no offset names (``k = len(starts)``: after the last record),
    or None when the offsets cannot be records a walk finds: past the end, a length past the
    end, a record of ``opcode`` shorter than ``least``, or records that overlap.
    """
    offsets = np.concatenate(found) if len(found) > 1 else np.ascontiguousarray(found[0])
    parts = np.cumsum([0] + [len(f) for f in found]).astype(np.int64)
    usable, starts, opcodes, lengths, gaps = _indexed(buffer, offsets, parts, header, opcode, least)
    return (starts, opcodes, lengths, gaps) if usable else None

"""Compiled filling of laid-out Message records (:func:`.mcap_records.sample_records`) from a chunk's arrays.

A records buffer holds one row of Message records per sample, every constant byte already in
place (:func:`.mcap_records.filled`); what changes per message is its ``sequence``, its
``log_time`` and ``publish_time`` and its float64 array. numpy writes those field by field
through a structured view, and since a row is an odd number of bytes long every float64 of it
is unaligned: numpy's slow, element-wise path. Here one compiled pass (numba, ``nogil``, so
the study runs beside it) stores every value with an unaligned store of its own width,
little-endian as MCAP and CDR store them on the little-endian machines this runs on. The
byte offsets come from :mod:`.mcap_records`; this module only stores.
"""

from __future__ import annotations

import sys

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

if sys.byteorder != "little":  # pragma: no cover - every supported platform is little-endian
    raise ImportError("record_fill stores native bytes; MCAP and CDR are little-endian")


@intrinsic
def _store(typingctx, buffer, offset, value):
    """``buffer[offset:offset + size of value] = value``'s bytes, for a 1-D ``uint8`` ``buffer`` (no alignment needed)."""
    signature = types.void(buffer, offset, value)

    def codegen(context, builder, sig, args):
        array = context.make_array(sig.args[0])(context, builder, args[0])
        where = builder.gep(array.data, [args[1]])
        stored = builder.store(args[2], builder.bitcast(where, context.get_value_type(sig.args[2]).as_pointer()))
        stored.align = 1
        return context.get_dummy_value()

    return signature, codegen


@njit(cache=True, nogil=True)
def _fill(raw, size, base, times, first_sequence, values, columns, sequence_at, log_time_at, publish_time_at, data_at):
    k = times.shape[0]
    m = columns.shape[0]
    for s in range(k):
        row = base + s * size
        _store(raw, row + sequence_at, np.uint32((first_sequence + s) & 0xFFFFFFFF))
        _store(raw, row + log_time_at, times[s])
        _store(raw, row + publish_time_at, times[s])
        for j in range(m):
            _store(raw, row + data_at + 8 * j, values[s, columns[j]])


def fill_messages(rows: np.ndarray, *, prefix: str, ns: np.ndarray, first_sequence: int | np.ndarray, values: np.ndarray,
                  columns: np.ndarray | None = None, field: str = "data") -> None:
    """Fill message ``prefix`` (``"<topic number>."``) of every row of ``rows`` (a C-contiguous records array).

    Row ``s`` gets ``sequence = (first_sequence + s) mod 2**32``, ``log_time = publish_time =
    ns[s]`` [ns] and the float64 array ``field`` = ``values[s, columns]`` (``values`` ``(k, *)``,
    every column by default): the bytes that assigning those fields writes.
    """
    k = len(rows)
    if k == 0:
        return
    fields = rows.dtype.fields
    if fields is None:
        raise ValueError("a structured records array is expected")
    raw = rows.view(np.uint8).reshape(-1)
    data = np.ascontiguousarray(values, dtype=np.float64).reshape(k, -1)
    columns = np.arange(data.shape[1], dtype=np.int64) if columns is None else np.asarray(columns, dtype=np.int64)
    if len(columns) != fields[f"{prefix}{field}"][0].shape[0] or len(ns) != k:
        raise ValueError(f"{k} rows of {fields[f'{prefix}{field}'][0].shape[0]} values expected, "
                         f"found {len(ns)} times and {len(columns)} columns")
    _fill(raw, rows.dtype.itemsize, 0, np.ascontiguousarray(ns, dtype=np.int64), int(first_sequence), data, columns,
          fields[f"{prefix}sequence"][1], fields[f"{prefix}log_time"][1], fields[f"{prefix}publish_time"][1],
          fields[f"{prefix}{field}"][1])

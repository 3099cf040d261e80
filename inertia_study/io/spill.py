"""H kept between the coupling study's passes in an unlinked temporary file, so it is computed once.

Pass 1 of :func:`~inertia_study.analysis.coupling.study.study_coupling` hands every chunk of H
to a :class:`SpilledInertia` (a chunk sink); pass 2 reads the chunks back instead of computing
H again. Each sample's upper triangle (``n (n + 1) / 2`` float64, 168 bytes for 6 axes) is
written sequentially; the file lives in the page cache, not in the process' memory, and pass 2
reads it chunk by chunk into one reused buffer, so memory stays one chunk whatever the
trajectory length. At most :data:`LIMIT` bytes are kept (the first chunks); pass 2 computes H
for the samples after them: on the virtual machines this was measured on, memory the kernel
hands out afresh costs about 2 ns a byte (the host reclaims what the guest frees), as much as
computing H again for a spill of an hour, and the page cache stays bounded. The numbers are the ones computed: a chunk whose H is not exactly
symmetric (no backend makes one, but the triangle would lose it) or a failed write ends the
spill, and the study computes H again.

When to spill (:func:`spill_inertia`): when the temporary folder (``TMPDIR``, see
:func:`tempfile.gettempdir`; ``/var/tmp`` instead when it is held in memory, a tmpfs) has at
least twice the file's size free; otherwise the study recomputes H, as it does for a range of
a trajectory studied in pieces (``batch``).
"""

from __future__ import annotations

import io
import os
import shutil
import tempfile
from collections.abc import Iterator
from types import TracebackType

import numpy as np
from numba import njit

HEADROOM = 2.0  # spill only when the folder has this many times the file's size free
LIMIT = 256 * 2**20  # bytes kept at most (1.6 M samples of 6 axes, 27 min at 1 kHz); pass 2 computes the rest
RAM_FILE_SYSTEMS = ("tmpfs", "ramfs")  # no spill there by default: the file would be memory


@njit(cache=True, nogil=True)
def _pack(H, out):  # pragma: no cover - compiled
    """Row-major upper triangle of each ``H[t]`` ``(k, n, n)`` into ``out`` ``(k, n (n + 1) / 2)``; whether H is exactly symmetric."""
    k, n, _ = H.shape
    symmetric = True
    for t in range(k):
        m = 0
        for i in range(n):
            for j in range(i, n):
                v = H[t, i, j]
                symmetric &= v == H[t, j, i]
                out[t, m] = v
                m += 1
    return symmetric


@njit(cache=True, nogil=True)
def _unpack(packed, H):  # pragma: no cover - compiled
    """The symmetric ``H`` ``(k, n, n)`` from its packed upper triangles ``(k, n (n + 1) / 2)`` (:func:`_pack`'s inverse)."""
    k, n, _ = H.shape
    for t in range(k):
        m = 0
        for i in range(n):
            for j in range(i, n):
                v = packed[t, m]
                H[t, i, j] = v
                H[t, j, i] = v
                m += 1


def spill_size(n: int, samples: int) -> int:
    """Bytes of the spilled H of ``samples`` samples of an ``n``-axis robot."""
    return samples * (n * (n + 1) // 2) * 8


class SpilledInertia:
    """Chunks of H ``(k, n, n)`` written to an unlinked temporary file during pass 1, read back in pass 2.

    Call it as a chunk sink, ``spill(samples, H)``, with consecutive chunks from sample 0;
    then :meth:`replay` gives them back. Use it as a context manager (or :meth:`close` it) to
    free the file at once.
    """

    def __init__(self, n: int, *, folder: str | None = None, limit: int = LIMIT) -> None:
        self.n = n
        self.limit = limit
        self.folder = folder or tempfile.gettempdir()  # where the file is
        self._file: io.BufferedRandom | None = tempfile.TemporaryFile(dir=self.folder)  # noqa: SIM115 - closed by close()
        self._chunks: list[slice] = []
        self._packed = np.empty((0, n * (n + 1) // 2))
        self._size = 0  # bytes written
        self._full = False  # the limit was reached: the later chunks are not kept

    @property
    def failed(self) -> bool:
        """Whether the spill was given up (a write failed, or H was not exactly symmetric) or closed."""
        return self._file is None

    def _buffer(self, k: int) -> np.ndarray:
        if len(self._packed) < k:
            self._packed = np.empty((k, self.n * (self.n + 1) // 2))
        return self._packed[:k]

    def __call__(self, samples: slice, H: np.ndarray) -> None:
        """Write the chunk ``H`` ``(k, n, n)`` of ``samples`` (the samples after the last chunk's)."""
        if self._file is None or self._full:
            return
        if self._size + spill_size(self.n, len(H)) > self.limit:
            self._full = True  # keep the chunks so far, a prefix: pass 2 computes H for the others
            return
        follows = samples.start == (self._chunks[-1].stop if self._chunks else 0)
        packed = self._buffer(len(H))
        if not (follows and _pack(np.ascontiguousarray(H, dtype=np.float64), packed)):
            self.close()
            return
        try:
            self._file.write(packed.data)
        except OSError:  # the folder filled up since the check: compute H again instead
            self.close()
            return
        self._chunks.append(slice(samples.start, samples.stop))
        self._size += packed.nbytes

    def replay(self) -> Iterator[tuple[slice, np.ndarray]] | None:
        """``(samples, H)`` chunks as written (the array is reused), or None when the spill was given up.

        The chunks from the first up to :attr:`limit` bytes: the study computes H for the rest.
        """
        if self._file is None:
            return None
        if self._file.tell() != self._size:
            self.close()  # not everything reached the file
            return None
        return self._read(self._file)

    def _read(self, file: io.BufferedRandom) -> Iterator[tuple[slice, np.ndarray]]:
        file.flush()
        file.seek(0)
        largest = max((c.stop - c.start for c in self._chunks), default=0)
        H = np.empty((largest, self.n, self.n))
        for chunk in self._chunks:
            k = chunk.stop - chunk.start
            packed = self._buffer(k)
            if file.readinto(packed.data) != packed.nbytes:
                raise OSError(f"temporary file of H: short read at sample {chunk.start}")
            _unpack(packed, H[:k])
            yield chunk, H[:k]

    def close(self) -> None:
        """Delete the file (its space is freed at once: it has no name)."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> SpilledInertia:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None) -> None:
        self.close()


def mount_type(path: str, table: list[list[str]]) -> str:
    """The file system type of the absolute ``path`` by a mount table (``/proc/self/mounts``'s lines, split): '' if none."""
    best, kind = "", ""
    for fields in table:
        if len(fields) < 3:
            continue
        point = fields[1].replace("\\040", " ")
        inside = path == point or path.startswith(point.rstrip("/") + "/")
        if inside and len(point) >= len(best):  # the deepest mount holding it (the last one on ties)
            best, kind = point, fields[2]
    return kind


def ram_backed(folder: str) -> bool:
    """Whether ``folder`` lies on a file system held in memory (tmpfs, ramfs; Linux' mount table), False where unknown."""
    try:
        with open("/proc/self/mounts", encoding="utf-8", errors="replace") as mounts:
            table = [line.split() for line in mounts]
    except OSError:
        return False
    return mount_type(os.path.realpath(folder), table) in RAM_FILE_SYSTEMS


def spill_inertia(n: int, samples: int, *, folder: str | None = None) -> SpilledInertia | None:
    """A :class:`SpilledInertia` for ``samples`` samples of an ``n``-axis robot, or None when no folder has room.

    Room is :data:`HEADROOM` times :func:`spill_size` (at most :data:`LIMIT`) free. ``folder`` is used as given;
    by default the temporary folder (``TMPDIR``, :func:`tempfile.gettempdir`), or ``/var/tmp``
    when that one is held in memory (a tmpfs ``/tmp``: the file would be memory that cannot be
    evicted), and None when neither will do, or a folder cannot be used at all.
    """
    if folder is not None:
        candidates = [folder]
    else:
        candidates = [where for where in (tempfile.gettempdir(), "/var/tmp") if not ram_backed(where)]
    for where in candidates:
        try:
            if shutil.disk_usage(where).free >= HEADROOM * min(spill_size(n, samples), LIMIT):
                return SpilledInertia(n, folder=where)
        except OSError:
            continue
    return None

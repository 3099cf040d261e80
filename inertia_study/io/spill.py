"""H kept between the coupling study's passes in an unlinked temporary file, so it is computed once.

Pass 1 of :func:`~inertia_study.analysis.coupling.study.study_coupling` hands every chunk of H
to a :class:`SpilledInertia` (a chunk sink); pass 2 reads the chunks back instead of computing
H again. Each sample's upper triangle (``n (n + 1) / 2`` float64, 168 bytes for 6 axes; whole
matrices when H is not exactly symmetric, a floating base) is written sequentially; the file
lives in the page cache, not in the process' memory, and pass 2 reads it chunk by chunk into
one reused buffer, so memory stays one chunk whatever the trajectory length. The numbers are
the ones computed; a failed write gives the spill up and the study computes H again.

At most :data:`LIMIT` bytes are kept (the first chunks); pass 2 computes H for the samples
after them. On the virtual machines this was measured on, memory the kernel hands out afresh
costs about 2 ns a byte (the host takes back what the guest frees), about what computing H
again saves for a spill of an hour; and the page cache stays bounded.

When to spill (:func:`spill_inertia`): when the temporary folder (``TMPDIR``, see
:func:`tempfile.gettempdir`; ``/var/tmp`` instead when it is held in memory, a tmpfs) has at
least twice the file's size (at most the limit) free; otherwise the study recomputes H, as it
does for a range of a trajectory studied in pieces (``batch``).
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
        self._square = False  # whole matrices: the first chunk's H was not exactly symmetric
        self._stopped = False  # the later chunks are not kept (the limit, or H no longer symmetric)

    @property
    def failed(self) -> bool:
        """Whether the spill was given up (a write failed) or closed."""
        return self._file is None

    def _buffer(self, k: int) -> np.ndarray:
        if len(self._packed) < k:
            self._packed = np.empty((k, self.n * (self.n + 1) // 2))
        return self._packed[:k]

    def __call__(self, samples: slice, H: np.ndarray) -> None:
        """Write the chunk ``H`` ``(k, n, n)`` of ``samples`` (the samples after the last chunk's).

        Upper triangles when the first chunk's matrices are exactly symmetric (every backend's
        fixed-base H), whole matrices otherwise (a floating base's block of the base rounds
        ``m l_r l_c`` in two orders). A chunk that would pass :attr:`limit`, or lose its lower
        triangle, or not follow the last one, ends the spill: the chunks before it are replayed.
        """
        if self._file is None or self._stopped:
            return
        k = len(H)
        H = np.ascontiguousarray(H, dtype=np.float64)
        data = H.reshape(k, -1)
        if not self._square:
            packed = self._buffer(k)
            if _pack(H, packed):
                data = packed
            elif self._chunks:
                self._stopped = True
                return
            else:
                self._square = True
        if samples.start != (self._chunks[-1].stop if self._chunks else 0) or self._size + data.nbytes > self.limit:
            self._stopped = True  # keep the chunks so far, a prefix: pass 2 computes H for the others
            return
        try:
            self._file.write(data.data)
        except OSError:  # the folder filled up since the check: compute H again instead
            self.close()
            return
        self._chunks.append(slice(samples.start, samples.stop))
        self._size += data.nbytes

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
            into = H[:k] if self._square else self._buffer(k)
            if file.readinto(into.data) != into.nbytes:
                raise OSError(f"temporary file of H: short read at sample {chunk.start}")
            if not self._square:
                _unpack(into, H[:k])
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

"""Large arrays in pages of 4 kB, and their pages put in place ahead.

numpy asks the kernel for huge pages (2 MB) for every array of 4 MB or more. Where the kernel
then compacts memory to find them (transparent huge pages with ``defrag`` set to ``madvise``,
the default on these machines, with a page cache full of the file being read), each huge-page
fault can stall for milliseconds: measured here, 1-3 s of system time for the 400 MB decoded
from an hour of 1 kHz JointState messages, against about 0.3 s for the same memory in small
pages. The study's own chunk-sized arrays, allocated over and over, do better with numpy's huge
pages (the recordings' run took 20 % more CPU without them), so only the arrays as long as the
trajectory, written once, come from here: the readers' decoded values and the derivatives
fitted to them.

It imports nothing from the package: every layer may use it.
"""

from __future__ import annotations

import mmap
import sys

import numpy as np

SMALL_PAGES_FROM = 4 << 20  # [bytes] arrays at least this large from :func:`mapped` (numpy's own huge-page threshold)


def mapped(shape: tuple[int, ...], dtype) -> np.ndarray:
    """``np.empty(shape, dtype)`` in its own anonymous mapping, in pages of 4 kB: see :func:`mapping`."""
    return mapping(shape, dtype)[0]


def mapping(shape: tuple[int, ...], dtype) -> tuple[np.ndarray, mmap.mmap]:
    """An array like ``np.empty(shape, dtype)`` in its own anonymous mapping, in pages of 4 kB; and the mapping.

    numpy asks for huge pages for large arrays; where the kernel then compacts memory to
    find them (``defrag`` set to ``madvise``, a page cache full of the bag), each 2 MB page
    fault stalls for milliseconds: 1-3 s of system time for the 400 MB of an hour at 1 kHz,
    measured here, against about 0.3 s for the small pages' faults (0.2 s put in place
    ahead by :func:`populate`). The mapping is private (a forked process gets its own copy
    on write, as with the heap) and let go with the last array that views it.
    """
    count = int(np.prod(shape))
    memory = mmap.mmap(-1, max(count * np.dtype(dtype).itemsize, 1), flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    return np.frombuffer(memory, dtype, count=count).reshape(shape), memory


POPULATE_BYTES = 4 << 20  # pages of a block put in place ahead of the values written
_POPULATE_WRITE = getattr(mmap, "MADV_POPULATE_WRITE", 23)  # Linux 5.14 and later
_populating = [sys.platform == "linux"]


def populate(memory: mmap.mmap, start: int, end: int) -> int:
    """Put the pages of ``memory[start:end]`` in place in one call (no fault per page); where they now end.

    Where the kernel does not have it, nothing is done (the pages come with their faults).
    """
    end = min(end, len(memory))
    start -= start % mmap.PAGESIZE
    if _populating[0] and end > start:
        try:
            memory.madvise(_POPULATE_WRITE, start, end - start)
        except OSError:
            _populating[0] = False
    return end


def empty(shape: tuple[int, ...], dtype=np.float64) -> np.ndarray:
    """``np.empty(shape, dtype)``, in small pages (:func:`mapped`) from :data:`SMALL_PAGES_FROM` bytes."""
    if int(np.prod(shape)) * np.dtype(dtype).itemsize < SMALL_PAGES_FROM or sys.platform != "linux":
        return np.empty(shape, dtype)
    return mapped(shape, dtype)

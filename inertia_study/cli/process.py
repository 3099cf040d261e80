"""Process-wide settings of the command line.

A study with recordings allocates and frees the same few buffer sizes (a study chunk's
arrays, 0.1-8 MB) on several threads (the study, the recording writers, compression). glibc's allocator
raises its mmap threshold to the largest block freed so far, after which those buffers come
from the heap, whose free space fragments across threads and is not given back: measured
with both recordings of 1 h of 1 kHz UR5 (benchmarks/bench_recordings.py), the process grew
by about 0.15 GB per hour of trajectory. A fixed threshold of 128 kB (glibc's initial one)
keeps every buffer above it in its own mapping, returned to the system when freed.
``analyze`` sets it when it opens recordings, after reading the trajectory: each mapping
costs page faults when touched, which slowed the readers' many small blocks by about 1 s
per hour of a 1 kHz bag, for no gain there.
"""

from __future__ import annotations

MMAP_THRESHOLD = 128 * 1024  # [bytes] glibc's default initial value, kept fixed
_M_MMAP_THRESHOLD = -3  # mallopt parameter (malloc.h)


def fix_heap_threshold() -> bool:
    """Fix glibc's mmap threshold at :data:`MMAP_THRESHOLD`; False where the C library is not glibc."""
    import ctypes

    try:
        libc = ctypes.CDLL("libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD))

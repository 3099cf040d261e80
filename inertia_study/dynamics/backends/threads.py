"""How many threads the compiled kernels use, chosen once per process.

The kernels (numba, ``parallel=True``) split a chunk of samples over threads. Their speed
against a single-threaded reference (a Python loop over ``pin.crba``) depends on the
machine far more than on the code, and measured here (benchmarks/bench_inertia.py, 2-core
machine shared with other jobs) running on every CPU was *slower* than one thread: the two
CPUs are hyperthreads of one core that share its floating-point units, the work is scalar
floating point, and the threads wait at the end of every chunk for the slowest one, which
another process has descheduled. A study with recordings also runs compression and rerun's
encoder on threads of its own, beside the kernel.

So by default the kernels take half the CPUs this process may run on (one on a 2-CPU
machine), and the blocks of a chunk are handed out one at a time (dynamic scheduling), so a
thread held up does not hold the others. ``NUMBA_NUM_THREADS`` set in the environment wins.
"""

from __future__ import annotations

import os

_configured: int | None = None


def available_cpus() -> int:
    """CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        return os.cpu_count() or 1


def default_threads() -> int:
    """``NUMBA_NUM_THREADS`` when set, else half the available CPUs, at least one."""
    given = os.environ.get("NUMBA_NUM_THREADS", "").strip()
    if given.isdigit() and int(given) > 0:
        return int(given)
    return max(1, available_cpus() // 2)


def configure_threads(threads: int | None = None) -> int:
    """Set the kernels' thread count (once, or again when ``threads`` is given); return it."""
    global _configured
    if _configured is not None and threads is None:
        return _configured
    import numba
    from numba.core import config

    count = max(1, min(threads or default_threads(), int(getattr(config, "NUMBA_NUM_THREADS"))))  # noqa: B009 (set at import)
    numba.set_num_threads(count)
    numba.set_parallel_chunksize(1)  # dynamic scheduling: one block (256 samples) at a time
    _configured = count
    return count

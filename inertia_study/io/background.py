"""The writers' threads run behind the study: a lower scheduling priority for each (Linux).

A run with recordings has more runnable threads than a 2-CPU machine has CPUs: the study on
the caller's thread, and the recordings' (series, MCAP compression and writing, rerun's
encoder and file). With equal priorities the scheduler shares the CPUs among them all, so
the study, which the others follow one chunk behind, waits while they run: for an hour of
UR5 with both recordings its compiled kernel took 3.5-3.6 s of wall time for 2.8 s of CPU.
At a nice value 10 above the main thread's, the writers run on the CPU the study leaves them and
still catch up at once when it waits (their queues are bounded, so they cannot fall far
behind): the kernel's wall time is then its CPU time (2.9-3.0 s), and the run 0.5-0.7 s
shorter (benchmarks/bench_recordings.py; docs/recordings.md).

Linux applies ``setpriority(PRIO_PROCESS, tid)`` to one thread, and threads started by it
(rerun's own) inherit the value. Elsewhere the call would lower the whole process, so it is
not made.
"""

from __future__ import annotations

import os
import sys
import threading

BACKGROUND_NICE = 10  # above the process's own nice value (its main thread's), at most 19


def run_behind() -> None:
    """Run the calling thread :data:`BACKGROUND_NICE` behind the process's main thread (Linux only).

    For the first line of a writer thread, or a thread pool's ``initializer``. The same value
    however often it is called, and from whichever thread (a pool started by a writer's
    thread already runs behind); a refusal is ignored.
    """
    if not sys.platform.startswith("linux"):
        return
    tid = threading.get_native_id()
    try:
        behind = min(19, os.getpriority(os.PRIO_PROCESS, os.getpid()) + BACKGROUND_NICE)  # the main thread's id is the pid
        if os.getpriority(os.PRIO_PROCESS, tid) < behind:
            os.setpriority(os.PRIO_PROCESS, tid, behind)
    except OSError:  # a container that forbids it: equal priorities, as before
        pass

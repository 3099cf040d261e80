"""The Dask cluster of a batch: a ``LocalCluster`` sized to the machine, or an existing scheduler."""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from inertia_study.errors import InertiaStudyError

CONNECT_TIMEOUT = 5.0  # [s] to reach a scheduler
WORKERS_TIMEOUT = 60.0  # [s] to wait for the workers asked for on an existing cluster


# Local workers run one CPU-bound task at a time that allocates a chunk's temporaries again and
# again: the statistical profiler (a thread sampling every stack each 10 ms) and glibc's
# aggressive trimming that Dask sets for its nannies (MALLOC_TRIM_THRESHOLD_, which also turns
# off malloc's adaptive mmap threshold, so every large temporary is a fresh mmap) slowed such
# tasks 1.5 to 2 times side by side on a 2-core machine (docs/fleet.md). The event loops'
# health check every 20 ms (``admin.tick``) kept an idle 2-worker cluster at 10 % of a core
# (scheduler, nannies and workers together), 3.6 % at 1 s.
LOCAL_WORKER_CONFIG = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s"}
UNSET_ENVIRON = ("MALLOC_TRIM_THRESHOLD_", "NUMBA_NUM_THREADS")


def start_method() -> str:
    """How a local cluster's nannies start their workers: ``fork`` where it is safe, else ``spawn``.

    A forked worker starts in a tenth of a second with this process' modules already imported
    (a spawned one imports numpy, Pinocchio, Dask and this package again: about a second on
    each core, docs/fleet.md). Forking is used on Linux only, and only from a process without
    threads (:func:`fork_safe`): the command's own process computes nothing before its cluster
    starts. Dask's ``distributed.worker.multiprocessing-method`` set by the user wins.
    """
    import dask

    chosen = dask.config.get("distributed.worker.multiprocessing-method", default="spawn")
    if chosen != "spawn" or not sys.platform.startswith("linux"):
        return chosen
    return "fork" if fork_safe() else "spawn"


def fork_safe() -> bool:
    """Whether this process may fork workers: no thread of its own yet, and none in a library.

    No other Python thread (the forked child would inherit its locks, held or not), numba's
    threading layer not started, and rerun not imported (its threads are not Python's).
    """
    import threading

    parallel = sys.modules.get("numba.np.ufunc.parallel")
    numba_threads = parallel is not None and getattr(parallel, "_is_initialized", True)
    return threading.active_count() == 1 and not numba_threads and "rerun" not in sys.modules


def spawn_environ() -> dict:
    """The environment a nanny gives its worker, less what slows the study's tasks.

    Not ``NUMBA_NUM_THREADS``: a nanny sets these variables in *this* process before it starts
    a worker, and numba refuses a value that differs from its thread pool's once the pool is
    running, in this process or in a worker forked from it (where numba reads the variable
    again when it compiles a kernel the cache lacks). Each task sets its kernels to one thread
    instead (:func:`~inertia_study.io.fleet.tasks.one_thread`).
    """
    import dask

    environ = dask.config.get("distributed.nanny.pre-spawn-environ", default={}) or {}
    return {key: value for key, value in environ.items() if key not in UNSET_ENVIRON}


class ClusterError(InertiaStudyError, ConnectionError):
    """A scheduler that cannot be reached, or a cluster without the workers asked for."""


def machine_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def check_workers(workers: int | None) -> None:
    """Refuse a worker count below 1."""
    if workers is not None and workers < 1:
        raise ClusterError(f"{{workers}} must be at least 1, found {workers}", parameters=("workers",))


@contextmanager
def dask_client(scheduler: str | None = None, *, workers: int | None = None,
                timeout: float = CONNECT_TIMEOUT) -> Iterator[Any]:
    """A ``distributed.Client``, closed (with its local cluster) when the block ends.

    Args:
        scheduler: ``tcp://HOST:PORT`` of a running scheduler; None starts a ``LocalCluster``
            of ``workers`` single-threaded worker processes (default: one per core).
        workers: local workers to start; with ``scheduler``, the workers to wait for.
        timeout: seconds to reach ``scheduler``.

    Raises:
        ClusterError: the scheduler does not answer within ``timeout``, or the workers asked
            for do not join within :data:`WORKERS_TIMEOUT`.

    """
    check_workers(workers)
    import dask
    from distributed import Client, LocalCluster

    cluster = None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=f"{timeout}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError, TypeError) as err:
            text = " ".join(str(err).split())
            raise ClusterError(f"cannot reach the Dask scheduler at {scheduler!r} within {timeout:g} s ({text})") from None
    else:
        count = workers or machine_cores()
        with dask.config.set(LOCAL_WORKER_CONFIG | {"distributed.nanny.pre-spawn-environ": spawn_environ(),
                                                    "distributed.worker.multiprocessing-method": start_method()}):
            cluster = LocalCluster(n_workers=count, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR)
            client = Client(cluster, set_as_default=False)
    try:
        if scheduler is not None and workers:
            try:
                client.wait_for_workers(workers, timeout=WORKERS_TIMEOUT)
            except TimeoutError:
                have = len(client.scheduler_info(n_workers=-1)["workers"])
                raise ClusterError(f"{{workers}} {workers} asked for, but the scheduler at {scheduler} has {have} "
                                   f"after {WORKERS_TIMEOUT:g} s", parameters=("workers",)) from None
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def worker_count(client: Any) -> int:
    """The workers connected to ``client``'s scheduler now."""
    return len(client.nthreads())

"""Time per stage of a run, for ``analyze --profile``: what the next bottleneck is.

Code marks its stages with :func:`stage` (``with stage("H"): ...``); nothing is timed unless
a caller opened :func:`profiling`, so the marks cost one context-variable look-up each. Work
on other threads (compression, file writes) records into the :class:`Stages` its owner
captured with :func:`current` when it was built. Stages on different threads overlap in
time, so their busy times can add up to more than the wall time.

It imports nothing from the package: every layer may mark its stages.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

STAGE_ORDER = ("read", "derivatives", "H", "statistics", "torques", "envelopes", "MCAP encode", "MCAP compress", "MCAP write",
               "rrd encode", "rrd write")


class Stages:
    """Busy seconds and calls per stage name; safe to add to from several threads."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self._lock = threading.Lock()

    def add(self, name: str, seconds: float) -> None:
        """Count ``seconds`` [s] of work in stage ``name``."""
        with self._lock:
            self.seconds[name] = self.seconds.get(name, 0.0) + seconds
            self.calls[name] = self.calls.get(name, 0) + 1

    @contextmanager
    def time(self, name: str) -> Iterator[None]:
        """Time the block as stage ``name``."""
        start = time.perf_counter()
        try:
            yield
        finally:
            self.add(name, time.perf_counter() - start)

    def rows(self) -> list[tuple[str, float, int]]:
        """``(stage, seconds, calls)``, in :data:`STAGE_ORDER`, then any other stage."""
        names = [n for n in STAGE_ORDER if n in self.seconds] + sorted(set(self.seconds) - set(STAGE_ORDER))
        return [(name, self.seconds[name], self.calls[name]) for name in names]


_CURRENT: ContextVar[Stages | None] = ContextVar("inertia_study_stages", default=None)


def current() -> Stages | None:
    """The stages being recorded in this context, if any."""
    return _CURRENT.get()


@contextmanager
def stage(name: str) -> Iterator[None]:
    """Time the block as stage ``name`` when profiling, else do nothing."""
    stages = _CURRENT.get()
    if stages is None:
        yield
        return
    with stages.time(name):
        yield


@contextmanager
def profiling() -> Iterator[Stages]:
    """Record the stages of the block; yields the :class:`Stages`."""
    stages = Stages()
    token = _CURRENT.set(stages)
    try:
        yield stages
    finally:
        _CURRENT.reset(token)

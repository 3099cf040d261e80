"""How long computations report progress without printing: a :class:`Stages` object passed in.

The core never prints (docs/architecture.md); a function with long loops takes
``progress: Stages`` and runs each loop inside ``with progress.stage(name, total) as advance``,
calling ``advance(count)`` as it goes. The command line passes a terminal or plain-text
reporter (:class:`inertia_study.cli.console.Progress`); the default, :data:`SILENT`, does nothing.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from typing import Protocol


class Stages(Protocol):
    """Anything with ``stage(name, total=None, unit="samples")`` yielding ``advance(count)``."""

    def stage(self, name: str, total: int | None = None,
              unit: str = "samples") -> AbstractContextManager[Callable[[int], None]]:
        """A stage of ``total`` units (``None``: unknown); yields ``advance(count)``."""
        ...


class Silent:
    """Reports nothing."""

    @contextmanager
    def stage(self, name: str, total: int | None = None, unit: str = "samples") -> Iterator[Callable[[int], None]]:
        """A stage that reports nothing."""
        yield lambda count: None


SILENT = Silent()

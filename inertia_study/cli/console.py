"""What the commands say while they run, on stderr: progress of long stages and "wrote FILE (SIZE)".

Data (tables, JSON) goes to stdout; everything here goes to stderr, so ``analyze --json >
out.json --mcap run.mcap`` keeps the JSON clean. ``inertia-study --quiet`` silences it all
(warnings and errors still show).

Progress: on a terminal a rich progress bar per stage (stage, samples done, samples/s, ETA);
elsewhere (a pipe, a log file, CI) plain lines, the first once a stage has run for
:data:`PLAIN_DELAY` seconds and then every :data:`PLAIN_INTERVAL` seconds, so short runs print
nothing and long ones leave a readable log.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

PLAIN_DELAY = 2.0  # [s] a stage shorter than this prints no plain progress line
PLAIN_INTERVAL = 10.0  # [s] between plain progress lines


@dataclass
class Settings:
    """Set by the root command's options for one invocation."""

    quiet: bool = False


SETTINGS = Settings()


def human_size(size: int) -> str:
    """``1.23 MB``: decimal units, three significant digits."""
    value = float(size)
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if value < 1000 or unit == "TB":
            return f"{int(value)} {unit}" if unit == "B" else f"{value:.3g} {unit}"
        value /= 1000
    raise AssertionError("unreachable")


def path_size(path: Path) -> tuple[int, int]:
    """``(bytes, files)`` of a file, or of every file under a folder."""
    path = Path(path)
    if path.is_dir():
        files = [p for p in path.rglob("*") if p.is_file()]
        return sum(p.stat().st_size for p in files), len(files)
    return path.stat().st_size, 1


def wrote(path: Path, detail: str = "") -> None:
    """``wrote PATH (SIZE)`` on stderr, ``wrote PATH/ (N files, SIZE)`` for a folder; ``detail`` after a colon."""
    if SETTINGS.quiet:
        return
    size, files = path_size(path)
    what = f"{path}/ ({files} files, {human_size(size)})" if Path(path).is_dir() else f"{path} ({human_size(size)})"
    print(f"wrote {what}" + (f": {detail}" if detail else ""), file=sys.stderr, flush=True)


def _duration(seconds: float) -> str:
    seconds = max(0.0, seconds)
    if seconds < 60:
        return f"{seconds:.0f} s"
    minutes, rest = divmod(int(round(seconds)), 60)
    return f"{minutes} min {rest:02d} s" if minutes < 60 else f"{minutes // 60} h {minutes % 60:02d} min"


def _rate(value: float, unit: str) -> str:
    return f"{value / 1e6:.3g} M {unit}/s" if value >= 1e6 else f"{value / 1e3:.3g} k {unit}/s" if value >= 1e3 else f"{value:.3g} {unit}/s"


class PlainStage:
    """Progress of one stage as plain lines (not a terminal)."""

    def __init__(self, name: str, total: int | None, unit: str, stream: TextIO, clock: Callable[[], float]) -> None:
        self.name, self.total, self.unit, self.stream, self.clock = name, total, unit, stream, clock
        self.done = 0
        self.start = clock()
        self.next_line = self.start + PLAIN_DELAY
        self.printed = False

    def advance(self, count: int) -> None:
        """``count`` more units done; a line when one is due."""
        self.done += count
        now = self.clock()
        if now >= self.next_line:
            self.line(now)
            self.next_line = now + PLAIN_INTERVAL

    def line(self, now: float) -> None:
        """One progress line: done (of total), rate, ETA."""
        elapsed = now - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        text = f"{self.name}: {self.done}"
        if self.total:
            text += f" of {self.total} {self.unit} ({100.0 * self.done / self.total:.0f}%)"
        else:
            text += f" {self.unit}"
        if self.done and rate > 0:
            text += f", {_rate(rate, self.unit)}"
            if self.total:
                text += f", ETA {_duration((self.total - self.done) / rate)}"
        print(text, file=self.stream, flush=True)
        self.printed = True

    def finish(self) -> None:
        """A closing line, if the stage printed any or took longer than :data:`PLAIN_DELAY`."""
        elapsed = self.clock() - self.start
        if self.printed or elapsed >= PLAIN_DELAY:
            rate = f" ({_rate(self.done / elapsed, self.unit)})" if self.done and elapsed > 0 else ""
            print(f"{self.name}: done in {_duration(elapsed)}{rate}", file=self.stream, flush=True)


class Progress:
    """The long stages of one command.

    ``with progress.stage("inertia", total=T) as advance: ... advance(k)``. ``mode``:
    ``"rich"`` (a terminal), ``"plain"`` or ``"off"``; default from ``--quiet`` and whether
    stderr is a terminal.
    """

    def __init__(self, mode: str | None = None, *, stream: TextIO | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.stream = stream or sys.stderr
        if mode is None:
            mode = "off" if SETTINGS.quiet else "rich" if _is_terminal(self.stream) else "plain"
        self.mode, self.clock = mode, clock

    @contextmanager
    def stage(self, name: str, total: int | None = None, unit: str = "samples") -> Iterator[Callable[[int], None]]:
        """A stage; yields ``advance(count)``."""
        if self.mode == "off":
            yield lambda count: None
        elif self.mode == "plain":
            plain = PlainStage(name, total, unit, self.stream, self.clock)
            yield plain.advance
            plain.finish()
        else:
            with self._rich(name, total, unit) as advance:
                yield advance

    @contextmanager
    def _rich(self, name: str, total: int | None, unit: str) -> Iterator[Callable[[int], None]]:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            SpinnerColumn,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )
        from rich.progress import Progress as RichProgress

        if total is None:
            columns = [SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn()]
        else:
            columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn(unit),
                       TextColumn("{task.fields[rate]}"), TextColumn("ETA"), TimeRemainingColumn()]
        with RichProgress(*columns, console=Console(file=self.stream), transient=True) as bar:
            task = bar.add_task(name, total=total, rate="")
            start = self.clock()

            def advance(count: int) -> None:
                bar.advance(task, count)
                elapsed = self.clock() - start
                done = bar.tasks[0].completed
                bar.update(task, rate=_rate(done / elapsed, unit) if elapsed > 0 else "")

            yield advance


def _is_terminal(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False

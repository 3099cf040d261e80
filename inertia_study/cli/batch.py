"""``inertia-study batch``: the study of ``analyze`` and ``report`` over a fleet of recordings, on Dask."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from inertia_study.cli import FLAGS, app, user_errors, warn
from inertia_study.cli.analyze import check_choice
from inertia_study.cli.load_options import PayloadFrame, PayloadOption, payload_robot
from inertia_study.cli.report import (
    Budget,
    BudgetOn,
    Coupling,
    DrivesOption,
    Method,
    Reference,
    StrictLimits,
    TorqueShare,
)
from inertia_study.cli.trajectory_options import End, Fix, Resample, Start, Time, Topic, trajectory_options
from inertia_study.dynamics.backends import BACKENDS, DEFAULT_METHOD
from inertia_study.errors import InertiaStudyError
from inertia_study.io.fleet import SPLIT_SAMPLES


class NothingStudied(InertiaStudyError, ValueError):
    """Every recording of the batch failed."""


def eta_text(seconds: float | None) -> str:
    """``ETA 1 min 5 s``, or ``ETA ?`` before anything is known."""
    if seconds is None:
        return "ETA ?"
    seconds = int(round(seconds))
    return f"ETA {seconds // 60} min {seconds % 60} s" if seconds >= 60 else f"ETA {seconds} s"


def rate_text(rate: float) -> str:
    """``1.23 M samples/s``."""
    if rate >= 1e5:
        return f"{rate / 1e6:.3g} M samples/s"
    return f"{rate / 1e3:.3g} k samples/s" if rate >= 1e3 else f"{rate:.3g} samples/s"


class PlainProgress:
    """One line per recording on stderr (not a terminal: logs, CI)."""

    def __init__(self, total: int) -> None:
        self.width = len(str(total))

    def __call__(self, progress) -> None:
        """Print the line of the recording just finished."""
        row = progress.row
        state = "failed" if row["error"] is not None else f"{row['samples']} samples"
        cached = " (cached)" if progress.done <= progress.cached else ""
        print(f"batch [{progress.done:>{self.width}}/{progress.total}] {row['path']}: {state}{cached}; "
              f"{rate_text(progress.rate)}, {eta_text(progress.eta)}", file=sys.stderr, flush=True)

    def close(self) -> None:
        """Nothing to tidy."""


class BarProgress:
    """A rich progress bar on stderr: recordings done, samples/s, ETA."""

    def __init__(self, total: int) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

        self.progress = Progress(TextColumn("batch"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[rate]}"),
                                 TextColumn("{task.fields[eta]}"), TextColumn("{task.fields[state]}"),
                                 console=Console(stderr=True), transient=False)
        self.task = self.progress.add_task("batch", total=total, rate="", eta="", state="")
        self.started = False  # drawn from the first recording on: no drawing thread while workers are forked

    def __call__(self, progress) -> None:
        """Advance the bar."""
        if not self.started:
            self.progress.start()
            self.started = True
        state = f"{progress.cached} cached, {progress.failed} failed" if progress.cached or progress.failed else ""
        self.progress.update(self.task, completed=progress.done, rate=rate_text(progress.rate),
                             eta=eta_text(progress.eta), state=state)

    def close(self) -> None:
        """Stop drawing."""
        if self.started:
            self.progress.stop()


@app.command("batch")
@user_errors
def batch(
    inputs: Annotated[list[str], typer.Argument(
        help="Recordings: files, folders (searched recursively for .mcap and .csv) or globs (quote them).",
        show_default=False)],
    robot_spec: Annotated[str, typer.Option("--robot",
        help="Name in robots/, example-robot-data name, or .yaml/.urdf/.xml path.", show_default=False)],
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for the tables, summary.json, report and cache.",
                                         show_default=False)],
    drives: DrivesOption = None,
    frame: Annotated[str, typer.Option(help="link | paper | motor.")] = "paper",
    scheduler: Annotated[str | None, typer.Option(
        help="Address of a running Dask scheduler (tcp://HOST:PORT); default: a local cluster.")] = None,
    workers: Annotated[int | None, typer.Option(
        help="Local worker processes (default: one per core); with --scheduler, wait for this many.")] = None,
    split: Annotated[int, typer.Option(
        help="Study a recording longer than this many samples in ranges of about this size, one task each (0: never).")
    ] = SPLIT_SAMPLES,
    progress: Annotated[bool | None, typer.Option(
        "--progress/--plain", help="Progress bar, or one line per recording (default: a bar on a terminal).")] = None,
    torque_share: TorqueShare = 0.01,
    coupling: Coupling = 0.1,
    budget: Budget = 0.05,
    budget_on: BudgetOn = "max",
    reference: Reference = "rated",
    method: Method = DEFAULT_METHOD,
    strict_limits: StrictLimits = False,
    topic: Topic = None,
    fix: Fix = None,
    time: Time = "auto",
    resample: Resample = None,
    start: Start = None,
    end: End = None,
    payload: PayloadOption = None,
    payload_frame: PayloadFrame = None,
) -> None:
    """Study every recording of a fleet on Dask: per-recording table, fleet envelope, couplings, report.

    Each recording gets what `analyze --json` computes (in --frame), its diagonal ratios, largest
    couplings, drive check and recommended simplified model. Results are cached in DIR/cache by content and
    options: a rerun computes only new or changed files. Ctrl-C keeps every finished result.
    """
    from inertia_study.analysis.coupling.metrics import CouplingThresholds
    from inertia_study.analysis.coupling.study import CouplingOptions
    from inertia_study.io.fleet.batch import plan_batch, robot_spec_for, run_batch, write_batch
    from inertia_study.io.fleet.cluster import check_workers
    from inertia_study.io.fleet.tasks import StudySettings
    from inertia_study.io.readers.robots import load_robot
    from inertia_study.model.drives import FRAMES

    check_choice(frame, FRAMES, "--frame")
    check_choice(method, list(BACKENDS), "--method")
    check_workers(workers)
    coupling_options = CouplingOptions(thresholds=CouplingThresholds(torque_share=torque_share, coupling=coupling),
                                       budget=budget, budget_metric=budget_on, reference=reference, series=0)
    if split < 0:
        raise typer.BadParameter(f"must be >= 0 samples, found {split}", param_hint="--split")
    settings = StudySettings(frame=frame, method=method, reading=trajectory_options(topic, fix, time, resample, start, end),
                             coupling=coupling_options, strict_limits=strict_limits, names=dict(FLAGS), split=split)
    base_robot = load_robot(robot_spec, drives=drives)
    robot, _ = payload_robot(base_robot, payload, payload_frame)  # checked here, applied once per worker
    for note in robot.notes:
        warn(note)
    spec = robot_spec_for(robot_spec, drives, base_robot, payload=payload, payload_frame=payload_frame)
    plan = plan_batch(inputs, output, robot=robot, robot_spec=spec, settings=settings)
    bar = progress if progress is not None else sys.stderr.isatty()
    reporter = BarProgress(len(plan.jobs)) if bar else PlainProgress(len(plan.jobs))
    try:
        result = run_batch(plan, scheduler=scheduler, workers=workers, on_progress=reporter)
    finally:
        reporter.close()
    written = write_batch(plan, result)
    for row in result.failed:
        warn(f"skipped: {row['error']}")
    counts = (f"{len(result.rows)} recordings: {result.computed} computed, {result.cache_hits} from the cache, "
              f"{len(result.failed)} failed")
    if len(result.failed) == len(result.rows):
        raise NothingStudied(f"none of the {len(result.rows)} recordings could be studied ({output}/summary.json "
                             "lists each error)")
    files = ", ".join(sorted({str(p.relative_to(output)).split("/")[0] for p in written}))
    print(f"wrote {output}/: {files} ({counts})")

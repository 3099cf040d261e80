"""The outputs of a command: one rule for all of them, checked before any work starts.

Every output (``-o``, ``--mcap``, ``--rrd``, a report folder) follows
:func:`inertia_study.io.writers.outputs.check_output`: an existing file is replaced only with
``--force``; never one of the run's inputs, never a device, pipe or directory. Partial files
left beside an output by a killed run are named in a warning, with what to do about them.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

from inertia_study.errors import OutputError


def run_inputs(robot_spec: str | None, trajectory_file: Path | None, drives: Path | None) -> list[Path]:
    """The input files of a run: trajectory, drives overlay and the robot's files (named, or the program's)."""
    from inertia_study.cli.trajectory_options import robot_choice
    from inertia_study.errors import InertiaStudyError
    from inertia_study.io.readers.robots import shipped_drives, shipped_robots
    from inertia_study.io.resources import DEFAULT_ROBOT

    files = [p for p in (trajectory_file, drives) if p is not None]
    spec = robot_spec
    if trajectory_file is not None:
        try:
            spec = robot_choice(trajectory_file, robot_spec, DEFAULT_ROBOT)[0]
        except InertiaStudyError:  # an unreadable trajectory is reported when it is read
            pass
    if spec:
        shipped = shipped_robots()
        if spec in shipped:
            files.append(shipped[spec])
        elif (overlay := shipped_drives(spec)) is not None:
            files.append(overlay)
        else:
            files.append(Path(spec))
    return files


def check_outputs(outputs: Sequence[Path | None], *, inputs: Iterable[Path | str | None], force: bool) -> None:
    """Refuse any output that cannot be written (before any work starts); warn about stale partial files.

    Raises:
        OutputError: an output that :func:`~inertia_study.io.writers.outputs.check_output`
            refuses, or the same file given for two outputs.

    """
    from inertia_study.io.writers.outputs import check_output

    inputs = list(inputs)
    paths = [Path(p) for p in outputs if p is not None]
    resolved = [check_output(path, inputs=inputs, force=force) for path in paths]
    if len(set(resolved)) < len(resolved):
        raise OutputError(f"{paths[0]}: the same file is given for two outputs")
    warn_stale({path.parent for path in paths})


def warn_stale(folders: Iterable[Path]) -> None:
    """One warning per folder that holds partial files no running process is writing."""
    from inertia_study.cli import warn
    from inertia_study.io.writers.outputs import stale_partials

    for folder in sorted({Path(f) if str(f) else Path(".") for f in folders}):
        stale = stale_partials(folder)
        if not stale:
            continue
        shown = ", ".join(f"{p.name} ({size_text(p)})" for p in stale[:3]) + (", ..." if len(stale) > 3 else "")
        warn(f"{folder}: {len(stale)} partial file(s) left by interrupted runs: {shown}; "
             "`inertia-study recover FILE` turns a partial .mcap or .rrd into a valid recording, "
             "delete the others")


def size_text(path: Path) -> str:
    """The size of a file (or folder) as ``12.3 MB``."""
    try:
        size = sum(p.stat().st_size for p in path.rglob("*")) if path.is_dir() else path.stat().st_size
    except OSError:
        return "?"
    if size < 1000:
        return f"{size} bytes"
    scaled, units = float(size) / 1000, ["kB", "MB", "GB", "TB"]
    while scaled >= 1000 and len(units) > 1:
        scaled, units = scaled / 1000, units[1:]
    return f"{scaled:.1f} {units[0]}"

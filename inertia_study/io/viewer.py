"""Opening a recording in the rerun viewer (a separate process; this returns at once)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from inertia_study.errors import InertiaStudyError

VIEWABLE = (".rrd", ".rbl", ".mcap")


class ViewerError(InertiaStudyError, OSError):
    """A file the viewer cannot open, or a viewer that cannot start."""


def viewer_command(path: Path) -> list[str]:
    """The command that opens ``path`` in the rerun viewer installed with rerun-sdk."""
    return [sys.executable, "-m", "rerun", str(path)]


def open_viewer(path: Path):
    """Start the rerun viewer on an ``.rrd`` or ``.mcap`` file, detached from this process."""
    path = Path(path)
    if path.suffix.lower() not in VIEWABLE:
        raise ViewerError(f"{path}: the viewer opens {', '.join(VIEWABLE)} files, not {path.suffix or 'this file'!r}")
    if not path.is_file():
        raise ViewerError(f"{path}: no such file")
    return launch(viewer_command(path))


def launch(command: list[str]) -> subprocess.Popen:
    """Start ``command`` in its own session (it outlives this process); do not wait for it."""
    try:
        return subprocess.Popen(command, stdin=subprocess.DEVNULL, start_new_session=True)
    except OSError as err:
        raise ViewerError(f"cannot start the rerun viewer: {err.strerror or err}") from err

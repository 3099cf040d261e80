"""Opening a recording in the rerun viewer (a separate process, left running).

The viewer is started detached, listening on localhost only (``--bind 127.0.0.1``: its gRPC
server would otherwise accept connections from the network on port 9876), and watched for
:data:`STARTUP_WAIT` seconds: a viewer that dies at once (no display, a GPU it cannot use) is
reported with the last line it wrote, instead of a success message.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path

from inertia_study.errors import InertiaStudyError

VIEWABLE = (".rrd", ".rbl", ".mcap")
BIND = "127.0.0.1"  # the viewer's own server: this machine only
STARTUP_WAIT = 3.0  # [s] a viewer still running after this is taken to have opened


class ViewerError(InertiaStudyError, OSError):
    """A file the viewer cannot open, or a viewer that cannot start."""


def viewer_command(path: Path) -> list[str]:
    """The command that opens ``path`` in the rerun viewer installed with rerun-sdk, bound to localhost."""
    return [sys.executable, "-m", "rerun", "--bind", BIND, str(path)]


def display_problem(environ: Mapping[str, str] | None = None, platform: str | None = None) -> str | None:
    """Why no window can open here (Linux without ``DISPLAY`` or ``WAYLAND_DISPLAY``), or None."""
    env: Mapping[str, str] = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    if platform.startswith("linux") and not (env.get("DISPLAY") or env.get("WAYLAND_DISPLAY")):
        return "no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    return None


def open_viewer(path: Path, *, wait: float = STARTUP_WAIT) -> subprocess.Popen:
    """Start the rerun viewer on an ``.rrd`` or ``.mcap`` file; raise :class:`ViewerError` if it cannot run."""
    path = Path(path)
    if path.suffix.lower() not in VIEWABLE:
        raise ViewerError(f"{path}: the viewer opens {', '.join(VIEWABLE)} files, not {path.suffix or 'this file'!r}")
    if not path.is_file():
        raise ViewerError(f"{path}: no such file")
    problem = display_problem()
    if problem:
        raise ViewerError(f"cannot open the rerun viewer on {path}: {problem}; copy the file to a machine with a "
                          f"display and run `rerun {path.name}` there")
    return launch(viewer_command(path), wait=wait, what=f"the rerun viewer on {path}")


def launch(command: list[str], *, wait: float = STARTUP_WAIT, what: str = "the rerun viewer") -> subprocess.Popen:
    """Start ``command`` in its own session (it outlives this process); fail if it exits within ``wait`` s."""
    with tempfile.TemporaryFile(mode="w+b") as log:  # its stderr: read if it dies, then dropped
        try:
            process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=log,
                                       start_new_session=True)
        except OSError as err:
            raise ViewerError(f"cannot start {what}: {err.strerror or err}") from err
        try:
            status = process.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            return process  # running: the viewer has opened
        log.seek(0)
        said = last_line(log.read().decode("utf-8", "replace"))
        raise ViewerError(f"{what} exited at once (status {status})" + (f": {said}" if said else ""))


def last_line(text: str) -> str:
    """The last non-empty line of ``text``, without terminal colour codes, shortened to 300 characters."""
    import re

    lines = [re.sub(r"\x1b\[[0-9;]*m", "", line).strip() for line in text.splitlines()]
    lines = [line for line in lines if line]
    return lines[-1][:300] if lines else ""

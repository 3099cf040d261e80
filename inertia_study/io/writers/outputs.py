"""Output files: checked before any work starts, written under a temporary name, renamed at the end.

A file carries its final name only once it is complete: writers open
:class:`AtomicOutput`, write to ``<dir>/.<name>.<random>.partial`` and :meth:`~AtomicOutput.commit`
renames it. On an error the partial file is removed; a killed process leaves it behind (its
complete part stays readable) but never the final name.
"""

from __future__ import annotations

import errno
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from inertia_study.errors import OutputError
from inertia_study.io.writers.textfile import current_umask

PARTIAL_SUFFIX = ".partial"


def check_output(path: Path, *, inputs: Iterable[Path | str | None] = (), force: bool = False) -> Path:
    """Raise :class:`OutputError` unless ``path`` can be written; return it resolved.

    Refused: a missing or unwritable directory, a directory as the path, an existing file
    without ``force``, and a path equal to one of ``inputs`` (even with ``force``).
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise OutputError(f"{path}: output directory {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{path}: output directory {folder} is not writable")
    resolved = path.resolve()
    for source in inputs:
        if source is not None and Path(source).exists() and Path(source).resolve() == resolved:
            raise OutputError(f"{path}: output would overwrite the input file {source}")
    if path.is_dir():
        raise OutputError(f"{path}: is a directory, not a file")
    if path.exists() and not force:
        raise OutputError(f"{path}: already exists (use {{force}} to overwrite)", parameters=("force",))
    return resolved


def write_error(path: Path, err: OSError) -> OutputError:
    """An :class:`OutputError` naming the final path and what the system said."""
    if err.errno == errno.ENOSPC:
        return OutputError(f"{path}: disk full while writing (no space left on device)")
    return OutputError(f"{path}: cannot write: {err.strerror or err}")


class AtomicOutput:
    """A binary file written under a temporary name in the destination's directory.

    Attributes:
        path: the final name.
        partial: the temporary name while writing.
        stream: the open binary file.

    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        try:
            handle, name = tempfile.mkstemp(
                prefix=f".{self.path.name}.", suffix=PARTIAL_SUFFIX, dir=self.path.parent or "."
            )
        except OSError as err:
            raise write_error(self.path, err) from err
        self.partial = Path(name)
        self.stream = os.fdopen(handle, "wb")

    def commit(self) -> None:
        """Close and rename to the final name."""
        try:
            self.stream.close()
            os.chmod(self.partial, 0o666 & ~current_umask())  # mkstemp makes 0600
            os.replace(self.partial, self.path)
        except OSError as err:
            self.abort()
            raise write_error(self.path, err) from err

    def abort(self) -> None:
        """Close and remove the partial file (never raises)."""
        try:
            self.stream.close()
        except OSError:
            pass
        try:
            self.partial.unlink()
        except OSError:
            pass


"""Output files: checked before any work starts, written under a temporary name, renamed at the end.

The one place that writes files atomically. A file carries its final name only once it is
complete: it is written to ``<dir>/.<name>.<random>.partial`` (created exclusively, in the
destination's folder, so the rename cannot cross file systems), flushed to disk
(``fsync``) and renamed over the final name. On an error the partial file is removed; a
killed process leaves it behind (its complete part stays readable) but never the final name.

* :class:`AtomicOutput`: an open binary stream with :meth:`~AtomicOutput.commit` and
  :meth:`~AtomicOutput.abort`, for writers that stream (the recordings).
* :func:`atomic_stream`: the same as a context manager (text or binary).
* :func:`atomic_path`: a partial *path*, for writers that want a file name (a compiler).
* :func:`atomic_folder`: a whole folder built under a partial name (the report).
* :func:`write_text_atomic`: one text file in one call.

:func:`check_output` applies the one rule for every output before any work starts: an
existing file is replaced only when asked (``force``); never one of the run's inputs (same
resolved path or same inode, through symlinks and hard links), never a directory, a device,
a pipe or a socket (outputs are regular files). While a partial file is written its
descriptor holds an exclusive ``flock``; :func:`stale_partials` finds the partial files
beside an output that no running process holds (left by a killed run).
"""

from __future__ import annotations

import errno
import fcntl
import io
import os
import shutil
import stat
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from inertia_study.errors import OutputError

PARTIAL_SUFFIX = ".partial"


def check_output(path: Path, *, inputs: Iterable[Path | str | None] = (), force: bool = False) -> Path:
    """Raise :class:`OutputError` unless ``path`` can be written; return it resolved.

    A missing output folder is fine: the writers create it (and its parents) when they start
    writing, if the nearest folder that exists is writable. Refused: an unwritable folder, a
    file where a folder should be; a path that is one of ``inputs`` (the same resolved path or
    the same inode, even with ``force``); a directory, a device, a pipe or a socket, or a
    symlink to one (even with ``force``); an existing file without ``force``.
    """
    path = Path(path)
    folder = _folder(path)
    existing = nearest_existing(folder)
    if not existing.is_dir():
        raise OutputError(f"{path}: cannot create the output folder {folder}: {existing} is a file")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"{path}: output directory {existing} is not writable")
    for source in inputs:
        if source is not None and same_file(path, Path(source)):
            raise OutputError(f"{path}: output would overwrite the input file {source}")
    try:
        info = os.stat(path)  # follows a symlink: what would be written over
    except OSError:
        return path.resolve()
    if stat.S_ISDIR(info.st_mode):
        raise OutputError(f"{path}: is a directory, not a file")
    if not stat.S_ISREG(info.st_mode):
        raise OutputError(f"{path}: is {file_kind(info.st_mode)}, not a regular file; outputs are written to regular files only")
    if not force:
        raise OutputError(f"{path}: already exists (use {{force}} to overwrite)", parameters=("force",))
    return path.resolve()


def same_file(path: Path, other: Path) -> bool:
    """Whether ``path`` and ``other`` name the same file: equal resolved paths, or the same inode."""
    try:
        if not other.exists():  # a robot name, a file still to be made
            return False
        return path.resolve() == other.resolve() or (path.exists() and os.path.samefile(path, other))
    except (OSError, RuntimeError):  # a missing file, or a symlink loop
        return False


def file_kind(mode: int) -> str:
    """``a character device``, ``a pipe``... for an ``st_mode`` that is not a regular file."""
    for test, name in ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a pipe"), (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a directory")):
        if test(mode):
            return name
    return "not a regular file"


def partial_target(partial: Path) -> Path:
    """The final name a partial file was written for: ``.run.mcap.k2x8_q1a.partial`` -> ``run.mcap``."""
    name = partial.name
    if not (name.startswith(".") and name.endswith(PARTIAL_SUFFIX)):
        return partial
    stem = name[1:-len(PARTIAL_SUFFIX)]
    return partial.with_name(stem.rsplit(".", 1)[0] if "." in stem else stem)


def is_partial(path: Path) -> bool:
    """Whether ``path`` is named as this module names partial files."""
    name = Path(path).name
    return name.startswith(".") and name.endswith(PARTIAL_SUFFIX) and len(name) > len(PARTIAL_SUFFIX) + 1


def in_use(partial: Path) -> bool:
    """Whether a running process still writes ``partial`` (it holds the partial's ``flock``)."""
    try:
        handle = os.open(partial, os.O_RDONLY | os.O_NONBLOCK)
    except OSError:
        return False
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False
    finally:
        os.close(handle)  # also drops the lock just taken
    return False


def stale_partials(folder: Path) -> list[Path]:
    """Partial files and folders in ``folder`` that no running process is writing (left by a killed run)."""
    try:
        names = sorted(os.listdir(folder))
    except OSError:
        return []
    found = [Path(folder) / name for name in names if is_partial(Path(name))]
    return [path for path in found if _plain_entry(path) and not in_use(path)]


def _plain_entry(path: Path) -> bool:
    """A regular file or a folder itself (not a symlink, device or pipe that merely has a partial's name)."""
    try:
        mode = os.lstat(path).st_mode
    except OSError:
        return False
    return stat.S_ISREG(mode) or stat.S_ISDIR(mode)


def _lock(handle: int) -> None:
    """Hold an exclusive ``flock`` on a new partial file while it is written (see :func:`in_use`)."""
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:  # a file system without locks: partials then look stale while written
        pass


def nearest_existing(folder: Path) -> Path:
    """``folder`` or the closest of its parents that exists."""
    folder = Path(folder)
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return folder


def make_folder(path: Path) -> Path:
    """Create the folder that ``path`` goes into (and its parents); return it.

    Raises:
        OSError: it cannot be created (the callers turn it into an :class:`OutputError`).

    """
    folder = _folder(Path(path))
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def write_error(path: Path, err: OSError) -> OutputError:
    """An :class:`OutputError` naming the final path and what the system said."""
    if isinstance(err, OutputError):
        return err
    if err.errno == errno.ENOSPC:
        return OutputError(f"{path}: disk full while writing ({err.strerror or 'no space left on device'})")
    return OutputError(f"{path}: cannot write: {err.strerror or err}")


def current_umask() -> int:
    """The process umask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _folder(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


def _partial_file(path: Path) -> tuple[int, Path]:
    """A new, empty partial file beside ``path`` (its folder created if need be): its descriptor and name."""
    handle, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=PARTIAL_SUFFIX, dir=make_folder(path))
    _lock(handle)
    return handle, Path(name)


def _publish(partial: Path, path: Path, *, mode: int = 0o666) -> None:
    """Give the complete ``partial`` the usual mode and rename it to ``path``; sync the folder."""
    os.chmod(partial, mode & ~current_umask())  # mkstemp and mkdtemp make 0600 / 0700
    os.replace(partial, path)
    try:  # the rename itself reaches the disk with the folder
        folder = os.open(_folder(path), os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(folder)
    except OSError:
        pass
    finally:
        os.close(folder)


def _sync(stream: IO) -> None:
    """Flush ``stream`` and its file to the disk."""
    stream.flush()
    os.fsync(stream.fileno())


class WriteBehind:
    """A binary stream's ``write`` and ``flush`` that hand the file to the disk every ``every`` bytes.

    Without it the operating system writes a recording back when it chooses, often only at
    the final ``fsync`` of :meth:`AtomicOutput.commit`, which then waits for the whole file
    (seconds for an hour of recordings). Syncing on the writing thread as the file grows
    (``fdatasync``, which releases the GIL) keeps that last wait to the tail; it costs the
    writing thread the time the disk takes, while the study computes.
    """

    def __init__(self, stream: IO, *, every: int = 64 << 20) -> None:
        self.stream = stream
        self.every = every
        self._unsynced = 0

    def write(self, data) -> int:
        """Write ``data``; sync the file once ``every`` bytes are unsynced."""
        written = self.stream.write(data)
        self._unsynced += len(data)
        if self._unsynced >= self.every:
            self.stream.flush()
            os.fdatasync(self.stream.fileno())
            self._unsynced = 0
        return written

    def flush(self) -> None:
        """Hand what is written to the operating system."""
        self.stream.flush()


class AtomicOutput:
    """A binary file written under a partial name in the destination's directory.

    Attributes:
        path: the final name.
        partial: the temporary name while writing.
        stream: the open binary file.

    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        try:
            handle, self.partial = _partial_file(self.path)
        except OSError as err:
            raise write_error(self.path, err) from err
        self.stream: IO = os.fdopen(handle, "wb")  # atomic_stream may wrap it in a text layer

    def flush(self) -> None:
        """Hand what is written to the operating system (errors as :class:`OutputError`)."""
        try:
            self.stream.flush()
        except OSError as err:
            raise write_error(self.path, err) from err

    def commit(self) -> None:
        """Flush to disk, close and rename to the final name."""
        try:
            _sync(self.stream)
            self.stream.close()
            _publish(self.partial, self.path)
        except OSError as err:
            self.abort()
            raise write_error(self.path, err) from err

    def abort(self) -> None:
        """Close and remove the partial file (never raises)."""
        try:
            self.stream.close()
        except OSError:
            pass
        self.partial.unlink(missing_ok=True)


@contextmanager
def atomic_stream(path: Path, *, text: bool = False) -> Iterator[IO]:
    """An open partial file, named ``path`` when the block ends without an error.

    Raises:
        OutputError: the file cannot be created or written (the partial file is removed).

    """
    output = AtomicOutput(path)
    stream: IO = output.stream
    if text:
        stream = io.TextIOWrapper(output.stream, encoding="utf-8")
        output.stream = stream  # committed and closed through the wrapper
    try:
        yield stream
    except OSError as err:
        output.abort()
        raise write_error(output.path, err) from err
    except BaseException:
        output.abort()
        raise
    output.commit()


@contextmanager
def atomic_path(path: Path, *, mode: int = 0o666) -> Iterator[Path]:
    """The name of an empty partial file to fill; renamed to ``path`` when the block ends.

    For writers that take a file name rather than a stream. The partial file is synced,
    given ``mode`` (less the umask) and renamed on success, removed on any error.

    Raises:
        OutputError: the partial file cannot be created, synced or renamed.

    """
    path = Path(path)
    try:
        handle, partial = _partial_file(path)  # kept open: its lock says the file is being written
    except OSError as err:
        raise write_error(path, err) from err
    try:
        yield partial
        with open(partial, "rb+") as written:
            os.fsync(written.fileno())
        _publish(partial, path, mode=mode)
    except OSError as err:
        partial.unlink(missing_ok=True)
        raise write_error(path, err) from err
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    finally:
        os.close(handle)


@contextmanager
def atomic_folder(path: Path) -> Iterator[Path]:
    """A partial folder to fill; it replaces the folder ``path`` when the block ends.

    An earlier folder at ``path`` is moved aside first and deleted once the new one is in
    place (restored if the rename fails). The files written in the block are synced.

    Raises:
        OutputError: the folder cannot be created, written or renamed (nothing is left).

    """
    path = Path(path)
    try:
        partial = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=PARTIAL_SUFFIX, dir=make_folder(path)))
        lock = os.open(partial, os.O_RDONLY)
    except OSError as err:
        raise write_error(path, err) from err
    _lock(lock)
    old: Path | None = None
    try:
        yield partial
        for written in sorted(partial.rglob("*")):
            if written.is_file():
                with open(written, "rb+") as handle:
                    os.fsync(handle.fileno())
        if path.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old", dir=_folder(path)))
            os.replace(path, old / path.name)
        _publish(partial, path, mode=0o777)
    except BaseException as err:
        shutil.rmtree(partial, ignore_errors=True)
        if old is not None and (old / path.name).exists() and not path.exists():
            os.replace(old / path.name, path)
        if isinstance(err, OSError):
            raise write_error(path, err) from err
        raise
    finally:
        os.close(lock)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path``; on any failure no file is left under ``path``.

    Raises:
        OutputError: the folder cannot be created or written, or the write fails.

    """
    check_output(path, force=True)
    with atomic_stream(path, text=True) as stream:
        stream.write(text)

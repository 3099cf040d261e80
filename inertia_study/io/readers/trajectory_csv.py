"""Trajectories as CSV: a time column ``t`` [s] and one position column per joint.

Optional columns ``<joint>.qd`` and ``<joint>.qdd`` carry velocities and accelerations; when
absent they are estimated (:func:`inertia_study.trajectory.trajectory.local_polynomial_derivatives`).
Lines starting with ``#`` are comments. Writing them is :mod:`inertia_study.io.writers.trajectory_csv`.

The numbers are parsed by ``pyarrow.csv`` (multi-threaded C++, straight into float64
columns), never by Python. Only when pyarrow refuses the file, or the numbers break a rule,
is the file looked at line by line to say where: pyarrow's streaming reader finds the block
of rows that fails, and only that block is scanned in Python. The same scan handles the
lines pyarrow cannot skip (comments after the header, whitespace-only lines): a file that
has them is read again with them removed.

What is checked, each error one line with the file, the line and the column: UTF-8 text
(a byte-order mark is skipped), the header, a number in every cell, finite values within
:data:`MAX_VALUE`, times within :data:`MAX_TIME` and strictly increasing by at least
:data:`MIN_STEP`, positions that look like degrees on revolute joints, and given velocities
(accelerations) that disagree with the positions' (velocities') derivative.
"""

from __future__ import annotations

import codecs
import csv
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from inertia_study.errors import TrajectoryError, where
from inertia_study.trajectory.recorded import VELOCITY_TOLERANCE, velocity_consistency
from inertia_study.trajectory.trajectory import (
    MAX_TIME,
    MAX_VALUE,
    MIN_STEP,
    Trajectory,
    looks_like_degrees,
    make_trajectory,
)

DEGREE = math.pi / 180.0
LOCATE_BLOCK = 1 << 20  # [bytes] block size of the streaming re-read that finds a bad row
HEADER_LINE_LIMIT = 1 << 20  # [bytes] a longer line before the data is not a CSV header
BOM = codecs.BOM_UTF8


@dataclass(frozen=True)
class Header:
    """The header of a CSV trajectory.

    Attributes:
        columns: the column names, stripped.
        line: the 1-based line the header is on.
        data_start: byte offset of the first line after the header.

    """

    columns: list[str]
    line: int
    data_start: int


def read_header(path: Path) -> Header:
    """The header line (the first line that is neither blank nor a ``#`` comment).

    Raises:
        TrajectoryError: unreadable, not UTF-8 text, or no header line.

    """
    try:
        with path.open("rb") as handle:
            position = 0
            for number in range(1, 1 << 62):
                raw = handle.readline(HEADER_LINE_LIMIT)
                if not raw:
                    break
                if len(raw) == HEADER_LINE_LIMIT and not raw.endswith(b"\n"):
                    raise TrajectoryError(f"{where(path, number)}not a text CSV file (a line of more than "
                                          f"{HEADER_LINE_LIMIT} bytes before any header)")
                text = decode_line(path, number, raw[len(BOM):] if number == 1 and raw.startswith(BOM) else raw)
                position += len(raw)
                if "\r" in text.rstrip("\r\n"):
                    raise TrajectoryError(f"{where(path, number)}lines end in a bare carriage return (CR, classic Mac "
                                          "text): save the file with LF or CRLF line ends")
                if text.strip() and not text.lstrip().startswith("#"):
                    return Header([c.strip() for c in split_row(path, number, text)], number, position)
    except OSError as err:
        raise TrajectoryError(f"{path}: cannot read: {err.strerror or err}") from err
    raise TrajectoryError(f"{path}: empty file (expected a header line starting with 't')")


def decode_line(path: Path, number: int, raw: bytes) -> str:
    """``raw`` as text; an error naming the line and the byte when it is not UTF-8 (or has a NUL)."""
    if b"\x00" in raw:
        raise TrajectoryError(f"{where(path, number)}not a text CSV file (a NUL byte at column {raw.index(0) + 1})")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise TrajectoryError(f"{where(path, number)}not UTF-8 text: byte {raw[err.start]:#04x} at column "
                              f"{err.start + 1} (save the file as UTF-8)") from None


def split_row(path: Path, number: int, text: str) -> list[str]:
    """The cells of one line (``csv`` quoting rules); an error naming the line when it cannot be split."""
    try:
        return next(csv.reader([text]))
    except csv.Error as err:
        raise TrajectoryError(f"{where(path, number)}unreadable line: {err}") from None


def check_columns(path: Path, header: Header, joint_names: tuple[str, ...]) -> None:
    """Raise unless the header has ``t``, every joint, and only known columns, each once."""
    columns, line = header.columns, header.line
    if "t" not in columns:
        raise TrajectoryError(f"{where(path, line)}no time column 't' (columns: {', '.join(columns)})")
    known = {"t"} | set(joint_names)
    known |= {f"{j}.qd" for j in joint_names} | {f"{j}.qdd" for j in joint_names}
    for name in columns:
        if name not in known:
            raise TrajectoryError(
                f"{where(path, line, name)}unknown column {name!r} (expected 't', joint names "
                f"{', '.join(joint_names)}, and optional '<joint>.qd', '<joint>.qdd')"
            )
    if len(set(columns)) != len(columns):
        duplicate = next(c for c in columns if columns.count(c) > 1)
        raise TrajectoryError(f"{where(path, line, duplicate)}duplicate column {duplicate!r}")
    missing = [j for j in joint_names if j not in columns]
    if missing:
        raise TrajectoryError(f"{where(path, line)}missing joint column(s): {', '.join(missing)}")


# -- where the rows are -----------------------------------------------------------------


class Lines:
    """The data lines of a file from ``start`` (a byte offset; its first line is number ``first``).

    Row ``k`` of what pyarrow parsed is the ``k``-th line that is not empty (pyarrow skips
    empty lines, and fails on every other line that is not a row), so rows are found by
    counting newlines with numpy, block by block; no Python loop over lines.
    """

    def __init__(self, path: Path, start: int, first: int) -> None:
        self.path, self.start, self.first = path, start, first

    def find(self, rows: list[int]) -> dict[int, tuple[int, int]]:
        """For each row index, ``(line number, byte offset of the line)`` (rows past the end are left out)."""
        wanted = sorted(set(rows))
        found: dict[int, tuple[int, int]] = {}
        seen, line, offset, line_start = 0, self.first, self.start, self.start  # state before each block
        with self.path.open("rb") as handle:
            handle.seek(self.start)
            while len(found) < len(wanted):
                block = handle.read(1 << 24)
                if not block:
                    break
                raw = np.frombuffer(block, np.uint8)
                ends = np.flatnonzero(raw == 10)  # in the block
                last = len(block) < 1 << 24 and (not ends.size or ends[-1] != len(block) - 1)
                if last:
                    ends = np.append(ends, len(block))  # a last line without a newline
                if not ends.size:
                    offset += len(block)
                    continue
                starts = np.concatenate([[line_start - offset], ends[:-1] + 1])  # may start in an earlier block
                carriage = np.zeros(len(ends), bool)
                inside = ends > np.maximum(starts, 0)
                carriage[inside] = raw[ends[inside] - 1] == 13
                full = (ends - starts - carriage) > 0  # pyarrow skips "" and "\r" lines only
                counts = seen + np.cumsum(full)
                for row in wanted:
                    if row not in found and row < counts[-1]:
                        k = int(np.searchsorted(counts, row + 1))
                        found[row] = (line + k, offset + int(starts[k]))
                seen = int(counts[-1])
                line += len(ends)
                line_start = offset + int(ends[-1]) + 1
                offset += len(block)
        return found

    def text(self, offset: int) -> bytes:
        """The line that starts at byte ``offset`` (without its line end)."""
        with self.path.open("rb") as handle:
            handle.seek(offset)
            return handle.readline().rstrip(b"\r\n")

    def from_offset(self, offset: int, line: int) -> Iterator[tuple[int, bytes]]:
        """``(line number, raw line)`` from byte ``offset`` (line ``line``) to the end."""
        with self.path.open("rb") as handle:
            handle.seek(offset)
            yield from enumerate(handle, start=line)


class CleanedLines:
    """Data lines with comments and blank lines taken out, each with its line number in the file."""

    def __init__(self, kept: list[bytes], numbers: np.ndarray) -> None:
        self.kept, self.numbers = kept, numbers

    def from_row(self, row: int) -> Iterator[tuple[int, bytes]]:
        """``(line number, cleaned line)`` from row ``row`` on."""
        for k in range(row, len(self.kept)):
            yield int(self.numbers[k]), self.kept[k]


class NeedsCleaning(Exception):
    """The data has lines pyarrow cannot skip (comments, whitespace-only lines)."""


def cleaned(path: Path, header: Header) -> CleanedLines:
    """Every data line with its ``#`` comment cut off; blank lines dropped."""
    kept: list[bytes] = []
    numbers: list[int] = []
    with path.open("rb") as handle:
        handle.seek(header.data_start)
        for number, raw in enumerate(handle, start=header.line + 1):
            decode_line(path, number, raw)
            body = raw.split(b"#", 1)[0].strip()
            if body:
                kept.append(body + b"\n")
                numbers.append(number)
    return CleanedLines(kept, np.array(numbers, dtype=np.int64))


# -- parsing ----------------------------------------------------------------------------


def _options(columns: list[str], *, use_threads: bool = True, block_size: int | None = None):
    import pyarrow as pa
    from pyarrow import csv as pacsv

    read = pacsv.ReadOptions(column_names=columns, use_threads=use_threads,
                             **({"block_size": block_size} if block_size else {}))
    convert = pacsv.ConvertOptions(column_types={name: pa.float64() for name in columns}, null_values=[],
                                   strings_can_be_null=False, quoted_strings_can_be_null=False)
    return read, pacsv.ParseOptions(), convert


def _source(path: Path, start: int, lines: CleanedLines | None):
    """What pyarrow reads: the file from the data's first byte, or the cleaned lines."""
    import pyarrow as pa

    if lines is not None:
        return pa.BufferReader(b"".join(lines.kept))
    source = pa.OSFile(str(path))  # not memory-mapped: mapped pages would count as this process's memory
    source.seek(start)
    return source


def parse(path: Path, header: Header, lines: CleanedLines | None = None):
    """The data as a pyarrow table of float64 columns, and the cleaned lines it was read from (or None).

    Raises:
        TrajectoryError: where the data is wrong (:func:`locate`).

    """
    import pyarrow as pa
    from pyarrow import csv as pacsv

    if lines is None and path.stat().st_size <= header.data_start:
        return pa.table({name: pa.array([], pa.float64()) for name in header.columns}), None
    read, parse_options, convert = _options(header.columns)
    try:
        with _source(path, header.data_start, lines) as source:
            return pacsv.read_csv(source, read_options=read, parse_options=parse_options, convert_options=convert), lines
    except (pa.ArrowInvalid, pa.ArrowException) as err:
        failure = str(err).splitlines()[0] if str(err) else type(err).__name__
    return locate(path, header, lines, failure)


def locate(path: Path, header: Header, lines: CleanedLines | None, failure: str):
    """After pyarrow refused the data: the error at the first bad line, or the table without comments.

    pyarrow's streaming reader reads the rows again in blocks of :data:`LOCATE_BLOCK` bytes;
    the rows of the blocks it returns are good, so the first bad row is in the block that
    fails, and only the lines from there are checked in Python.
    """
    import pyarrow as pa
    from pyarrow import csv as pacsv

    read, parse_options, convert = _options(header.columns, use_threads=False, block_size=LOCATE_BLOCK)
    good = 0
    try:
        with _source(path, header.data_start, lines) as source:
            for batch in pacsv.open_csv(source, read_options=read, parse_options=parse_options, convert_options=convert):
                good += batch.num_rows
    except (pa.ArrowInvalid, pa.ArrowException):
        pass
    if lines is not None:
        rows = lines.from_row(good)
    else:
        data = Lines(path, header.data_start, header.line + 1)
        found = data.find([good]).get(good)
        rows = data.from_offset(found[1], found[0]) if found else iter(())
    try:
        problem = first_bad_line(path, header, rows)
    except NeedsCleaning:
        if lines is not None:  # cannot happen: cleaned lines have no comments
            raise
        return parse(path, header, cleaned(path, header))
    raise TrajectoryError(problem or f"{where(path, header.line + 1 + good)}{failure}")


def first_bad_line(path: Path, header: Header, rows: Iterator[tuple[int, bytes]]) -> str | None:
    """The message for the first line of ``rows`` that is not a row of numbers.

    Raises:
        NeedsCleaning: a comment or whitespace-only line comes first (pyarrow reads the
            file once they are removed).

    """
    columns = header.columns
    for number, raw in rows:
        text = decode_line(path, number, raw)
        body = text.rstrip("\r\n")
        if not body:
            continue
        if "#" in body or not body.strip():
            raise NeedsCleaning
        row = split_row(path, number, body)
        if len(row) != len(columns):
            return f"{where(path, number)}expected {len(columns)} values, found {len(row)}"
        for name, cell in zip(columns, row):
            if not is_number(cell):
                return f"{where(path, number, name)}not a number: {cell.strip()!r}"
    return None


def is_number(cell: str) -> bool:
    """Whether pyarrow reads ``cell`` as a float64 (ASCII decimal, ``nan``, ``inf``; no ``_``)."""
    if not cell.isascii() or "_" in cell:
        return False
    try:
        float(cell)
    except ValueError:
        return False
    return True


# -- the numbers ------------------------------------------------------------------------


@dataclass
class Table:
    """The parsed numbers in model order, and how to say where a row is in the file.

    Attributes:
        path, header: the file and its header.
        t: times ``(T,)`` [s].
        matrices: ``""`` (positions), ``".qd"``, ``".qdd"`` -> ``(T, n)`` in model order.
        series: every column of the file by name, a view of ``t`` or of a matrix column.
        lines: the cleaned lines when the file was read without its comments, else None.

    """

    path: Path
    header: Header
    t: np.ndarray
    matrices: dict[str, np.ndarray]
    series: dict[str, np.ndarray]
    lines: CleanedLines | None

    @property
    def rows(self) -> int:
        """Number of data rows."""
        return len(self.t)

    def where(self, row: int, column: str | None = None) -> str:
        """``file:line (column 'x'): `` of a data row."""
        return where(self.path, self.line(row), column)

    def line(self, row: int) -> int:
        """The line number of data row ``row``."""
        if self.lines is not None:
            return int(self.lines.numbers[row])
        return Lines(self.path, self.header.data_start, self.header.line + 1).find([row])[row][0]

    def cell(self, row: int, column: str) -> str:
        """The text of a cell, as written in the file."""
        if self.lines is not None:
            raw = self.lines.kept[row]
        else:
            data = Lines(self.path, self.header.data_start, self.header.line + 1)
            raw = data.text(data.find([row])[row][1])
        cells = next(csv.reader([raw.decode("utf-8", errors="replace").strip()]))
        index = self.header.columns.index(column)
        return cells[index].strip() if index < len(cells) else ""


def to_arrays(path: Path, header: Header, holder: list, joint_names: tuple[str, ...], lines: CleanedLines | None) -> Table:
    """The pyarrow table in ``holder`` (taken out of it) as numpy arrays in model order.

    The table is copied block by block (pyarrow's record batches, one per block of the file
    it parsed), each block's memory released once copied, so the numbers exist about once,
    not twice, at the peak.
    """
    import pyarrow as pa

    pool = pa.default_memory_pool()
    table = holder.pop()
    rows = table.num_rows
    batches = table.to_batches()
    del table
    t = np.empty(rows)
    matrices = {suffix: np.empty((rows, len(joint_names)))
                for suffix in ("", ".qd", ".qdd") if f"{joint_names[0]}{suffix}" in header.columns}
    series: dict[str, np.ndarray] = {"t": t}
    for suffix, matrix in matrices.items():
        series.update({f"{joint}{suffix}": matrix[:, i] for i, joint in enumerate(joint_names)})
    at = 0
    batches.reverse()
    while batches:
        batch = batches.pop()
        for name, column in zip(batch.schema.names, batch.columns):
            series[name][at:at + batch.num_rows] = column.to_numpy(zero_copy_only=False)
        at += batch.num_rows
        del batch, column
        pool.release_unused()  # give the block's memory back now, not at the allocator's leisure
    return Table(path, header, t, matrices, series, lines)


def check_values(table: Table) -> None:
    """Finite values within :data:`MAX_VALUE`, times within :data:`MAX_TIME`, increasing by :data:`MIN_STEP`."""
    for name, values in table.series.items():
        limit = MAX_TIME if name == "t" else MAX_VALUE
        bad = ~(np.abs(values) <= limit)  # NaN too
        if bad.any():
            k = int(np.argmax(bad))
            cell = table.cell(k, name)
            if not math.isfinite(values[k]):
                raise TrajectoryError(f"{table.where(k, name)}value must be finite, found {cell!r}")
            what = "time" if name == "t" else "value"
            raise TrajectoryError(f"{table.where(k, name)}{what} {cell} is beyond the limit of {limit:g}"
                                  + (" s" if name == "t" else "") + " (a float too large to compute with)")
    t = table.t
    if len(t) < 2:
        return
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0)) + 1
        raise TrajectoryError(
            f"{table.where(k, 't')}time must be strictly increasing: sample {k} at t = {t[k]:.9g} s follows "
            f"t = {t[k - 1]:.9g} s (line {table.line(k - 1)})"
        )
    if np.any(steps < MIN_STEP):
        k = int(np.argmax(steps < MIN_STEP)) + 1
        raise TrajectoryError(f"{table.where(k, 't')}a time step of {steps[k - 1]:.3g} s after t = {t[k - 1]:.9g} s "
                              f"is below the least step of {MIN_STEP:g} s")


def check_radians(table: Table, joint_names: tuple[str, ...], revolute: Mapping[str, tuple[float, float]]) -> None:
    """Revolute positions far beyond a full turn and the joint's limits look like degrees: an error."""
    is_revolute = np.array([j in revolute for j in joint_names])
    lower = np.array([revolute.get(j, (-math.inf, math.inf))[0] for j in joint_names])
    upper = np.array([revolute.get(j, (-math.inf, math.inf))[1] for j in joint_names])
    found = looks_like_degrees(table.matrices[""], lower, upper, is_revolute)
    if found is not None:
        k, axis = found
        name = joint_names[axis]
        raise TrajectoryError(
            f"{table.where(k, name)}{table.matrices[''][k, axis]:.6g} on revolute joint {name!r} is far beyond a full "
            f"turn and its limits {lower[axis]:.4g} .. {upper[axis]:.4g} rad: positions are radians (this looks like "
            f"degrees; multiply them by pi/180)"
        )


DERIVATIVES = {  # suffix -> (what it is, the column suffix it is the derivative of, that one's name, unit)
    "qd": ("velocities", "", "positions", "rad/s or m/s"),
    "qdd": ("accelerations", ".qd", "velocities", "rad/s^2 or m/s^2"),
}


def check_derivative(table: Table, joint_names: tuple[str, ...], suffix: str) -> None:
    """Given ``<joint>.<suffix>`` columns must agree with the derivative of the column they derive.

    The check of recorded JointState velocities
    (:func:`inertia_study.trajectory.recorded.velocity_consistency`): integrated over short
    baselines, they must follow the change of what they derive within 10 % plus the noise.
    Units off by a constant factor (deg/s with radians) give a factor that the error names.
    """
    what, of, of_name, unit = DERIVATIVES[suffix]
    t = table.t
    if len(t) < 3:
        return
    for name in joint_names:
        x, v = table.series[f"{name}{of}"], table.series[f"{name}.{suffix}"]
        spread = float(velocity_consistency(t, x[:, None], v[:, None])[0])
        if spread <= 1.0:
            continue
        factor = integral_factor(t, x, v)
        if abs(factor * DEGREE - 1) < 0.05:
            hint = f"; they are {factor:.4g} times too large: degrees while positions are radians?"
        elif abs(factor + 1) < 0.1:
            hint = "; they have the wrong sign"
        elif math.isfinite(factor) and factor != 0:
            hint = f"; they are about {factor:.3g} times the derivative"
        else:
            hint = ""
        raise TrajectoryError(
            f"{where(table.path, table.header.line, f'{name}.{suffix}')}{what} of joint {name!r} disagree with the "
            f"derivative of its {of_name} (their integral strays {spread:.3g} times the allowed "
            f"{VELOCITY_TOLERANCE:g} of the motion){hint} ({what} are in {unit})"
        )


def integral_factor(t: np.ndarray, x: np.ndarray, v: np.ndarray) -> float:
    """The factor ``c`` that best fits ``integral v dt = c dx`` over the whole trajectory (least squares)."""
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    dx = x - x[0]
    scale = float(np.dot(dx, dx))
    return float(np.dot(dx, integral) / scale) if scale > 0 else math.nan


def read_csv_trajectory(
    path: Path,
    joint_names: tuple[str, ...],
    *,
    half_width: int = 3,
    revolute: Mapping[str, tuple[float, float]] | None = None,
) -> Trajectory:
    """Read a CSV trajectory for a robot with ``joint_names``.

    Args:
        path: the CSV file.
        joint_names: the model's joints, in its order (the file's columns may be in any order).
        half_width: half width of the derivative filter's window [samples].
        revolute: the revolute joints and their position limits ``(lower, upper)`` [rad]
            (infinite: none); positions far beyond a full turn and the limits are refused as
            degrees (:func:`inertia_study.trajectory.trajectory.looks_like_degrees`).

    Raises:
        TrajectoryError: the first problem found, with file, line and column.

    """
    header = read_header(path)
    check_columns(path, header, joint_names)
    for suffix in ("qd", "qdd"):
        check_given(path, header, joint_names, suffix)
    arrow_table, lines = parse(path, header)
    holder = [arrow_table]
    del arrow_table
    table = to_arrays(path, header, holder, joint_names, lines)
    if table.rows == 0:
        raise TrajectoryError(f"{where(path, header.line)}a trajectory needs at least 2 samples, found 0 "
                              "(no data lines after the header)")
    check_values(table)
    if table.rows < 2:
        raise TrajectoryError(f"{path}: a trajectory needs at least 2 samples, found {table.rows}")
    if revolute:
        check_radians(table, joint_names, revolute)
    qd, qdd = table.matrices.get(".qd"), table.matrices.get(".qdd")
    if qd is not None:
        check_derivative(table, joint_names, "qd")
        if qdd is not None:
            check_derivative(table, joint_names, "qdd")
    t, q = table.t, table.matrices[""]
    del table
    return make_trajectory(t, q, joint_names, qd=qd, qdd=qdd, source=str(path), half_width=half_width)


def check_given(path: Path, header: Header, joint_names: tuple[str, ...], suffix: str) -> None:
    """``.<suffix>`` columns are given for every joint or for none."""
    names = [f"{j}.{suffix}" for j in joint_names]
    present = [n in header.columns for n in names]
    if any(present) and not all(present):
        absent = [n for n, p in zip(names, present) if not p]
        raise TrajectoryError(f"{where(path, header.line)}give '.{suffix}' for every joint or none; "
                              f"missing {', '.join(absent)}")

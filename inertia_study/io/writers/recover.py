"""Recovering a partial recording left by a killed run: a valid file up to its last complete chunk.

A recording is written under a partial name (:mod:`inertia_study.io.writers.outputs`) and
renamed when complete, so a killed run (``kill -9``, a power cut) leaves
``.run.mcap.k2x8_q1a.partial`` and never ``run.mcap``. What it holds up to the last flush
is sound, but readers refuse it: an MCAP file lacks its summary and footer, an ``.rrd`` its
footer (``rerun rrd verify``: "missing footer"), and the last record is cut short.

* **MCAP**: the complete top-level records are copied as they are (header, schemas,
  channels, metadata, attachments, every chunk that decompresses to its declared size and
  matches its CRC when it has one); each chunk gets freshly computed message indexes, and
  the file a data end, a summary (chunk, metadata and attachment indexes, statistics) and a
  footer. Work is one pass at disk speed, memory one chunk.
* **rerun .rrd**: rerun's own tool copies every complete message into a new file with a
  footer (``rerun rrd filter --continue-on-error``), so the copy is what rerun itself can
  read; the dashboard blueprint, sent when a recording finishes, is not in a partial file.
"""

from __future__ import annotations

import subprocess
import sys
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from inertia_study.errors import InertiaStudyError
from inertia_study.io.codecs.mcap_records import (
    MAGIC,
    UNREADABLE,
    decompress,
    iter_records,
    message_field,
    message_index_of,
    parse_record,
    record_starts,
    require_tested_mcap,
    summary_section,
)
from inertia_study.io.writers.outputs import atomic_path, atomic_stream, in_use, is_partial, partial_target

RRD_MAGICS = (b"RRF2", b"RRF1", b"RRF0")  # rerun's file headers
RECOVERED = ".recovered"


class RecoveryError(InertiaStudyError, ValueError):
    """A file that cannot be recovered (not a recording, still being written, nothing complete in it)."""


@dataclass(frozen=True)
class Recovered:
    """What :func:`recover_recording` wrote.

    Attributes:
        path: the recovered file.
        kind: ``"mcap"`` or ``"rrd"``.
        kept: bytes of the partial file that the recovered one holds (the complete records; MCAP).
        dropped: bytes after them (the cut-short tail; MCAP).
        chunks: complete chunks kept (MCAP), or ``None``.
        messages: messages kept (MCAP), or ``None``.
        end_time: log time of the last message kept [ns since the epoch of the file] (MCAP), or ``None``.
        complete: the partial file held every message (it was killed while writing its summary).

    """

    path: Path
    kind: str
    kept: int | None
    dropped: int | None
    chunks: int | None = None
    messages: int | None = None
    end_time: int | None = None
    complete: bool = False


def recording_kind(path: Path) -> str:
    """``"mcap"`` or ``"rrd"``: from the final name a partial file was written for, else from its first bytes."""
    suffix = partial_target(path).suffix.lower() if is_partial(path) else path.suffix.lower()
    if suffix in (".mcap", ".rrd"):
        return suffix[1:]
    try:
        with open(path, "rb") as handle:
            head = handle.read(len(MAGIC))
    except OSError as err:
        raise RecoveryError(f"{path}: cannot read: {err.strerror or err}") from err
    if head == MAGIC:
        return "mcap"
    if head[:4] in RRD_MAGICS:
        return "rrd"
    raise RecoveryError(f"{path}: not a partial MCAP or rerun recording (it starts with {head[:8]!r})")


def recovered_path(partial: Path) -> Path:
    """Where the recovered file goes by default: ``.run.mcap.x.partial`` -> ``run.recovered.mcap`` beside it."""
    target = partial_target(partial) if is_partial(partial) else partial
    kind = recording_kind(partial)
    stem = target.name[: -len(target.suffix)] if target.suffix.lower() == f".{kind}" else target.name
    return target.with_name(f"{stem}{RECOVERED}.{kind}")


def recover_recording(partial: Path, output: Path) -> Recovered:
    """Write the recoverable part of ``partial`` to ``output`` (atomically; ``partial`` is left as it is).

    Raises:
        RecoveryError: ``partial`` is being written by a running process, is not a
            recording, or holds no complete record.
        OutputError: ``output`` cannot be written.

    """
    partial, output = Path(partial), Path(output)
    if not partial.is_file():
        raise RecoveryError(f"{partial}: no such file")
    if in_use(partial):
        raise RecoveryError(f"{partial}: still being written by a running inertia-study (it holds the file's lock); "
                            "wait for it to finish or stop it first")
    kind = recording_kind(partial)
    return recover_mcap(partial, output) if kind == "mcap" else recover_rrd(partial, output)


class _McapCopy:
    """Copies complete records into ``out`` and keeps the indexes and statistics of the new file."""

    def __init__(self, out) -> None:
        from mcap.records import Statistics

        self.out = out
        self.position = 0
        self.schemas: dict[int, Any] = {}
        self.channels: dict[int, Any] = {}
        self.chunk_indexes: list = []
        self.attachment_indexes: list = []
        self.metadata_indexes: list = []
        self.chunks = 0
        self.statistics = Statistics(attachment_count=0, channel_count=0, channel_message_counts={}, chunk_count=0,
                                     message_count=0, metadata_count=0, message_start_time=0, message_end_time=0,
                                     schema_count=0)

    def write(self, data: bytes) -> None:
        self.out.write(data)
        self.position += len(data)

    def record(self, opcode: int, record: bytes) -> None:
        """Copy one complete top-level record (indexes and statistics are written anew, not copied)."""
        from mcap.opcode import Opcode
        from mcap.records import AttachmentIndex, MetadataIndex

        if opcode in (Opcode.MESSAGE_INDEX, Opcode.CHUNK_INDEX, Opcode.ATTACHMENT_INDEX, Opcode.METADATA_INDEX,
                      Opcode.STATISTICS, Opcode.SUMMARY_OFFSET):
            return
        if opcode == Opcode.CHUNK:
            return self.chunk(record)
        parsed = parse_record(record)
        offset = self.position
        if opcode == Opcode.SCHEMA:
            self.schemas.setdefault(parsed.id, parsed)
        elif opcode == Opcode.CHANNEL:
            self.channels.setdefault(parsed.id, parsed)
        elif opcode == Opcode.METADATA:
            self.metadata_indexes.append(MetadataIndex(offset=offset, length=len(record), name=parsed.name))
        elif opcode == Opcode.ATTACHMENT:
            self.attachment_indexes.append(AttachmentIndex(
                offset=offset, length=len(record), log_time=parsed.log_time, create_time=parsed.create_time,
                data_size=len(parsed.data), name=parsed.name, media_type=parsed.media_type))
        elif opcode == Opcode.MESSAGE:
            buffer, start = np.frombuffer(record, np.uint8), np.zeros(1, dtype=np.int64)
            time = int(message_field(buffer, start, "log_time")[0])
            self.count(time, time, {int(message_field(buffer, start, "channel_id")[0]): 1})
        self.write(record)

    def chunk(self, record: bytes) -> None:
        """Copy a chunk that decompresses whole (and matches its CRC), with message indexes made from its records."""
        from mcap.opcode import Opcode
        from mcap.records import ChunkIndex

        chunk = parse_record(record)
        data = decompress(chunk)  # IncompleteChunk when cut short or corrupt
        raw = data.tobytes()
        if chunk.uncompressed_crc and zlib.crc32(raw) != chunk.uncompressed_crc:
            raise _Corrupt(f"chunk CRC mismatch at byte {self.position}")
        opcodes, starts = record_starts(raw)
        for inner in np.flatnonzero(opcodes != Opcode.MESSAGE):  # schemas and channels may sit in a chunk
            begin = int(starts[inner])
            end = int(starts[inner + 1]) if inner + 1 < len(starts) else len(data)
            parsed = parse_record(data[begin:end].tobytes())
            if opcodes[inner] == Opcode.SCHEMA:
                self.schemas.setdefault(parsed.id, parsed)
            elif opcodes[inner] == Opcode.CHANNEL:
                self.channels.setdefault(parsed.id, parsed)
        starts = starts[opcodes == Opcode.MESSAGE]
        start = self.position
        self.write(record)
        indexes, offsets, counts = message_index_of(data, starts, self.position)
        self.write(indexes)
        self.chunk_indexes.append(ChunkIndex(
            message_start_time=chunk.message_start_time, message_end_time=chunk.message_end_time,
            chunk_start_offset=start, chunk_length=len(record), message_index_offsets=offsets,
            message_index_length=len(indexes), compression=chunk.compression,
            compressed_size=len(chunk.data), uncompressed_size=chunk.uncompressed_size))
        if starts.size:
            self.count(chunk.message_start_time, chunk.message_end_time, counts)
        self.chunks += 1

    def count(self, start: int, end: int, counts: dict[int, int]) -> None:
        stats = self.statistics
        stats.message_start_time = start if stats.message_count == 0 else min(stats.message_start_time, start)
        stats.message_end_time = max(stats.message_end_time, end)
        for channel_id, count in counts.items():
            stats.channel_message_counts[channel_id] = stats.channel_message_counts.get(channel_id, 0) + count
            stats.message_count += count

    def finish(self) -> None:
        """Write the data end, the summary and the footer."""
        stats = self.statistics
        stats.schema_count, stats.channel_count, stats.chunk_count = len(self.schemas), len(self.channels), self.chunks
        stats.metadata_count, stats.attachment_count = len(self.metadata_indexes), len(self.attachment_indexes)
        for channel_id in self.channels:
            stats.channel_message_counts.setdefault(channel_id, 0)
        self.write(summary_section(
            self.position, schemas=list(self.schemas.values()), channels=list(self.channels.values()),
            statistics=stats, chunk_indexes=self.chunk_indexes, attachment_indexes=self.attachment_indexes,
            metadata_indexes=self.metadata_indexes))


class _Corrupt(Exception):
    """A record that is complete in length but whose contents are damaged."""


def recover_mcap(partial: Path, output: Path) -> Recovered:
    """The MCAP part of :func:`recover_recording`: complete records copied, indexes and summary made anew."""
    from mcap.opcode import Opcode

    require_tested_mcap()
    size = partial.stat().st_size
    kept, complete = len(MAGIC), False
    with open(partial, "rb") as source:
        if source.read(len(MAGIC)) != MAGIC:
            raise RecoveryError(f"{partial}: not an MCAP file (no MCAP magic at the start)")
        with atomic_stream(output) as out:
            copy = _McapCopy(out)
            copy.write(MAGIC)
            for opcode, _, record in iter_records(source, size):
                if opcode in (Opcode.DATA_END, Opcode.FOOTER):
                    complete = True  # the data section is whole: every message is in
                    break
                try:
                    copy.record(opcode, record)
                except (*UNREADABLE, _Corrupt):
                    break  # damaged from here on: keep what came before
                kept += len(record)
            if not copy.chunks and not copy.statistics.message_count:
                raise RecoveryError(f"{partial}: no complete chunk to recover ({size} bytes; the run was killed before "
                                    "its first chunk was written)")
            copy.finish()
    stats = copy.statistics
    return Recovered(output, "mcap", kept=kept, dropped=size - kept, chunks=copy.chunks,
                     messages=stats.message_count, end_time=stats.message_end_time, complete=complete)


def recover_rrd(partial: Path, output: Path) -> Recovered:
    """The rerun part of :func:`recover_recording`: rerun's own tool copies every complete message."""
    with atomic_path(output) as target:
        command = [sys.executable, "-m", "rerun", "rrd", "filter", "--continue-on-error", str(partial), "-o", str(target)]
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=RRD_TIMEOUT, stdin=subprocess.DEVNULL)
        except (OSError, subprocess.TimeoutExpired) as err:
            raise RecoveryError(f"{partial}: rerun could not copy the recording: {err}") from err
        if done.returncode != 0 or target.stat().st_size <= len(RRD_MAGICS[0]):
            reason = next((line for line in reversed(done.stderr.splitlines()) if line.strip()), "no output")
            raise RecoveryError(f"{partial}: rerun could not copy the recording: {_plain(reason)}")
        if not _recordings(target):
            raise RecoveryError(f"{partial}: no complete message to recover (the run was killed before its first flush)")
    return Recovered(output, "rrd", kept=None, dropped=None)


def _recordings(path: Path) -> list:
    """The recording stores rerun finds in ``path``."""
    import warnings

    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return list(RrdReader(str(path)).recordings())
        except (RuntimeError, ValueError, OSError):
            return []


RRD_TIMEOUT = 3600.0  # [s] rerun copies at disk speed; a bound all the same


def _plain(line: str) -> str:
    """A log line of rerun's without its colour codes."""
    import re

    return re.sub(r"\x1b\[[0-9;]*m", "", line).strip()

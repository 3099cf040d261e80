"""An MCAP writer for many messages at once: chunks of message records built with numpy.

The stock ``mcap.writer.Writer`` packs every message with ``struct`` (16-21 us each here);
a 1 h, 1 kHz study has tens of millions. This writer takes a chunk's message records
already laid out (a contiguous byte buffer, see
:func:`inertia_study.io.codecs.mcap_records.sample_records`) with the byte offset of each
message per channel. The records are framed by :mod:`inertia_study.io.codecs.mcap_records`
(the chunk, its message indexes, the summary section); header, schemas, channels, metadata
and attachments are mcap's own record classes (``mcap.records``).

Layout of the file: magic, Header, Schemas and Channels (in the data section, outside the
chunks, so every complete chunk is decodable when a run is killed), Metadata, Attachments,
then Chunks each followed by its MessageIndex records, DataEnd, the summary (schemas,
channels, statistics, chunk, attachment and metadata indexes, summary offsets), Footer, magic.

Chunks are compressed with zstd (with the zstd frame checksum; the MCAP chunk CRC is 0,
"not computed", which the spec allows) on one worker thread, in order, while the caller
builds the next chunk; each chunk is flushed to the operating system once written.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Protocol

import numpy as np
import zstandard
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)

from inertia_study.io.background import run_behind
from inertia_study.io.codecs.mcap_records import (
    MAGIC,
    chunk_header,
    message_index_records,
    record_bytes,
    require_tested_mcap,
    summary_section,
)

ZSTD_LEVEL = -3
MAX_PENDING = 4  # chunks queued for the writer before add_chunk waits
COMPRESSION_THREADS = 2


class ByteStream(Protocol):
    """Where the file's bytes go: a binary file, or a wrapper of one with ``write`` and ``flush``."""

    def write(self, data: Any, /) -> int:
        """Write ``data`` (bytes or a buffer)."""

    def flush(self) -> None:
        """Hand what is written to the operating system."""


class BulkMcapWriter:
    """Writes an MCAP file whose messages arrive as whole chunks of records.

    Every operation is queued, in order, to one worker thread that owns the stream; an
    error there (a full disk) is raised by the next :meth:`add_chunk`, :meth:`wait` or
    :meth:`finish`.

    Args:
        stream: a binary file open for writing, positioned at 0.
        level: zstd compression level.

    """

    def __init__(self, stream: ByteStream, *, level: int = ZSTD_LEVEL) -> None:
        require_tested_mcap()
        from inertia_study.stages import current

        self._stages = current()  # this writer's threads record their busy time there (analyze --profile)
        self._stream = stream
        self._position = 0
        self._level = level
        self._local = threading.local()  # a zstd compressor per compression thread
        self._compression = ThreadPoolExecutor(max_workers=COMPRESSION_THREADS, thread_name_prefix="mcap-zstd",
                                               initializer=run_behind)
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mcap-writer", initializer=run_behind)
        self._pending: deque[Future] = deque()
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._statistics = Statistics(
            attachment_count=0, channel_count=0, channel_message_counts={}, chunk_count=0,
            message_count=0, metadata_count=0, message_start_time=0, message_end_time=0, schema_count=0,
        )

    # -- queueing -------------------------------------------------------------------------

    def _submit(self, function, *args: Any) -> Future:
        while len(self._pending) >= MAX_PENDING:
            self._pending.popleft().result()
        future = self._executor.submit(function, *args)
        self._pending.append(future)
        return future

    def wait(self) -> None:
        """Block until everything queued is written; raise the first error."""
        while self._pending:
            self._pending.popleft().result()

    def close(self) -> None:
        """Stop the worker without finishing the file (after an error)."""
        for future in self._pending:
            future.cancel()
        self._executor.shutdown(wait=True, cancel_futures=True)
        self._compression.shutdown(wait=True, cancel_futures=True)
        self._pending.clear()

    # -- worker side ----------------------------------------------------------------------

    def _write(self, data: bytes | memoryview) -> None:
        self._stream.write(data)
        self._position += len(data)

    def _write_record(self, record: McapRecord) -> tuple[int, int]:
        data = record_bytes(record)
        offset = self._position
        self._write(data)
        return offset, len(data)

    # -- records --------------------------------------------------------------------------

    def start(self, *, profile: str, library: str) -> None:
        """Write the magic and the Header record."""
        def job() -> None:
            self._write(MAGIC)
            self._write_record(Header(profile=profile, library=library))
        self._submit(job)

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Write a Schema record; return its id."""
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._statistics.schema_count += 1
        self._submit(self._write_record, schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        """Write a Channel record; return its id."""
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata=dict(metadata))
        self._channels.append(channel)
        self._statistics.channel_count += 1
        self._statistics.channel_message_counts[channel.id] = 0
        self._submit(self._write_record, channel)
        return channel.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write a Metadata record (values must be ``str``) and index it."""
        record = Metadata(name=name, metadata=dict(data))
        self._statistics.metadata_count += 1

        def job() -> None:
            offset, length = self._write_record(record)
            self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))
        self._submit(job)

    def add_attachment(self, name: str, media_type: str, data: bytes, *, log_time: int = 0, create_time: int = 0) -> None:
        """Write an Attachment record and index it."""
        record = Attachment(create_time=create_time, log_time=log_time, name=name, media_type=media_type, data=data)
        self._statistics.attachment_count += 1

        def job() -> None:
            offset, length = self._write_record(record)
            self._attachment_indexes.append(AttachmentIndex(
                offset=offset, length=length, create_time=create_time, log_time=log_time,
                data_size=len(data), name=name, media_type=media_type,
            ))
        self._submit(job)

    def add_chunk(self, parts: Sequence[np.ndarray], log_times: np.ndarray | dict[int, np.ndarray],
                  offsets: dict[int, np.ndarray]) -> Future:
        """Queue one chunk: compress, write it with its message indexes, flush.

        Args:
            parts: contiguous ``uint8`` buffers whose concatenation is the chunk's Message
                records; they must not change until the returned future is done.
            log_times: ``log_time`` of each sample's messages ``(k,)`` [ns], non-decreasing;
                or per channel id, when channels have different numbers of messages.
            offsets: for every channel id, the byte offset in the records of each of its
                messages ``(k,)``; message s of every channel has ``log_times[s]``.

        """
        stats = self._statistics
        if isinstance(log_times, dict):
            runs = [times for times in log_times.values() if len(times)]
            start, end = min(int(times[0]) for times in runs), max(int(times[-1]) for times in runs)
        else:
            start, end = int(log_times[0]), int(log_times[-1])
        if stats.message_count == 0:
            stats.message_start_time = start
        stats.message_start_time = min(stats.message_start_time, start)
        stats.message_end_time = max(stats.message_end_time, end)
        for channel_id, where in offsets.items():
            stats.channel_message_counts[channel_id] += len(where)
            stats.message_count += len(where)
        stats.chunk_count += 1
        size = sum(part.nbytes for part in parts)
        compressed = self._compression.submit(self._compress, parts, size)
        return self._submit(self._write_chunk, compressed, size, log_times, offsets, start, end)

    def _compress(self, parts: Sequence[np.ndarray], size: int) -> bytes:
        if self._stages is None:
            return self._compress_parts(parts, size)
        with self._stages.time("MCAP compress"):
            return self._compress_parts(parts, size)

    def _compress_parts(self, parts: Sequence[np.ndarray], size: int) -> bytes:
        """One zstd frame of the parts, one after the other.

        ``ZstdCompressor.compress`` releases the GIL while it works; a ``compressobj`` holds
        it (measured: the study's thread ran at half speed beside it), so the parts are
        joined first (one copy of about a megabyte).
        """
        compressor = getattr(self._local, "compressor", None)
        if compressor is None:
            compressor = self._local.compressor = zstandard.ZstdCompressor(level=self._level, write_checksum=True)
        data = parts[0] if len(parts) == 1 else np.concatenate([np.ravel(part) for part in parts])
        assert data.nbytes == size
        return compressor.compress(data.data.cast("B"))

    def _write_chunk(self, compressing: Future, size: int, log_times, offsets: dict[int, np.ndarray],
                     start: int, end: int) -> None:
        compressed = compressing.result()
        begin = time.perf_counter()
        self._write_compressed(compressed, size, log_times, offsets, start, end)
        if self._stages is not None:
            self._stages.add("MCAP write", time.perf_counter() - begin)

    def _write_compressed(self, compressed: bytes, size: int, log_times, offsets: dict[int, np.ndarray],
                          start: int, end: int) -> None:
        chunk_start = self._position
        self._write(chunk_header(len(compressed), compression="zstd", start=start, end=end, uncompressed_size=size))
        self._write(compressed)
        chunk_length = self._position - chunk_start
        indexes, index_offsets = message_index_records(log_times, offsets, self._position)
        self._write(indexes)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=start, message_end_time=end, chunk_start_offset=chunk_start,
            chunk_length=chunk_length, message_index_offsets=index_offsets,
            message_index_length=len(indexes), compression="zstd",
            compressed_size=len(compressed), uncompressed_size=size,
        ))
        self._stream.flush()

    def finish(self) -> None:
        """Write DataEnd, the summary section and the footer; wait for the worker."""
        self._submit(self._write_summary)
        self.wait()
        self._executor.shutdown(wait=True)
        self._compression.shutdown(wait=True)

    def _write_summary(self) -> None:
        self._write(summary_section(
            self._position, schemas=self._schemas, channels=self._channels, statistics=self._statistics,
            chunk_indexes=self._chunk_indexes, attachment_indexes=self._attachment_indexes,
            metadata_indexes=self._metadata_indexes,
        ))
        self._stream.flush()

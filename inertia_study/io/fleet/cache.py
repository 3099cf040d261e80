"""Batch results on disk, one JSON file per recording, keyed by its content and the options.

A key is the BLAKE2b digest of the recording's content hash (SHA-256 of its bytes) and a fingerprint of everything
else the result depends on (robot and drives files, frame, method, reading and coupling
options, the package version). Each entry is written atomically when its recording is done,
so an interrupted batch keeps every finished result and a rerun computes only the rest. A
hit found under another path (a renamed or copied file) is given the new path.

Beside the entries, ``inputs.json`` remembers each recording's content hash with its size and
modification time when it was hashed. It only predicts, before hashing, whether a batch is
likely to compute anything (and so to need its cluster started early); the hashes computed
in each run alone decide what is a hit.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Sequence
from pathlib import Path

from inertia_study.io.writers.outputs import write_text_atomic

MEMO = "inputs.json"  # path -> [size, mtime_ns, content hash] of the last run
CACHE_FORMAT = 3  # bump when a row or a key changes meaning (2: drive checks; 3: SHA-256 content hashes)


def result_key(content: str, fingerprint: str) -> str:
    """The cache key of a recording with content hash ``content`` under ``fingerprint``."""
    return hashlib.blake2b(f"{CACHE_FORMAT}:{content}:{fingerprint}".encode(), digest_size=20).hexdigest()


def relocated(row: dict, path: str) -> dict:
    """``row`` as if computed for ``path`` (the same content under another name)."""
    old = row["path"]
    if old == path:
        return row
    row = {**row, "path": path}
    summary = row.get("summary")
    if summary and isinstance(summary.get("trajectory"), str) and summary["trajectory"].startswith(old):
        row["summary"] = {**summary, "trajectory": path + summary["trajectory"][len(old):]}
    error = row.get("error")
    if isinstance(error, str) and error.startswith(old):
        row["error"] = path + error[len(old):]
    return row


class ResultCache:
    """The cache folder; ``get`` and ``put`` rows by key."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)

    def entry(self, key: str) -> Path:
        """The file of ``key``."""
        return self.folder / key[:2] / f"{key}.json"

    def get(self, key: str, path: str) -> dict | None:
        """The row stored under ``key``, for ``path``; None when absent or unreadable."""
        try:
            row = json.loads(self.entry(key).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(row, dict) or "path" not in row or "error" not in row:
            return None
        return relocated(row, path)

    def put(self, key: str, row: dict) -> None:
        """Store ``row`` under ``key`` (atomically)."""
        target = self.entry(key)
        target.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(target, json.dumps(row, allow_nan=True))

    def likely_misses(self, paths: Sequence[str], fingerprints: Sequence[str]) -> bool:
        """Whether some recording is likely not in the cache, judged without reading any.

        True unless every path has the size and modification time the memo remembers and an
        entry under the key of the remembered hash.
        """
        memo = self.memo()
        for path, fingerprint in zip(paths, fingerprints):
            known = memo.get(os.path.abspath(path))
            if not isinstance(known, list) or len(known) != 3 or known[:2] != file_stamp(path) or not self.entry(result_key(known[2], fingerprint)).is_file():
                return True
        return False

    def remember(self, paths: Sequence[str], hashes: Sequence[str]) -> None:
        """Add the content hashes of ``paths`` (just computed) to the memo."""
        memo = self.memo()
        for path, content in zip(paths, hashes):
            memo[os.path.abspath(path)] = [*file_stamp(path), content]
        self.folder.mkdir(parents=True, exist_ok=True)
        write_text_atomic(self.folder / MEMO, json.dumps(memo))

    def memo(self) -> dict[str, list]:
        """The remembered ``path -> [size, mtime_ns, hash]`` (empty when absent or unreadable)."""
        try:
            memo = json.loads((self.folder / MEMO).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return {}
        return memo if isinstance(memo, dict) else {}


def file_stamp(path: str) -> list:
    """``[size, mtime_ns]`` of a file, or ``[-1, -1]`` when it cannot be read."""
    try:
        stat = os.stat(path)
    except OSError:
        return [-1, -1]
    return [stat.st_size, stat.st_mtime_ns]

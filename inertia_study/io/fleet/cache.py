"""Batch results on disk, one JSON file per recording, keyed by its content and the options.

A key is the BLAKE2b digest of the recording's content hash (SHA-256 of its bytes) and a fingerprint of everything
else the result depends on (robot and drives files, frame, method, reading and coupling
options, the package version). Each entry is written atomically when its recording is done,
so an interrupted batch keeps every finished result and a rerun computes only the rest. A
hit found under another path (a renamed or copied file) is given the new path.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from inertia_study.io.writers.outputs import write_text_atomic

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

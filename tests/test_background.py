"""The writers' threads run at a lower priority than the study (io/background.py)."""

from __future__ import annotations

import io
import os
import sys
import threading

import pytest

from inertia_study.io.background import BACKGROUND_NICE, run_behind
from inertia_study.io.codecs.mcap_bulk import BulkMcapWriter

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="per-thread priorities are Linux's")


def nice() -> int:
    return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())


def test_run_behind_lowers_the_calling_thread_only_once_and_threads_it_starts_inherit_it():
    before = nice()
    seen = {}

    def behind() -> None:
        run_behind()
        seen["thread"] = nice()
        run_behind()  # again, or in a thread it started: still one step behind the main thread
        seen["again"] = nice()

        def child() -> None:
            seen["child"] = nice()
            run_behind()
            seen["child, again"] = nice()

        thread = threading.Thread(target=child)
        thread.start()
        thread.join()

    thread = threading.Thread(target=behind)
    thread.start()
    thread.join()
    behind_value = min(19, before + BACKGROUND_NICE)
    assert set(seen.values()) == {behind_value}
    assert nice() == before  # the caller's thread (the study's) keeps its priority


def test_the_mcap_writers_compression_and_writing_threads_run_behind():
    before = nice()
    writer = BulkMcapWriter(io.BytesIO())
    try:
        for pool in (writer._compression, writer._executor):
            assert pool.submit(nice).result() == min(19, before + BACKGROUND_NICE)
    finally:
        writer.close()
    assert nice() == before

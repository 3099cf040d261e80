"""``inertia-study recover``: a partial recording of a killed run becomes a valid one up to its last complete chunk."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import ROOT, assert_one_line_error, run
from mcap.reader import make_reader
from mcap.records import Chunk, MessageIndex
from mcap.stream_reader import StreamReader, breakup_chunk
from recording_cases import partial_files, record

from inertia_study.io.writers.outputs import AtomicOutput
from inertia_study.io.writers.recover import RecoveryError, recover_recording, recovered_path

RERUN = [sys.executable, "-m", "rerun"]


@pytest.fixture(scope="module")
def complete(tmp_path_factory):
    """A finished MCAP and rerun recording of rl15's test motion (three MCAP chunks)."""
    folder = tmp_path_factory.mktemp("complete")
    _, motion, mcap, rrd = record(folder, "rl15", rrd=True)
    return mcap, rrd, motion


def summary_of(path):
    with open(path, "rb") as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        times = [message.log_time for _, _, message in reader.iter_messages()]
        metadata = [m.name for m in reader.iter_metadata()]
    return summary, times, metadata


def cut(path, size, folder):
    partial = folder / f".{path.name}.cut{size:08d}.partial"
    partial.write_bytes(path.read_bytes()[:size])
    return partial


def test_every_cut_of_an_mcap_file_recovers_its_complete_chunks(complete, tmp_path):
    mcap, _, _ = complete
    whole, whole_times, _ = summary_of(mcap)
    size = mcap.stat().st_size
    counts = []
    for at in np.linspace(size * 0.2, size, 9).astype(int):
        partial = cut(mcap, int(at), tmp_path)
        try:
            result = recover_recording(partial, tmp_path / f"r{at}.mcap")
        except RecoveryError as err:
            assert "no complete chunk" in str(err)
            counts.append(0)
            continue
        summary, times, metadata = summary_of(result.path)
        assert summary.statistics.message_count == len(times) == result.messages
        assert times == whole_times[:len(times)] and metadata == ["inertia_study"]
        assert len(summary.chunk_indexes) == result.chunks and result.kept + result.dropped == at
        counts.append(len(times))
    assert counts == sorted(counts) and counts[-1] == len(whole_times)  # more file, more messages; all at the end
    assert 0 < counts[4] < counts[-1]


def test_recovered_message_indexes_point_at_their_messages(complete, tmp_path):
    mcap, _, _ = complete
    result = recover_recording(cut(mcap, int(mcap.stat().st_size * 0.7), tmp_path), tmp_path / "r.mcap")
    with open(result.path, "rb") as handle:
        records = list(StreamReader(handle, emit_chunks=True).records)
    checked = 0
    for k, item in enumerate(records):
        if not isinstance(item, Chunk):
            continue
        messages = list(breakup_chunk(item))
        indexes = []
        for following in records[k + 1:]:
            if not isinstance(following, MessageIndex):
                break
            indexes.append(following)
        by_channel = {}
        for m in messages:
            by_channel.setdefault(m.channel_id, []).append(m.log_time)
        assert {index.channel_id for index in indexes} == set(by_channel)
        for index in indexes:
            assert [t for t, _ in index.records] == by_channel[index.channel_id]
            checked += len(index.records)
    assert checked == result.messages


def test_a_damaged_chunk_ends_the_recovery_before_it(complete, tmp_path):
    mcap, _, _ = complete
    data = bytearray(mcap.read_bytes())
    data[len(data) // 2] ^= 0xFF  # inside a chunk in the middle (zstd's checksum finds it)
    partial = tmp_path / ".run.mcap.damaged1.partial"
    partial.write_bytes(bytes(data))
    result = recover_recording(partial, tmp_path / "r.mcap")
    summary, times, _ = summary_of(result.path)
    chunks = len(summary_of(mcap)[0].chunk_indexes)
    assert 1 <= result.chunks < chunks and len(times) == result.messages and result.dropped > 0


def test_an_rrd_recovers_through_rerun_up_to_its_last_complete_message(complete, tmp_path):
    _, rrd, _ = complete
    partial = cut(rrd, int(rrd.stat().st_size * 0.6), tmp_path)
    check = subprocess.run([*RERUN, "rrd", "verify", str(partial)], capture_output=True, text=True)
    assert check.returncode != 0  # the partial itself: no footer
    result = recover_recording(partial, recovered_path(partial))
    assert result.path.name == "rl15.recovered.rrd"
    check = subprocess.run([*RERUN, "rrd", "verify", str(result.path)], capture_output=True, text=True)
    assert check.returncode == 0, check.stderr


def test_a_partial_still_being_written_is_not_touched(tmp_path):
    writing = AtomicOutput(tmp_path / "live.mcap")
    writing.stream.write(b"\x89MCAP0\r\n")
    writing.flush()
    with pytest.raises(RecoveryError, match="still being written by a running inertia-study"):
        recover_recording(writing.partial, tmp_path / "x.mcap")
    writing.abort()


def test_the_command_writes_beside_the_partial_and_deletes_it(complete, tmp_path):
    mcap, _, _ = complete
    partial = cut(mcap, int(mcap.stat().st_size * 0.7), tmp_path)
    result = run("recover", partial, "--keep")
    assert result.exit_code == 0, result.output
    assert f"wrote {tmp_path / 'rl15.recovered.mcap'}" in result.stdout and "complete chunk(s)" in result.stdout
    assert partial.exists()
    assert_one_line_error(run("recover", partial), "rl15.recovered.mcap: already exists", "--force")
    result = run("recover", partial, "-o", tmp_path / "again.mcap")
    assert result.exit_code == 0 and not partial.exists() and f"deleted {partial}" in result.stdout


@pytest.mark.parametrize("content, fragment", [
    (b"t,A1\n0,0\n", "not a partial MCAP or rerun recording"),
    (b"\x89MCAP0\r\n\x01\x02", "no complete chunk to recover"),
    (b"", "not a partial MCAP or rerun recording"),
])
def test_what_cannot_be_recovered_is_one_line(tmp_path, content, fragment):
    path = tmp_path / "thing.bin"
    path.write_bytes(content)
    assert_one_line_error(run("recover", path), fragment)
    assert_one_line_error(run("recover", tmp_path), "a folder; give one partial file")
    assert_one_line_error(run("recover", tmp_path / "none.partial"), "no such file")


PROGRAM = "robot: rl15\nperiod: 0.001\nstart: [0, 0, 0, 0, 0, 0]\nmoves:\n  - ptp: [40, -20, 30, 50, 40, 90]\n  - wait: 100\n"


def run_until(folder, pattern: str, size: int, timeout: float = 120.0):
    """Start ``analyze --mcap --rrd`` on a 100 s program at 1 kHz; SIGKILL it once a partial matching ``pattern`` has ``size`` bytes."""
    program = folder / "long.yaml"
    program.write_text(PROGRAM)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    child = subprocess.Popen([sys.executable, "-m", "inertia_study", "analyze", "--trajectory", str(program),
                              "--mcap", str(folder / "run.mcap"), "--rrd", str(folder / "run.rrd")],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline and child.poll() is None:
            # both recordings under way: the .rrd partial has rerun's first bytes (its stream opens on a thread of
            # its own while the study starts, so on a loaded machine it can lag the MCAP file)
            if any(p.stat().st_size >= size for p in folder.glob(pattern)) and any(
                    p.stat().st_size > 0 for p in folder.glob(".run.rrd.*.partial")):
                break
            time.sleep(0.02)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()


@pytest.mark.slow
@pytest.mark.parametrize("size", [300_000, 3_000_000])
def test_kill_9_of_analyze_leaves_recoverable_partials(tmp_path, size):
    run_until(tmp_path, ".run.mcap.*.partial", size)
    assert not (tmp_path / "run.mcap").exists() and not (tmp_path / "run.rrd").exists()
    partials = partial_files(tmp_path)
    assert {p.name.split(".")[2] for p in partials} == {"mcap", "rrd"}
    warning = run("analyze", "--trajectory", ROOT / "trajectories" / "rl15-demo.csv", "-o", tmp_path / "next.txt")
    assert "2 partial file(s) left by interrupted runs" in warning.stderr
    for partial in partials:
        result = run("recover", partial)
        assert result.exit_code == 0, result.output
    summary, times, metadata = summary_of(tmp_path / "run.recovered.mcap")
    assert summary.statistics.message_count == len(times) > 0 and metadata == ["inertia_study"]
    assert np.all(np.diff(times) >= 0)
    check = subprocess.run([*RERUN, "rrd", "verify", str(tmp_path / "run.recovered.rrd")], capture_output=True, text=True)
    assert check.returncode == 0, check.stderr
    assert partial_files(tmp_path) == []

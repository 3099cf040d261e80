"""The one atomic-write helper: partial names, sync before rename, nothing left on failure."""

from __future__ import annotations

import os
import tempfile

import pytest

from inertia_study.errors import OutputError
from inertia_study.io.writers import outputs
from inertia_study.io.writers.outputs import (
    AtomicOutput,
    atomic_folder,
    atomic_path,
    atomic_stream,
    check_output,
    current_umask,
    write_text_atomic,
)


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_partial_name_is_hidden_unique_and_beside_the_target(tmp_path):
    first, second = AtomicOutput(tmp_path / "a.mcap"), AtomicOutput(tmp_path / "a.mcap")
    for output in (first, second):
        assert output.partial.parent == tmp_path
        assert output.partial.name.startswith(".a.mcap.") and output.partial.name.endswith(outputs.PARTIAL_SUFFIX)
    assert first.partial != second.partial
    first.stream.write(b"one")
    first.commit()
    second.abort()
    assert (tmp_path / "a.mcap").read_bytes() == b"one" and leftovers(tmp_path) == []


def test_text_file_gets_the_usual_mode_and_is_synced_before_the_rename(tmp_path, monkeypatch):
    events = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: (events.append("fsync"), real_fsync(fd))[1])
    monkeypatch.setattr(os, "replace", lambda a, b: (events.append("replace"), real_replace(a, b))[1])
    path = tmp_path / "out.txt"
    write_text_atomic(path, "héllo\n")
    assert path.read_text(encoding="utf-8") == "héllo\n"
    assert events[:2] == ["fsync", "replace"]
    assert path.stat().st_mode & 0o777 == 0o666 & ~current_umask()
    assert leftovers(tmp_path) == []


def test_an_error_in_the_block_leaves_nothing_and_keeps_the_old_file(tmp_path):
    path = tmp_path / "keep.csv"
    path.write_text("old")
    with pytest.raises(OutputError, match="keep.csv: disk full"), atomic_stream(path, text=True) as stream:
        stream.write("new")
        raise OSError(28, "No space left on device")
    with pytest.raises(KeyError), atomic_stream(path) as stream:
        raise KeyError("not an I/O error: passed on as it is")
    assert path.read_text() == "old" and leftovers(tmp_path) == []


def test_missing_folders_are_created(tmp_path):
    write_text_atomic(tmp_path / "no" / "such" / "x.txt", "x")
    assert (tmp_path / "no" / "such" / "x.txt").read_text() == "x"
    with atomic_path(tmp_path / "new" / "x.so") as partial:
        partial.write_bytes(b"so")
    assert (tmp_path / "new" / "x.so").read_bytes() == b"so" and leftovers(tmp_path / "new") == []


def test_a_file_where_a_folder_should_be_is_one_output_error(tmp_path):
    (tmp_path / "file").write_text("not a folder")
    with pytest.raises(OutputError, match="file is a file"):
        check_output(tmp_path / "file" / "sub" / "x.txt")
    with pytest.raises(OutputError, match="cannot write"), atomic_path(tmp_path / "file" / "x.so"):
        pass


def test_atomic_path_for_writers_that_want_a_name(tmp_path):
    target = tmp_path / "lib.so"
    with atomic_path(target, mode=0o777) as partial:
        assert partial.is_file() and partial.name.endswith(outputs.PARTIAL_SUFFIX)
        partial.write_bytes(b"\x7fELF")
    assert target.read_bytes() == b"\x7fELF" and target.stat().st_mode & 0o777 == 0o777 & ~current_umask()
    with pytest.raises(RuntimeError), atomic_path(tmp_path / "failed.so") as partial:
        partial.write_bytes(b"half")
        raise RuntimeError("compiler failed")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lib.so"]


def test_a_folder_replaces_the_old_one_only_when_complete(tmp_path):
    target = tmp_path / "report"
    with atomic_folder(target) as folder:
        (folder / "a.md").write_text("first")
    with pytest.raises(OutputError, match="No space left"), atomic_folder(target) as folder:
        (folder / "a.md").write_text("second")
        raise OSError(28, "No space left on device")
    assert (target / "a.md").read_text() == "first"
    with atomic_folder(target) as folder:
        (folder / "b.md").write_text("third")
    assert sorted(p.name for p in target.iterdir()) == ["b.md"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


# -- the one rule for every output ---------------------------------------------------------


def test_an_input_is_never_an_output_by_path_symlink_or_hard_link(tmp_path):
    source = tmp_path / "t.csv"
    source.write_text("t,A1\n")
    (tmp_path / "link.csv").symlink_to(source)
    os.link(source, tmp_path / "hard.csv")
    for target in ("t.csv", "link.csv", "hard.csv", "./t.csv"):
        with pytest.raises(OutputError, match="output would overwrite the input file"):
            check_output(tmp_path / target, inputs=[source], force=True)
    assert check_output(tmp_path / "other.csv", inputs=[source, None, "rl15"]) == (tmp_path / "other.csv").resolve()


def test_outputs_are_regular_files_only(tmp_path):
    (tmp_path / "null").symlink_to("/dev/null")
    os.mkfifo(tmp_path / "fifo")
    cases = {"/dev/full": "a character device", str(tmp_path / "null"): "a character device",
             str(tmp_path / "fifo"): "a pipe", str(tmp_path): "is a directory"}
    for path, kind in cases.items():
        with pytest.raises(OutputError, match=kind):
            check_output(path, force=True)


def test_an_existing_file_needs_force(tmp_path):
    path = tmp_path / "out.json"
    path.write_text("mine")
    with pytest.raises(OutputError, match=r"already exists \(use force to overwrite\)") as err:
        check_output(path)
    assert err.value.spelled({"force": "--force"}).endswith("(use --force to overwrite)")
    assert check_output(path, force=True) == path.resolve()


def test_a_planted_symlink_at_a_temporary_name_is_never_followed(tmp_path, monkeypatch):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    names = iter(["planted", "fresh"])
    monkeypatch.setattr(tempfile, "_get_candidate_names", lambda: names)
    (tmp_path / ".out.txt.planted.partial").symlink_to(victim)  # the name an attacker guessed
    write_text_atomic(tmp_path / "out.txt", "new")
    assert victim.read_text() == "keep" and (tmp_path / "out.txt").read_text() == "new"
    assert (tmp_path / ".out.txt.planted.partial").is_symlink()  # mkstemp (O_EXCL) took the next name


def test_partials_being_written_are_not_stale_and_killed_ones_are(tmp_path):
    writing = AtomicOutput(tmp_path / "a.mcap")
    with atomic_path(tmp_path / "lib.so") as compiling:
        assert outputs.in_use(writing.partial) and outputs.in_use(compiling)
        assert outputs.stale_partials(tmp_path) == []
    left = tmp_path / ".run.mcap.k2x8_q1a.partial"  # what a killed run leaves
    left.write_bytes(b"\x89MCAP0\r\n")
    assert outputs.stale_partials(tmp_path) == [left]
    assert outputs.partial_target(left) == tmp_path / "run.mcap"
    assert outputs.partial_target(writing.partial) == tmp_path / "a.mcap"
    writing.abort()
    assert outputs.stale_partials(tmp_path) == [left]

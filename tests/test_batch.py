"""`inertia-study batch` without a cluster of its own: inputs, bad input, the fleet folds, a LocalCluster run."""

from __future__ import annotations

import json
import os
import socket
import textwrap
import time

import numpy as np
import pytest
from conftest import assert_one_line_error, run
from fleet_cases import ROBOT, motion

from inertia_study.analysis.fleet import failed_row, fleet_couplings, fleet_envelope, worst_recordings
from inertia_study.io.fleet.cache import ResultCache
from inertia_study.io.fleet.inputs import BatchInputError, find_recordings
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.writers.trajectory_csv import write_csv_trajectory

PARALLEL_SUM = ("@njit(parallel=True)\n"  # a numba kernel that starts numba's thread pool
                "def total(x):\n"
                "    s = 0.0\n"
                "    for i in prange(len(x)):\n"
                "        s += x[i]\n"
                "    return s\n")


@pytest.fixture(scope="module")
def robot():
    return load_robot(ROBOT)


@pytest.fixture
def recording(tmp_path, robot):
    path = tmp_path / "data" / "r.csv"
    path.parent.mkdir()
    write_csv_trajectory(path, motion(robot, 1, duration=1.0))
    return path


def test_find_recordings_searches_folders_and_globs(tmp_path):
    for name in ("a/x.mcap", "a/b/y.CSV", "a/.hidden/z.csv", "a/notes.txt", "out/recordings.csv", "c.csv"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("")
    found = find_recordings([tmp_path / "a", str(tmp_path / "*.csv"), tmp_path / "c.csv", tmp_path],
                            exclude=[tmp_path / "out"])
    assert [p.relative_to(tmp_path).as_posix() for p in found] == ["a/b/y.CSV", "a/x.mcap", "c.csv"]
    with pytest.raises(BatchInputError, match="matches no file"):
        find_recordings([str(tmp_path / "*.bag")])
    with pytest.raises(BatchInputError, match="no such file or folder"):
        find_recordings([tmp_path / "missing"])


def row(path, peaks, ratio, times, significant=(), droppable=()):
    n = len(ratio)
    return {"path": path, "error": None, "samples": 10, "duration_s": 1.0, "summary": {"max_abs": peaks},
            "t_max_abs": times, "ratio": ratio, "t_diagonal_min": [0.1] * n, "t_diagonal_max": [0.2] * n,
            "significant": [list(p) for p in significant], "droppable": [list(p) for p in droppable],
            "k_max": np.full((n, n), 0.5).tolist(), "notes": []}


def test_envelope_and_couplings_fold_the_rows():
    rows = [
        row("a", [[1.0, 0.5], [0.5, 2.0]], [1.2, 1.1], [[0.0, 1.0], [1.0, 2.0]], significant=[(0, 1)]),
        failed_row("bad", "bad: broken"),
        row("b", [[3.0, 0.5], [0.4, 1.0]], [1.1, 1.5], [[5.0, 6.0], [7.0, 8.0]], droppable=[(0, 1)]),
    ]
    envelope = fleet_envelope(rows)
    np.testing.assert_array_equal(envelope.max_abs, [[3.0, 0.5], [0.5, 2.0]])
    assert envelope.where[0][0] == {"path": "b", "time": 5.0}
    assert envelope.where[0][1] == {"path": "a", "time": 1.0}  # a tie goes to the first recording
    np.testing.assert_array_equal(envelope.ratio, [1.2, 1.5])
    assert [w["path"] for w in envelope.ratio_where] == ["a", "b"]
    couplings = fleet_couplings(rows, 2)
    assert couplings.significant == [[0, 1]] and couplings.significant_in == [1]
    assert couplings.droppable_everywhere == []  # droppable in b only
    assert [w["path"] for w in worst_recordings(rows, envelope)] == ["a", "b"]
    assert fleet_envelope([failed_row("bad", "x")]) is None


def test_cache_entry_found_under_another_name(tmp_path):
    cache = ResultCache(tmp_path)
    cache.put("ab" * 20, {"path": "old.csv", "error": None, "summary": {"trajectory": "old.csv"}})
    hit = cache.get("ab" * 20, "new.csv")
    assert hit["path"] == "new.csv" and hit["summary"]["trajectory"] == "new.csv"
    assert cache.get("cd" * 20, "x.csv") is None
    cache.entry("ef" * 20).parent.mkdir(parents=True)
    cache.entry("ef" * 20).write_text("{truncated")
    assert cache.get("ef" * 20, "x.csv") is None  # a damaged entry is recomputed


def test_memo_predicts_misses_without_reading(tmp_path):
    """The memo of the last run's hashes says whether a batch is likely to compute anything."""
    import os

    from inertia_study.io.fleet.cache import result_key
    from inertia_study.io.fleet.inputs import content_hash

    cache = ResultCache(tmp_path / "cache")
    paths = [tmp_path / "a.csv", tmp_path / "b.csv"]
    for k, path in enumerate(paths):
        path.write_text(f"t,A1\n0,{k}\n")
    names, prints = [str(p) for p in paths], ["opts", "opts"]
    assert cache.likely_misses(names, prints)  # no memo yet
    hashes = [content_hash(p) for p in paths]
    cache.remember(names, hashes)
    assert cache.likely_misses(names, prints)  # remembered, but no entries
    for path, content in zip(names, hashes):
        cache.put(result_key(content, "opts"), {"path": path, "error": None})
    assert not cache.likely_misses(names, prints)
    assert cache.likely_misses(names, ["other options", "opts"])  # other keys
    assert cache.likely_misses([*names, str(tmp_path / "new.csv")], [*prints, "opts"])
    stamp = os.stat(paths[1])
    os.utime(paths[1], ns=(stamp.st_atime_ns, stamp.st_mtime_ns + 1000))  # touched: maybe changed
    assert cache.likely_misses(names, prints)
    (tmp_path / "cache" / "inputs.json").write_text("{not json")
    assert cache.likely_misses(names, prints)


def test_workers_forked_only_from_a_process_without_threads():
    """A fresh process forks its local workers; after numba's threads or any thread, it spawns them."""
    import subprocess
    import sys

    from conftest import ROOT

    code = ("import threading, numpy as np\n"
            "from numba import njit, prange\n"
            "from inertia_study.io.fleet.cluster import start_method\n"
            "print(start_method())\n"
            + PARALLEL_SUM +
            "total(np.ones(4))\n"
            "print(start_method())\n")
    done = subprocess.run([sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": str(ROOT)},
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == (["fork", "spawn"] if sys.platform.startswith("linux") else ["spawn", "spawn"])
    code = ("import threading, time\n"
            "from inertia_study.io.fleet.cluster import start_method\n"
            "threading.Thread(target=time.sleep, args=(1,)).start()\n"
            "print(start_method())\n")
    done = subprocess.run([sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": str(ROOT)},
                          capture_output=True, text=True, timeout=120)
    assert done.stdout.split() == ["spawn"], done.stderr


@pytest.mark.slow  # a fresh process starts a LocalCluster: about 4 s
def test_forked_worker_compiles_after_its_threads_started():
    """A forked worker may compile kernels its cache lacks after its thread pool started (a first run).

    Numba reads NUMBA_NUM_THREADS again when it compiles and refuses a value that differs from
    its running pool's; the nanny puts its environment into the batch process itself, so none
    of it may change that variable.
    """
    import subprocess
    import sys

    from conftest import ROOT

    code = ("def task():\n"
            "    import numpy as np\n"
            "    from numba import njit, prange\n"
            "    def make():\n"
            + textwrap.indent(PARALLEL_SUM, "        ") +
            "        return total\n"
            "    first = make()(np.ones(8))\n"  # the worker's thread pool starts
            "    return first + make()(np.ones(8))\n"  # a second compilation reads the environment again
            "if __name__ == '__main__':\n"
            "    from inertia_study.io.fleet.cluster import dask_client, start_method\n"
            "    import os\n"
            "    method = start_method()\n"
            "    with dask_client(workers=os.cpu_count() or 1) as client:\n"
            "        print(method, client.submit(task).result(), os.environ.get('NUMBA_NUM_THREADS'))\n")
    done = subprocess.run([sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": str(ROOT)},
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    method = "fork" if sys.platform.startswith("linux") else "spawn"
    assert done.stdout.split() == [method, "16.0", str(os.environ.get("NUMBA_NUM_THREADS"))]


def test_empty_folder(tmp_path):
    (tmp_path / "empty").mkdir()
    assert_one_line_error(run("batch", tmp_path / "empty", "--robot", ROBOT, "-o", tmp_path / "out"),
                          "no recording", "empty")


def test_glob_matching_nothing(tmp_path):
    assert_one_line_error(run("batch", str(tmp_path / "*.mcap"), "--robot", ROBOT, "-o", tmp_path / "out"),
                          "matches no file")


def test_output_that_is_a_file(tmp_path, recording):
    target = tmp_path / "out.txt"
    target.write_text("keep me")
    assert_one_line_error(run("batch", recording, "--robot", ROBOT, "-o", target), "is a file, not a folder")
    assert target.read_text() == "keep me"


def test_unreachable_scheduler_fails_within_10_s(tmp_path, recording):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    started = time.monotonic()
    result = run("batch", recording, "--robot", ROBOT, "-o", tmp_path / "out", "--scheduler", f"tcp://127.0.0.1:{port}")
    assert time.monotonic() - started < 10
    assert_one_line_error(result, "cannot reach the Dask scheduler", str(port))


def test_bad_worker_count_and_robot(tmp_path, recording):
    assert_one_line_error(run("batch", recording, "--robot", ROBOT, "-o", tmp_path / "out", "--workers", "0"),
                          "--workers must be at least 1")
    assert_one_line_error(run("batch", recording, "--robot", "no-such-robot", "-o", tmp_path / "out"), "unknown robot")


@pytest.mark.slow  # starts a LocalCluster: about 5 s
def test_local_cluster_by_default(tmp_path, robot, recording):
    """No --scheduler: a LocalCluster; a failing file and a good one, plain progress lines."""
    (recording.parent / "bad.csv").write_text("t,A1\n0,1\n")
    result = run("batch", recording.parent, "--robot", ROBOT, "-o", tmp_path / "out", "--workers", "1", "--frame", "motor")
    assert result.exit_code == 0, result.output
    assert "batch [2/2]" in result.stderr and "samples/s" in result.stderr and "ETA" in result.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    errors = {r["path"].rsplit("/", 1)[-1]: r["error"] for r in summary["recordings"]}
    assert errors["r.csv"] is None and "bad.csv" in errors["bad.csv"]
    expected = json.loads(run("analyze", "--robot", ROBOT, "--trajectory", recording, "--json", "--frame", "motor").stdout)
    good = next(r for r in summary["recordings"] if r["error"] is None)
    np.testing.assert_allclose(good["max_abs"], expected["max_abs"], rtol=1e-12, atol=0)


@pytest.mark.slow  # a fresh process starts a LocalCluster: about 5 s
def test_command_forks_its_workers(tmp_path, robot, recording):
    """`inertia-study batch` as a command: its workers are forked, its rows those of `analyze --json`."""
    import subprocess
    import sys

    from conftest import ROOT

    write_csv_trajectory(recording.parent / "s.csv", motion(robot, 2, duration=1.0))
    code = ("import sys\n"
            "import inertia_study.io.fleet.cluster as cluster\n"
            "chosen = cluster.start_method\n"
            "cluster.start_method = lambda: print('workers started by', chosen(), file=sys.stderr) or chosen()\n"
            "from inertia_study.cli import main\n"
            "sys.argv = ['inertia-study', *sys.argv[1:]]\n"
            "main()\n")
    done = subprocess.run([sys.executable, "-c", code, "batch", str(recording.parent), "--robot", ROBOT, "-o",
                           str(tmp_path / "out"), "--workers", "2", "--plain"],
                          env={**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    method = "fork" if sys.platform.startswith("linux") else "spawn"
    assert f"workers started by {method}" in done.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert [r["error"] for r in summary["recordings"]] == [None, None]
    for row in summary["recordings"]:
        expected = json.loads(run("analyze", "--robot", ROBOT, "--trajectory", row["path"], "--json").stdout)
        np.testing.assert_allclose(row["max_abs"], expected["max_abs"], rtol=1e-12, atol=0)


def test_passes_over_ranges_join_into_the_whole_study(robot):
    """Pass 1 and pass 2 cut into ranges and merged in order give the single-pass study."""
    from inertia_study.analysis.coupling.study import (
        CouplingOptions,
        finish_study,
        first_pass,
        plan_models,
        second_pass,
        study_coupling,
    )
    from inertia_study.io.fleet.tasks import sample_ranges

    trajectory = motion(robot, 5, duration=3.0)  # 300 samples
    options, chunk = CouplingOptions(), 64
    whole = study_coupling(robot, trajectory, options=options, chunk_size=chunk)
    ranges = sample_ranges(trajectory.samples, 100, align=chunk)
    assert [(r.start, r.stop) for r in ranges] == [(0, 128), (128, 256), (256, 300)]
    first = first_pass(robot, trajectory, ranges[0], chunk_size=chunk)
    for r in ranges[1:]:
        first.merge(first_pass(robot, trajectory, r, chunk_size=chunk))
    plan = plan_models(robot, first, options)
    second = second_pass(robot, trajectory, plan, slice(0, 0), options=options, chunk_size=chunk)
    for r in ranges:
        second.merge(second_pass(robot, trajectory, plan, r, options=options, chunk_size=chunk))
    split = finish_study(robot, trajectory, plan, second, options=options, method=whole.method)
    for name in ("max_abs", "min", "max", "argmax_abs"):
        np.testing.assert_array_equal(getattr(split.elements, name), getattr(whole.elements, name))
    for name in ("mean", "std"):
        np.testing.assert_allclose(getattr(split.elements, name), getattr(whole.elements, name), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(split.flags.droppable, whole.flags.droppable)
    np.testing.assert_array_equal(split.coupling.diagonal_argmin, whole.coupling.diagonal_argmin)
    for name, errors in whole.errors.items():
        np.testing.assert_array_equal(split.errors[name].max, errors.max)
        np.testing.assert_allclose(split.errors[name].rms, errors.rms, rtol=1e-12)
    assert split.recommended == whole.recommended
    np.testing.assert_array_equal(split.envelope.high, whole.envelope.high)


def check_row(path, figures, ok, margins=None):
    """A row whose one axis has the drive-check figures ``figures`` (peak, rms, speed, ratio)."""
    names = ("peak_motor_torque", "rms_motor_torque", "peak_motor_speed_rpm", "inertia_ratio")
    axis = {"axis": 1, "joint": "A1", **dict(zip(names, figures)), "max_torque": 10.0, "rated_torque": 5.0,
            "max_speed_rpm": 3000.0, "max_inertia_ratio": 10.0, "ok": ok,
            "margins": margins or {"peak_torque": 1 - figures[0] / 10.0, "rms_torque": None, "speed": None,
                                   "inertia_ratio": None}}
    return {**row(path, [[1.0]], [1.0], [[0.0]]), "drive_check": [axis], "t_peak_motor_torque": [0.5],
            "t_peak_motor_speed": [0.7], "t_diagonal_max": [0.9]}


def test_fleet_drive_check_is_the_worst_row():
    from inertia_study.analysis.fleet import fleet_drive_check, worst_drive_recordings

    rows = [check_row("a", (4.0, 2.0, 100.0, None), True), failed_row("bad", "bad: broken"),
            check_row("b", (8.0, 2.0, 50.0, 3.0), None), check_row("c", (12.0, 1.0, 80.0, 2.0), False)]
    [axis] = fleet_drive_check(rows)
    assert (axis["peak_motor_torque"], axis["rms_motor_torque"], axis["peak_motor_speed_rpm"],
            axis["inertia_ratio"]) == (12.0, 2.0, 100.0, 3.0)
    assert axis["where"]["peak_motor_torque"] == {"path": "c", "time": 0.5}
    assert axis["where"]["rms_motor_torque"] == {"path": "a", "time": None}  # a tie goes to the first recording
    assert axis["where"]["peak_motor_speed_rpm"] == {"path": "a", "time": 0.7}
    assert axis["where"]["inertia_ratio"] == {"path": "b", "time": 0.9}  # None (no rotor) is not a maximum
    assert axis["ok"] is False and axis["failed"] == ["c"] and axis["recordings"] == 3
    assert fleet_drive_check(rows[:1])[0]["ok"] is True
    assert fleet_drive_check(rows[:3])[0]["ok"] is None  # b could not be checked in full
    assert fleet_drive_check([failed_row("bad", "x")]) == []
    worst = worst_drive_recordings(rows)
    assert [(w["path"], w["check"], w["failed"]) for w in worst] == [("c", "peak_torque", ["A1"]),
                                                                    ("b", "peak_torque", []), ("a", "peak_torque", [])]
    np.testing.assert_allclose([w["use"] for w in worst], [1.2, 0.8, 0.4], rtol=1e-12)


def test_torques_over_ranges_join_into_the_whole(robot):
    """Torque accumulators of consecutive ranges, merged in order, give the single pass's statistics."""
    from inertia_study.analysis.coupling.study import first_pass
    from inertia_study.analysis.torques import TorqueSink
    from inertia_study.io.fleet.tasks import sample_ranges

    trajectory = motion(robot, 6, duration=3.0)
    whole = TorqueSink(robot, trajectory)
    first_pass(robot, trajectory, chunk_size=64, sinks=[whole])
    joined = TorqueSink(robot, trajectory)
    for samples in sample_ranges(trajectory.samples, 100, align=64):
        part = TorqueSink(robot, trajectory)
        first_pass(robot, trajectory, samples, chunk_size=64, sinks=[part])
        joined.accumulator.merge(part.accumulator.series())
    a, b = whole.result(), joined.result()
    assert a.samples == b.samples == trajectory.samples
    for name in ("link", "motor", "motor_speed", "power"):
        np.testing.assert_array_equal(getattr(b, name).peak, getattr(a, name).peak)
        np.testing.assert_array_equal(getattr(b, name).argmax, getattr(a, name).argmax)
        np.testing.assert_allclose(getattr(b, name).rms, getattr(a, name).rms, rtol=1e-12)
    for name, part in a.parts.items():
        np.testing.assert_array_equal(b.parts[name].argmax, part.argmax)
        np.testing.assert_allclose(b.parts[name].rms, part.rms, rtol=1e-12)


def test_bad_payload_before_any_work(tmp_path, recording):
    assert_one_line_error(run("batch", recording, "--robot", ROBOT, "-o", tmp_path / "out", "--payload", "heavy"),
                          "--payload", "MASS[@X,Y,Z")
    assert_one_line_error(run("batch", recording, "--robot", ROBOT, "-o", tmp_path / "out", "--payload-frame", "link6"),
                          "--payload-frame", "no --payload")
    assert not (tmp_path / "out").exists()


def test_tasks_keep_one_kernel_thread():
    """A worker's first task runs its kernels on one thread, though the kernels' own default would take more."""
    import os
    import subprocess
    import sys

    from conftest import ROOT

    code = ("import numba\n"
            "from inertia_study.io.fleet.tasks import RobotSpec, warm_worker\n"
            "warm_worker(RobotSpec('rl15'))\n"  # one_thread(), then the backend's first use
            "print(numba.get_num_threads())\n")
    env = {**os.environ, "NUMBA_NUM_THREADS": "2", "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["1"]


def test_a_recording_keeps_pass_1s_h_for_pass_2(monkeypatch, robot, recording):
    """batch's study of a whole recording replays pass 1's H from the spill: the same row as computing it again."""
    from inertia_study.io.fleet import tasks
    replays = []
    spill = tasks.spill_inertia

    def counted(n, samples, **kwargs):
        kept = spill(n, samples, **kwargs)
        assert kept is not None
        replay = kept.replay
        kept.replay = lambda: replays.append(samples) or replay()
        return kept

    spec = tasks.RobotSpec(spec=ROBOT)
    monkeypatch.setattr(tasks, "spill_inertia", counted)
    kept = tasks.study_file(str(recording), robot, tasks.StudySettings(), spec)
    assert replays == [100]  # 1 s at 100 Hz
    monkeypatch.setattr(tasks, "spill_inertia", lambda n, samples, **kwargs: None)
    computed = tasks.study_file(str(recording), robot, tasks.StudySettings(), spec)
    assert json.dumps(kept, sort_keys=True) == json.dumps(computed, sort_keys=True)

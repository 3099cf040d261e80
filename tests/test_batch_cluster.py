"""`inertia-study batch` on a real dask.distributed cluster: a scheduler and two workers on localhost.

No mocks: the scheduler and the workers are the `dask` command's own processes, started here
with this checkout on their path, given a bounded time to come up, and always torn down.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import ROOT, run
from fleet_cases import ROBOT, make_fleet, motion

from inertia_study.io.readers.robots import load_robot
from inertia_study.io.readers.trajectories import TrajectoryOptions, load_trajectory
from inertia_study.io.writers.trajectory_csv import write_csv_trajectory

pytestmark = pytest.mark.slow  # a cluster start and three batch runs: about 30 s on 2 cores

DASK = Path(sys.executable).with_name("dask")
START_TIMEOUT = 60.0  # [s] for the scheduler and both workers to be up
TOPIC = "/joint_states"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop(processes: list[subprocess.Popen]) -> None:
    """Terminate the processes started here (by their handles), killing any that hang."""
    for process in reversed(processes):
        if process.poll() is None:
            process.terminate()
    for process in reversed(processes):
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=10)


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    """``tcp://127.0.0.1:PORT`` of a scheduler with two single-threaded workers."""
    from distributed import Client

    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
           "MPLBACKEND": "Agg"}
    logs = tmp_path_factory.mktemp("dask-logs")
    processes: list[subprocess.Popen] = []

    def start(name: str, *args: str) -> None:
        log = (logs / f"{name}.log").open("w")
        processes.append(subprocess.Popen([str(DASK), *args], env=env, stdout=log, stderr=subprocess.STDOUT,
                                          stdin=subprocess.DEVNULL, cwd=logs))

    try:
        start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")
        for k in range(2):
            start(f"worker{k}", "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                  "--name", f"w{k}", "--memory-limit", "2GB")
        deadline = time.monotonic() + START_TIMEOUT
        while True:
            try:
                with Client(address, timeout="5s", set_as_default=False) as client:
                    client.wait_for_workers(2, timeout=max(1.0, deadline - time.monotonic()))
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        yield address
    finally:
        stop(processes)


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fleet")
    robot = load_robot(ROBOT)
    return folder, robot, make_fleet(folder / "data", robot)


def analyze_json(path: Path, *extra) -> dict:
    args = ["analyze", "--robot", ROBOT, "--trajectory", path, "--json", *extra]
    if path.suffix == ".mcap":
        args += ["--topic", TOPIC]
    result = run(*args)
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def batch(data: Path, out: Path, address: str, *extra):
    result = run("batch", data, "--robot", ROBOT, "-o", out, "--topic", TOPIC, "--scheduler", address, "--plain", *extra)
    assert result.exit_code == 0, result.output
    return result, json.loads((out / "summary.json").read_text()), json.loads((out / "fleet.json").read_text())


def close(a, b) -> None:
    np.testing.assert_allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float), rtol=1e-12, atol=1e-12)


def same(a, b) -> None:
    """JSON values equal: numbers to 1e-12, everything else exactly."""
    if isinstance(b, dict):
        assert isinstance(a, dict) and set(a) == set(b)
        for key in b:
            same(a[key], b[key])
    elif isinstance(b, list):
        assert isinstance(a, list) and len(a) == len(b)
        for x, y in zip(a, b):
            same(x, y)
    elif isinstance(b, float) and not isinstance(a, bool):
        close(a, b)
    else:
        assert a == b


DRIVE_FIGURES = ("peak_motor_torque", "rms_motor_torque", "peak_motor_speed_rpm", "inertia_ratio")


def test_batch_on_a_real_cluster(scheduler, fleet):
    folder, robot, cases = fleet
    data, out = folder / "data", folder / "out"
    names = robot.joint_names
    result, summary, info = batch(data, out, scheduler)

    # one object per recording, exactly the interface's keys; the bad ones with their one-line error
    paths = {Path(r["path"]).resolve(): r for r in summary["recordings"]}
    assert {"recordings", "envelope"} <= set(summary)
    assert set(paths) == {p.resolve() for p in cases["good"] + cases["bad"]}  # notes.txt is not a recording
    for record in summary["recordings"]:
        assert {"path", "samples", "max_abs", "error"} <= set(record)
    truncated, wrong = (paths[p.resolve()] for p in cases["bad"])
    assert "cut short" in truncated["error"] and "\n" not in truncated["error"]
    assert f"no topic {TOPIC!r}" in wrong["error"] and "/arm/joint_states" in wrong["error"]
    assert truncated["samples"] is None and truncated["max_abs"] is None
    assert f"skipped: {truncated['error']}" in result.stderr

    # every good row equals `analyze --json` on its file
    table = pq.read_table(out / "recordings.parquet").to_pylist()
    rows = {Path(r["path"]).resolve(): r for r in table}
    full = {Path(json.loads(line)["path"]).resolve(): json.loads(line)
            for line in (out / "recordings.jsonl").read_text().splitlines()}
    for path in cases["good"]:
        expected = analyze_json(path)
        record, row, whole = paths[path.resolve()], rows[path.resolve()], full[path.resolve()]
        assert record["error"] is None and record["samples"] == expected["samples"]
        close(record["max_abs"], expected["max_abs"])
        for key in ("max_abs", "min", "max", "mean", "std"):
            close(whole["summary"][key], expected[key])
        assert whole["summary"]["joint_names"] == expected["joint_names"]
        for i, a in enumerate(names):
            close(row[f"ratio_{a}"], expected["diagonal"]["ratio"][i])
            close(row[f"diag_min_{a}"], expected["diagonal"]["min"][i])
            for j, b in enumerate(names):
                close(row[f"max_abs_{a}_{b}"], expected["max_abs"][i][j])
        assert row["recommended"] in ("full", "masked", "block", "diagonal", "constant")
        # the drive check, whole in summary.json and jsonl, its figures in the table's columns
        assert len(expected["drive_check"]) == robot.n
        same(record["drive_check"], expected["drive_check"])
        same(whole["drive_check"], expected["drive_check"])
        for i, a in enumerate(names):
            check = expected["drive_check"][i]
            for figure in DRIVE_FIGURES:
                same(row[f"{figure}_{a}"], check[figure])
            assert row[f"drive_ok_{a}"] == check["ok"]
        t = load_trajectory(path, robot, TrajectoryOptions(topic=TOPIC if path.suffix == ".mcap" else None)).t
        close(whole["t_peak_motor_torque"], t[expected["torque"]["motor"]["argmax"]])

    # the envelope is the maximum over the rows, and says where it is reached
    good = [paths[p.resolve()] for p in cases["good"]]
    peaks = np.array([r["max_abs"] for r in good])
    np.testing.assert_array_equal(summary["envelope"]["max_abs"], peaks.max(axis=0))
    for i, a in enumerate(names):
        for j, b in enumerate(names):
            where = summary["envelope"]["where"][i][j]
            holder = rows[Path(where["path"]).resolve()]
            assert holder[f"max_abs_{a}_{b}"] == summary["envelope"]["max_abs"][i][j]
            assert where["time"] == holder[f"t_max_abs_{a}_{b}"]
    ratios = np.array([[rows[p.resolve()][f"ratio_{a}"] for a in names] for p in cases["good"]])
    close(info["envelope"]["ratio"], ratios.max(axis=0))

    # the fleet's worst drive check is the maximum over the rows, held where it says
    worst = summary["drive_check"]
    assert [w["joint"] for w in worst] == list(names) and worst == info["drive_check"]
    for i, a in enumerate(names):
        for figure in DRIVE_FIGURES:
            values = [rows[p.resolve()][f"{figure}_{a}"] for p in cases["good"]]
            assert worst[i][figure] == max(values)
            assert rows[Path(worst[i]["where"][figure]["path"]).resolve()][f"{figure}_{a}"] == worst[i][figure]
        where = worst[i]["where"]["peak_motor_torque"]
        assert where["time"] == rows[Path(where["path"]).resolve()][f"t_peak_motor_torque_{a}"]
        oks = [rows[p.resolve()][f"drive_ok_{a}"] for p in cases["good"]]
        assert worst[i]["ok"] == (False if False in oks else (True if None not in oks else None))
        assert len(worst[i]["failed"]) == oks.count(False) and worst[i]["recordings"] == len(cases["good"])
    assert "## Drive check" in (out / "report.md").read_text()

    # the robot was loaded once per worker, not once per recording; both workers took tasks
    run_info = info["run"]
    assert run_info["computed"] == 7 and run_info["cache_hits"] == 0 and run_info["failed"] == 2
    assert run_info["workers"] == 2 and run_info["robot_loads"] == 2
    assert (out / "report.md").is_file() and (out / "figures" / "envelope.png").stat().st_size > 1000

    # a rerun computes nothing
    result, again, info = batch(data, out, scheduler)
    assert info["run"]["computed"] == 0 and info["run"]["cache_hits"] == 7
    assert "0 computed, 7 from the cache" in result.stdout
    assert again == summary

    # one new file: one computation
    added = data / "csv" / "run_new.csv"
    write_csv_trajectory(added, motion(robot, 77))
    _, summary, info = batch(data, out, scheduler)
    assert info["run"]["computed"] == 1 and info["run"]["cache_hits"] == 7
    assert len(summary["recordings"]) == 8
    # a renamed copy is a cache hit, reported under its new name
    shutil.copy(added, data / "csv" / "run_copy.csv")
    _, summary, info = batch(data, out, scheduler)
    assert info["run"]["computed"] == 0 and info["run"]["cache_hits"] == 9
    copy = next(r for r in summary["recordings"] if r["path"].endswith("run_copy.csv"))
    assert copy["max_abs"] == next(r for r in summary["recordings"] if r["path"].endswith("run_new.csv"))["max_abs"]


def test_batch_with_a_payload(scheduler, fleet, tmp_path):
    """--payload: rows equal `analyze --json --payload` on each file; the payload is part of the cache key."""
    _, robot, cases = fleet
    data, out = tmp_path / "data", tmp_path / "out"
    data.mkdir()
    files = [Path(shutil.copy(p, data)) for p in cases["good"] if p.suffix == ".csv"]
    files.append(Path(shutil.copy(cases["good"][0], data)))  # an MCAP with shuffled names and extra joints
    payload = ["--payload", "12.5@0.01,-0.02,0.08,0.03,0.04,0.02"]
    _, plain_summary, info = batch(data, out, scheduler)
    assert info["run"]["computed"] == 3
    _, summary, info = batch(data, out, scheduler, *payload)
    assert info["run"]["computed"] == 3 and info["run"]["cache_hits"] == 0  # another payload: computed again
    assert info["run"]["robot_loads"] <= 2  # the robot with its payload, once per worker
    assert summary["options"]["payload"]["mass"] == 12.5 and plain_summary["options"]["payload"] is None
    assert summary["options"]["payload"]["frame"] == analyze_json(files[0], *payload)["payload"]["frame"]
    records = {Path(r["path"]).resolve(): r for r in summary["recordings"]}
    for path in files:
        expected, record = analyze_json(path, *payload), records[path.resolve()]
        close(record["max_abs"], expected["max_abs"])
        same(record["drive_check"], expected["drive_check"])
        assert not np.allclose(record["max_abs"], next(r for r in plain_summary["recordings"]
                                                      if r["path"] == record["path"])["max_abs"])
    _, again, info = batch(data, out, scheduler, *payload)
    assert info["run"]["computed"] == 0 and again == summary


def test_interrupt_keeps_finished_results(scheduler, tmp_path):
    from inertia_study.io.fleet.batch import BatchInterrupted, plan_batch, robot_spec_for, run_batch
    from inertia_study.io.fleet.tasks import StudySettings

    robot = load_robot(ROBOT)
    for k in range(4):
        write_csv_trajectory(tmp_path / f"r{k}.csv", motion(robot, 200 + k))
    settings = StudySettings()
    plan = plan_batch([tmp_path], tmp_path / "out", robot=robot, robot_spec=robot_spec_for(ROBOT, None, robot),
                      settings=settings)

    def ctrl_c(progress):
        raise KeyboardInterrupt  # as if pressed once the first recording is in

    with pytest.raises(BatchInterrupted, match="interrupted: 1 of 4 recordings done"):
        run_batch(plan, scheduler=scheduler, on_progress=ctrl_c)
    again = run_batch(plan, scheduler=scheduler)
    assert again.cache_hits == 1 and again.computed == 3
    assert again.cluster_start > 0  # the memo knew of misses: reached before hashing
    done = run_batch(plan, scheduler=scheduler)
    assert done.cache_hits == 4 and done.computed == 0
    assert done.cluster_start == 0  # every file as the memo remembers it: no scheduler reached


def test_long_recording_split_into_range_tasks(scheduler, tmp_path):
    """A recording longer than --split is studied in range tasks on both workers; the row is the same."""
    robot = load_robot(ROBOT)
    path = tmp_path / "data" / "long.csv"
    path.parent.mkdir()
    write_csv_trajectory(path, motion(robot, 300, duration=20.0))  # 2000 samples: 4 ranges of 500
    result = run("batch", path.parent, "--robot", ROBOT, "-o", tmp_path / "out", "--scheduler", scheduler,
                 "--split", "500", "--plain", "--frame", "motor")
    assert result.exit_code == 0, result.output
    [row] = [json.loads(line) for line in (tmp_path / "out" / "recordings.jsonl").read_text().splitlines()]
    expected = json.loads(run("analyze", "--robot", ROBOT, "--trajectory", path, "--json", "--frame", "motor").stdout)
    for key in ("max_abs", "min", "max", "mean", "std"):
        close(row["summary"][key], expected[key])
    same(row["drive_check"], expected["drive_check"])  # torques of the ranges merged in order
    assert row["error"] is None and row["samples"] == 2000 and row["ranges"] == 4


def test_ctrl_c_keeps_finished_results(scheduler, tmp_path):
    """SIGINT to a running batch: one ERROR line, exit 1, every finished row in the cache; a rerun resumes."""
    import signal

    robot = load_robot(ROBOT)
    data, out = tmp_path / "data", tmp_path / "out"
    data.mkdir()
    for k in range(6):
        write_csv_trajectory(data / f"r{k}.csv", motion(robot, 400 + k, rate=1000.0, duration=30.0))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    process = subprocess.Popen([sys.executable, "-m", "inertia_study", "batch", str(data), "--robot", ROBOT, "-o", str(out),
                                "--scheduler", scheduler, "--plain"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 60
        while not list(out.glob("cache/*/*.json")) and time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    entries = list(out.glob("cache/*/*.json"))
    done = len(entries)
    assert process.returncode == 1
    errors = [line for line in stderr.splitlines() if line.startswith("ERROR")]
    assert errors == [f"ERROR: interrupted: {done} of 6 recordings done, their results kept in {out / 'cache'}; "
                      "run the same command again to do the rest"], stderr
    assert "Traceback" not in stderr and 1 <= done < 6
    for entry in entries:
        assert json.loads(entry.read_text())["error"] is None  # complete, readable rows
    _, _, info = batch(data, out, scheduler)
    assert info["run"]["cache_hits"] == done and info["run"]["computed"] == 6 - done

"""Time `inertia-study batch` on a fleet of recordings against the sum of its per-file work.

The issue's target: 200 recordings of 60 s at 1 kHz (12 M samples) on a 2-core machine, wall
time at most 1.2 x (sum of the per-file compute times) / cores, and the peak RSS of each
worker flat (the same after its last recording as after its first).

    python benchmarks/bench_batch.py               # 8 recordings (quick)
    python benchmarks/bench_batch.py --files 200   # the issue's 12 M samples

The recordings (rl15, JointState MCAP with velocities, zstd) are written once into
``--folder`` (default in /tmp) and reused. Then, each in a fresh process:

1. the reference: every recording studied one after the other by the very task the
   workers run (:func:`~inertia_study.io.fleet.tasks.study_recording`, one thread), timed;
2. the same tasks on a plain ``multiprocessing`` pool of one process per core (no Dask);
3. the batch as ``inertia-study batch`` runs it (:func:`~inertia_study.io.fleet.batch.plan_batch`,
   :func:`~inertia_study.io.fleet.batch.run_batch` and :func:`~inertia_study.io.fleet.batch.write_batch`)
   on a fresh LocalCluster of one single-threaded worker per core, with an empty cache. It
   runs in a process that has computed nothing before, as the command's own: such a process
   forks its workers (:func:`~inertia_study.io.fleet.cluster.start_method`).

It prints the ratio of the batch's wall time (tasks only; with hashing and the cluster start;
the whole command from loading the robot to the last output) to the reference's sum divided
by the cores, to the sum of the batch's own task times divided by the cores (Dask's overhead
alone: on a shared machine tasks run slower side by side than alone), and to the pool's wall
time, and each worker's peak RSS after its first and after its last recording.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

RATE = 1000.0  # [Hz]
SECONDS = 60.0
ROBOT = "rl15"


def write_fleet(folder: Path, files: int) -> list[Path]:
    """``files`` recordings of 60 s at 1 kHz, each a different smooth motion (written once)."""
    import numpy as np

    from inertia_study.io.readers.robots import load_robot
    from inertia_study.io.writers.jointstate_mcap import write_jointstate_mcap
    from inertia_study.trajectory.trajectory import Trajectory

    robot = load_robot(ROBOT)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    t = np.arange(int(SECONDS * RATE)) / RATE
    lower = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    for k in range(files):
        path = folder / f"episode{k:04d}.mcap"
        paths.append(path)
        if path.exists():
            continue
        rng = np.random.default_rng(k)
        middle = lower + (upper - lower) * rng.uniform(0.35, 0.65, robot.n)
        amplitude = 0.3 * (upper - lower) / 2 * rng.uniform(0.3, 1.0, robot.n)
        w = 2 * np.pi * rng.uniform(0.05, 0.5, robot.n)
        q = middle + amplitude * np.sin(t[:, None] * w)
        qd = amplitude * w * np.cos(t[:, None] * w)
        write_jointstate_mcap(path, Trajectory(t=t, q=q, qd=qd, qdd=0 * q, joint_names=robot.joint_names,
                                               source=f"bench {k}"))
    return paths


def pool_task(job):
    from inertia_study.io.fleet.tasks import study_recording

    return study_recording(job)["seconds"]


def process_pool(jobs, processes: int) -> tuple[float, list[float]]:
    """The jobs on a plain ``multiprocessing`` pool (spawned, warmed up): wall time [s] and task times."""
    import multiprocessing

    with multiprocessing.get_context("spawn").Pool(processes) as pool:
        pool.map(pool_task, jobs[:processes], chunksize=1)  # imports, compilation, robot
        started = time.perf_counter()
        seconds = pool.map(pool_task, jobs, chunksize=1)
        return time.perf_counter() - started, seconds


def reference_task(jobs):
    """Every job one after the other in this (fresh) process, after one to load the kernels: the task times."""
    from inertia_study.io.fleet.tasks import study_recording

    study_recording(jobs[0])  # compile and load once, as each worker does on its first task
    seconds = []
    for job in jobs:
        outcome = study_recording(job)
        assert outcome["row"]["error"] is None, outcome["row"]["error"]
        seconds.append(outcome["seconds"])
    return seconds


def reference_times(jobs) -> list[float]:
    """:func:`reference_task` in a process of its own (this one computes nothing, as the command's own)."""
    import multiprocessing

    with multiprocessing.get_context("spawn").Pool(1) as pool:
        return pool.apply(reference_task, (jobs,))


def batch_child(folder: Path, files: int, workers: int | None) -> None:
    """The batch as ``inertia-study batch`` runs it, in this fresh process; prints its timings as JSON.

    A fresh process, as the command's own: nothing computed before the cluster starts (so its
    workers are forked, see :func:`~inertia_study.io.fleet.cluster.start_method`).
    """
    import json

    started = time.perf_counter()
    from inertia_study.io.fleet.batch import plan_batch, robot_spec_for, run_batch, write_batch
    from inertia_study.io.fleet.cluster import start_method
    from inertia_study.io.fleet.tasks import StudySettings
    from inertia_study.io.readers.robots import load_robot

    imported = time.perf_counter()
    paths = sorted((folder / "data").glob("episode*.mcap"))[:files]
    out = folder / "out"
    robot = load_robot(ROBOT)
    plan = plan_batch(paths, out, robot=robot, robot_spec=robot_spec_for(ROBOT, None, robot), settings=StudySettings())
    planned = time.perf_counter()
    method = start_method()
    result = run_batch(plan, workers=workers)
    ran = time.perf_counter()
    write_batch(plan, result)
    written = time.perf_counter()
    assert result.computed == len(paths) and not result.failed
    print(json.dumps({"imports": imported - started, "plan": planned - imported, "run": ran - planned,
                      "write": written - ran, "whole": written - imported, "wall": result.wall,
                      "warm_up": result.warm_up, "hashing": result.hashing, "cluster_start": result.cluster_start,
                      "seconds": result.seconds, "workers": result.workers, "robot_loads": result.robot_loads,
                      "rss_first": result.rss_first, "peak_rss": result.peak_rss, "method": method}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--files", type=int, default=8, help="recordings of 60 s at 1 kHz")
    parser.add_argument("--folder", type=Path, default=Path(tempfile.gettempdir()) / "inertia-study-bench-batch")
    parser.add_argument("--workers", type=int, default=None, help="default: one per core")
    parser.add_argument("--batch-child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.batch_child:
        batch_child(args.folder, args.files, args.workers)
        return

    import json
    import subprocess

    from inertia_study.io.fleet.batch import RecordingJob, robot_spec_for
    from inertia_study.io.fleet.cluster import machine_cores
    from inertia_study.io.fleet.tasks import StudySettings
    from inertia_study.io.readers.robots import load_robot

    started = time.perf_counter()
    paths = write_fleet(args.folder / "data", args.files)
    print(f"{len(paths)} recordings of {SECONDS:g} s at {RATE:g} Hz in {args.folder / 'data'} "
          f"({time.perf_counter() - started:.1f} s to write the missing ones)")
    robot = load_robot(ROBOT)
    spec = robot_spec_for(ROBOT, None, robot)
    jobs = [RecordingJob(path=str(path), robot=spec, settings=StudySettings()) for path in paths]
    cores = args.workers or machine_cores()

    reference = reference_times(jobs)
    samples = sum(int(SECONDS * RATE) for _ in paths)
    ideal = sum(reference) / cores
    print(f"reference: {len(reference)} recordings one after the other in {sum(reference):.2f} s "
          f"({samples / sum(reference) / 1e6:.3g} M samples/s); / {cores} cores = {ideal:.2f} s")

    pool_wall, pool_seconds = process_pool(jobs, cores)
    print(f"process pool (no Dask): {len(jobs)} recordings on {cores} processes in {pool_wall:.2f} s after its "
          f"start; task times sum to {sum(pool_seconds):.2f} s")

    shutil.rmtree(args.folder / "out", ignore_errors=True)
    child = subprocess.run([sys.executable, __file__, "--batch-child", "--files", str(args.files), "--folder",
                            str(args.folder)] + (["--workers", str(args.workers)] if args.workers else []),
                           check=True, capture_output=True, text=True)
    b = json.loads(child.stdout.strip().splitlines()[-1])
    before_tasks = b["run"] - b["wall"]
    print(f"batch (a fresh process, workers started by {b['method']}): {len(b['seconds'])} recordings on "
          f"{len(b['workers'])} workers, robot loaded {b['robot_loads']}x; {b['wall']:.2f} s from the first task to "
          f"the last result ({samples / b['wall'] / 1e6:.3g} M samples/s); task times sum to {sum(b['seconds']):.2f} s")
    print(f"  before the first task: {b['plan']:.2f} s loading the robot and finding the inputs, then {before_tasks:.2f} s: "
          f"cluster start {b['cluster_start']:.2f} s, workers loading robot and kernels {b['warm_up']:.2f} s while "
          f"hashing {b['hashing']:.2f} s; after: {b['write']:.2f} s writing the tables, summary and report")
    print(f"  the whole command {b['whole']:.2f} s (and {b['imports']:.2f} s importing the package before it)")
    print(f"ratio wall / (reference sum / cores): {b['wall'] / ideal:.3f} (tasks only), "
          f"{b['run'] / ideal:.3f} (with hashing and the cluster start), {b['whole'] / ideal:.3f} (the whole command: "
          f"robot, inputs, hashing, cluster, tasks, outputs); target <= 1.2")
    own = sum(b["seconds"]) / cores
    print(f"ratio wall / (sum of the batch's own task times / cores): {b['wall'] / own:.3f} (tasks only: Dask's "
          f"scheduling overhead alone), {b['run'] / own:.3f} (with hashing and the cluster start), {b['whole'] / own:.3f} "
          f"(the whole command)")
    print(f"  the tasks side by side took {sum(b['seconds']) / sum(reference):.3f} x their time one at a time (the pool's: "
          f"{sum(pool_seconds) / sum(reference):.3f} x): what {cores} tasks at once cost each other on these cores")
    print(f"ratio wall / process pool wall: {b['wall'] / pool_wall:.3f} (the same tasks without Dask, same cores)")
    for worker in sorted(b["workers"]):
        print(f"  worker {worker}: {b['workers'][worker]} recordings, peak RSS {b['rss_first'][worker] / 2**20:.0f} MB "
              f"after its first, {b['peak_rss'][worker] / 2**20:.0f} MB after its last")


if __name__ == "__main__":
    main()

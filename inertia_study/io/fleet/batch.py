"""A batch run: the recordings, what the cache already has, the rest on Dask, the fleet outputs.

:func:`plan_batch` checks everything that can be checked before a cluster starts (inputs,
output folder, robot); :func:`run_batch` hashes each recording, takes the cached rows and
submits one task per remaining recording (:func:`~inertia_study.io.fleet.tasks.study_recording`),
storing each row in the cache as soon as it arrives; :func:`write_batch` writes the tables,
``summary.json`` and the report.

A batch that will compute something starts its cluster before hashing, so the workers load
the robot and the kernels while the recordings are hashed (the cache's memo of the last
run's hashes, by file size and modification time, tells beforehand whether every recording
is likely a cache hit; the content hashes alone decide what is one).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

from inertia_study.analysis.fleet import failed_row, fleet_couplings, fleet_envelope, worst_recordings
from inertia_study.errors import InertiaStudyError, OutputError
from inertia_study.io.fleet.cache import ResultCache, result_key
from inertia_study.io.fleet.inputs import content_hash, find_recordings
from inertia_study.io.fleet.tasks import (
    RecordingJob,
    RobotSpec,
    StudySettings,
    peak_rss,
    settings_for,
    study_recording,
    warm_worker,
)
from inertia_study.model.payload import parse_payload, payload_summary
from inertia_study.model.robot import Robot
from inertia_study.version import __version__

CACHE_FOLDER = "cache"
HASH_THREADS = 4  # hashlib releases the GIL: the reads of one overlap the hashing of another


class BatchInterrupted(InertiaStudyError, RuntimeError):
    """The batch was interrupted (Ctrl-C); the finished recordings are in the cache."""


@dataclass(frozen=True)
class BatchPlan:
    """What a batch will do.

    Attributes:
        output: the output folder.
        robot: the robot, loaded by the caller (joint names and units of the outputs).
        robot_spec: how workers load it.
        settings: the study settings of every recording.
        jobs: one per recording, in input order.

    """

    output: Path
    robot: Robot
    robot_spec: RobotSpec
    settings: StudySettings
    jobs: tuple[RecordingJob, ...]

    def fingerprints(self) -> list[str]:
        """The fingerprint of each job's settings (the part of its cache key besides its content)."""
        return [settings_fingerprint(self.robot_spec, settings_for(Path(job.path), self.settings)) for job in self.jobs]


@dataclass
class BatchProgress:
    """Where a running batch stands, handed to the progress callback after each recording.

    Attributes:
        total: recordings in the batch.
        done: recordings finished (cached ones included).
        cached: cache hits.
        failed: recordings with an error.
        samples: samples studied by this run (not counting cache hits).
        elapsed: seconds since the computation started.
        row: the row just finished, or None for the first call.

    """

    total: int
    done: int = 0
    cached: int = 0
    failed: int = 0
    samples: int = 0
    elapsed: float = 0.0
    row: dict | None = None

    @property
    def rate(self) -> float:
        """Samples per second studied by this run."""
        return self.samples / self.elapsed if self.elapsed > 0 else 0.0

    @property
    def eta(self) -> float | None:
        """Seconds left, from the mean time per computed recording so far (None before one)."""
        computed = self.done - self.cached
        left = self.total - self.done
        if computed <= 0 or self.elapsed <= 0:
            return None if left else 0.0
        return left * self.elapsed / computed


@dataclass
class BatchResult:
    """A finished batch.

    Attributes:
        rows: one per recording, in input order.
        cache_hits: rows taken from the cache.
        computed: rows computed by this run.
        robot_loads: robot loads on the workers (at most one per worker process).
        workers: the worker of each computed row.
        seconds: per computed recording, the task's time [s].
        peak_rss: the largest peak RSS reported by each worker [bytes].
        rss_first: each worker's peak RSS after its first task [bytes].
        wall: seconds from submitting the first task to the last result.
        warm_up: seconds to load the robot and kernels on the workers before that (while
            the recordings are hashed when the cluster started first).
        hashing: seconds to hash the recordings.
        cluster_start: seconds to start the local cluster or reach the scheduler (0: none).

    """

    rows: list[dict]
    cache_hits: int = 0
    computed: int = 0
    robot_loads: int = 0
    workers: dict[str, int] = field(default_factory=dict)
    seconds: list[float] = field(default_factory=list)
    peak_rss: dict[str, int] = field(default_factory=dict)
    rss_first: dict[str, int] = field(default_factory=dict)
    wall: float = 0.0
    warm_up: float = 0.0
    hashing: float = 0.0
    cluster_start: float = 0.0

    @property
    def failed(self) -> list[dict]:
        """The rows with an error."""
        return [row for row in self.rows if row["error"] is not None]


def file_fingerprint(path: Path | None) -> str:
    """The content hash of a file, or empty when there is none."""
    return content_hash(path) if path is not None and path.is_file() else ""


def settings_fingerprint(robot_spec: RobotSpec, settings: StudySettings) -> str:
    """A digest of everything besides the recording that a row depends on."""
    text = json.dumps({"robot": dataclasses.asdict(robot_spec), "settings": dataclasses.asdict(settings),
                       "version": __version__}, sort_keys=True, default=str)
    return hashlib.blake2b(text.encode(), digest_size=20).hexdigest()


def check_output_folder(output: Path) -> Path:
    """Create the output folder if needed; refuse a file or a folder whose parent is missing."""
    output = Path(output)
    if output.exists() and not output.is_dir():
        raise OutputError(f"{output}: is a file, not a folder (the batch writes several files into a folder)")
    if not output.exists():
        if not output.parent.is_dir():
            raise OutputError(f"{output}: the folder above it, {output.parent}, does not exist")
        try:
            output.mkdir()
        except OSError as err:
            raise OutputError(f"{output}: cannot create the folder: {err.strerror or err}") from err
    return output


def robot_spec_for(spec: str, drives: Path | None, robot: Robot, *, payload: str | None = None,
                   payload_frame: str | None = None) -> RobotSpec:
    """The :class:`RobotSpec` of a loaded robot, with the hash of its files and the payload it carries.

    ``robot`` is the robot as loaded from ``spec`` and ``drives`` (without the payload);
    ``payload`` is the text :func:`~inertia_study.model.payload.parse_payload` takes, applied
    by each worker once, when it loads the robot. Both are part of every cache key.
    """
    parts = [file_fingerprint(robot.source), file_fingerprint(drives)]
    return RobotSpec(spec=spec, drives=str(drives) if drives else None, fingerprint=":".join(parts),
                     payload=payload, payload_frame=payload_frame)


def batch_options(plan: BatchPlan) -> dict:
    """The ``options`` object of ``summary.json``: robot, drives, payload, frame, method, reading, split."""
    spec, settings = plan.robot_spec, plan.settings
    payload = None
    if spec.payload is not None:
        payload = payload_summary(parse_payload(spec.payload), spec.payload_frame, plan.robot)
    return {"robot": spec.spec, "drives": spec.drives, "payload": payload, "frame": settings.frame,
            "method": settings.method, "reading": dataclasses.asdict(settings.reading), "split": settings.split,
            "strict_limits": settings.strict_limits}


def plan_batch(inputs: Sequence[str | Path], output: Path, *, robot: Robot, robot_spec: RobotSpec,
               settings: StudySettings) -> BatchPlan:
    """Find the recordings and check the output folder (nothing is read yet).

    Raises:
        BatchInputError: an input names no recording.
        OutputError: ``output`` is a file or cannot be created.

    """
    output = Path(output)
    if output.exists() and not output.is_dir():
        check_output_folder(output)
    recordings = find_recordings(inputs, exclude=[output])
    check_output_folder(output)
    jobs = tuple(RecordingJob(path=str(path), robot=robot_spec, settings=settings) for path in recordings)
    return BatchPlan(output=output, robot=robot, robot_spec=robot_spec, settings=settings, jobs=jobs)


def hash_inputs(plan: BatchPlan, *, threads: int = HASH_THREADS) -> list[str]:
    """The content hash of every recording of ``plan``, in order."""
    with ThreadPoolExecutor(max_workers=threads) as pool:  # hashlib releases the GIL
        return list(pool.map(content_hash, [Path(job.path) for job in plan.jobs]))


def lost_task(job: RecordingJob, err: BaseException) -> dict:
    """The outcome of a task that failed outside the recording's study (a worker died)."""
    text = " ".join(str(err).split()) or type(err).__name__
    return {"row": failed_row(job.path, f"{job.path}: task failed on the cluster: {text}"), "cacheable": False,
            "robot_loaded": False, "worker": "?", "seconds": 0.0, "peak_rss": 0}


def run_batch(plan: BatchPlan, *, scheduler: str | None = None, workers: int | None = None,
              on_progress: Callable[[BatchProgress], None] | None = None) -> BatchResult:
    """Rows for every recording of ``plan``: cached ones, and the rest computed on Dask.

    Args:
        plan: from :func:`plan_batch`.
        scheduler: ``tcp://HOST:PORT`` of a running scheduler; None: a local cluster.
        workers: local worker processes (default one per core), or the workers to wait for.
        on_progress: called after each recording (cached ones first).

    Raises:
        BatchInputError: a recording cannot be read.
        ClusterError: the scheduler cannot be reached.
        BatchInterrupted: Ctrl-C; every recording finished so far is in the cache.

    """
    cache = ResultCache(plan.output / CACHE_FOLDER)
    fingerprints = plan.fingerprints()
    result = BatchResult(rows=[])
    with ExitStack() as stack:
        cluster = None
        if cache.likely_misses([job.path for job in plan.jobs], fingerprints):
            cluster = stack.enter_context(Cluster(plan, scheduler=scheduler, workers=workers, result=result))
        started = time.perf_counter()
        hashes = hash_inputs(plan)
        result.hashing = time.perf_counter() - started
        keys = [result_key(h, f) for h, f in zip(hashes, fingerprints)]
        cache.remember([job.path for job in plan.jobs], hashes)
        rows, todo, progress = cached_rows(plan, keys, cache, result, on_progress)
        if todo:
            if cluster is None:
                cluster = stack.enter_context(Cluster(plan, scheduler=scheduler, workers=workers, result=result))
            try:
                compute(plan, keys, todo, rows, cache, result, progress, on_progress, cluster=cluster)
            except KeyboardInterrupt:
                done = sum(cache.entry(key).is_file() for key in keys)  # what a rerun will find
                raise BatchInterrupted(f"interrupted: {done} of {len(keys)} recordings done, their results kept in "
                                       f"{plan.output / CACHE_FOLDER}; run the same command again to do the rest") from None
    result.rows = [row for row in rows if row is not None]
    return result


def cached_rows(plan: BatchPlan, keys: Sequence[str], cache: ResultCache, result: BatchResult,
                on_progress: Callable[[BatchProgress], None] | None) -> tuple[list[dict | None], list[int], BatchProgress]:
    """The rows the cache has (None for the others), the indices still to compute, the progress so far."""
    report = on_progress or (lambda _: None)
    rows: list[dict | None] = [None] * len(keys)
    progress = BatchProgress(total=len(keys))
    todo = []
    for index, (job, key) in enumerate(zip(plan.jobs, keys)):
        row = rows[index] = cache.get(key, job.path)
        if row is None:
            todo.append(index)
            continue
        result.cache_hits += 1
        progress.done += 1
        progress.cached += 1
        progress.failed += row["error"] is not None
        progress.row = row
        report(progress)
    return rows, todo, progress


class Cluster:
    """The batch's Dask client, its workers warming up from the moment it starts (a context manager).

    On entering, the local cluster starts (or the scheduler is reached) and every worker is
    given its warm-up task (:func:`~inertia_study.io.fleet.tasks.warm_worker`: the robot and
    the kernels), which runs while the caller goes on (hashing the recordings);
    :meth:`ready` waits for the warm-ups, so the recordings' tasks are timed alone.
    """

    def __init__(self, plan: BatchPlan, *, scheduler: str | None, workers: int | None, result: BatchResult) -> None:
        self.plan, self.scheduler, self.workers, self.result = plan, scheduler, workers, result
        self.stack = ExitStack()
        self.warming: list = []
        self.started = 0.0

    def __enter__(self) -> Cluster:
        from inertia_study.io.fleet.cluster import dask_client

        started = time.perf_counter()
        self.client = self.stack.enter_context(dask_client(self.scheduler, workers=self.workers))
        self.started = time.perf_counter()
        self.result.cluster_start = self.started - started
        addresses = sorted(self.client.scheduler_info(n_workers=-1)["workers"])[:len(self.plan.jobs)]
        self.warming = [self.client.submit(warm_worker, self.plan.robot_spec, self.plan.settings.method,
                                           workers=[address], allow_other_workers=False, pure=False,
                                           key=f"inertia-study-warm-up-{address}")
                        for address in addresses]
        return self

    def ready(self):
        """The client, once every worker has loaded the robot and the kernels."""
        for outcome in self.client.gather(self.warming):
            self.result.robot_loads += bool(outcome["robot_loaded"])
        self.warming = []
        self.result.warm_up = time.perf_counter() - self.started
        return self.client

    def __exit__(self, *exc) -> None:
        self.stack.close()


def compute(plan: BatchPlan, keys: Sequence[str], todo: list[int], rows: list[dict | None], cache: ResultCache,
            result: BatchResult, progress: BatchProgress, on_progress: Callable[[BatchProgress], None] | None, *,
            cluster: Cluster) -> None:
    """Submit ``todo`` (indices into ``plan.jobs``) and fold each result in as it arrives."""
    from distributed import as_completed

    report = on_progress or (lambda _: None)
    client = cluster.ready()
    started = time.perf_counter()
    futures = {client.submit(study_recording, plan.jobs[i], key=f"inertia-study-{keys[i]}-{i}", pure=False): i
               for i in todo}
    for future in as_completed(futures, loop=client.loop):
        index = futures[future]
        try:
            outcome = future.result()
        except Exception as err:  # noqa: BLE001 (the worker died or the task could not run)
            outcome = lost_task(plan.jobs[index], err)
        future.release()
        row = outcome["row"]
        if outcome["cacheable"]:
            cache.put(keys[index], row)
        rows[index] = row
        fold(result, outcome)
        progress.done += 1
        progress.failed += row["error"] is not None
        progress.samples += row["samples"] or 0
        progress.elapsed = time.perf_counter() - started
        progress.row = row
        report(progress)
    result.wall = time.perf_counter() - started


def fold(result: BatchResult, outcome: dict) -> None:
    """Count one task's outcome into ``result``."""
    worker = outcome["worker"]
    result.computed += 1
    result.robot_loads += bool(outcome["robot_loaded"])
    result.workers[worker] = result.workers.get(worker, 0) + 1
    result.seconds.append(outcome["seconds"])
    result.rss_first.setdefault(worker, outcome["peak_rss"])
    result.peak_rss[worker] = max(result.peak_rss.get(worker, 0), outcome["peak_rss"])


def write_batch(plan: BatchPlan, result: BatchResult) -> list[Path]:
    """Write the fleet outputs into ``plan.output``; return the files written."""
    from inertia_study.io.writers.fleet_outputs import write_fleet

    envelope = fleet_envelope(result.rows)
    couplings = fleet_couplings(result.rows, plan.robot.n)
    worst = worst_recordings(result.rows, envelope) if envelope is not None else []
    run = {"recordings": len(result.rows), "cache_hits": result.cache_hits, "computed": result.computed,
           "failed": len(result.failed), "robot_loads": result.robot_loads, "workers": len(result.workers),
           "client_peak_rss": peak_rss()}
    return write_fleet(plan.output, result.rows, robot=plan.robot, frame=plan.settings.frame, envelope=envelope,
                       couplings=couplings, worst=worst, run=run, options=batch_options(plan))

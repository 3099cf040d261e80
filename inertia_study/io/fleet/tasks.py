"""What runs on a Dask worker: one recording in, one fleet row out.

The task travels as a reference to :func:`study_recording` plus a small
:class:`RecordingJob` (paths and options, a few hundred bytes); the recording itself is read
by the worker from its path, so every worker must see the files under the same names. The
robot is loaded once per worker process and kept in :data:`ROBOTS`, keyed by the robot's
:class:`RobotSpec` (name or path, drives file, and the hash of their contents), so a worker
studying 100 recordings loads it once.

A recording longer than ``StudySettings.split`` samples is cut into ranges: its task reads it,
hands the trajectory to the scheduler and runs each pass of the coupling study as one task
per range (:func:`study_in_ranges`), so one long recording also uses every core.
"""

from __future__ import annotations

import os
import resource
import threading
import time
from collections.abc import Mapping
from contextlib import nullcontext
from dataclasses import dataclass, field, replace
from pathlib import Path

from inertia_study.analysis.coupling.study import (
    CouplingOptions,
    CouplingStudy,
    FirstPass,
    ModelPlan,
    SecondPass,
    finish_study,
    first_pass,
    plan_models,
    second_pass,
    study_coupling,
)
from inertia_study.analysis.fleet import failed_row, recording_row
from inertia_study.analysis.torques import SeriesAccumulator, TorqueSink
from inertia_study.dynamics.backends import DEFAULT_METHOD
from inertia_study.dynamics.inertia import CHUNK_SIZE
from inertia_study.errors import InertiaStudyError, TrajectoryError
from inertia_study.io.fleet import SPLIT_SAMPLES
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.readers.trajectories import TrajectoryOptions, limit_messages, load_trajectory
from inertia_study.io.spill import spill_inertia
from inertia_study.model.payload import parse_payload, with_payload
from inertia_study.model.robot import Robot
from inertia_study.trajectory.trajectory import Trajectory


@dataclass(frozen=True)
class RobotSpec:
    """Which robot to load, as ``load_robot`` takes it.

    Attributes:
        spec: a name or a path (as ``--robot``).
        drives: the drives overlay, or None.
        fingerprint: a hash of the robot and drives files' contents (empty for a name), so a
            worker never reuses a robot whose files have changed.
        payload: a payload the robot carries, ``MASS[@X,Y,Z[,IXX,IYY,IZZ]]``
            (:func:`~inertia_study.model.payload.parse_payload`), or None.
        payload_frame: the frame that carries it (None: the tool frame).

    """

    spec: str
    drives: str | None = None
    fingerprint: str = ""
    payload: str | None = None
    payload_frame: str | None = None

    def load(self) -> Robot:
        """The robot (reads its files), carrying the payload if there is one."""
        robot = load_robot(self.spec, drives=Path(self.drives) if self.drives else None)
        if self.payload is None:
            return robot
        return with_payload(robot, parse_payload(self.payload), self.payload_frame)


@dataclass(frozen=True)
class StudySettings:
    """Everything a recording's row depends on besides the recording and the robot.

    Attributes:
        frame: frame of the element statistics (``link``, ``paper``, ``motor``).
        method: inertia backend.
        reading: how to read each file (topic, fixed joints, time base, resampling, window).
        coupling: options of the coupling study.
        strict_limits: a position outside the joint limits fails the recording.
        split: a recording longer than this many samples is studied in ranges of about
            this size, one task each, on whichever workers are free (0: never split).
        names: how the caller spells the library's parameter names in messages (the CLI's
            flags); see :meth:`~inertia_study.errors.InertiaStudyError.spelled`.

    """

    frame: str = "paper"
    method: str = DEFAULT_METHOD
    split: int = SPLIT_SAMPLES
    reading: TrajectoryOptions = field(default_factory=TrajectoryOptions)
    coupling: CouplingOptions = field(default_factory=CouplingOptions)
    strict_limits: bool = False
    names: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class RecordingJob:
    """One task: a recording and how to study it."""

    path: str
    robot: RobotSpec
    settings: StudySettings


ROBOTS: dict[RobotSpec, Robot] = {}  # this process' robots (a worker's cache)
ROBOTS_LOCK = threading.Lock()


def worker_robot(spec: RobotSpec) -> tuple[Robot, bool]:
    """The robot of ``spec``, loaded on first use in this process; and whether this call loaded it."""
    with ROBOTS_LOCK:
        if spec in ROBOTS:
            return ROBOTS[spec], False
        robot = spec.load()
        ROBOTS[spec] = robot
        return robot, True


def peak_rss() -> int:
    """Peak resident memory of this process so far [bytes]."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def settings_for(path: str | Path, settings: StudySettings) -> StudySettings:
    """The settings that apply to ``path``: a fleet mixes formats, and the MCAP options leave others alone."""
    if Path(path).suffix.lower() == ".mcap" or not settings.reading.recording_only():
        return settings
    return replace(settings, reading=replace(settings.reading, topic=None, fix={}, time="auto", resample=None))


def study_file(path: str, robot: Robot, settings: StudySettings, spec: RobotSpec) -> dict:
    """The fleet row of one recording (raises the project's errors)."""
    trajectory = load_trajectory(Path(path), robot, settings_for(path, settings).reading)
    limits = limit_messages(Path(path), robot, trajectory)
    if limits and settings.strict_limits:
        raise TrajectoryError(limits[0])
    ranges = [slice(0, trajectory.samples)]
    if settings.split and trajectory.samples > settings.split and in_worker():
        ranges = sample_ranges(trajectory.samples, settings.split)
    if len(ranges) > 1:
        study = study_in_ranges(robot, trajectory, settings, spec, ranges)
    else:
        # pass 1's H kept for pass 2 when the temporary folder has room (else computed again), as `report` does
        with spill_inertia(robot.n, trajectory.samples) or nullcontext() as spill:
            study = study_coupling(robot, trajectory, options=settings.coupling, method=settings.method, keep=spill)
    row = recording_row(study, frame=settings.frame, path=path)
    row["notes"] += limits
    row["ranges"] = len(ranges)  # tasks per pass
    return row


def sample_ranges(samples: int, size: int, *, align: int | None = None) -> list[slice]:
    """About ``samples / size`` consecutive ranges covering ``samples``, cut at multiples of ``align``.

    By default ranges of at least a chunk are cut where the whole-trajectory chunks are
    (:data:`~inertia_study.dynamics.inertia.CHUNK_SIZE`), so every chunk of H is the same.
    """
    if align is None:
        align = CHUNK_SIZE if size >= CHUNK_SIZE else 1
    count = max(1, -(-samples // max(size, 1)))
    step = max(align, -(-samples // count // align) * align)
    return [slice(start, min(start + step, samples)) for start in range(0, samples, step)]


def range_first_pass(spec: RobotSpec, trajectory: Trajectory, samples: slice,
                     method: str) -> tuple[FirstPass, dict[str, SeriesAccumulator] | None]:
    """Pass 1 of the coupling study over one range (a task), with the range's torque accumulators."""
    one_thread()
    robot = worker_robot(spec)[0]
    torques = torque_sink(robot, trajectory)
    first = first_pass(robot, trajectory, samples, method=method, sinks=[] if torques is None else [torques])
    return first, None if torques is None else torques.accumulator.series()


def torque_sink(robot: Robot, trajectory: Trajectory) -> TorqueSink | None:
    """The torques the coupling study computes with H (default loads; none for a floating base)."""
    return None if robot.base_dofs else TorqueSink(robot, trajectory)


def range_second_pass(spec: RobotSpec, trajectory: Trajectory, plan: ModelPlan, samples: slice,
                      options: CouplingOptions, method: str) -> SecondPass:
    """Pass 2 of the coupling study over one range (a task)."""
    one_thread()
    return second_pass(worker_robot(spec)[0], trajectory, plan, samples, options=options, method=method)


def study_in_ranges(robot: Robot, trajectory: Trajectory, settings: StudySettings, spec: RobotSpec,
                    ranges: list[slice]) -> CouplingStudy:
    """The coupling study of a long recording, each pass cut into range tasks on the cluster.

    Runs inside a task: the trajectory is handed to the scheduler once, the range tasks go to
    any free worker (which fetches it), and this task leaves its worker slot while it waits.
    The passes join in order, so the study equals a single pass up to the rounding of the
    sums behind mean and std.
    """
    from distributed import worker_client

    with worker_client() as client:
        [shared] = client.scatter([trajectory], hash=False)
        parts = client.gather([client.submit(range_first_pass, spec, shared, r, settings.method, pure=False)
                               for r in ranges])
        first = parts[0][0]
        for part, _ in parts[1:]:
            first.merge(part)
        torques = torque_sink(robot, trajectory)
        if torques is not None:
            for _, series in parts:
                torques.accumulator.merge(series)
        plan = plan_models(robot, first, settings.coupling)
        seconds = client.gather([client.submit(range_second_pass, spec, shared, plan, r, settings.coupling,
                                               settings.method, pure=False) for r in ranges])
    second = second_pass(robot, trajectory, plan, slice(0, 0), options=settings.coupling, method=settings.method)
    for part in seconds:
        second.merge(part)
    return finish_study(robot, trajectory, plan, second, options=settings.coupling, method=settings.method,
                        torques=None if torques is None else torques.accumulator.result())


def in_worker() -> bool:
    """Whether this runs inside a Dask worker's task."""
    try:
        from distributed import get_worker

        get_worker()
    except (ImportError, ValueError):
        return False
    return True


def one_thread() -> None:
    """Run this task's compiled kernels on one thread: the cluster's workers are the parallelism.

    Through :func:`~inertia_study.dynamics.backends.threads.configure_threads`, so the kernels'
    own first-use default (half the CPUs) does not override it in a worker's first task.
    """
    from inertia_study.dynamics.backends.threads import configure_threads

    configure_threads(1)  # numba's setting is per calling thread: set on every task


WARM_SAMPLES = 64


def warm_worker(spec: RobotSpec, method: str = DEFAULT_METHOD) -> dict:
    """Load the robot and the compiled kernels on this worker before its first recording (a task).

    Studies a short motion inside the joint limits, so the first recording's task times the
    recording alone, like every other. Returns ``{"worker", "robot_loaded", "seconds"}``.
    A robot that does not load here is left for the recordings' tasks to report.
    """
    import numpy as np

    started = time.perf_counter()
    one_thread()
    try:
        robot, loaded = worker_robot(spec)
    except InertiaStudyError:
        return {"worker": worker_name(), "robot_loaded": False, "seconds": time.perf_counter() - started}
    t = np.arange(WARM_SAMPLES) * 1e-3
    lower = np.where(np.isfinite(robot.lower), robot.lower, -1.0)
    upper = np.where(np.isfinite(robot.upper), robot.upper, 1.0)
    w = 2 * np.pi * 5.0
    q = (lower + upper) / 2 + 0.01 * (upper - lower) * np.sin(w * t)[:, None]
    qd = 0.01 * (upper - lower) * w * np.cos(w * t)[:, None]
    qdd = -0.01 * (upper - lower) * w**2 * np.sin(w * t)[:, None]
    try:
        trajectory = Trajectory(t=t, q=q, qd=qd, qdd=qdd, joint_names=robot.joint_names, source="warm-up")
        study_coupling(robot, trajectory, method=method)
    except Exception:  # noqa: BLE001, S110 (only a head start: the first recording does the same work)
        pass
    return {"worker": worker_name(), "robot_loaded": loaded, "seconds": time.perf_counter() - started}


def study_recording(job: RecordingJob) -> dict:
    """Run one job; never raises for a bad recording.

    Returns:
        ``{"row", "cacheable", "robot_loaded", "worker", "seconds", "peak_rss"}``: the fleet
        row (with ``error`` set when the recording could not be studied), whether the row may
        be cached (the project's errors are; an unexpected failure is not), whether this task
        loaded the robot, the worker process, the time spent [s] and the worker's peak RSS
        [bytes] after the task.

    """
    started = time.perf_counter()
    one_thread()
    robot_loaded, cacheable = False, True
    try:
        robot, robot_loaded = worker_robot(job.robot)
    except InertiaStudyError as err:  # this worker cannot load it (files not shared?): not the recording's fault
        row, cacheable = failed_row(job.path, f"on worker {worker_name()}: {err.spelled(job.settings.names)}"), False
    else:
        try:
            row = study_file(job.path, robot, job.settings, job.robot)
        except InertiaStudyError as err:
            row = failed_row(job.path, err.spelled(job.settings.names))
        except MemoryError:
            row, cacheable = failed_row(job.path, f"{job.path}: out of memory on worker {worker_name()}"), False
        except Exception as err:  # noqa: BLE001 (one bad file must not stop the fleet)
            text = " ".join(str(err).split())
            row, cacheable = failed_row(job.path, f"{job.path}: unexpected {type(err).__name__}: {text}"), False
    return {"row": row, "cacheable": cacheable, "robot_loaded": robot_loaded, "worker": worker_name(),
            "seconds": time.perf_counter() - started, "peak_rss": peak_rss()}


def worker_name() -> str:
    """The Dask worker's address, or the process id outside a worker."""
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"pid {os.getpid()}"

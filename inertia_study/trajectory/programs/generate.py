"""Generating a program's trajectory: moves one after the other, sampled every period.

Moves run back to back, each from rest to rest, on one continuous time line; the
trajectory samples it at ``t_k = k * period`` for ``k = 0 .. K`` with ``K * period`` the
first grid time at or after the end, where the robot stands at its final configuration. A
move need not end on a grid time: samples are the exact motion at their times, so ``q`` and
``qd`` are continuous and ``qdd`` is exact (it jumps where a trapezoid switches phase).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from inertia_study.model.limits import MAX_SAMPLES
from inertia_study.model.robot import Robot
from inertia_study.trajectory.programs.kinematics import Kinematics
from inertia_study.trajectory.programs.lin import LinChecks, LinSegment
from inertia_study.trajectory.programs.program import Program, Ptp, Wait
from inertia_study.trajectory.programs.ptp import plan_ptp
from inertia_study.trajectory.trajectory import Trajectory

ANALYTIC = "analytic: exact derivatives of the programmed motion"


@dataclass(frozen=True)
class MoveReport:
    """One executed move.

    Its index, kind, start time and duration [s], and what sets its speed (leading axis or
    path).
    """

    index: int
    kind: str
    start: float
    duration: float
    detail: str


@dataclass(frozen=True)
class GeneratedProgram:
    """A program's trajectory and what each move did."""

    trajectory: Trajectory
    moves: tuple[MoveReport, ...]


def grid_indices(period: float, start: float, end: float) -> np.ndarray:
    """The ``k`` with ``start <= k * period < end``."""
    return np.arange(_first_at_or_after(period, start), _first_at_or_after(period, end))


def _first_at_or_after(period: float, time: float) -> int:
    """The smallest ``k >= 0`` with ``k * period >= time`` (exact in floating point)."""
    k = max(math.ceil(time / period), 0)
    while k > 0 and (k - 1) * period >= time:
        k -= 1
    while k * period < time:
        k += 1
    return k


def check_samples(period: float, end: float, move) -> None:
    """Refuse a move whose end ``end`` [s] takes the trajectory past :data:`MAX_SAMPLES` (before sampling it).

    Raises:
        LimitExceeded: naming the move, the sample count and the limit.

    """
    samples = end / period + 1 if period > 0 else math.inf
    MAX_SAMPLES.check(samples, f"{move.where}move {move.index} ({move.kind}) ends at t = {end:.6g} s: at a period of "
                               f"{period:.6g} s the trajectory would have ")


class _Frames(dict):
    """Kinematics per frame name, built on first use."""

    def __init__(self, robot: Robot) -> None:
        super().__init__()
        self.robot = robot

    def get_frame(self, name: str, where: str) -> Kinematics:
        if name not in self:
            self[name] = Kinematics(self.robot.model, name, where)
        return self[name]


def plan_move(move, q0: np.ndarray, program: Program, robot: Robot, frames: _Frames):
    """A segment with ``duration`` and ``sample(tau, ...)`` for ``move`` starting at ``q0``."""
    if isinstance(move, Wait):
        return _Dwell(q0, move.duration), "dwell"
    if isinstance(move, Ptp):
        kinematics = frames.get_frame(move.frame, move.where) if move.pose is not None else None
        segment = plan_ptp(move, q0, program.limits, kinematics, robot.lower, robot.upper, robot.joint_names)
        detail = f"leading axis {robot.joint_names[segment.leading]}" if segment.leading >= 0 else "no motion"
        return segment, detail + f", {move.profile}"
    checks = LinChecks(robot.lower, robot.upper, program.limits.velocity, program.singularity_threshold,
                       robot.joint_names, robot.joint_types)
    lin = LinSegment(move, q0, frames.get_frame(move.frame, move.where), checks)
    length, angle = np.linalg.norm(lin.offset), np.degrees(np.linalg.norm(lin.axis))
    return lin, f"frame {move.frame}: {length:.4g} m, {angle if angle > 1e-9 else 0.0:.4g} deg, {move.profile}"


@dataclass(frozen=True)
class _Dwell:
    q0: np.ndarray
    duration: float

    def sample(self, tau: np.ndarray, **_) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        m, n = len(tau), len(self.q0)
        return np.tile(self.q0, (m, 1)), np.zeros((m, n)), np.zeros((m, n)), self.q0.copy()


def generate_program(program: Program, robot: Robot) -> GeneratedProgram:
    """Execute ``program`` on ``robot``: the sampled trajectory, with exact ``qd`` and ``qdd``.

    Raises:
        MotionError: a move that cannot be executed (unreachable, singular, limits, jump).

    """
    frames = _Frames(robot)
    q = np.asarray(program.start, float).copy()
    time, parts, reports = 0.0, [], []
    for move in program.moves:
        segment, detail = plan_move(move, q, program, robot, frames)
        check_samples(program.period, time + segment.duration, move)
        ks = grid_indices(program.period, time, time + segment.duration)
        kwargs = {"first_sample": int(ks[0]) if ks.size else 0, "start_time": time}
        qs, qds, qdds, q = segment.sample(ks * program.period - time, **kwargs)
        parts.append((ks, qs, qds, qdds))
        reports.append(MoveReport(move.index, move.kind, time, segment.duration, detail))
        time += segment.duration
    inside = grid_indices(program.period, 0.0, time).size  # samples during the moves
    tail = np.arange(inside, max(inside + 1, 2))  # at rest at the end (at least 2 samples)
    n = robot.n
    parts.append((tail, np.tile(q, (len(tail), 1)), np.zeros((len(tail), n)), np.zeros((len(tail), n))))
    k = np.concatenate([p[0] for p in parts])
    trajectory = Trajectory(
        t=k * program.period,
        q=np.concatenate([p[1] for p in parts]),
        qd=np.concatenate([p[2] for p in parts]),
        qdd=np.concatenate([p[3] for p in parts]),
        joint_names=robot.joint_names,
        source=program.source,
        derivatives=ANALYTIC,
    )
    return GeneratedProgram(trajectory, tuple(reports))

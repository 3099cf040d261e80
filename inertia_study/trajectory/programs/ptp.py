"""Synchronised point-to-point moves: every axis starts and ends together.

All axes follow one normalised profile ``s(t)`` from 0 to 1 along the joint-space line,
``q(t) = q0 + (q1 - q0) s(t)``, so ``qd = (q1 - q0) s'`` and ``qdd = (q1 - q0) s''``
exactly. The profile's limits are the tightest over the axes,
``V = min_i speed v_i / |dq_i|``, ``A = min_i accel a_i / |dq_i|``,
``J = min_i accel j_i / |dq_i|``, so the leading axis moves at exactly its fraction of its
limit and the others proportionally slower (phase-synchronous PTP, as industrial
controllers do).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inertia_study.errors import MotionError
from inertia_study.trajectory.programs.kinematics import Kinematics, target_placement
from inertia_study.trajectory.programs.profiles import Profile, make_profile
from inertia_study.trajectory.programs.program import AxisLimits, Ptp

SINGULAR_DET = 1e-9  # |det J| below which a start configuration counts as singular


@dataclass(frozen=True)
class PtpSegment:
    """A planned PTP move from ``q0`` to ``q1`` (each ``(n,)``) along ``profile``.

    Attributes:
        leading: the axis whose velocity limit sets the speed (-1 when nothing moves).

    """

    q0: np.ndarray
    q1: np.ndarray
    profile: Profile
    leading: int

    @property
    def duration(self) -> float:
        """Move time [s]."""
        return self.profile.duration

    def sample(self, tau: np.ndarray, **_) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qd, qdd)`` at move times ``tau`` ``(m,)``, each ``(m, n)``, and the end ``q1``."""
        s, sd, sdd = self.profile.evaluate(tau)
        delta = self.q1 - self.q0
        return self.q0 + s[:, None] * delta, sd[:, None] * delta, sdd[:, None] * delta, self.q1.copy()


def synchronised_profile(
    delta: np.ndarray, limits: AxisLimits, *, speed: float, accel: float, kind: str
) -> tuple[Profile, int]:
    """The common profile of a joint displacement ``delta`` ``(n,)`` and its leading axis."""
    moving = np.abs(delta) > 0.0
    if not moving.any():
        return Profile(np.zeros(0), np.zeros(0), np.zeros(0)), -1
    span = np.where(moving, np.abs(delta), np.nan)
    v = speed * limits.velocity / span
    a = accel * limits.acceleration / span
    j = accel * limits.jerk / span
    leading = int(np.nanargmin(v))
    profile = make_profile(kind, velocity=float(np.nanmin(v)), acceleration=float(np.nanmin(a)), jerk=float(np.nanmin(j)))
    return profile, leading


def ptp_target(move: Ptp, q0: np.ndarray, kinematics: Kinematics | None, lower: np.ndarray, upper: np.ndarray,
               joint_names: tuple[str, ...]) -> np.ndarray:
    """The joint target of a PTP move: given joints, or the IK solution of its pose."""
    if move.joints is not None:
        return np.where(np.isnan(move.joints), q0, move.joints)
    assert kinematics is not None, "a pose target comes with its frame's kinematics"
    start = kinematics.pose(q0)
    target = target_placement(move.pose, start)
    seed = q0 if move.seed is None else move.seed
    result = kinematics.solve(target, seed, max_iterations=500)
    label = f"{move.where}move {move.index} (ptp to a pose of {kinematics.frame!r}): "
    if not result.converged:
        raise MotionError(
            f"{label}pose unreachable: the closest configuration found is {result.position_error:.3g} m and "
            f"{np.degrees(result.orientation_error):.3g} deg away (check the position, or give a seed)",
            move=move.index,
        )
    q1 = result.q
    outside = np.flatnonzero((q1 < lower - 1e-12) | (q1 > upper + 1e-12))
    if outside.size:
        i = int(outside[0])
        raise MotionError(
            f"{label}the IK solution puts joint {joint_names[i]!r} at {q1[i]:.6g}, outside its limits "
            f"[{lower[i]:.6g}, {upper[i]:.6g}] (give a seed nearer the wanted configuration, or a joint target)",
            move=move.index,
        )
    if move.config == "keep":
        check_same_configuration(kinematics, q0, q1, label, move.index)
    return q1


def check_same_configuration(kinematics: Kinematics, q0: np.ndarray, q1: np.ndarray, label: str, index: int) -> None:
    """Refuse an IK solution in another configuration branch than ``q0``.

    For a square (6-axis) Jacobian, branches (shoulder, elbow, wrist flips) are separated by
    singular configurations where ``det J = 0``; a change of the sign of ``det J`` between
    the start and the solution means the arm would switch branch. Robots with another number
    of axes, and starts at a singular configuration (no branch to keep), are not checked.
    """
    J0, J1 = kinematics.jacobian(q0), kinematics.jacobian(q1)
    if J0.shape[1] != 6:
        return
    d0, d1 = np.linalg.det(J0), np.linalg.det(J1)
    if abs(d0) > SINGULAR_DET and d0 * d1 < 0.0:
        raise MotionError(
            f"{label}the IK solution is in another configuration than the start (det J changes sign "
            f"from {d0:.3g} to {d1:.3g}: a shoulder, elbow or wrist flip): give a joint target, a seed, "
            "or 'config: any' to allow it",
            move=index,
        )


def plan_ptp(move: Ptp, q0: np.ndarray, limits: AxisLimits, kinematics: Kinematics | None,
             lower: np.ndarray, upper: np.ndarray, joint_names: tuple[str, ...]) -> PtpSegment:
    """Plan a PTP move starting at rest at ``q0``."""
    q1 = ptp_target(move, q0, kinematics, lower, upper, joint_names)
    profile, leading = synchronised_profile(q1 - q0, limits, speed=move.speed, accel=move.accel, kind=move.profile)
    return PtpSegment(q0=q0.copy(), q1=q1, profile=profile, leading=leading)

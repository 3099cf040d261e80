"""Straight-line Cartesian moves (LIN) converted to joints along the path.

The frame moves from ``M0 = (R0, p0)`` to ``M1 = (R1, p1)`` with
``p(s) = p0 + s (p1 - p0)`` and ``R(s) = R0 exp(s [w0])``, ``w0 = log3(R0^T R1)`` (the
slerp of the two orientations), ``s(t)`` a rest-to-rest profile whose limits are the
Cartesian ones divided by the path length ``L = |p1 - p0|`` [m] and the rotation angle
``|w0|`` [rad]. The frame's twist in world axes is then ``s' xi`` with the constant
``xi = (p1 - p0, R0 w0)``, and its classical acceleration ``s'' xi``; at each sample

    q    by damped least-squares IK, started from the Taylor step of the previous sample,
    qd   = J^+ (s' xi),
    qdd  = J^+ (s'' xi - Jdot qd),

with ``J`` the frame Jacobian (world axes) and ``J^+`` its pseudo-inverse (the inverse for
six axes), so velocities and accelerations are exact, not differences. Every sample is
checked: pose reached, smallest singular value of ``J`` above the threshold, no jump from the
predicted configuration, joint position and speed limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from inertia_study.errors import MotionError
from inertia_study.trajectory.programs.kinematics import Kinematics, target_placement
from inertia_study.trajectory.programs.profiles import Profile, make_profile
from inertia_study.trajectory.programs.program import Lin

JUMP_TOLERANCE = 1e-2  # [rad or m]: largest IK correction of the Taylor prediction accepted


@dataclass(frozen=True)
class LinChecks:
    """What every LIN sample must satisfy: joint limits ``(n,)`` and the singularity bound."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    singularity_threshold: float
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...] = ()

    def show(self, i: int, value: float) -> str:
        """``value`` of joint ``i`` for a message: degrees for revolute joints, else SI."""
        if self.joint_types and self.joint_types[i] == "revolute":
            return f"{np.degrees(value):.6g} deg"
        return f"{value:.6g}"


class LinSegment:
    """A planned LIN move of ``kinematics``' frame from configuration ``q0``."""

    def __init__(self, move: Lin, q0: np.ndarray, kinematics: Kinematics, checks: LinChecks) -> None:
        self.move, self.q0, self.kinematics, self.checks = move, q0.copy(), kinematics, checks
        self.start = kinematics.pose(q0)
        self.target = target_placement(move.pose, self.start)
        self.offset = self.target.translation - self.start.translation
        self.axis = pin.log3(self.start.rotation.T @ self.target.rotation)  # w0 [rad]
        self.xi = np.concatenate([self.offset, self.start.rotation @ self.axis])
        self.profile = lin_profile(move, float(np.linalg.norm(self.offset)), float(np.linalg.norm(self.axis)))

    @property
    def duration(self) -> float:
        """Move time [s]."""
        return self.profile.duration

    def placement(self, s: float) -> pin.SE3:
        """The frame's placement at path parameter ``s`` in [0, 1]."""
        rotation = self.start.rotation @ pin.exp3(s * self.axis)
        return pin.SE3(rotation, self.start.translation + s * self.offset)

    def sample(
        self, tau: np.ndarray, *, first_sample: int = 0, start_time: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qd, qdd)`` at move times ``tau`` ``(m,)`` (ascending), and the end configuration.

        ``first_sample`` and ``start_time`` [s] place the move in the whole trajectory, so
        that a failure names the trajectory's sample and time.
        """
        self._first, self._start_time = first_sample, start_time
        times = np.append(np.asarray(tau, float), self.duration)
        s, sd, sdd = self.profile.evaluate(times)
        n = len(self.q0)
        q, qd, qdd = np.empty((len(times), n)), np.empty((len(times), n)), np.empty((len(times), n))
        previous = (0.0, self.q0, np.zeros(n), np.zeros(n))
        self._count = len(times) - 1
        for k, t in enumerate(times):
            q[k], qd[k], qdd[k] = self._solve_sample(k, t, s[k], sd[k], sdd[k], previous)
            previous = (t, q[k], qd[k], qdd[k])
        return q[:-1], qd[:-1], qdd[:-1], q[-1].copy()

    def _solve_sample(self, k, t, s, sd, sdd, previous):
        t0, q0, qd0, qdd0 = previous
        h = t - t0
        predicted = q0 + h * qd0 + 0.5 * h * h * qdd0
        result = self.kinematics.solve(self.placement(s), predicted, max_iterations=50)
        q = result.q
        sample = f"sample {self._first + k}" if k < self._count else "its end"
        where = f"{self.move.where}move {self.move.index} (lin) at {sample} (t = {self._start_time + t:.6g} s, s = {s:.4g}): "
        if not result.converged:
            raise self._fail(k, f"{where}the line leaves the workspace: pose missed by {result.position_error:.3g} m, "
                                f"{np.degrees(result.orientation_error):.3g} deg")
        J = self.kinematics.jacobian(q)
        sigma = np.linalg.svd(J, compute_uv=False)
        if sigma[-1] < self.checks.singularity_threshold:
            raise self._fail(k, f"{where}the line passes a singularity (smallest singular value of the Jacobian "
                                f"{sigma[-1]:.3g} < {self.checks.singularity_threshold:.3g})")
        jump = np.abs(q - predicted)
        if jump.max() > JUMP_TOLERANCE:
            i = int(jump.argmax())
            raise self._fail(k, f"{where}joint {self.checks.joint_names[i]!r} jumps by {self.checks.show(i, jump[i])} "
                                "from the continuous path (configuration change)")
        self._check_limits(k, where, q, self.checks.lower, self.checks.upper, "position")
        qd = np.linalg.lstsq(J, sd * self.xi, rcond=None)[0]
        self._check_limits(k, where, np.abs(qd), -np.inf, self.checks.velocity * (1 + 1e-9), "speed")
        qdd = np.linalg.lstsq(J, sdd * self.xi - self.kinematics.drift(q, qd), rcond=None)[0]
        return q, qd, qdd

    def _check_limits(self, k, where, values, lower, upper, what):
        bad = np.flatnonzero((values < lower) | (values > upper))
        if bad.size:
            i = int(bad[0])
            lower, upper = np.broadcast_to(lower, values.shape), np.broadcast_to(upper, values.shape)
            bound = upper[i] if values[i] > upper[i] else lower[i]
            hint = "lower the Cartesian speed" if what == "speed" else "the line leaves the joint range"
            unit = "/s" if what == "speed" else ""
            raise self._fail(k, f"{where}joint {self.checks.joint_names[i]!r} {what} {self.checks.show(i, values[i])}{unit} "
                                f"beyond its limit {self.checks.show(i, bound)}{unit} ({hint})")

    def _fail(self, k: int, message: str) -> MotionError:
        return MotionError(message, move=self.move.index, sample=self._first + k)


def lin_profile(move: Lin, length: float, angle: float) -> Profile:
    """The path profile of a LIN move of ``length`` [m] turning by ``angle`` [rad]."""
    limits = []
    if length > 0.0:
        limits.append((move.velocity / length, move.acceleration / length))
    if angle > 0.0:
        limits.append((move.angular_velocity / angle, move.angular_acceleration / angle))
    if not limits:
        return Profile(np.zeros(0), np.zeros(0), np.zeros(0))
    velocity = min(v for v, _ in limits)
    acceleration = min(a for _, a in limits)
    return make_profile(move.profile, velocity=velocity, acceleration=acceleration, jerk=acceleration / move.jerk_time)

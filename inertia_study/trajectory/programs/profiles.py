"""Rest-to-rest motion profiles of a path parameter ``s`` from 0 to 1.

A profile is a sequence of segments of constant jerk; the state ``(s, s', s'')`` at each
segment start is integrated exactly, so positions, velocities and accelerations at any time
are closed-form polynomials (no finite differences anywhere).

* trapezoid: constant acceleration ``A`` to the cruise speed ``V``, cruise, constant
  deceleration (a triangle when ``V`` is not reached);
* S-curve (double S, Biagiotti and Melchiorri, *Trajectory Planning for Automatic
  Machines and Robots*, 2008, section 3.4): jerk ``+-J`` ramps the acceleration, so the
  acceleration is continuous; seven segments, some of zero length when ``A`` or ``V`` is not
  reached.

Units: ``s`` is dimensionless, ``V`` in [1/s], ``A`` in [1/s^2], ``J`` in [1/s^3].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PROFILES = ("trapezoid", "scurve")


@dataclass(frozen=True)
class Profile:
    """Piecewise-constant-jerk motion of ``s`` from rest at 0 to rest at 1.

    Attributes:
        durations: segment durations ``(k,)`` [s].
        jerk: jerk of each segment ``(k,)`` [1/s^3].
        start_acceleration: ``s''`` at the start of each segment ``(k,)`` [1/s^2] (jumps
            between segments are allowed: a trapezoid has them).

    """

    durations: np.ndarray
    jerk: np.ndarray
    start_acceleration: np.ndarray

    @property
    def duration(self) -> float:
        """Total time [s]."""
        return float(self.durations.sum())

    def _starts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Segment start times, and ``s``, ``s'`` at each segment start."""
        d, j, a = self.durations, self.jerk, self.start_acceleration
        ds = a * d**2 / 2 + j * d**3 / 6
        dv = a * d + j * d**2 / 2
        times = np.concatenate([[0.0], np.cumsum(d)[:-1]])
        v0 = np.concatenate([[0.0], np.cumsum(dv)[:-1]])
        s0 = np.concatenate([[0.0], np.cumsum(v0 * d + ds)[:-1]])
        return times, s0, v0

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(s, s', s'')`` at times ``t`` [s] (``(m,)`` each); at rest outside ``[0, T]``."""
        t = np.asarray(t, dtype=float)
        if len(self.durations) == 0:
            return np.ones_like(t), np.zeros_like(t), np.zeros_like(t)
        times, s0, v0 = self._starts()
        k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1)
        tau = t - times[k]
        a, j = self.start_acceleration[k], self.jerk[k]
        s = s0[k] + v0[k] * tau + a * tau**2 / 2 + j * tau**3 / 6
        sd = v0[k] + a * tau + j * tau**2 / 2
        sdd = a + j * tau
        before, after = t < 0.0, t >= self.duration
        s[before], sd[before], sdd[before] = 0.0, 0.0, 0.0
        s[after], sd[after], sdd[after] = 1.0, 0.0, 0.0
        return s, sd, sdd

    @property
    def peak_velocity(self) -> float:
        """Largest ``s'`` [1/s] (reached at the end of the acceleration phase)."""
        _, _, v0 = self._starts()
        ends = v0 + self.start_acceleration * self.durations + self.jerk * self.durations**2 / 2
        return float(max(v0.max(), ends.max()))


def _profile(durations: list[float], jerk: list[float], start_acceleration: list[float]) -> Profile:
    return Profile(np.array(durations, float), np.array(jerk, float), np.array(start_acceleration, float))


def trapezoid(velocity: float, acceleration: float) -> Profile:
    """Time-optimal rest-to-rest profile over distance 1 with ``|s'| <= V``, ``|s''| <= A``.

    Acceleration time ``t_a = V / A`` and cruise time ``t_c = 1 / V - V / A`` when
    ``V^2 <= A``; otherwise a triangle with ``t_a = 1 / sqrt(A)`` and peak ``sqrt(A)``.
    """
    V, A = velocity, acceleration
    if V * V >= A:  # the cruise speed is not reached
        ta = 1.0 / math.sqrt(A)
        return _profile([ta, ta], [0.0, 0.0], [A, -A])
    ta, tc = V / A, 1.0 / V - V / A
    return _profile([ta, tc, ta], [0.0, 0.0, 0.0], [A, 0.0, -A])


def scurve(velocity: float, acceleration: float, jerk: float) -> Profile:
    """Time-optimal jerk-limited (double S) rest-to-rest profile over distance 1.

    Symmetric case of Biagiotti and Melchiorri (2008), Eqs. (3.25)-(3.27) with zero end
    velocities: jerk time ``T_j``, acceleration-phase time ``T_a >= 2 T_j`` (equal when the
    acceleration limit is not reached), cruise time ``T_v`` (zero when the speed is not
    reached); the peak speed is ``A_p (T_a - T_j)`` with ``A_p = J T_j``.
    """
    V, A, J = velocity, acceleration, jerk
    tj = min(A / J, math.sqrt(V / J))  # A reached when V J >= A^2
    ta = tj + V / (J * tj)
    tv = 1.0 / V - ta
    if tv < 0.0:  # the speed V is not reached: cruise-free, try with A reached
        tj = A / J
        ta = (tj + math.sqrt(tj * tj + 4.0 / A)) / 2.0
        tv = 0.0
        if ta < 2.0 * tj:  # neither A nor V reached
            tj = (1.0 / (2.0 * J)) ** (1.0 / 3.0)
            ta = 2.0 * tj
    tc = ta - 2.0 * tj  # constant-acceleration time
    ap = J * tj
    return _profile(
        [tj, tc, tj, tv, tj, tc, tj],
        [J, 0.0, -J, 0.0, -J, 0.0, J],
        [0.0, ap, ap, 0.0, 0.0, -ap, -ap],
    )


def make_profile(kind: str, *, velocity: float, acceleration: float, jerk: float | None = None) -> Profile:
    """A ``trapezoid`` or ``scurve`` profile; limits in [1/s], [1/s^2], [1/s^3]."""
    if kind == "trapezoid":
        return trapezoid(velocity, acceleration)
    if kind == "scurve":
        if jerk is None:
            raise ValueError("an S-curve needs a jerk limit")
        return scurve(velocity, acceleration, jerk)
    raise ValueError(f"unknown profile {kind!r} (profiles: {', '.join(PROFILES)})")

"""The programmed motion on the controller's clock.

A trajectory comes at its own period (5 ms for the RL15 demo); the controller runs at the
control period (1 ms by default). Between two samples the reference is the quintic Hermite
polynomial that matches position, velocity and acceleration at both ends, so ``q``, ``qd``
and ``qdd`` stay consistent (``qd`` is the derivative of ``q`` everywhere) and every sample of
the trajectory is reproduced exactly. On the interval ``[t_a, t_b]``, ``h = t_b - t_a``,
``s = (t - t_a) / h`` and ``d = q_b - q_a``:

    q(s) = q_a + h qd_a s + h^2 qdd_a s^2 / 2 + c3 s^3 + c4 s^4 + c5 s^5
    c3 = 10 d - h (6 qd_a + 4 qd_b) - h^2 (3 qdd_a - qdd_b) / 2
    c4 = -15 d + h (8 qd_a + 7 qd_b) + h^2 (3 qdd_a / 2 - qdd_b)
    c5 = 6 d - 3 h (qd_a + qd_b) - h^2 (qdd_a - qdd_b) / 2
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inertia_study.control.simulation.rigid import SimulationError
from inertia_study.trajectory.trajectory import Trajectory


@dataclass(frozen=True)
class Reference:
    """The reference at the control instants ``t_k = t_0 + k T``.

    Attributes:
        t: ``(K + 1,)`` [s].
        q, qd, qdd: ``(K + 1, n)`` [rad, rad/s, rad/s^2 (m for prismatic axes)].
        period: T [s].

    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    period: float

    @property
    def periods(self) -> int:
        """Number of control periods K."""
        return len(self.t) - 1


def control_instants(trajectory: Trajectory, period: float) -> np.ndarray:
    """``t_0 + k T`` for every period that fits in the trajectory; refuses a period <= 0 or longer than it."""
    if not (np.isfinite(period) and period > 0):
        raise SimulationError(f"{{control_period}} must be > 0 s, found {period!r}", parameters=("control_period",))
    duration = trajectory.duration
    if period > duration:
        raise SimulationError(f"{{control_period}} {period:g} s is longer than the trajectory ({duration:.6g} s)",
                              parameters=("control_period",))
    K = int(np.floor(duration / period * (1 + 1e-12)))
    return trajectory.t[0] + period * np.arange(K + 1)


def interpolate(trajectory: Trajectory, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``q``, ``qd``, ``qdd`` ``(len(times), n)`` at ``times`` (within the trajectory) by quintic Hermite."""
    t = trajectory.t
    times = np.clip(np.asarray(times, dtype=float), t[0], t[-1])
    k = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 2)
    h = (t[k + 1] - t[k])[:, None]
    s = ((times - t[k])[:, None]) / h
    qa, qb = trajectory.q[k], trajectory.q[k + 1]
    va, vb = h * trajectory.qd[k], h * trajectory.qd[k + 1]
    aa, ab = h**2 * trajectory.qdd[k], h**2 * trajectory.qdd[k + 1]
    d = qb - qa
    c = [qa, va, 0.5 * aa,
         10 * d - 6 * va - 4 * vb - 1.5 * aa + 0.5 * ab,
         -15 * d + 8 * va + 7 * vb + 1.5 * aa - ab,
         6 * d - 3 * va - 3 * vb - 0.5 * aa + 0.5 * ab]
    q = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))))
    qd = (c[1] + s * (2 * c[2] + s * (3 * c[3] + s * (4 * c[4] + s * 5 * c[5])))) / h
    qdd = (2 * c[2] + s * (6 * c[3] + s * (12 * c[4] + s * 20 * c[5]))) / h**2
    return q, qd, qdd


def reference_on_grid(trajectory: Trajectory, period: float) -> Reference:
    """The trajectory at the control instants (:func:`control_instants`)."""
    times = control_instants(trajectory, period)
    q, qd, qdd = interpolate(trajectory, times)
    return Reference(times, q, qd, qdd, float(period))

"""Per-axis controllers as state space, continuous and sampled (pure numpy, no python-control).

The proper controller of :mod:`inertia_study.control.tuning`,
``C(s) = kp + kd s / (tf s + 1) (+ ki / s)`` from angle error ``e`` to torque ``u``, is
realised with the filter state ``xf`` (``tf xf' = e - xf``) and, for PID, the integral
``xi' = e``:

    u = kp e + kd (e - xf) / tf (+ ki xi)

It is sampled at the control period ``T`` with Tustin's rule (the bilinear map
``s = (2 / T) (z - 1) / (z + 1)``, which keeps a stable controller stable and its DC gain
exact), while the plant is sampled with a zero-order hold (exact for a torque held over each
period); :mod:`inertia_study.control.model` builds the same objects with python-control,
and the tests compare the two routes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inertia_study.control.tuning import Gains, TuningError


def controller_matrices(gains: Gains, kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C, D)`` of one axis' controller, states ``xf`` (and ``xi`` for PID)."""
    if gains.tf <= 0:
        raise TuningError("an ideal PD/PID (no derivative filter, tf = 0) is improper and has no state space: "
                          "tune it with a finite {filter_ratio}", parameters=("filter_ratio",))
    tf = gains.tf
    if kind == "pd":
        return (np.array([[-1.0 / tf]]), np.array([[1.0 / tf]]), np.array([[-gains.kd / tf]]),
                np.array([[gains.kp + gains.kd / tf]]))
    return (np.array([[-1.0 / tf, 0.0], [0.0, 0.0]]), np.array([[1.0 / tf], [1.0]]),
            np.array([[-gains.kd / tf, gains.ki]]), np.array([[gains.kp + gains.kd / tf]]))


def tustin(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, period: float):
    """Tustin (bilinear) discretisation at ``period`` [s]: ``(Ad, Bd, Cd, Dd)``.

    With ``M = (I - A T / 2)^-1``: ``Ad = M (I + A T / 2)``, ``Bd = M B T``, ``Cd = C M``,
    ``Dd = D + C M B T / 2`` (the realisation whose state is the midpoint average).
    """
    n = A.shape[0]
    M = np.linalg.inv(np.eye(n) - 0.5 * period * A)
    return M @ (np.eye(n) + 0.5 * period * A), M @ B * period, C @ M, D + 0.5 * period * C @ M @ B


@dataclass(frozen=True)
class DiscreteController:
    """Decentralised sampled controllers, one per axis, padded to the same number of states.

    Attributes:
        Ad: ``(n, m, m)``; Bd, Cd: ``(n, m)``; Dd: ``(n,)``: ``x+ = Ad x + Bd e``, ``u = Cd x + Dd e``.
        period: the control period T [s].
        delay: 1 to apply each output one period after its sample (computation delay), else 0.

    """

    Ad: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray
    Dd: np.ndarray
    period: float
    delay: int = 1

    @property
    def n(self) -> int:
        """Number of axes."""
        return len(self.Dd)

    @classmethod
    def off(cls, n: int, period: float) -> DiscreteController:
        """No feedback at all (the robot runs open loop on its feedforward)."""
        return cls(np.zeros((n, 1, 1)), np.zeros((n, 1)), np.zeros((n, 1)), np.zeros(n), float(period), 1)


def discrete_controller(gains: tuple[Gains, ...], kind: str, period: float, *, delay: bool = True) -> DiscreteController:
    """Every axis' controller sampled with :func:`tustin` at ``period`` (gains in the frame the loop runs in)."""
    m = 1 if kind == "pd" else 2
    n = len(gains)
    Ad, Bd, Cd, Dd = np.zeros((n, m, m)), np.zeros((n, m)), np.zeros((n, m)), np.zeros(n)
    for i, g in enumerate(gains):
        a, b, c, d = tustin(*controller_matrices(g, kind), period)
        Ad[i], Bd[i], Cd[i], Dd[i] = a, b[:, 0], c[0], d[0, 0]
    return DiscreteController(Ad, Bd, Cd, Dd, float(period), int(delay))

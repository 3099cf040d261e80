"""The operational-space inertia at the tool along a trajectory: ``Lambda = (J H^-1 J^T)^-1``.

``Lambda`` (6 x 6) is the inertia the tool presents to a force and moment applied at it:
``F = Lambda a`` for the tool's spatial acceleration ``a`` (Khatib 1987). H is the robot's,
rotors included (:mod:`inertia_study.dynamics.inertia`); ``J`` is the tool frame's Jacobian
at its origin in world axes (Pinocchio's ``LOCAL_WORLD_ALIGNED``), linear rows first, so
Lambda's blocks are [kg] (linear), [kg m] (mixed) and [kg m^2] (angular).

The mobility ``A = J H^-1 J^T`` is singular where the tool loses a direction (a wrist or
elbow singularity, or an arm of fewer than 6 axes); there ``Lambda`` is unbounded. Each
sample's condition number ``cond(A) = cond(Lambda)`` is computed, and Lambda enters the
statistics only where it is at most :data:`CONDITION_LIMIT`. The translational block
``Lambda_v = (J_v H^-1 J_v^T)^-1`` (3 x 3: the inertia felt by a pure force at the tool
point, free to rotate) stays finite through rotational singularities and is kept likewise,
with its own condition number.

Jacobians come from Pinocchio one sample at a time (nothing batched exists), filled into one
``(k, 6, n)`` chunk; the algebra is batched over the chunk.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inertia_study.analysis.statistics import ElementAccumulator, ElementStats
from inertia_study.model.pinocchio_model import last_body_frame
from inertia_study.model.robot import Robot
from inertia_study.trajectory.programs.kinematics import WORLD, Kinematics

AXES = ("x", "y", "z", "rx", "ry", "rz")  # rows and columns of Lambda: linear, then angular
CONDITION_LIMIT = 1e8  # a sample's Lambda is used when cond(J H^-1 J^T) is at most this


def operational_space_inertia(H: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mobility ``A = J H^-1 J^T`` ``(k, m, m)`` and its condition number ``(k,)`` (inf where singular).

    Args:
        H: joint-space inertia ``(k, n, n)``, symmetric positive definite.
        J: task Jacobians ``(k, m, n)``: ``(k, 6, n)``, or ``(k, 3, n)`` for the linear rows.

    ``Lambda = A^-1`` where the condition number allows (:func:`invert_where`).

    """
    A = J @ np.linalg.solve(H, np.swapaxes(J, 1, 2))
    A = 0.5 * (A + np.swapaxes(A, 1, 2))
    eig = np.linalg.eigvalsh(A)
    low, high = eig[:, 0], eig[:, -1]
    with np.errstate(divide="ignore", invalid="ignore"):
        condition = np.where(low > 0, high / np.where(low > 0, low, 1.0), np.inf)
    return A, condition


def invert_where(A: np.ndarray, condition: np.ndarray, limit: float = CONDITION_LIMIT) -> np.ndarray:
    """``A^-1`` of the samples whose condition number is at most ``limit``, ``(k', m, m)`` in order."""
    good = condition <= limit
    Lambda = np.linalg.inv(A[good])
    return 0.5 * (Lambda + np.swapaxes(Lambda, 1, 2))


@dataclass(frozen=True)
class CartesianStats:
    """Statistics of the operational-space inertia along a trajectory.

    Attributes:
        tool_frame: the Pinocchio frame at the tool.
        samples: samples of the trajectory.
        condition_limit: samples with a larger condition number are left out.
        full: statistics of the 6 x 6 Lambda (``(6, 6)`` arrays; ``argmax_abs`` counts the
            samples used), None where no sample was usable.
        full_samples: samples in ``full``.
        condition_max: ``max_t cond(Lambda)`` over every sample (inf: singular somewhere).
        translational: the same for ``Lambda_v`` (3 x 3).
        translational_samples, translational_condition_max: likewise.

    """

    tool_frame: str
    samples: int
    condition_limit: float
    full: ElementStats | None
    full_samples: int
    condition_max: float
    translational: ElementStats | None
    translational_samples: int
    translational_condition_max: float


class OperationalSpaceAccumulator:
    """A study sink: Lambda at the tool for each chunk of H, folded into running statistics.

    Pass it in ``study_inertia(..., sinks=[acc])``; read :meth:`result` afterwards.

    Args:
        robot: the robot.
        q: the trajectory's positions ``(T, n)``, the ones the chunks of H come from.
        tool_frame: a frame of the model; default the last joint's child body
            (:func:`~inertia_study.model.pinocchio_model.last_body_frame`).
        condition_limit: see :data:`CONDITION_LIMIT`.

    """

    def __init__(self, robot: Robot, q: np.ndarray, *, tool_frame: str | None = None,
                 condition_limit: float = CONDITION_LIMIT) -> None:
        self.tool_frame = tool_frame or last_body_frame(robot.model)
        self.kinematics = Kinematics(robot.model, self.tool_frame)  # FrameNotFound lists the frames
        self.q = q
        self.limit = condition_limit
        self.full = ElementAccumulator(6)
        self.linear = ElementAccumulator(3)
        self.counts = {"full": 0, "linear": 0}
        self.condition = {"full": 0.0, "linear": 0.0}
        self.samples = 0

    def jacobians(self, q: np.ndarray) -> np.ndarray:
        """Tool Jacobians ``(k, 6, n)`` at ``q`` ``(k, n)`` (tool origin, world axes)."""
        J = np.empty((len(q), 6, self.kinematics.model.nv))
        for k, qk in enumerate(q):
            J[k] = self.kinematics.jacobian(qk, WORLD)
        return J

    def __call__(self, samples: slice, H: np.ndarray) -> None:
        """Fold in the chunk ``H`` ``(k, n, n)`` of the samples ``samples``."""
        J = self.jacobians(self.q[samples])
        for key, rows, accumulator in (("full", slice(0, 6), self.full), ("linear", slice(0, 3), self.linear)):
            A, condition = operational_space_inertia(H, J[:, rows])
            self.condition[key] = max(self.condition[key], float(condition.max()))
            Lambda = invert_where(A, condition, self.limit)
            if len(Lambda):
                accumulator.add(slice(self.counts[key], self.counts[key] + len(Lambda)), Lambda)
                self.counts[key] += len(Lambda)
        self.samples += len(H)

    def result(self) -> CartesianStats:
        """The statistics of every chunk folded in so far."""
        return CartesianStats(
            tool_frame=self.tool_frame,
            samples=self.samples,
            condition_limit=self.limit,
            full=self.full.result() if self.counts["full"] else None,
            full_samples=self.counts["full"],
            condition_max=self.condition["full"],
            translational=self.linear.result() if self.counts["linear"] else None,
            translational_samples=self.counts["linear"],
            translational_condition_max=self.condition["linear"],
        )


def cartesian_units() -> list[list[str]]:
    """``(6, 6)`` units of Lambda: kg (linear), kg m (mixed), kg m^2 (angular)."""
    return [["kg" if i < 3 and j < 3 else "kg m^2" if i >= 3 and j >= 3 else "kg m" for j in range(6)] for i in range(6)]

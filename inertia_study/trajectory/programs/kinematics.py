"""Frame kinematics for programs: forward kinematics, Jacobians, damped least-squares IK.

Joint coordinates ``q`` are ``(n,)`` in the robot's order ([rad] or [m]); Pinocchio's
configuration vector is built from them (unbounded revolute joints store cos, sin).
Jacobians are ``(6, n)``, linear rows first: ``LOCAL`` (frame axes) for the IK error
``log6(M^-1 M_target)``, ``LOCAL_WORLD_ALIGNED`` (frame origin, world axes) for velocities.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from inertia_study.errors import InertiaStudyError
from inertia_study.model.pinocchio_model import pinocchio_configuration

IK_TOLERANCE = 1e-12  # |log6 error| at which the IK stops [m, rad]
WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
LOCAL = pin.ReferenceFrame.LOCAL


def target_placement(pose, start: pin.SE3) -> pin.SE3:
    """The placement a :class:`~inertia_study.trajectory.programs.program.Pose` asks for.

    ``start`` is the frame's placement at the beginning of the move; absent parts are kept.
    """
    rotation = start.rotation if pose.rotation is None else pose.rotation
    if pose.translate is not None:
        position = start.translation + pose.translate
    elif pose.position is not None:
        position = pose.position
    else:
        position = start.translation
    return pin.SE3(np.asarray(rotation, float), np.asarray(position, float))


class FrameNotFound(InertiaStudyError, KeyError):
    """A Cartesian frame the model lacks; the message lists the frames it has."""

    def __init__(self, name: str, frames: list[str], context: str = "") -> None:
        self.name = name
        self.frames = frames
        super().__init__(f"{context}frame {name!r} is not in the model (frames: {', '.join(frames)})")

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True)
class IkResult:
    """Outcome of an IK solve.

    Configuration ``q`` ``(n,)``, residual ``|log6|`` split into position [m] and
    orientation [rad], and the iterations used.
    """

    q: np.ndarray
    position_error: float
    orientation_error: float
    iterations: int

    @property
    def converged(self) -> bool:
        """Whether the residual is below :data:`IK_TOLERANCE` scaled for safety (1e-9)."""
        return self.position_error < 1e-9 and self.orientation_error < 1e-9


class Kinematics:
    """Kinematics of one frame of a model, with its own Pinocchio data."""

    def __init__(self, model: pin.Model, frame: str, context: str = "") -> None:
        if not model.existFrame(frame):
            names = [f.name for f in model.frames if f.type in (pin.FrameType.OP_FRAME, pin.FrameType.BODY)]
            raise FrameNotFound(frame, names, context)
        self.model = model
        self.data = model.createData()
        self.frame = frame
        self.fid = model.getFrameId(frame)
        self._plain = model.nq == model.nv  # no unbounded joints: configuration = q

    def config(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio configuration ``(nq,)`` for joint coordinates ``q`` ``(n,)``."""
        if self._plain:
            return np.asarray(q, dtype=float)
        return pinocchio_configuration(self.model, q[None, :])[0]

    def pose(self, q: np.ndarray) -> pin.SE3:
        """Placement of the frame in the world at ``q``."""
        pin.framesForwardKinematics(self.model, self.data, self.config(q))
        return self.data.oMf[self.fid].copy()

    def jacobian(self, q: np.ndarray, reference=WORLD) -> np.ndarray:
        """Frame Jacobian ``(6, n)`` at ``q`` in ``reference`` (LOCAL or LOCAL_WORLD_ALIGNED)."""
        return pin.computeFrameJacobian(self.model, self.data, self.config(q), self.fid, reference)

    def drift(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """``Jdot qd`` ``(6,)`` [m/s^2, rad/s^2].

        The frame's classical acceleration at zero joint acceleration (world axes, origin of
        the frame).
        """
        pin.forwardKinematics(self.model, self.data, self.config(q), qd, np.zeros(self.model.nv))
        return pin.getFrameClassicalAcceleration(self.model, self.data, self.fid, WORLD).vector

    def solve(
        self,
        target: pin.SE3,
        q0: np.ndarray,
        *,
        max_iterations: int = 200,
        damping: float = 1e-6,
        max_step: float = 0.3,
    ) -> IkResult:
        """Damped least-squares (Levenberg-Marquardt) IK from ``q0``.

        Iterates ``q += J^T (J J^T + lambda^2 I)^-1 e`` with ``e = log6(M(q)^-1 M_target)``
        and ``J`` the LOCAL frame Jacobian; the step is clipped to ``max_step`` [rad] and
        ``lambda`` grows while the error does not fall (so far-off targets converge).
        """
        q = np.array(q0, dtype=float)
        lam = damping
        error = self._error(q, target)
        iterations = 0
        while iterations < max_iterations and np.linalg.norm(error) >= IK_TOLERANCE and lam <= 1e6:
            iterations += 1
            J = self.jacobian(q, LOCAL)
            step = J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(6), error)
            norm = np.linalg.norm(step)
            if norm > max_step:
                step *= max_step / norm
            trial = q + step
            trial_error = self._error(trial, target)
            if np.linalg.norm(trial_error) < np.linalg.norm(error):
                q, error, lam = trial, trial_error, max(lam / 10.0, damping)
            else:
                lam *= 10.0
        return IkResult(q, float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:])), iterations)

    def _error(self, q: np.ndarray, target: pin.SE3) -> np.ndarray:
        return pin.log6(self.pose(q).actInv(target)).vector

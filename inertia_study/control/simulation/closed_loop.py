"""One closed-loop run: the robot with its drives, a sampled controller, a reference, a feedforward.

Everything here is link side (joint torques and angles): the drives' motor-side data are
referred once through :class:`~inertia_study.model.drives.Drives` (rotor inertia as
``armature``, friction and peak torque), the controller's gains through
:meth:`~inertia_study.model.drives.Drives.to_link`. The loop itself is
:func:`inertia_study.control.simulation.loop.run_loop`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inertia_study.control.discrete import DiscreteController
from inertia_study.control.simulation.loop import run_loop
from inertia_study.control.simulation.reference import Reference
from inertia_study.control.simulation.rigid import RigidModel, SimulationError, rigid_model
from inertia_study.model.robot import Robot


@dataclass(frozen=True)
class Plant:
    """The robot as the controller drives it, link side.

    Attributes:
        rigid: bodies and rotors (:class:`~inertia_study.control.simulation.rigid.RigidModel`).
        viscous: ``(n,)`` viscous friction ``b r^2`` [N m s/rad].
        coulomb: ``(n,)`` Coulomb friction ``|r| c`` [N m].
        torque_limit: ``(n,)`` peak joint torque ``|r| tau_max`` [N m]; inf where unknown or not simulated.

    """

    rigid: RigidModel
    viscous: np.ndarray
    coulomb: np.ndarray
    torque_limit: np.ndarray

    @property
    def n(self) -> int:
        """Number of axes."""
        return self.rigid.n


def robot_plant(robot: Robot, *, friction: bool = True, saturation: bool = True, rotors: bool = True,
                tool: str | None = None) -> Plant:
    """The plant of ``robot``: rotor inertia, friction and torque saturation from its drive data."""
    drives = robot.drives
    n = robot.n
    limit = np.abs(drives.link_torque(drives.max_torque))
    limit = np.where(np.isfinite(limit) & saturation, limit, np.inf)
    return Plant(
        rigid=rigid_model(robot, rotors=rotors, tool=tool),
        viscous=drives.viscous_in("link") if friction else np.zeros(n),
        coulomb=np.abs(drives.link_torque(drives.coulomb)) if friction else np.zeros(n),
        torque_limit=limit,
    )


@dataclass(frozen=True)
class Run:
    """What one run produced, at the control instants ``t`` ``(K + 1,)``.

    Attributes:
        t: [s]; q, qd: ``(K + 1, n)`` the robot's joints; tau: ``(K, n)`` the torque applied
            over each period [N m, link side]; saturated: ``(K, n)`` where it was clipped.
        diverged: the first period whose state is not finite (the arrays stop there), or None.

    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray
    diverged: int | None


def coulomb_speed(plant: Plant, inertia: np.ndarray, period: float) -> np.ndarray:
    """Per axis the speed below which Coulomb friction is linear: what it removes in one period, ``c T / J``."""
    return plant.coulomb * period / np.maximum(inertia, 1e-300)


def simulate(plant: Plant, controller: DiscreteController, reference: Reference, feedforward: np.ndarray, *,
             substeps: int = 1, initial: tuple[np.ndarray, np.ndarray] | None = None,
             inertia: np.ndarray | None = None) -> Run:
    """Run the loop over the reference's periods.

    Args:
        plant: the robot.
        controller: the sampled controller, link side, at the reference's period.
        reference: the motion to track (:func:`~inertia_study.control.simulation.reference.reference_on_grid`).
        feedforward: ``(K, n)`` torque added over each period [N m, link side].
        substeps: Runge-Kutta steps per period (>= 1).
        initial: ``(q, qd)`` at ``t_0``; default the reference's.
        inertia: ``(n,)`` smallest link-side inertia of each axis, for the Coulomb friction's
            linear zone (:func:`coulomb_speed`); default the rotors'.

    """
    n, K = plant.n, reference.periods
    if controller.n != n or feedforward.shape != (K, n):
        raise SimulationError(f"controller for {controller.n} axes and feedforward {feedforward.shape} do not fit "
                              f"{n} axes over {K} periods")
    if abs(controller.period - reference.period) > 1e-12 * reference.period:
        raise SimulationError(f"controller period {controller.period!r} s differs from the reference's {reference.period!r} s")
    if int(substeps) < 1:
        raise SimulationError(f"{{substeps}} must be >= 1, found {substeps!r}", parameters=("substeps",))
    q0, qd0 = initial if initial is not None else (reference.q[0], reference.qd[0])
    J = inertia if inertia is not None else plant.rigid.armature
    q, qd = np.empty((K + 1, n)), np.empty((K + 1, n))
    tau, saturated = np.empty((K, n)), np.zeros((K, n), dtype=np.uint8)
    diverged = run_loop(*plant.rigid.arrays(), plant.viscous, plant.coulomb, coulomb_speed(plant, J, reference.period),
                        plant.torque_limit, controller.Ad, controller.Bd, controller.Cd, controller.Dd,
                        controller.delay, np.ascontiguousarray(reference.q), np.ascontiguousarray(feedforward, dtype=float),
                        float(reference.period), int(substeps), np.array(q0, dtype=float), np.array(qd0, dtype=float),
                        q, qd, tau, saturated)
    stop = K + 1 if diverged < 0 else diverged + 1
    return Run(reference.t[:stop], q[:stop], qd[:stop], tau[:stop - 1], saturated[:stop - 1].astype(bool),
               None if diverged < 0 else int(diverged))

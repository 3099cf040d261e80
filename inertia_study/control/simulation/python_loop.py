"""The closed loop of :mod:`~inertia_study.control.simulation.loop` in plain Python over ``pin.aba``.

An independent route for the tests (Pinocchio's forward dynamics on a copy of the model with
``armature = J_m r^2``, numpy for the controller) and the reference the benchmark measures
the compiled loop against (benchmarks/bench_simulation.py). Same semantics, period by period:
sample, controller update, delayed output plus feedforward, saturation, Coulomb friction held,
classical Runge-Kutta.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from inertia_study.control.discrete import DiscreteController
from inertia_study.control.simulation.closed_loop import Plant, Run, coulomb_speed
from inertia_study.control.simulation.reference import Reference
from inertia_study.model.robot import Robot


def pinocchio_with_rotors(robot: Robot, plant: Plant):
    """A copy of the robot's model with the plant's reflected rotor inertia as ``armature``."""
    model = robot.model.copy()
    model.armature[:] = plant.rigid.armature
    return model


def simulate_python(robot: Robot, plant: Plant, controller: DiscreteController, reference: Reference,
                    feedforward: np.ndarray, *, periods: int | None = None, substeps: int = 1,
                    inertia: np.ndarray | None = None) -> Run:
    """The first ``periods`` periods (default all) of the loop, without compilation (fixed-base, 1-DoF joints)."""
    model = pinocchio_with_rotors(robot, plant)
    data = model.createData()
    K = reference.periods if periods is None else min(periods, reference.periods)
    n, T = plant.n, reference.period
    h = T / substeps
    speed = coulomb_speed(plant, plant.rigid.armature if inertia is None else inertia, T)
    q, qd = reference.q[0].astype(float).copy(), reference.qd[0].astype(float).copy()
    x = np.zeros(controller.Bd.shape)
    held = np.zeros(n)
    qs, qds = [q.copy()], [qd.copy()]
    taus, sats = [], []

    def accel(q, qd, drive):
        return pin.aba(model, data, q, qd, drive - plant.viscous * qd)

    for k in range(K):
        e = reference.q[k] - q
        v = np.einsum("im,im->i", controller.Cd, x) + controller.Dd * e
        x = np.einsum("iab,ib->ia", controller.Ad, x) + controller.Bd * e[:, None]
        command = feedforward[k] + (held if controller.delay else v)
        held = v
        tau = np.clip(command, -plant.torque_limit, plant.torque_limit)
        sats.append(tau != command)
        taus.append(tau)
        w = np.clip(np.divide(qd, speed, out=np.zeros(n), where=speed > 0), -1.0, 1.0)
        drive = tau - plant.coulomb * w
        for _ in range(substeps):
            a1 = accel(q, qd, drive)
            v2 = qd + 0.5 * h * a1
            a2 = accel(q + 0.5 * h * qd, v2, drive)
            v3 = qd + 0.5 * h * a2
            a3 = accel(q + 0.5 * h * v2, v3, drive)
            v4 = qd + h * a3
            a4 = accel(q + h * v3, v4, drive)
            q = q + h / 6.0 * (qd + 2 * v2 + 2 * v3 + v4)
            qd = qd + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        qs.append(q.copy())
        qds.append(qd.copy())
    return Run(reference.t[:K + 1], np.array(qs), np.array(qds), np.array(taus).reshape(K, n),
               np.array(sats, dtype=bool).reshape(K, n), None)

"""The study rerun for each payload mass: how H, the couplings and the drive checks change.

Each mass gives a robot carrying the payload (:func:`~inertia_study.model.payload.payload_series`)
and a full study along the same trajectory, so every number of one point is exactly what a
run with ``--payload`` of that mass gives.
"""

from __future__ import annotations

from dataclasses import dataclass

from inertia_study.analysis.coupling.study import CouplingOptions, CouplingStudy, study_coupling
from inertia_study.analysis.drive_check import AxisCheck, check_drives
from inertia_study.analysis.statistics import ElementStats, study_inertia
from inertia_study.analysis.torques import TorqueSink, TorqueStats
from inertia_study.dynamics.backends import DEFAULT_METHOD
from inertia_study.dynamics.torque import Loads
from inertia_study.model.payload import Payload, payload_series
from inertia_study.model.robot import Robot
from inertia_study.trajectory.trajectory import Trajectory


@dataclass(frozen=True)
class SweepPoint:
    """The study at one payload mass.

    Attributes:
        mass: the payload [kg].
        elements: link-frame statistics of H.
        torques: the torque statistics (None for a floating base).
        drive_check: per axis (empty without torques).

    """

    mass: float
    elements: ElementStats
    torques: TorqueStats | None
    drive_check: list[AxisCheck]


def sweep_inertia(robot: Robot, trajectory: Trajectory, masses: tuple[float, ...], *, payload: Payload | None = None,
                  frame: str | None = None, loads: Loads | None = None, method: str = DEFAULT_METHOD) -> list[SweepPoint]:
    """The element statistics, torques and drive checks for each payload mass (one pass each)."""
    points = []
    for mass, carrying in payload_series(robot, masses, payload=payload, frame=frame):
        sink = TorqueSink(carrying, trajectory, loads) if loads is not None or not carrying.base_dofs else None
        elements = study_inertia(carrying, trajectory, method=method, sinks=[sink] if sink is not None else [])
        torques = None if sink is None else sink.result()
        checks = [] if torques is None else check_drives(carrying.drives, torques, elements, carrying.joint_names)
        points.append(SweepPoint(mass=mass, elements=elements, torques=torques, drive_check=checks))
    return points


def sweep_coupling(robot: Robot, trajectory: Trajectory, masses: tuple[float, ...], *, payload: Payload | None = None,
                   frame: str | None = None, options: CouplingOptions | None = None, loads: Loads | None = None,
                   method: str = DEFAULT_METHOD) -> list[tuple[float, CouplingStudy]]:
    """The whole coupling study (both passes, torques included) for each payload mass."""
    return [(mass, study_coupling(carrying, trajectory, options=options, method=method, loads=loads))
            for mass, carrying in payload_series(robot, masses, payload=payload, frame=frame)]

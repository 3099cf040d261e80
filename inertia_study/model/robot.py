"""The robot: a rigid Pinocchio model, its joint limits and the drive train of every axis.

Conventions (docs/conventions.md): joint order is the model's order; angles in [rad],
prismatic positions in [m]; drive-train quantities are on the motor side of the gearbox
unless a name says otherwise. The gear ratio ``r_i`` is motor angle per joint angle, so a
motor turns ``r_i`` times as far as its joint; its sign only says which way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from inertia_study.model.drives import Drives

if TYPE_CHECKING:  # pinocchio takes a while to import; the model is built elsewhere
    import pinocchio as pin


@dataclass(frozen=True)
class Robot:
    """A robot ready for the computation.

    Attributes:
        name: short name (file stem or example-robot-data name).
        model: the rigid-body Pinocchio model, ``armature`` zero; the reflected rotor
            inertia is added by the computation, never stored in the model.
        joint_names: the moving joints in model order, one per axis.
        joint_types: ``"revolute"`` or ``"prismatic"`` per axis.
        lower: lower position limits [rad or m], ``-inf`` when none.
        upper: upper position limits [rad or m], ``+inf`` when none.
        max_velocity: joint speed limits [rad/s or m/s], NaN when unknown.
        drives: drive train of every axis.
        kind: where it came from: ``"yaml"``, ``"urdf"``, ``"mjcf"`` or ``"example-robot-data"``.
        source: the description file.
        notes: remarks on the description, for reports.
        base_dofs: 6 for a floating base (a free-flyer root), else 0. The six base axes come
            first (``base_x, base_y, base_z, base_rx, base_ry, base_rz``, typed prismatic and
            revolute): their rows and columns of H are the base twist in the base frame
            (linear, then angular velocity), as Pinocchio orders a free flyer's velocity.

    """

    name: str
    model: pin.Model
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    max_velocity: np.ndarray
    drives: Drives
    kind: str
    source: Path | None = None
    notes: tuple[str, ...] = field(default=())
    base_dofs: int = 0

    @property
    def n(self) -> int:
        """Number of axes."""
        return len(self.joint_names)

    def with_drives(self, drives: Drives) -> Robot:
        """The same robot with other drive trains."""
        return Robot(**{**self.__dict__, "drives": drives})

"""The drive train of every axis: gear ratio, rotor inertia and motor limits.

Drive-train quantities are on the motor side of the gearbox unless a name says otherwise. The
gear ratio ``r_i`` is motor angle per joint angle, so a motor turns ``r_i`` times as far as its
joint; its sign only says which way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RPM = 2.0 * np.pi / 60.0  # [rad/s] per [rev/min]


@dataclass(frozen=True)
class Drives:
    """Drive train of every axis, each field an ``(n,)`` array in joint order.

    Attributes:
        gear_ratio: ``r_i`` = motor angle / joint angle [-], signed, never 0.
        rotor_inertia: ``J_m,i`` about the motor shaft, motor side [kg m^2].
        rated_torque: motor rated (continuous) torque [N m], NaN when unknown.
        max_torque: motor peak torque [N m], NaN when unknown.
        max_speed: motor maximum speed [rad/s], NaN when unknown.
        viscous: viscous friction, motor side [N m s/rad], 0 when unknown.
        coulomb: Coulomb friction magnitude, motor side [N m], 0 when unknown.
        known: whether drive data was given for the axis (else r = 1, J_m = 0).
        source: the file the data came from, if any.

    """

    gear_ratio: np.ndarray
    rotor_inertia: np.ndarray
    rated_torque: np.ndarray
    max_torque: np.ndarray
    max_speed: np.ndarray
    viscous: np.ndarray
    coulomb: np.ndarray
    known: np.ndarray
    source: str | None = None

    @classmethod
    def none(cls, n: int) -> Drives:
        """No drive data: direct drive (r = 1) with massless rotors (J_m = 0)."""
        nan = np.full(n, np.nan)
        return cls(
            gear_ratio=np.ones(n),
            rotor_inertia=np.zeros(n),
            rated_torque=nan.copy(),
            max_torque=nan.copy(),
            max_speed=nan.copy(),
            viscous=np.zeros(n),
            coulomb=np.zeros(n),
            known=np.zeros(n, dtype=bool),
        )

    @property
    def any_known(self) -> bool:
        """True when at least one axis has drive data."""
        return bool(self.known.any())

    @property
    def reflected_inertia(self) -> np.ndarray:
        """Rotor inertia seen from the link side, ``J_m r^2`` [kg m^2], shape ``(n,)``."""
        return self.rotor_inertia * self.gear_ratio**2

    def axis(self, i: int) -> dict[str, float | bool]:
        """The drive data of axis ``i`` as plain numbers (for tables and JSON)."""
        return {
            "known": bool(self.known[i]),
            "gear_ratio": float(self.gear_ratio[i]),
            "rotor_inertia": float(self.rotor_inertia[i]),
            "rated_torque": float(self.rated_torque[i]),
            "max_torque": float(self.max_torque[i]),
            "max_speed": float(self.max_speed[i]),
            "viscous": float(self.viscous[i]),
            "coulomb": float(self.coulomb[i]),
        }

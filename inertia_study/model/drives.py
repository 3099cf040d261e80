"""The drive train of every axis, and every conversion between the link and the motor side.

This is the one module that multiplies or divides by gear ratios (docs/conventions.md).
Drive-train quantities are on the motor side of the gearbox unless a name says otherwise. The
gear ratio ``r_i`` is motor angle per joint angle, so a motor turns ``r_i`` times as far as its
joint; its sign only says which way. With ``R = diag(r)`` and a lossless gearbox:

* speed: ``w_m = R qd``; torque: ``tau_m = R^-1 tau`` (the same power on both sides);
* inertia and viscous damping: ``J_link = R J_m R``, ``H_motor = R^-1 H R^-1``;
* the RL15 paper's frame ``h_aij = h_ij / r_i``: motor torque per link acceleration.

A gearbox of efficiency ``eta`` (0 < eta <= 1) loses power in the direction it flows: when the
motor drives the load (motoring, link-side power ``tau qd >= 0``) the motor supplies
``tau / (r eta)``; when the load drives the motor (braking, ``tau qd < 0``) it needs only
``tau eta / r`` (:meth:`Drives.gearbox_input_torque`). The rotor's inertia and the motor's
friction act on the motor side, before the gearbox, so they pass through it without loss
(:meth:`Drives.motor_side_torque`).

Frames of an inertia matrix, all elementwise scalings of H by the constant ``(n, n)`` matrix
:meth:`Drives.scale`, so a statistic of one frame maps exactly onto the others:

* ``link``  : ``H`` itself, link torque per link acceleration; symmetric.
* ``paper`` : ``h_aij = h_ij / r_i`` (RL15, Eq. 3); not symmetric.
* ``motor`` : ``R^-1 H R^-1``, motor torque per motor acceleration; symmetric, with diagonal
  ``J_m,i + H_rigid,ii / r_i^2``, the effective inertia each motor sees.

A negative gear ratio flips the sign of row i in ``paper`` and of row and column i in
``motor`` (the diagonal keeps its sign: ``r_i^2 > 0``).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from inertia_study.errors import InertiaStudyError

RPM = 2.0 * np.pi / 60.0  # [rad/s] per [rev/min]
GEAR_RATIO_RANGE = (1e-6, 1e6)  # |r|: the motor frame divides H by r^2, statistics square it again
MAX_REFLECTED_INERTIA = 1e12  # [kg m^2] J_m r^2: beyond it no drive exists and sums overflow


def referral_problem(gear_ratio: float, rotor_inertia: float = 0.0) -> str | None:
    """Why a drive cannot be referred between the link and motor sides in floating point (None: it can).

    ``|r|`` must lie in :data:`GEAR_RATIO_RANGE` and ``J_m r^2`` stay below
    :data:`MAX_REFLECTED_INERTIA`; otherwise ``H / r^2`` or ``J_m r^2`` overflow (or lose
    every digit) in the motor and paper frames.
    """
    low, high = GEAR_RATIO_RANGE
    if not low <= abs(gear_ratio) <= high:
        return (f"gear_ratio {gear_ratio!r} is out of range: |r| must be between {low:g} and {high:g} "
                "(the motor frame divides by r^2)")
    reflected = rotor_inertia * gear_ratio**2
    if not reflected <= MAX_REFLECTED_INERTIA:
        return (f"rotor_inertia {rotor_inertia!r} kg m^2 times gear_ratio^2 is {reflected:.3g} kg m^2 on the link "
                f"side, more than {MAX_REFLECTED_INERTIA:g}")
    return None


class Frame(StrEnum):
    """Which side of the gearbox an inertia matrix is on (the values are the CLI's words)."""

    LINK = "link"
    PAPER = "paper"
    MOTOR = "motor"

    @classmethod
    def parse(cls, frame: str) -> Frame:
        """The frame called ``frame``; :class:`UnknownFrame` for any other word."""
        try:
            return cls(frame)
        except ValueError:
            raise UnknownFrame(frame) from None

    @property
    def symmetric(self) -> bool:
        """True for ``link`` and ``motor``; ``paper`` scales rows only."""
        return self is not Frame.PAPER


FRAMES = tuple(frame.value for frame in Frame)


class UnknownFrame(InertiaStudyError, ValueError):
    """A frame name other than link, paper or motor."""

    parameter = "frame"

    def __init__(self, frame: object) -> None:
        super().__init__(f"unknown frame {frame!r} (choose from {', '.join(FRAMES)})")


class EfficiencyError(InertiaStudyError, ValueError):
    """A gearbox efficiency outside (0, 1]."""

    def __init__(self, efficiency: np.ndarray) -> None:
        bad = np.asarray(efficiency, dtype=float).ravel()
        super().__init__(f"gearbox efficiency must lie in (0, 1], found {bad.tolist()}")


class CoulombSpeedError(InertiaStudyError, ValueError):
    """A smoothing speed of the Coulomb friction that is not a positive number."""

    def __init__(self, value: float) -> None:
        super().__init__(f"{{coulomb_speed}} must be > 0 [rad/s], found {value!r}", parameters=("coulomb_speed",))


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
        efficiency: gearbox efficiency ``eta`` in (0, 1] [-], the same motoring and
            braking; 1 (lossless) when unknown or when not given (``None`` becomes ones).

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
    efficiency: np.ndarray = None  # type: ignore[assignment]  # None: lossless, set in __post_init__

    def __post_init__(self) -> None:
        if self.efficiency is None:
            object.__setattr__(self, "efficiency", np.ones(len(self.gear_ratio)))
        efficiency = np.asarray(self.efficiency, dtype=float)
        if efficiency.shape != np.shape(self.gear_ratio) or not np.all((efficiency > 0) & (efficiency <= 1)):
            raise EfficiencyError(efficiency)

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
            efficiency=np.ones(n),
        )

    @property
    def any_known(self) -> bool:
        """True when at least one axis has drive data."""
        return bool(self.known.any())

    @property
    def reflected_inertia(self) -> np.ndarray:
        """Rotor inertia seen from the link side, ``J_m r^2`` [kg m^2], shape ``(n,)``."""
        return self.rotor_inertia * self.gear_ratio**2

    def scale(self, frame: str) -> np.ndarray:
        """The ``(n, n)`` matrix S with ``H_frame = S * H_link`` (elementwise)."""
        r = np.asarray(self.gear_ratio, dtype=float)
        match Frame.parse(frame):
            case Frame.LINK:
                return np.ones((r.size, r.size))
            case Frame.PAPER:
                return np.repeat((1.0 / r)[:, None], r.size, axis=1)
            case Frame.MOTOR:
                return 1.0 / np.outer(r, r)

    def refer(self, H: np.ndarray, frame: str) -> np.ndarray:
        """``H`` ``(..., n, n)`` from the link side into ``frame``; the same array for ``link``."""
        if Frame.parse(frame) is Frame.LINK:
            return H
        return H * self.scale(frame)

    def motor_torque(self, tau: np.ndarray, *, out: np.ndarray | None = None) -> np.ndarray:
        """Motor torque [N m] delivering the link-side torque ``tau`` ``(..., n)``: ``tau / r`` (into ``out`` when given)."""
        return np.divide(tau, self.gear_ratio, out=out)

    def link_torque(self, tau_motor: np.ndarray) -> np.ndarray:
        """Link-side torque ``(..., n)`` of the motor torque ``tau_motor`` [N m]: ``r tau_m``."""
        return tau_motor * self.gear_ratio

    def gearbox_input_torque(self, tau: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Motor torque [N m] that makes the gearbox deliver the link-side torque ``tau`` at ``qd``.

        ``tau / (r eta)`` while motoring (``tau qd >= 0``: power flows to the load, and a
        standstill counts as motoring, the conservative side), ``tau eta / r`` while braking
        (``tau qd < 0``). Shapes ``(..., n)``; with ``eta = 1`` it is :meth:`motor_torque`.
        """
        if np.all(self.efficiency == 1.0):
            return self.motor_torque(tau)
        motoring = tau * qd >= 0.0
        factor = np.where(motoring, 1.0 / self.efficiency, self.efficiency)
        return tau * factor / self.gear_ratio

    def motor_side_torque(self, tau_load: np.ndarray, tau_motor_side: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Motor torque [N m] for a link-side torque split into what crosses the gearbox and what does not.

        ``tau_load`` ``(..., n)`` [N m, link side] is delivered through the gearbox
        (:meth:`gearbox_input_torque`); ``tau_motor_side`` ``(..., n)`` is a motor-side torque
        (rotor inertia, motor friction) already referred to the link side, taken back without
        loss (:meth:`motor_torque`).
        """
        return self.gearbox_input_torque(tau_load, qd) + self.motor_torque(tau_motor_side)

    def friction_torque(self, qd: np.ndarray, *, coulomb_speed: float) -> np.ndarray:
        """Link-side friction torque ``(..., n)`` [N m] of the motor-side friction at joint speeds ``qd``.

        On the motor side ``b w_m + c tanh(qd / v_eps) sign(r)``, with ``w_m = r qd``, the
        viscous ``b`` and Coulomb ``c`` coefficients of the drive data and a smooth sign whose
        width ``v_eps = coulomb_speed`` [rad/s or m/s, joint side] keeps the torque continuous
        through zero speed (``tanh`` is 0.76 at ``qd = v_eps``, 0.9999 at ``5 v_eps``); referred
        to the link side without loss: ``r`` times it, i.e. ``b r^2 qd + |r| c tanh(qd / v_eps)``.
        """
        if not (np.isfinite(coulomb_speed) and coulomb_speed > 0):
            raise CoulombSpeedError(coulomb_speed)
        motor_side = self.viscous * self.motor_speed(qd)
        if self.coulomb.any():
            motor_side += self.coulomb * np.sign(self.gear_ratio) * np.tanh(qd / coulomb_speed)
        return self.link_torque(motor_side)

    def motor_speed(self, qd: np.ndarray, *, out: np.ndarray | None = None) -> np.ndarray:
        """Motor speed [rad/s] of the joint speed ``qd`` ``(..., n)``: ``r qd`` (into ``out`` when given)."""
        return np.multiply(qd, self.gear_ratio, out=out)

    def joint_speed(self, motor_speed: np.ndarray) -> np.ndarray:
        """Joint speed ``(..., n)`` [rad/s or m/s] of the motor speed [rad/s]: ``w_m / r``."""
        return motor_speed / self.gear_ratio

    def viscous_in(self, frame: str) -> np.ndarray:
        """Viscous friction ``(n,)`` as torque per speed in ``frame``, like H's diagonal.

        ``b r^2`` (link), ``b r`` (paper: motor torque per joint speed), ``b`` (motor), with
        ``b`` the motor-side coefficient [N m s/rad].
        """
        match Frame.parse(frame):
            case Frame.LINK:
                return self.viscous * self.gear_ratio**2
            case Frame.PAPER:
                return self.viscous * self.gear_ratio
            case Frame.MOTOR:
                return self.viscous.copy()

    def to_link(self, coefficient: np.ndarray, frame: str) -> np.ndarray:
        """A per-axis coefficient ``(n,)`` of torque per motion given in ``frame``, as the link side sees it.

        For an inertia, a viscous friction or a controller gain (torque per angle, per speed,
        per angle-second): ``c r^2`` from ``motor``, ``c r`` from ``paper``, ``c`` from ``link``;
        the inverse of the diagonal of :meth:`scale` (``to_link(viscous_in(f), f) == viscous_in("link")``).
        """
        return np.asarray(coefficient, dtype=float) / np.diag(self.scale(frame))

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
            "efficiency": float(self.efficiency[i]),
        }

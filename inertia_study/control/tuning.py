"""Single-axis PD and PID tuning by pole placement on ``G(s) = 1 / (J s^2 + B s)``.

The plant is one axis with inertia ``J`` [kg m^2] and viscous friction ``B`` [N m s/rad],
from torque [N m] to angle [rad] (motor side in the ``motor`` frame). With
``C(s) = kp + kd s + ki / s`` the closed loop has the characteristic polynomial

    PD :  J s^2 + (B + kd) s + kp
    PID:  J s^3 + (B + kd) s^2 + kp s + ki

Gains are chosen on the nominal inertia so the poles are the pair
``s = -zeta w +- j w sqrt(1 - zeta^2)`` (natural frequency ``w`` [rad/s], the requested
bandwidth, and damping ``zeta``), plus for PID a real pole at ``-a w``
(``a = integral_ratio``). With another inertia J' the same gains move the pair to
``w' = w sqrt(J / J')`` and ``zeta' = zeta sqrt(J / J')`` (for B = 0): the RL15 paper's
"diagonal elements shape the pole-placement region".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inertia_study.errors import InertiaStudyError
from inertia_study.model.limits import MAX_MAGNITUDE

CONTROLLERS = ("pd", "pid")


class TuningError(InertiaStudyError, ValueError):
    """A bandwidth, damping or controller that cannot be used."""


@dataclass(frozen=True)
class Gains:
    """Gains of ``C(s) = kp + kd s + ki / s`` [N m/rad, N m s/rad, N m/(rad s)]."""

    kp: float
    kd: float
    ki: float = 0.0

    @property
    def kind(self) -> str:
        """``pd`` or ``pid``."""
        return "pid" if self.ki != 0.0 else "pd"


def check_request(bandwidth: float, damping: float, controller: str, integral_ratio: float = 1.0) -> None:
    """Reject a bandwidth <= 0, a damping <= 0, an unknown controller or integral ratio <= 0 (or any beyond 1e12)."""
    if not (np.isfinite(bandwidth) and 0 < bandwidth <= MAX_MAGNITUDE):
        raise TuningError(f"bandwidth must be > 0 rad/s (and at most {MAX_MAGNITUDE:g}), found {bandwidth!r}")
    if not (np.isfinite(damping) and 0 < damping <= MAX_MAGNITUDE):
        raise TuningError(f"damping must be > 0 (and at most {MAX_MAGNITUDE:g}), found {damping!r}")
    if controller not in CONTROLLERS:
        raise TuningError(f"controller must be one of {', '.join(CONTROLLERS)}, found {controller!r}")
    if not (np.isfinite(integral_ratio) and 0 < integral_ratio <= MAX_MAGNITUDE):
        raise TuningError(f"integral ratio must be > 0, found {integral_ratio!r}")


def tune(
    inertia: float, viscous: float, *, bandwidth: float, damping: float, controller: str = "pd", integral_ratio: float = 1.0
) -> Gains:
    """Gains placing the closed-loop poles of ``1 / (J s^2 + B s)`` as in the module doc.

    ``kd`` comes out negative when the friction alone, ``B > 2 zeta w J``, damps more than
    asked; the poles are still where requested.

    Args:
        inertia: nominal ``J`` [kg m^2] (> 0).
        viscous: ``B`` [N m s/rad] (>= 0).
        bandwidth: natural frequency ``w`` of the dominant pair [rad/s].
        damping: ``zeta`` of the pair [-].
        controller: ``pd`` or ``pid``.
        integral_ratio: the PID's real pole at ``-integral_ratio * w``.

    """
    check_request(bandwidth, damping, controller, integral_ratio)
    J, B, w, z = float(inertia), float(viscous), float(bandwidth), float(damping)
    if controller == "pd":
        return Gains(kp=J * w**2, kd=2.0 * z * w * J - B)
    a = float(integral_ratio)
    return Gains(kp=J * w**2 * (1.0 + 2.0 * z * a), kd=J * w * (2.0 * z + a) - B, ki=J * a * w**3)


def characteristic(inertia: float, viscous: float, gains: Gains, controller: str) -> np.ndarray:
    """Coefficients of the closed-loop characteristic polynomial, highest power first."""
    if controller == "pd":
        return np.array([inertia, viscous + gains.kd, gains.kp])
    return np.array([inertia, viscous + gains.kd, gains.kp, gains.ki])


def closed_loop_poles(inertia: float, viscous: float, gains: Gains, controller: str) -> np.ndarray:
    """Closed-loop poles [rad/s], sorted by real then imaginary part."""
    return np.sort_complex(np.roots(characteristic(inertia, viscous, gains, controller)))


def requested_poles(bandwidth: float, damping: float, controller: str, integral_ratio: float = 1.0) -> np.ndarray:
    """The poles :func:`tune` places, sorted like :func:`closed_loop_poles`."""
    w, z = bandwidth, damping
    root = np.sqrt(complex(z**2 - 1.0))
    poles = [-z * w + w * root, -z * w - w * root]
    if controller == "pid":
        poles.append(-integral_ratio * w)
    return np.sort_complex(np.array(poles, dtype=complex))


def pair_frequency_damping(poles: np.ndarray) -> tuple[float, float]:
    """Natural frequency [rad/s] and damping of the slowest complex pair (or the two slowest poles)."""
    complex_pair = poles[np.abs(poles.imag) > 1e-12 * np.abs(poles).max()]
    pair = complex_pair if complex_pair.size else poles[np.argsort(np.abs(poles))[:2]]
    p = pair[np.argmin(np.abs(pair))]
    if complex_pair.size:
        w = float(abs(p))
        return w, float(-p.real / w)
    w = float(np.sqrt(abs(pair[0] * pair[1])))  # overdamped: s^2 + 2 z w s + w^2 = (s - p1)(s - p2)
    return w, float(-(pair[0] + pair[1]).real / (2.0 * w))

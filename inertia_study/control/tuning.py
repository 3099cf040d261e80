"""Single-axis PD and PID tuning by pole placement on ``G(s) = 1 / (J s^2 + B s)``.

The plant is one axis with inertia ``J`` [kg m^2] and viscous friction ``B`` [N m s/rad],
from torque [N m] to angle [rad] (motor side in the ``motor`` frame). The controller is
proper: the derivative acts through a first-order filter of time constant ``tf`` [s],

    C(s) = kp + kd s / (tf s + 1) (+ ki / s),

so the closed loop has the characteristic polynomial

    PD :  J tf s^3 + (J + B tf) s^2 + (B + kd + kp tf) s + kp
    PID:  J tf s^4 + (J + B tf) s^3 + (B + kd + kp tf) s^2 + (kp + ki tf) s + ki

Gains and filter are chosen on the nominal inertia so the poles are exactly the pair
``s = -zeta w +- j w sqrt(1 - zeta^2)`` (natural frequency ``w`` [rad/s], the requested
bandwidth, and damping ``zeta``), for PID a real pole at ``-a w`` (``a = integral_ratio``),
and a real pole at ``-N w`` that the filter brings (``N = filter_ratio``, default 10: a
decade above the pair, so it changes the pair's response by about 1/N). Matching the
coefficients gives ``tf = J / (J c - B)``, with ``c`` the sum of the negated placed poles;
the filter's own pole is ``-1 / tf = -(N + 2 zeta (+ a)) w + B / J``. ``filter_ratio = inf``
gives the ideal (improper) ``kp + kd s`` with ``kp = J w^2``, ``kd = 2 zeta w J - B``.
With another inertia J' the same gains move the pair to about ``w' = w sqrt(J / J')`` and
``zeta' = zeta sqrt(J / J')`` (for B = 0): the RL15 paper's "diagonal elements shape the
pole-placement region".

A controller sampled at the control period ``T`` must keep its bandwidth and its filter pole
below the Nyquist frequency ``pi / T`` (:func:`check_sampling`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inertia_study.errors import InertiaStudyError
from inertia_study.model.limits import MAX_MAGNITUDE

CONTROLLERS = ("pd", "pid")
FILTER_RATIO = 10.0  # the filter's closed-loop pole at -FILTER_RATIO * bandwidth


class TuningError(InertiaStudyError, ValueError):
    """A bandwidth, damping or controller that cannot be used."""


@dataclass(frozen=True)
class Gains:
    """Gains of ``C(s) = kp + kd s / (tf s + 1) + ki / s`` [N m/rad, N m s/rad, N m/(rad s), s].

    ``tf = 0`` is the ideal, improper ``kp + kd s (+ ki / s)``.
    """

    kp: float
    kd: float
    ki: float = 0.0
    tf: float = 0.0

    @property
    def kind(self) -> str:
        """``pd`` or ``pid``."""
        return "pid" if self.ki != 0.0 else "pd"


def check_request(bandwidth: float, damping: float, controller: str, integral_ratio: float = 1.0,
                  filter_ratio: float = FILTER_RATIO) -> None:
    """Reject a bandwidth <= 0, a damping <= 0, an unknown controller, an integral or filter ratio <= 0 (or any beyond 1e12)."""
    if not (np.isfinite(bandwidth) and 0 < bandwidth <= MAX_MAGNITUDE):
        raise TuningError(f"bandwidth must be > 0 rad/s (and at most {MAX_MAGNITUDE:g}), found {bandwidth!r}")
    if not (np.isfinite(damping) and 0 < damping <= MAX_MAGNITUDE):
        raise TuningError(f"damping must be > 0 (and at most {MAX_MAGNITUDE:g}), found {damping!r}")
    if controller not in CONTROLLERS:
        raise TuningError(f"controller must be one of {', '.join(CONTROLLERS)}, found {controller!r}")
    if not (np.isfinite(integral_ratio) and 0 < integral_ratio <= MAX_MAGNITUDE):
        raise TuningError(f"integral ratio must be > 0, found {integral_ratio!r}")
    if not (filter_ratio > 0 and not np.isnan(filter_ratio)):
        raise TuningError(f"{{filter_ratio}} must be > 0 (inf: no derivative filter), found {filter_ratio!r}",
                          parameters=("filter_ratio",))


def check_sampling(bandwidth: float, period: float, gains: tuple[Gains, ...] = (), names: tuple[str, ...] = ()) -> None:
    """Reject a control period whose Nyquist frequency ``pi / period`` is not above the bandwidth and filter poles.

    Args:
        bandwidth: natural frequency of the placed pair [rad/s].
        period: the control period T [s] (> 0).
        gains: per axis, whose derivative filter pole ``1 / tf`` must also lie below Nyquist.
        names: the axes, for the message.

    """
    if not (np.isfinite(period) and period > 0):
        raise TuningError(f"{{control_period}} must be > 0 s, found {period!r}", parameters=("control_period",))
    nyquist = np.pi / period
    if bandwidth >= nyquist:
        raise TuningError(
            f"bandwidth {bandwidth:.4g} rad/s ({bandwidth / (2 * np.pi):.4g} Hz) is not below the Nyquist frequency "
            f"{nyquist:.4g} rad/s ({0.5 / period:.4g} Hz) of {{control_period}} {period:g} s: lower {{bandwidth_hz}} "
            "or shorten the control period", parameters=("control_period", "bandwidth_hz"))
    for name, g in zip(names or [str(i + 1) for i in range(len(gains))], gains, strict=True):
        if g.tf > 0 and 1.0 / g.tf >= nyquist:
            raise TuningError(
                f"axis {name}: the derivative filter pole {1.0 / g.tf:.4g} rad/s is not below the Nyquist frequency "
                f"{nyquist:.4g} rad/s of {{control_period}} {period:g} s: lower {{filter_ratio}} or {{bandwidth_hz}}, "
                "or shorten the control period", parameters=("control_period", "filter_ratio", "bandwidth_hz"))


def tune(
    inertia: float, viscous: float, *, bandwidth: float, damping: float, controller: str = "pd",
    integral_ratio: float = 1.0, filter_ratio: float = FILTER_RATIO,
) -> Gains:
    """Gains and derivative filter placing the closed-loop poles of ``1 / (J s^2 + B s)`` as in the module doc.

    ``kd`` comes out negative when the friction alone, ``B > 2 zeta w J``, damps more than
    asked; the poles are still where requested.

    Args:
        inertia: nominal ``J`` [kg m^2] (> 0).
        viscous: ``B`` [N m s/rad] (>= 0).
        bandwidth: natural frequency ``w`` of the dominant pair [rad/s].
        damping: ``zeta`` of the pair [-].
        controller: ``pd`` or ``pid``.
        integral_ratio: the PID's real pole at ``-integral_ratio * w``.
        filter_ratio: the filter's closed-loop real pole at ``-filter_ratio * w``; ``inf``: no filter.

    """
    check_request(bandwidth, damping, controller, integral_ratio, filter_ratio)
    J, B, w, z = float(inertia), float(viscous), float(bandwidth), float(damping)
    if np.isinf(filter_ratio):
        if controller == "pd":
            return Gains(kp=J * w**2, kd=2.0 * z * w * J - B)
        a = float(integral_ratio)
        return Gains(kp=J * w**2 * (1.0 + 2.0 * z * a), kd=J * w * (2.0 * z + a) - B, ki=J * a * w**3)
    c = [float(x) for x in np.real(np.poly(requested_poles(w, z, controller, integral_ratio, filter_ratio)))]  # monic, highest first
    if J * c[1] <= B:
        raise TuningError(f"viscous friction {B!r} N m s/rad damps more than the placed poles allow "
                          f"(inertia {J!r}): raise {{filter_ratio}}", parameters=("filter_ratio",))
    tf = J / (J * c[1] - B)
    if controller == "pd":  # J tf (s^3 + c1 s^2 + c2 s + c3)
        kp = J * tf * c[3]
        return Gains(kp=kp, kd=J * tf * c[2] - B - kp * tf, tf=tf)
    ki = J * tf * c[4]  # J tf (s^4 + c1 s^3 + c2 s^2 + c3 s + c4)
    kp = J * tf * c[3] - ki * tf
    return Gains(kp=kp, kd=J * tf * c[2] - B - kp * tf, ki=ki, tf=tf)


def characteristic(inertia: float, viscous: float, gains: Gains, controller: str) -> np.ndarray:
    """Coefficients of the closed-loop characteristic polynomial, highest power first."""
    J, B, tf = inertia, viscous, gains.tf
    if tf == 0.0:
        if controller == "pd":
            return np.array([J, B + gains.kd, gains.kp])
        return np.array([J, B + gains.kd, gains.kp, gains.ki])
    if controller == "pd":
        return np.array([J * tf, J + B * tf, B + gains.kd + gains.kp * tf, gains.kp])
    return np.array([J * tf, J + B * tf, B + gains.kd + gains.kp * tf, gains.kp + gains.ki * tf, gains.ki])


def closed_loop_poles(inertia: float, viscous: float, gains: Gains, controller: str) -> np.ndarray:
    """Closed-loop poles [rad/s], sorted by real then imaginary part."""
    return np.sort_complex(np.roots(characteristic(inertia, viscous, gains, controller)))


def requested_poles(bandwidth: float, damping: float, controller: str, integral_ratio: float = 1.0,
                    filter_ratio: float = FILTER_RATIO) -> np.ndarray:
    """The poles :func:`tune` places, sorted like :func:`closed_loop_poles`."""
    w, z = bandwidth, damping
    root = np.sqrt(complex(z**2 - 1.0))
    poles = [-z * w + w * root, -z * w - w * root]
    if controller == "pid":
        poles.append(-integral_ratio * w)
    if np.isfinite(filter_ratio):
        poles.append(-filter_ratio * w)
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

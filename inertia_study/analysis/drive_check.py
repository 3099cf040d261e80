"""Drive check per axis: whether each motor and gearbox can do this motion.

Pure: from the torque statistics (:mod:`inertia_study.analysis.torques`), the link-frame
statistics of H and the drive data, per axis (all motor side):

| check | value | limit | passes when |
|---|---|---|---|
| peak torque | ``max_t |tau_m|`` [N m] | ``max_torque`` | value <= limit |
| thermal | ``RMS_t tau_m`` [N m] | ``rated_torque`` | value <= limit |
| speed | ``max_t |w_m|`` [rad/s] | ``max_speed`` | value <= limit |
| inertia ratio | ``max_t (H_rigid,ii / r_i^2) / J_m,i`` [-] | ``max_inertia_ratio`` (10) | value <= limit |

The margin of each is ``1 - value / limit`` (negative: exceeded by that fraction). The peak
power ``max_t |tau_m w_m|`` [W] is reported, not checked (the drive data has no power rating).
A check whose limit is unknown is not made and says why; an axis passes (``ok`` True) when
every check is made and passes, fails (False) when any made check fails, and is ``None``
otherwise. The inertia-ratio limit is a servo-sizing rule of thumb (a load much heavier
than the rotor, seen through a compliant gearbox, makes a resonance the speed loop cannot
damp); 10 is a common ceiling for geared arms, 1-5 for direct and belt drives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inertia_study.analysis.statistics import ElementStats
from inertia_study.analysis.torques import TorqueStats, plain
from inertia_study.model.drives import RPM, Drives

MAX_INERTIA_RATIO = 10.0
CHECKS = ("peak_torque", "rms_torque", "speed", "inertia_ratio")
MISSING = {  # what a check needs, in the "not checked" reason
    "peak_torque": "max torque",
    "rms_torque": "rated torque",
    "speed": "max speed",
    "inertia_ratio": "rotor inertia",
}


@dataclass(frozen=True)
class Check:
    """One check of one axis.

    Attributes:
        value: the figure along the trajectory.
        limit: the drive's limit, NaN when unknown.
        margin: ``1 - value / limit`` (NaN when not checked).
        ok: pass/fail, ``None`` when not checked.

    """

    value: float
    limit: float
    margin: float
    ok: bool | None


@dataclass(frozen=True)
class AxisCheck:
    """The drive check of one axis.

    Attributes:
        axis: 1-based axis number.
        joint: the joint's name.
        checks: :data:`CHECKS` by name.
        peak_power: ``max_t |tau_m w_m|`` [W].
        ok: every check made and passed (True), one failed (False), else None.
        not_checked: the reasons of the checks not made (``"no rated torque for axis 4 A4"``).

    """

    axis: int
    joint: str
    checks: dict[str, Check]
    peak_power: float
    ok: bool | None
    not_checked: tuple[str, ...]


def make_check(value: float, limit: float) -> Check:
    """Compare ``value`` with ``limit`` (unknown when NaN or not positive)."""
    if not (np.isfinite(limit) and limit > 0):
        return Check(value=float(value), limit=float("nan"), margin=float("nan"), ok=None)
    return Check(value=float(value), limit=float(limit), margin=float(1.0 - value / limit), ok=bool(value <= limit))


def inertia_ratio(drives: Drives, elements: ElementStats) -> np.ndarray:
    """``max_t (H_rigid,ii / r_i^2) / J_m,i`` per axis ``(n,)`` (inf where ``J_m`` is 0).

    From the link-frame maximum of each diagonal element (rotors included): its ``motor``
    frame value is ``J_m + H_rigid,ii / r^2``, the motor-side load plus the rotor once.
    """
    if elements.frame != "link":
        raise ValueError(f"inertia_ratio needs link-frame statistics, found {elements.frame!r}")
    load = np.diag(drives.refer(elements.max, "motor")) - drives.rotor_inertia
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(drives.rotor_inertia > 0, load / drives.rotor_inertia, np.inf)


def check_drives(drives: Drives, torques: TorqueStats, elements: ElementStats, joint_names: tuple[str, ...], *,
                 max_inertia_ratio: float = MAX_INERTIA_RATIO) -> list[AxisCheck]:
    """The drive check of every axis (see the module docstring)."""
    ratio = inertia_ratio(drives, elements)
    rows = []
    for i, joint in enumerate(joint_names):
        label = f"axis {i + 1} {joint}"
        if not drives.known[i]:
            checks = {name: make_check(value, np.nan) for name, value in zip(
                CHECKS, (torques.motor.peak[i], torques.motor.rms[i], torques.motor_speed.peak[i], ratio[i]), strict=True)}
            rows.append(AxisCheck(axis=i + 1, joint=joint, checks=checks, peak_power=float(torques.power.peak[i]),
                                  ok=None, not_checked=(f"no drive data for {label}",)))
            continue
        limit_ratio = max_inertia_ratio if drives.rotor_inertia[i] > 0 else np.nan
        checks = {
            "peak_torque": make_check(torques.motor.peak[i], drives.max_torque[i]),
            "rms_torque": make_check(torques.motor.rms[i], drives.rated_torque[i]),
            "speed": make_check(torques.motor_speed.peak[i], drives.max_speed[i]),
            "inertia_ratio": make_check(ratio[i], limit_ratio),
        }
        results = [c.ok for c in checks.values()]
        ok = False if False in results else (True if None not in results else None)
        missing = tuple(f"no {MISSING[name]} for {label}" for name, c in checks.items() if c.ok is None)
        rows.append(AxisCheck(axis=i + 1, joint=joint, checks=checks, peak_power=float(torques.power.peak[i]), ok=ok,
                              not_checked=missing))
    return rows


def drive_check_summary(rows: list[AxisCheck]) -> list[dict]:
    """The ``drive_check`` list of ``analyze --json`` and the report: one object per axis.

    ``axis`` (1-based), ``joint``, ``peak_motor_torque``, ``max_torque``, ``rms_motor_torque``,
    ``rated_torque`` [N m], ``peak_motor_speed_rpm``, ``max_speed_rpm``, ``inertia_ratio``,
    ``max_inertia_ratio``, ``peak_power`` [W], ``margins`` and ``checks`` (pass/fail) by check,
    ``ok``, ``not_checked``; ``null`` where unknown or not checked.
    """
    out = []
    for row in rows:
        c = row.checks
        out.append({
            "axis": row.axis,
            "joint": row.joint,
            "peak_motor_torque": plain(c["peak_torque"].value),
            "max_torque": plain(c["peak_torque"].limit),
            "rms_motor_torque": plain(c["rms_torque"].value),
            "rated_torque": plain(c["rms_torque"].limit),
            "peak_motor_speed_rpm": plain(c["speed"].value / RPM),
            "max_speed_rpm": plain(c["speed"].limit / RPM),
            "inertia_ratio": plain(c["inertia_ratio"].value),
            "max_inertia_ratio": plain(c["inertia_ratio"].limit),
            "peak_power": plain(row.peak_power),
            "margins": {name: plain(check.margin) for name, check in c.items()},
            "checks": {name: check.ok for name, check in c.items()},
            "ok": row.ok,
            "not_checked": list(row.not_checked),
        })
    return out

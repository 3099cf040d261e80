"""python-control objects from MODEL.json: per-axis plants, controllers and the coupled model.

:func:`build_control_model` turns the contents of a file written by ``inertia-study export``
(a :class:`~inertia_study.control.export.ModelExport`) into a :class:`ControlModel`;
``inertia_study.load_model(path)`` (:func:`inertia_study.io.model_json.load_model`) reads the
file and calls it. In the ``motor`` frame every system goes from motor torque ``tau``
[N m] to motor angle ``theta`` [rad]; in the ``link`` frame from joint torque to joint angle.

* per axis, at the ``min``, ``nominal`` and ``max`` effective inertia J over the trajectory,
  ``G(s) = 1 / (J s^2 + B s)`` continuous and sampled (zero-order hold at ``dt``);
* per axis, the controller ``C(s) = kp + kd s (+ ki / s)`` tuned on the nominal inertia,
  with the closed-loop poles, stability margins and -3 dB bandwidth at each inertia;
* at each operating point, the coupled model ``M theta'' + B theta' = tau`` as a state space
  with states ``theta_<joint>``, ``omega_<joint>``, inputs ``tau_<joint>``, outputs
  ``theta_<joint>`` (optionally with the exported mask applied to M).

python-control is imported here only (it imports matplotlib.pyplot eagerly).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inertia_study.control.export import BOUNDS, ModelExport
from inertia_study.control.tuning import Gains, tune


@dataclass(frozen=True)
class Margins:
    """Stability margins of the loop ``C G``.

    Gain margin [-] (inf when the phase never crosses -180 deg), phase margin [deg], and the
    frequencies where they are read [rad/s] (NaN where there is no crossing).
    """

    gain_margin: float
    phase_margin: float
    phase_crossover: float
    gain_crossover: float


@dataclass(frozen=True)
class AxisControl:
    """One axis: plants, controller and closed loops at the min, nominal and max inertia.

    Attributes:
        name: the joint.
        gear_ratio: r [-], the file's ``drives.gear_ratio``: the motor turns r times the joint
            (motor angle = r x joint angle, joint torque = r x motor torque, efficiency 1).
        inertia: ``{"min", "nominal", "max"}`` effective inertia [kg m^2].
        viscous: B [N m s/rad].
        plant, sampled: ``G(s)`` and its zero-order-hold discretisation, by bound.
        gains: the controller gains.
        controller: ``C(s)``.
        closed_loop: ``C G / (1 + C G)`` by bound.
        poles: closed-loop poles by bound [rad/s].
        margins: :class:`Margins` by bound.
        bandwidth: -3 dB bandwidth of the closed loop by bound [rad/s].

    """

    name: str
    gear_ratio: float
    inertia: dict[str, float]
    viscous: float
    plant: dict
    sampled: dict
    gains: Gains
    controller: object
    closed_loop: dict
    poles: dict[str, np.ndarray]
    margins: dict[str, Margins]
    bandwidth: dict[str, float]


@dataclass(frozen=True)
class OperatingPoint:
    """The coupled model at one sample: ``system`` continuous, ``sampled`` (ZOH at dt)."""

    index: int
    t: float
    reason: str
    inertia: np.ndarray
    system: object
    sampled: object


@dataclass(frozen=True)
class ControlModel:
    """What ``inertia_study.load_model`` returns.

    Attributes:
        export: the file's contents.
        frame: ``motor`` or ``link``.
        dt: period of the sampled systems [s].
        axes: one :class:`AxisControl` per joint, in model order.
        points: one :class:`OperatingPoint` per exported sample (full inertia matrix).
        controller: ``pd`` or ``pid`` (the file's, or the re-tuned one).
        bandwidth, damping: the tuning request [rad/s], [-].

    """

    export: ModelExport
    frame: str
    dt: float
    axes: tuple[AxisControl, ...]
    points: tuple[OperatingPoint, ...]
    controller: str
    bandwidth: float
    damping: float

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The joints, in model order."""
        return self.export.joint_names

    def axis(self, name: str) -> AxisControl:
        """The axis of joint ``name``."""
        return self.axes[self.joint_names.index(name)]

    def coupled(self, point: int = 0, *, masked: bool = False, sampled: bool = False):
        """The coupled state space at operating point ``point``; ``masked`` applies the mask to M."""
        import control as ct

        p = self.points[point]
        if not masked:
            return p.sampled if sampled else p.system
        system = coupled_system(p.inertia * self.export.mask, self.export.viscous, self.joint_names)
        return ct.sample_system(system, self.dt, "zoh") if sampled else system


def plant(inertia: float, viscous: float, name: str, bound: str = "nominal"):
    """``G(s) = 1 / (J s^2 + B s)`` named ``G_<name>_<bound>``, input ``tau_<name>``, output ``theta_<name>``."""
    import control as ct

    return ct.tf([1.0], [inertia, viscous, 0.0], inputs=f"tau_{name}", outputs=f"theta_{name}", name=f"G_{name}_{bound}")


def controller(gains: Gains, kind: str, name: str):
    """``C(s) = kp + kd s`` (PD) or ``(kd s^2 + kp s + ki) / s`` (PID), from angle error to torque."""
    import control as ct

    if kind == "pd":
        return ct.tf([gains.kd, gains.kp], [1.0], inputs=f"e_{name}", outputs=f"tau_{name}", name=f"C_{name}")
    return ct.tf([gains.kd, gains.kp, gains.ki], [1.0, 0.0], inputs=f"e_{name}", outputs=f"tau_{name}", name=f"C_{name}")


def coupled_system(inertia: np.ndarray, viscous: np.ndarray, joint_names: tuple[str, ...]):
    """State space of ``M theta'' + diag(B) theta' = tau`` with named signals."""
    import control as ct

    n = len(joint_names)
    Minv = np.linalg.inv(inertia)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [np.zeros((n, n)), -Minv * viscous[None, :]]])
    B = np.vstack([np.zeros((n, n)), Minv])
    C = np.hstack([np.eye(n), np.zeros((n, n))])
    return ct.ss(
        A, B, C, np.zeros((n, n)),
        inputs=[f"tau_{j}" for j in joint_names],
        outputs=[f"theta_{j}" for j in joint_names],
        states=[f"theta_{j}" for j in joint_names] + [f"omega_{j}" for j in joint_names],
    )


def margins(loop) -> Margins:
    """:class:`Margins` of an open loop."""
    import control as ct

    gm, pm, _, wpc, wgc, _ = ct.stability_margins(loop)
    return Margins(float(gm), float(pm), float(wpc), float(wgc))


def axis_control(export: ModelExport, i: int, gains: Gains, kind: str) -> AxisControl:
    """Every object of axis ``i`` built from ``export`` and the gains."""
    import control as ct

    name = export.joint_names[i]
    inertia = {bound: float(export.inertia(bound)[i]) for bound in BOUNDS}
    B = float(export.viscous[i])
    C = controller(gains, kind, name)
    plants = {bound: plant(J, B, name, bound) for bound, J in inertia.items()}
    loops = {bound: ct.feedback(C * G, 1) for bound, G in plants.items()}
    return AxisControl(
        name=name,
        gear_ratio=float(export.gear_ratio[i]),
        inertia=inertia,
        viscous=B,
        plant=plants,
        sampled={bound: ct.sample_system(G, export.dt, "zoh") for bound, G in plants.items()},
        gains=gains,
        controller=C,
        closed_loop=loops,
        poles={bound: np.sort_complex(ct.poles(T)) for bound, T in loops.items()},
        margins={bound: margins(C * G) for bound, G in plants.items()},
        bandwidth={bound: float(ct.bandwidth(T)) for bound, T in loops.items()},
    )


def build_control_model(
    export: ModelExport,
    *,
    bandwidth: float | None = None,
    damping: float | None = None,
    controller: str | None = None,
    integral_ratio: float | None = None,
) -> ControlModel:
    """python-control objects for ``export``; a given bandwidth, damping or controller re-tunes."""
    import control as ct

    spec = export.controller
    kind = controller or spec.kind
    gains = spec.gains
    if any(x is not None for x in (bandwidth, damping, controller, integral_ratio)):
        nominal = export.inertia("nominal")
        gains = tuple(
            tune(nominal[i], export.viscous[i],
                 bandwidth=spec.bandwidth if bandwidth is None else bandwidth,
                 damping=spec.damping if damping is None else damping,
                 controller=kind,
                 integral_ratio=spec.integral_ratio if integral_ratio is None else integral_ratio)
            for i in range(export.n)
        )
    axes = tuple(axis_control(export, i, gains[i], kind) for i in range(export.n))
    points = []
    for p in export.samples:
        system = coupled_system(p.inertia, export.viscous, export.joint_names)
        points.append(OperatingPoint(p.index, p.t, p.reason, p.inertia, system, ct.sample_system(system, export.dt, "zoh")))
    return ControlModel(
        export=export, frame=export.frame, dt=export.dt, axes=axes, points=tuple(points), controller=kind,
        bandwidth=spec.bandwidth if bandwidth is None else float(bandwidth),
        damping=spec.damping if damping is None else float(damping),
    )


def model_overview(control_model: ControlModel) -> dict:
    """Per axis the numbers a designer checks first, JSON-ready (``None`` for inf or NaN)."""

    def num(x: float) -> float | None:
        return float(x) if np.isfinite(x) else None

    axes = []
    for a in control_model.axes:
        axes.append({
            "name": a.name,
            "gear_ratio": a.gear_ratio,
            "inertia": a.inertia,
            "viscous": a.viscous,
            "kp": a.gains.kp, "kd": a.gains.kd, "ki": a.gains.ki,
            "poles": {b: [[float(p.real), float(p.imag)] for p in a.poles[b]] for b in BOUNDS},
            "phase_margin": {b: num(a.margins[b].phase_margin) for b in BOUNDS},
            "gain_margin": {b: num(a.margins[b].gain_margin) for b in BOUNDS},
            "bandwidth": {b: num(a.bandwidth[b]) for b in BOUNDS},
        })
    return {
        "frame": control_model.frame, "dt": control_model.dt, "model": control_model.export.models.exported,
        "controller": control_model.controller, "bandwidth": control_model.bandwidth, "damping": control_model.damping,
        "axes": axes, "operating_points": [{"index": p.index, "t": p.t, "reason": p.reason} for p in control_model.points],
    }

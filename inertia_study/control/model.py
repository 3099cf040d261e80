"""python-control objects from MODEL.json: plants, proper controllers and closed loops with named signals.

:func:`build_control_model` turns the contents of a file written by ``inertia-study export``
(a :class:`~inertia_study.control.export.ModelExport`) into a :class:`ControlModel`;
``inertia_study.load_model(path)`` (:func:`inertia_study.io.model_json.load_model`) reads the
file and calls it. In the ``motor`` frame every system goes from motor torque ``tau``
[N m] to motor angle ``theta`` [rad]; in the ``link`` frame from joint torque to joint angle.
Signals are named per axis: ``tau_<axis>``, ``theta_<axis>``, the error ``e_<axis>`` and the
reference ``theta_ref_<axis>``.

* per axis, at the ``min``, ``nominal`` and ``max`` effective inertia J over the trajectory,
  ``G(s) = 1 / (J s^2 + B s)`` continuous and sampled (zero-order hold at the control period ``dt``);
* per axis, the proper controller ``C(s) = kp + kd s / (tf s + 1) (+ ki / s)`` tuned on the
  nominal inertia (:mod:`inertia_study.control.tuning`), continuous and sampled (Tustin at
  ``dt``, followed by one period of computation delay ``z^-1``);
* per axis and bound the closed loops ``C G / (1 + C G)``, continuous and sampled; the
  closed-loop poles and the stability margins of the sampled loop (zero-order hold, Tustin
  controller, one period of delay) and of the continuous one;
* at each operating point, the coupled plant ``M theta'' + B theta' = tau``
  (:meth:`ControlModel.plant`), the decentralised controller (:meth:`ControlModel.controller`)
  and their interconnection (:meth:`ControlModel.closed_loop`, ``ct.interconnect``).

Axes are found by name or by 0-based index (``model.axis("A1")``, ``model.axis(0)``),
operating points by 0-based index (``model.plant(0)``). python-control is imported here only
(it imports matplotlib.pyplot eagerly).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inertia_study.control.discrete import controller_matrices
from inertia_study.control.export import BOUNDS, ModelExport, bandwidth_in_rad
from inertia_study.control.tuning import FILTER_RATIO, Gains, check_sampling, tune
from inertia_study.errors import InertiaStudyError, JointNotFound


class IndexOutOfRange(InertiaStudyError, IndexError):
    """An axis or operating point index outside ``0 .. count - 1``."""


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


@dataclass(frozen=True, repr=False)
class AxisControl:
    """One axis: plants, controller and closed loops at the min, nominal and max inertia.

    Attributes:
        name: the joint.
        gear_ratio: r [-], the file's ``drives.gear_ratio``: the motor turns r times the joint
            (motor angle = r x joint angle, joint torque = r x motor torque, efficiency 1).
        inertia: ``{"min", "nominal", "max"}`` effective inertia [kg m^2].
        viscous: B [N m s/rad].
        plant, sampled: ``G(s)`` and its zero-order-hold discretisation at ``dt``, by bound.
        gains: the controller gains (with the derivative filter's ``tf``).
        controller: ``C(s)``, proper.
        sampled_controller: ``C`` by Tustin at ``dt``, then one period of computation delay.
        closed_loop, sampled_loop: ``C G / (1 + C G)`` continuous and sampled, by bound.
        poles: closed-loop poles of the sampled loop by bound, as ``ln(z) / dt`` [rad/s].
        poles_z: the same in the z plane.
        continuous_poles: poles of the continuous loop by bound [rad/s] (those the tuning placed).
        margins: :class:`Margins` of the sampled loop (sample and hold, delay included), by bound.
        continuous_margins: :class:`Margins` of the continuous loop, by bound.
        bandwidth: -3 dB bandwidth of the continuous closed loop by bound [rad/s].

    """

    name: str
    gear_ratio: float
    inertia: dict[str, float]
    viscous: float
    plant: dict
    sampled: dict
    gains: Gains
    controller: object
    sampled_controller: object
    closed_loop: dict
    sampled_loop: dict
    poles: dict[str, np.ndarray]
    poles_z: dict[str, np.ndarray]
    continuous_poles: dict[str, np.ndarray]
    margins: dict[str, Margins]
    continuous_margins: dict[str, Margins]
    bandwidth: dict[str, float]

    def __repr__(self) -> str:
        pm = self.margins["nominal"].phase_margin
        return (f"AxisControl({self.name!r}, J {self.inertia['min']:.4g} .. {self.inertia['max']:.4g}, "
                f"kp {self.gains.kp:.4g}, kd {self.gains.kd:.4g}, ki {self.gains.ki:.4g}, tf {self.gains.tf:.3g} s, "
                f"sampled phase margin {pm:.3g} deg at the nominal J)")


@dataclass(frozen=True, repr=False)
class OperatingPoint:
    """The coupled model at one sample: ``system`` continuous, ``sampled`` (ZOH at dt)."""

    index: int
    t: float
    reason: str
    inertia: np.ndarray
    system: object
    sampled: object

    def __repr__(self) -> str:
        return f"OperatingPoint(sample {self.index}, t = {self.t:.6g} s, {self.reason})"


@dataclass(frozen=True, repr=False)
class ControlModel:
    """What ``inertia_study.load_model`` returns.

    Attributes:
        export: the file's contents.
        frame: ``motor`` or ``link``.
        dt: the control period [s]: every sampled system's period.
        axes: one :class:`AxisControl` per joint, in model order.
        points: one :class:`OperatingPoint` per exported sample (full inertia matrix).
        kind: ``pd`` or ``pid`` (the file's, or the re-tuned one).
        bandwidth, damping, filter_ratio: the tuning request [rad/s], [-], [-].

    """

    export: ModelExport
    frame: str
    dt: float
    axes: tuple[AxisControl, ...]
    points: tuple[OperatingPoint, ...]
    kind: str
    bandwidth: float
    damping: float
    filter_ratio: float = FILTER_RATIO

    def __repr__(self) -> str:
        names = self.joint_names
        axes = f"1 axis {names[0]}" if len(names) == 1 else f"{len(names)} axes {names[0]} .. {names[-1]}"
        return (f"ControlModel({self.export.source.robot}: {axes}, "
                f"{self.frame} frame, {self.kind} at {self.bandwidth_hz:.4g} Hz, damping {self.damping:g}, "
                f"dt {self.dt:g} s, {len(self.points)} operating points, mask {self.export.models.exported!r})")

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The joints, in model order."""
        return self.export.joint_names

    @property
    def bandwidth_hz(self) -> float:
        """The natural frequency the controllers were tuned for [Hz]."""
        return self.bandwidth / (2 * np.pi)

    def axis(self, key: str | int) -> AxisControl:
        """The axis of joint ``key``: its name, or its 0-based index in model order."""
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            if not 0 <= key < len(self.axes):
                raise IndexOutOfRange(f"axis index {key} is outside 0 .. {len(self.axes) - 1} "
                                      f"(joints: {', '.join(self.joint_names)})")
            return self.axes[int(key)]
        if key not in self.joint_names:
            raise JointNotFound(str(key), self.joint_names, "")
        return self.axes[self.joint_names.index(key)]

    def point(self, key: int) -> OperatingPoint:
        """The operating point of 0-based index ``key`` (``model.points`` lists them)."""
        if isinstance(key, OperatingPoint):
            return key
        if not self.points:
            raise IndexOutOfRange("the model has no operating points (export it with at= times)")
        if not (isinstance(key, (int, np.integer)) and not isinstance(key, bool) and 0 <= key < len(self.points)):
            raise IndexOutOfRange(f"operating point {key!r} is not an index 0 .. {len(self.points) - 1} "
                                f"(reasons: {'; '.join(p.reason for p in self.points)})")
        return self.points[int(key)]

    def plant(self, point: int = 0, *, discrete: bool = False, masked: bool = False):
        """The coupled MIMO plant at operating point ``point``: inputs ``tau_<axis>``, outputs ``theta_<axis>``.

        ``discrete``: zero-order hold at ``dt``; ``masked``: the exported mask applied to M.
        """
        import control as ct

        p = self.point(point)
        if masked:
            system = coupled_system(p.inertia * self.export.mask, self.export.viscous, self.joint_names)
            return ct.sample_system(system, self.dt, "zoh", name="P") if discrete else system
        return p.sampled if discrete else p.system

    def coupled(self, point: int = 0, *, masked: bool = False, sampled: bool = False):
        """The coupled state space at ``point`` (the same as :meth:`plant` with ``discrete=sampled``)."""
        return self.plant(point, discrete=sampled, masked=masked)

    def controller(self, discrete: bool = False, *, delay: bool = True):
        """The decentralised controller: inputs ``e_<axis>``, outputs ``tau_<axis>``, proper.

        ``discrete``: Tustin at ``dt``, followed (``delay``) by one period of computation delay.
        """
        return decentralised_controller([a.gains for a in self.axes], self.kind, self.joint_names,
                                        dt=self.dt if discrete else None, delay=delay)

    def closed_loop(self, point: int = 0, discrete: bool = False, *, masked: bool = False):
        """The plant at ``point`` under the decentralised controller: inputs ``theta_ref_<axis>``, outputs ``theta_<axis>``.

        Built with ``ct.interconnect`` from :meth:`plant`, :meth:`controller` and the error
        junction ``e = theta_ref - theta``; ``discrete`` samples all three at ``dt``.
        """
        return interconnected(self.plant(point, discrete=discrete, masked=masked), self.controller(discrete),
                              self.joint_names, self.dt if discrete else None)


def plant(inertia: float, viscous: float, name: str, bound: str = "nominal"):
    """``G(s) = 1 / (J s^2 + B s)`` named ``G_<name>_<bound>``, input ``tau_<name>``, output ``theta_<name>``."""
    import control as ct

    return ct.tf([1.0], [inertia, viscous, 0.0], inputs=f"tau_{name}", outputs=f"theta_{name}", name=f"G_{name}_{bound}")


def controller(gains: Gains, kind: str, name: str):
    """``C(s) = kp + kd s / (tf s + 1) (+ ki / s)`` as a transfer function from ``e_<name>`` to ``tau_<name>``."""
    import control as ct

    kp, kd, ki, tf = gains.kp, gains.kd, gains.ki, gains.tf
    if kind == "pd":
        num, den = [kp * tf + kd, kp], [tf, 1.0]
    else:
        num, den = [kp * tf + kd, kp + ki * tf, ki], [tf, 1.0, 0.0]
    return ct.tf(num, den, inputs=f"e_{name}", outputs=f"tau_{name}", name=f"C_{name}")


def axis_controller(gains: Gains, kind: str, name: str, *, dt: float | None = None, delay: bool = True):
    """One axis' controller as a state space, continuous or (``dt``) Tustin-sampled with the delay."""
    import control as ct

    A, B, C, D = controller_matrices(gains, kind)
    states = [f"xf_{name}"] + ([f"xi_{name}"] if kind == "pid" else [])
    continuous = ct.ss(A, B, C, D, inputs=f"e_{name}", outputs=f"tau_{name}", states=states, name=f"C_{name}")
    if dt is None:
        return continuous
    sampled = ct.sample_system(continuous, dt, "tustin")
    if not delay:
        return ct.ss(sampled.A, sampled.B, sampled.C, sampled.D, dt, inputs=f"e_{name}", outputs=f"tau_{name}",
                     states=states, name=f"C_{name}")
    m = len(states)  # the delayed output is one more state: d+ = C x + D e, tau = d
    A2 = np.block([[sampled.A, np.zeros((m, 1))], [sampled.C, np.zeros((1, 1))]])
    B2 = np.vstack([sampled.B, sampled.D])
    C2 = np.hstack([np.zeros((1, m)), np.ones((1, 1))])
    return ct.ss(A2, B2, C2, np.zeros((1, 1)), dt, inputs=f"e_{name}", outputs=f"tau_{name}",
                 states=[*states, f"delay_{name}"], name=f"C_{name}")


def decentralised_controller(gains, kind: str, joint_names: tuple[str, ...], *, dt: float | None = None,
                             delay: bool = True):
    """Every axis' controller side by side (block-diagonal), signals named per axis, named ``C``."""
    import control as ct

    parts = [axis_controller(g, kind, name, dt=dt, delay=delay) for g, name in zip(gains, joint_names, strict=True)]
    A = _block_diagonal([p.A for p in parts])
    B = _block_diagonal([p.B for p in parts])
    C = _block_diagonal([p.C for p in parts])
    D = _block_diagonal([p.D for p in parts])
    states = [s for p in parts for s in p.state_labels]
    return ct.ss(A, B, C, D, 0 if dt is None else dt, inputs=[f"e_{j}" for j in joint_names],
                 outputs=[f"tau_{j}" for j in joint_names], states=states, name="C")


def _block_diagonal(blocks: list[np.ndarray]) -> np.ndarray:
    rows, cols = sum(b.shape[0] for b in blocks), sum(b.shape[1] for b in blocks)
    out = np.zeros((rows, cols))
    r = c = 0
    for b in blocks:
        out[r:r + b.shape[0], c:c + b.shape[1]] = b
        r, c = r + b.shape[0], c + b.shape[1]
    return out


def error_junction(joint_names: tuple[str, ...], dt: float | None = None):
    """The static ``e_<axis> = theta_ref_<axis> - theta_<axis>``, named ``E``."""
    import control as ct

    n = len(joint_names)
    D = np.hstack([np.eye(n), -np.eye(n)])
    return ct.ss(np.zeros((0, 0)), np.zeros((0, 2 * n)), np.zeros((n, 0)), D, 0 if dt is None else dt,
                 inputs=[f"theta_ref_{j}" for j in joint_names] + [f"theta_{j}" for j in joint_names],
                 outputs=[f"e_{j}" for j in joint_names], name="E")


def interconnected(P, C, joint_names: tuple[str, ...], dt: float | None = None):
    """``ct.interconnect`` of plant, controller and error junction by signal name."""
    import control as ct

    return ct.interconnect(
        [P, C, error_junction(joint_names, dt)],
        inplist=[f"theta_ref_{j}" for j in joint_names], outlist=[f"theta_{j}" for j in joint_names],
        inputs=[f"theta_ref_{j}" for j in joint_names], outputs=[f"theta_{j}" for j in joint_names],
        name="closed_loop",
    )


def coupled_system(inertia: np.ndarray, viscous: np.ndarray, joint_names: tuple[str, ...]):
    """State space of ``M theta'' + diag(B) theta' = tau`` with named signals, named ``P``."""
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
        name="P",
    )


def margins(loop) -> Margins:
    """:class:`Margins` of an open loop (continuous or sampled).

    A sampled loop's margins come from the roots of its polynomials (python-control's
    ``poly`` method, about 10 times faster than the frequency-response fit its ``best``
    method falls back to, and equal to it within 1e-8 on the RL15 loops).
    """
    import warnings

    import control as ct

    with warnings.catch_warnings():  # python-control warns that a sampled loop's polynomials are badly scaled
        warnings.simplefilter("ignore", UserWarning)
        gm, pm, _, wpc, wgc, _ = ct.stability_margins(loop, method="poly" if ct.isdtime(loop, strict=True) else "best")
        if not np.isfinite(pm):
            gm, pm, _, wpc, wgc, _ = ct.stability_margins(loop)
    return Margins(float(gm), float(pm), float(wpc), float(wgc))


def s_plane(poles_z: np.ndarray, dt: float) -> np.ndarray:
    """Sampled poles as continuous-time equivalents ``ln(z) / dt`` [rad/s], sorted (a pole at z = 0 maps to -inf)."""
    with np.errstate(divide="ignore"):
        return np.sort_complex(np.log(poles_z.astype(complex)) / dt)


def axis_control(export: ModelExport, i: int, gains: Gains, kind: str) -> AxisControl:
    """Every object of axis ``i`` built from ``export`` and the gains."""
    import control as ct

    name, dt = export.joint_names[i], export.dt
    inertia = {bound: float(export.inertia(bound)[i]) for bound in BOUNDS}
    B = float(export.viscous[i])
    C = controller(gains, kind, name)
    Cd = axis_controller(gains, kind, name, dt=dt)
    plants = {bound: plant(J, B, name, bound) for bound, J in inertia.items()}
    sampled = {bound: ct.sample_system(G, dt, "zoh", name=f"G_{name}_{bound}_sampled") for bound, G in plants.items()}
    signals = {"inputs": f"theta_ref_{name}", "outputs": f"theta_{name}"}
    loops = {bound: ct.feedback(C * G, 1, name=f"T_{name}_{bound}", **signals) for bound, G in plants.items()}
    sampled_loops = {bound: ct.feedback(Cd * G, 1, name=f"T_{name}_{bound}_sampled", **signals)
                     for bound, G in sampled.items()}
    poles_z = {bound: np.sort_complex(ct.poles(T)) for bound, T in sampled_loops.items()}
    return AxisControl(
        name=name,
        gear_ratio=float(export.gear_ratio[i]),
        inertia=inertia,
        viscous=B,
        plant=plants,
        sampled=sampled,
        gains=gains,
        controller=C,
        sampled_controller=Cd,
        closed_loop=loops,
        sampled_loop=sampled_loops,
        poles={bound: s_plane(z, dt) for bound, z in poles_z.items()},
        poles_z=poles_z,
        continuous_poles={bound: np.sort_complex(ct.poles(T)) for bound, T in loops.items()},
        margins={bound: margins(Cd * G) for bound, G in sampled.items()},
        continuous_margins={bound: margins(C * G) for bound, G in plants.items()},
        bandwidth={bound: float(ct.bandwidth(T)) for bound, T in loops.items()},
    )


def build_control_model(
    export: ModelExport,
    *,
    bandwidth_hz: float | None = None,
    damping: float | None = None,
    controller: str | None = None,
    integral_ratio: float | None = None,
    filter_ratio: float | None = None,
    bandwidth: float | None = None,
) -> ControlModel:
    """python-control objects for ``export``; a given bandwidth [Hz], damping, controller or ratio re-tunes.

    ``bandwidth`` [rad/s] is the deprecated spelling of ``bandwidth_hz``.
    """
    import control as ct

    spec = export.controller
    kind = controller or spec.kind
    gains = spec.gains
    w = spec.bandwidth if bandwidth_hz is None and bandwidth is None else bandwidth_in_rad(bandwidth_hz, bandwidth, 0.0)
    ratio = spec.filter_ratio if filter_ratio is None else float(filter_ratio)
    if any(x is not None for x in (bandwidth_hz, bandwidth, damping, controller, integral_ratio, filter_ratio)):
        nominal = export.inertia("nominal")
        gains = tuple(
            tune(nominal[i], export.viscous[i], bandwidth=w,
                 damping=spec.damping if damping is None else damping,
                 controller=kind,
                 integral_ratio=spec.integral_ratio if integral_ratio is None else integral_ratio,
                 filter_ratio=ratio)
            for i in range(export.n)
        )
    check_sampling(w, export.dt, gains, export.joint_names)
    axes = tuple(axis_control(export, i, gains[i], kind) for i in range(export.n))
    points = []
    for p in export.samples:
        system = coupled_system(p.inertia, export.viscous, export.joint_names)
        points.append(OperatingPoint(p.index, p.t, p.reason, p.inertia, system,
                                     ct.sample_system(system, export.dt, "zoh", name="P")))
    return ControlModel(
        export=export, frame=export.frame, dt=export.dt, axes=axes, points=tuple(points), kind=kind,
        bandwidth=float(w), damping=spec.damping if damping is None else float(damping), filter_ratio=ratio,
    )


def model_overview(control_model: ControlModel) -> dict:
    """Per axis the numbers a designer checks first, JSON-ready (``None`` for inf or NaN)."""

    def num(x: float) -> float | None:
        return float(x) if np.isfinite(x) else None

    def poles(values: np.ndarray) -> list[list[float | None]]:
        return [[num(p.real), num(p.imag)] for p in values]

    axes = []
    for a in control_model.axes:
        axes.append({
            "name": a.name,
            "gear_ratio": a.gear_ratio,
            "inertia": a.inertia,
            "viscous": a.viscous,
            "kp": a.gains.kp, "kd": a.gains.kd, "ki": a.gains.ki, "tf": a.gains.tf,
            "poles": {b: poles(a.poles[b]) for b in BOUNDS},
            "continuous_poles": {b: poles(a.continuous_poles[b]) for b in BOUNDS},
            "phase_margin": {b: num(a.margins[b].phase_margin) for b in BOUNDS},
            "gain_margin": {b: num(a.margins[b].gain_margin) for b in BOUNDS},
            "continuous_phase_margin": {b: num(a.continuous_margins[b].phase_margin) for b in BOUNDS},
            "bandwidth": {b: num(a.bandwidth[b]) for b in BOUNDS},
        })
    return {
        "frame": control_model.frame, "dt": control_model.dt, "model": control_model.export.models.exported,
        "controller": control_model.kind, "bandwidth": control_model.bandwidth,
        "bandwidth_hz": control_model.bandwidth_hz, "damping": control_model.damping,
        "filter_ratio": num(control_model.filter_ratio), "discretisation": "tustin", "delay_periods": 1,
        "axes": axes, "operating_points": [{"index": p.index, "t": p.t, "reason": p.reason} for p in control_model.points],
    }

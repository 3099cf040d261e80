"""Close the loop on every simplified model: a controller built on it, tracking the motion on the robot.

For each of the coupling study's five models (full, masked, block, diagonal, constant;
:mod:`inertia_study.analysis.coupling.simplify`) the same robot runs the same motion under the
same decentralised PD/PID (tuned on the nominal diagonal inertia,
:func:`~inertia_study.control.summary.report_tuning`, sampled with Tustin at the control
period, one period of computation delay), with the feedforward

    tau_ff = H_s(q_ref) qdd_ref + n(q_ref, qd_ref) + b qd_ref + c sign(qd_ref)

built from that model's inertia matrix ``H_s`` plus the chosen compensation ``n``
(``full``: Coriolis, centrifugal and gravity torques, ``rnea(q, qd, 0)``; ``gravity``:
``g(q)``; ``none``) and, optionally, the drives' friction. The reference is known in
advance, so each period's feedforward is that of the middle of the period (the torque held
over it). Only the feedforward differs between models, so their tracking errors compare the
models and nothing else.

Per model: joint errors ``q_ref - q`` (max and RMS per axis [rad]), the tool error
``|p(q_ref) - p(q)|`` (forward kinematics of the tool point [mm]), time in torque saturation
per axis [s], and the peak motor torque [N m]. The closed-loop recommendation is the
simplest model (:attr:`~inertia_study.analysis.coupling.simplify.SimplifiedModel.simplicity`)
whose worst tool error stays within the tool budget and whose axes all leave saturation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inertia_study.control.discrete import discrete_controller
from inertia_study.control.export import ControllerSpec
from inertia_study.control.simulation.closed_loop import Plant, Run, robot_plant, simulate
from inertia_study.control.simulation.reference import Reference, interpolate, reference_on_grid
from inertia_study.control.simulation.rigid import SimulationError, inverse_dynamics, tool_path
from inertia_study.control.summary import report_tuning
from inertia_study.control.tuning import FILTER_RATIO, Gains, check_sampling
from inertia_study.dynamics.inertia import iter_inertia

COMPENSATIONS = ("full", "gravity", "none")
DEFAULT_CONTROL_PERIOD = 1e-3  # [s]
DEFAULT_TOOL_BUDGET_MM = 0.1  # [mm] worst tool error a recommended model may reach
SAME = 0.01  # tool errors within 1 % of each other count as equal in the containment check


@dataclass(frozen=True)
class SimulationOptions:
    """Choices of the closed-loop simulation (docs/simulation.md).

    Attributes:
        control_period: T [s] of the sampled controller (> 0, at most the trajectory).
        bandwidth_hz: natural frequency of the placed pair [Hz].
        damping: its damping ratio [-].
        controller: ``pd`` or ``pid``.
        integral_ratio: PID real pole at ``-integral_ratio * bandwidth``.
        filter_ratio: derivative filter's closed-loop pole at ``-filter_ratio * bandwidth``.
        compensation: ``full``, ``gravity`` or ``none`` (module doc).
        friction_compensation: add the drives' friction to the feedforward.
        delay: one period of computation delay (else the output applies at once).
        substeps: Runge-Kutta steps per control period.
        tool_budget_mm: worst tool error a recommended model may reach [mm] (the unit of the results).
        tool: the model frame whose origin is the tool point (default: ``tool``, else the last frame).

    """

    control_period: float = DEFAULT_CONTROL_PERIOD
    bandwidth_hz: float = 10.0
    damping: float = 0.7
    controller: str = "pd"
    integral_ratio: float = 1.0
    filter_ratio: float = FILTER_RATIO
    compensation: str = "full"
    friction_compensation: bool = True
    delay: bool = True
    substeps: int = 1
    tool_budget_mm: float = DEFAULT_TOOL_BUDGET_MM
    tool: str | None = None

    def __post_init__(self) -> None:
        if self.compensation not in COMPENSATIONS:
            raise SimulationError(f"{{compensation}} must be one of {', '.join(COMPENSATIONS)}, found {self.compensation!r}",
                                  parameters=("compensation",))
        if not (np.isfinite(self.tool_budget_mm) and self.tool_budget_mm > 0):
            raise SimulationError(f"{{tool_budget_mm}} must be > 0 mm, found {self.tool_budget_mm!r}",
                                  parameters=("tool_budget_mm",))
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise SimulationError(f"{{substeps}} must be an integer >= 1, found {self.substeps!r}", parameters=("substeps",))

    @property
    def bandwidth(self) -> float:
        """The natural frequency [rad/s]."""
        return 2.0 * np.pi * self.bandwidth_hz

    @property
    def tool_budget(self) -> float:
        """The tool budget [m]."""
        return 1e-3 * self.tool_budget_mm


@dataclass(frozen=True)
class ModelRun:
    """One simplified model in closed loop.

    Attributes:
        name, label, kept_pairs: the model (as in the coupling study).
        run: the raw run (:class:`~inertia_study.control.simulation.closed_loop.Run`).
        error: ``(K + 1, n)`` joint error ``q_ref - q`` [rad, m for prismatic axes].
        tool_error: ``(K + 1,)`` distance of the tool point from where the reference puts it [m].
        max_error, rms_error: ``(n,)`` over time [rad].
        tool_max, tool_rms: [m].
        saturated_s: ``(n,)`` time each motor spent at its peak torque [s].
        peak_motor_torque: ``(n,)`` largest applied motor torque [N m].
        warnings: what went wrong (an axis that never leaves saturation, a diverged run).

    """

    name: str
    label: str
    kept_pairs: int
    run: Run
    error: np.ndarray
    tool_error: np.ndarray
    max_error: np.ndarray
    rms_error: np.ndarray
    tool_max: float
    tool_rms: float
    saturated_s: np.ndarray
    peak_motor_torque: np.ndarray
    warnings: tuple[str, ...]

    @property
    def sound(self) -> bool:
        """True when every axis left saturation and the run did not diverge."""
        return not self.warnings

    def __repr__(self) -> str:
        return (f"ModelRun({self.name!r}, tool max {1e3 * self.tool_max:.4g} mm, rms {1e3 * self.tool_rms:.4g} mm, "
                f"{len(self.run.t) - 1} periods, {len(self.warnings)} warnings)")


@dataclass(frozen=True)
class Containment:
    """A model reported better than a model it contains.

    ``larger`` keeps every term of ``smaller`` (and more), yet its worst tool error is higher
    by ``excess`` [m]; ``equal`` when the two agree within :data:`SAME`.
    """

    larger: str
    smaller: str
    excess: float
    equal: bool


@dataclass(frozen=True)
class ClosedLoopStudy:
    """Every model's closed-loop run and what they say together.

    Attributes:
        options: the choices.
        frame: where the controllers were tuned (``motor`` or ``link``).
        spec: the tuned controllers (in ``frame``).
        reference: the motion on the control clock.
        runs: one :class:`ModelRun` per model, (a) full first.
        recommended: the closed-loop recommendation (module doc); ``full`` when none is within the budget.
        within_budget: whether ``recommended`` meets the tool budget.
        torque_recommended: the coupling study's recommendation (torque error budget).
        containments: models reported better than a model they contain.
        dropped: per model the pairs ``(i, j)`` (0-based, i < j) of H it drops.
        tool_frame: the model frame whose origin is the tool point.

    """

    options: SimulationOptions
    frame: str
    spec: ControllerSpec
    reference: Reference
    runs: tuple[ModelRun, ...]
    recommended: str
    within_budget: bool
    torque_recommended: str
    containments: tuple[Containment, ...]
    dropped: dict[str, tuple[tuple[int, int], ...]]
    tool_frame: str

    def run(self, name: str) -> ModelRun:
        """The run of model ``name``; KeyError naming the models."""
        for run in self.runs:
            if run.name == name:
                return run
        raise KeyError(f"no model {name!r} (models: {', '.join(r.name for r in self.runs)})")

    def __repr__(self) -> str:
        return (f"ClosedLoopStudy({len(self.runs)} models, T = {self.options.control_period:g} s, "
                f"{self.reference.periods} periods, recommended {self.recommended!r})")


def link_gains(robot, frame: str, gains: tuple[Gains, ...]) -> tuple[Gains, ...]:
    """The controllers' gains referred from ``frame`` to the link side (the filter is unchanged)."""
    d = robot.drives
    kp, kd, ki = (d.to_link(np.array([getattr(g, k) for g in gains]), frame) for k in ("kp", "kd", "ki"))
    return tuple(Gains(float(kp[i]), float(kd[i]), float(ki[i]), g.tf) for i, g in enumerate(gains))


def common_feedforward(robot, plant: Plant, q, qd, *, compensation: str, friction: bool) -> np.ndarray:
    """The part of the feedforward every model shares: compensation and friction ``(T, n)``."""
    zero = np.zeros_like(q)
    if compensation == "full":
        tau = inverse_dynamics(plant.rigid, q, qd, zero)
    elif compensation == "gravity":
        tau = inverse_dynamics(plant.rigid, q, zero, zero)
    else:
        tau = zero.copy()
    if friction:
        tau += plant.viscous * qd + plant.coulomb * np.sign(qd)
    return tau


def inertial_feedforward(robot, models, q, qdd, method: str) -> dict[str, np.ndarray]:
    """Per model ``H_s(q) qdd`` ``(T, n)`` [N m, link side], H chunk by chunk (rotors included)."""
    out = {m.name: np.empty_like(q) for m in models}
    for samples, H in iter_inertia(robot, q, method=method):
        for m in models:
            out[m.name][samples] = np.einsum("kij,kj->ki", m.apply(H), qdd[samples])
    return out


def saturation_warnings(run: Run, names: tuple[str, ...]) -> list[str]:
    """An axis saturated from some period to the very end never leaves saturation: one line each."""
    lines = []
    for i, name in enumerate(names):
        hits = np.flatnonzero(run.saturated[:, i])
        if hits.size and run.saturated[hits[0]:, i].all():
            lines.append(f"axis {name} saturates at t = {run.t[hits[0]]:.6g} s and never leaves saturation: "
                         "its motor cannot produce the torque the motion needs")
    return lines


def model_run(robot, simplified, run: Run, reference: Reference, tool_reference: np.ndarray, plant: Plant) -> ModelRun:
    """Errors, tool error, saturation and peak torque of one run."""
    stop = len(run.t)
    error = reference.q[:stop] - run.q
    tool_error = np.linalg.norm(tool_path(plant.rigid, run.q) - tool_reference[:stop], axis=1)
    warnings = saturation_warnings(run, robot.joint_names)
    if run.diverged is not None:
        warnings.append(f"the simulation diverged at t = {reference.t[run.diverged]:.6g} s (errors up to there)")
    motor = np.abs(robot.drives.motor_torque(run.tau)) if len(run.tau) else np.zeros((1, robot.n))
    return ModelRun(
        name=simplified.name, label=simplified.label, kept_pairs=simplified.kept_pairs, run=run,
        error=error, tool_error=tool_error,
        max_error=np.abs(error).max(axis=0), rms_error=np.sqrt((error**2).mean(axis=0)),
        tool_max=float(tool_error.max()), tool_rms=float(np.sqrt((tool_error**2).mean())),
        saturated_s=run.saturated.sum(axis=0) * reference.period,
        peak_motor_torque=motor.max(axis=0), warnings=tuple(warnings),
    )


def contains(larger, smaller) -> bool:
    """Whether model ``larger`` keeps every term ``smaller`` keeps (a constant model is contained in any H(q) model)."""
    if larger.name == smaller.name or not larger.configuration_dependent:
        return False
    return bool(np.all(larger.mask >= smaller.mask))


def containments(models, runs: dict[str, ModelRun]) -> tuple[Containment, ...]:
    """Pairs where a model that contains another shows a larger worst tool error."""
    found = []
    for a in models:
        for b in models:
            if contains(a, b) and runs[a.name].tool_max > runs[b.name].tool_max:
                excess = runs[a.name].tool_max - runs[b.name].tool_max
                found.append(Containment(a.name, b.name, excess, excess <= SAME * runs[b.name].tool_max))
    return tuple(found)


def recommend_closed_loop(models, runs: dict[str, ModelRun], budget: float) -> tuple[str, bool]:
    """The simplest sound model within ``budget`` [m]; ``("full", False)`` when there is none."""
    passing = [m for m in models if runs[m.name].sound and runs[m.name].tool_max <= budget]
    if not passing:
        return "full", False
    return min(passing, key=lambda m: m.simplicity).name, True


def dropped_pairs(model) -> tuple[tuple[int, int], ...]:
    """The pairs ``(i, j)``, i < j, of H that ``model`` drops."""
    n = len(model.mask)
    return tuple((i, j) for i in range(n) for j in range(i + 1, n) if not model.mask[i, j])


def simulate_study(study, options: SimulationOptions | None = None) -> ClosedLoopStudy:
    """Run every simplified model of ``study`` (a :class:`~inertia_study.analysis.coupling.study.CouplingStudy`) in closed loop."""
    options = options or SimulationOptions()
    robot, trajectory = study.robot, study.trajectory
    T = float(options.control_period)
    reference = reference_on_grid(trajectory, T)  # checks T > 0 and T <= duration
    frame, spec = report_tuning(study, bandwidth=options.bandwidth, damping=options.damping,
                                controller=options.controller, integral_ratio=options.integral_ratio,
                                filter_ratio=options.filter_ratio)
    check_sampling(options.bandwidth, T, spec.gains, robot.joint_names)
    plant = robot_plant(robot, tool=options.tool)
    controller = discrete_controller(link_gains(robot, frame, spec.gains), spec.kind, T, delay=options.delay)
    q, qd, qdd = interpolate(trajectory, reference.t[:-1] + 0.5 * T)  # the middle of each period
    shared = common_feedforward(robot, plant, q, qd, compensation=options.compensation,
                                friction=options.friction_compensation)
    inertial = inertial_feedforward(robot, study.models, q, qdd, study.method)
    smallest = np.diag(study.elements.min).copy()  # link side, rotors included
    tool_reference = tool_path(plant.rigid, reference.q)
    runs = {}
    for m in study.models:
        run = simulate(plant, controller, reference, shared + inertial[m.name], substeps=options.substeps,
                       inertia=smallest)
        runs[m.name] = model_run(robot, m, run, reference, tool_reference, plant)
    recommended, within = recommend_closed_loop(study.models, runs, options.tool_budget)
    return ClosedLoopStudy(
        options=options, frame=frame, spec=spec, reference=reference,
        runs=tuple(runs[m.name] for m in study.models), recommended=recommended, within_budget=within,
        torque_recommended=study.recommended, containments=containments(study.models, runs),
        dropped={m.name: dropped_pairs(m) for m in study.models}, tool_frame=plant.rigid.tool_name,
    )


def _num(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def pairs_text(pairs: tuple[tuple[int, int], ...], *, limit: int = 8) -> str:
    """``1-2, 1-3, ...`` (1-based) for the first ``limit`` pairs, then how many more."""
    words = [f"{i + 1}-{j + 1}" for i, j in pairs[:limit]]
    if len(pairs) > limit:
        words.append(f"and {len(pairs) - limit} more")
    return ", ".join(words)


def model_statement(cl: ClosedLoopStudy, name: str) -> str:
    """What model ``name`` costs in closed loop against the full model, in one sentence."""
    full, run = cl.run("full"), cl.run(name)
    if name == "full":
        return f"the full model tracks with a worst tool error of {1e3 * full.tool_max:.3g} mm"
    what = ("replacing H(q) by its constant diagonal" if name == "constant" else
            f"dropping couplings {pairs_text(cl.dropped[name])}" if cl.dropped[name] else "keeping every coupling")
    verb = "raises" if run.tool_max > full.tool_max else "changes"
    return f"{what} {verb} the worst tool error from {1e3 * full.tool_max:.3g} to {1e3 * run.tool_max:.3g} mm"


def closed_loop_summary(cl: ClosedLoopStudy, joint_names: tuple[str, ...]) -> dict:
    """The closed-loop study as one JSON-ready object (docs/simulation.md lists the keys)."""
    o = cl.options
    models = []
    for r in cl.runs:
        models.append({
            "name": r.name, "label": r.label, "kept_pairs": r.kept_pairs,
            "max_error": [_num(x) for x in r.max_error], "rms_error": [_num(x) for x in r.rms_error],
            "tool_error_mm": {"max": _num(1e3 * r.tool_max), "rms": _num(1e3 * r.tool_rms)},
            "saturated_s": [float(x) for x in r.saturated_s],
            "peak_motor_torque": [_num(x) for x in r.peak_motor_torque],
            "within_budget": bool(r.sound and r.tool_max <= o.tool_budget),
            "warnings": list(r.warnings),
        })
    spec = cl.spec
    return {
        "joint_names": list(joint_names),
        "control_period": o.control_period,
        "periods": cl.reference.periods,
        "duration_s": float(cl.reference.t[-1] - cl.reference.t[0]),
        "controller": {"kind": spec.kind, "frame": cl.frame, "bandwidth_hz": spec.bandwidth_hz,
                       "damping": spec.damping, "filter_ratio": _num(spec.filter_ratio),
                       "discretisation": "tustin", "delay_periods": int(o.delay)},
        "compensation": o.compensation,
        "friction_compensation": o.friction_compensation,
        "tool_frame": cl.tool_frame,
        "tool_budget_mm": o.tool_budget_mm,
        "units": {"max_error": "rad (m for prismatic axes), joint side", "rms_error": "rad (m for prismatic axes)",
                  "tool_error_mm": "mm", "saturated_s": "s", "peak_motor_torque": "N m (motor side)"},
        "models": models,
        "recommended": cl.recommended,
        "recommended_within_budget": cl.within_budget,
        "torque_recommended": cl.torque_recommended,
        "statement": model_statement(cl, cl.recommended),
        "torque_statement": model_statement(cl, cl.torque_recommended),
        "monotone": not any(not c.equal for c in cl.containments),
        "containments": [{"larger": c.larger, "smaller": c.smaller, "excess_mm": 1e3 * c.excess, "equal": c.equal}
                         for c in cl.containments],
    }

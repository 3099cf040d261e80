"""What a control designer takes away from a coupling study: the data of MODEL.json.

:func:`build_export` turns a :class:`~inertia_study.analysis.coupling.study.CouplingStudy` into a
:class:`ModelExport` (pure: arrays in, a dataclass out); :func:`check_export` verifies that
one is consistent, whether just built or read back from a file someone may have edited.
The file format is documented in docs/model-format.md; reading and writing it is
:mod:`inertia_study.io.model_json` (whose ``load_model`` also builds the python-control
objects of :mod:`inertia_study.control.model`).

Frames: ``motor`` (torque and angle of each motor; the diagonal is the effective inertia
``J_m,i + H_rigid,ii / r_i^2``) or ``link`` (joint torque and angle; needs no drive data).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from inertia_study.analysis.coupling.metrics import VariationThresholds
from inertia_study.control.tuning import (
    CONTROLLERS,
    FILTER_RATIO,
    Gains,
    check_request,
    check_sampling,
    closed_loop_poles,
    tune,
)
from inertia_study.dynamics.inertia import inertia_matrices
from inertia_study.errors import InertiaStudyError
from inertia_study.model.drives import Frame
from inertia_study.version import __version__

FORMAT = "inertia-study-model"
VERSION = 2  # 2: proper controllers (derivative filter), dt is the control period
EXPORT_FRAMES = (Frame.MOTOR.value, Frame.LINK.value)
BOUNDS = ("min", "nominal", "max")
RTOL = 1e-9  # relative tolerance of the consistency checks (JSON keeps 17 digits)
DT_GIVEN = "control_period"  # dt_source when the caller gave the period
DT_DEFAULT = "default control period"  # dt_source otherwise
DEFAULT_CONTROL_PERIOD = 1e-3  # [s]


class MissingDriveData(InertiaStudyError, ValueError):
    """The motor frame was asked for a robot whose drive data is missing."""

    def __init__(self, robot: str, joints: list[str]) -> None:
        self.joints = joints
        super().__init__(
            f"robot {robot!r} has no drive data (gear_ratio, rotor_inertia) for joints {', '.join(joints)}: "
            "the motor frame needs it; give {drives} FILE or use {frame=link}",
            parameters=("drives", "frame"),
        )


class InconsistentModel(InertiaStudyError, ValueError):
    """A model whose numbers contradict each other (for example an edited MODEL.json)."""


class ExportError(InertiaStudyError, ValueError):
    """An export request that cannot be met (frame, period, operating point, model name)."""


class _ByKey:
    """``section["key"]``: a field by its MODEL.json key, as when the section was the JSON object."""

    def __getitem__(self, key: str) -> Any:
        if key not in {f.name for f in fields(self)}:  # type: ignore[arg-type]
            raise KeyError(key)
        return getattr(self, key)


@dataclass(frozen=True)
class ExportThresholds(_ByKey):
    """The options of the coupling study that decided the model (MODEL.json ``thresholds``).

    Attributes:
        torque_share, coupling: when a pair is droppable [-] (docs/coupling.md).
        error_budget: error budget, fraction of the reference torque [-].
        budget_metric: ``max`` or ``rms``.
        reference: ``rated``, ``max`` or ``inertial``.
        variation: the ``max/min`` ratios from which an inertia varies somewhat, significantly.

    """

    torque_share: float
    coupling: float
    error_budget: float
    budget_metric: str
    reference: str
    variation: VariationThresholds


@dataclass(frozen=True)
class SimplifiedSummary:
    """One simplified model's torque errors along the trajectory (an entry of ``models.errors``).

    Attributes:
        label: its description.
        kept_pairs: number of off-diagonal pairs it keeps.
        max_percent, rms_percent: ``(n,)`` max and RMS torque error [% of the reference torque].
        pd_failures: samples where it is not positive definite.

    """

    label: str
    kept_pairs: int
    max_percent: np.ndarray
    rms_percent: np.ndarray
    pd_failures: int


@dataclass(frozen=True)
class ModelSelection(_ByKey):
    """The simplified models compared and the one exported (MODEL.json ``models``).

    Attributes:
        recommended: the simplest model within the error budget.
        blocks: the block model's partition, 1-based axis numbers as in the file.
        errors: one :class:`SimplifiedSummary` per model name, (a) full first.
        exported: the model whose mask the export carries.

    """

    recommended: str
    blocks: tuple[tuple[int, ...], ...]
    errors: dict[str, SimplifiedSummary]
    exported: str


@dataclass(frozen=True)
class RunSource(_ByKey):
    """Where the numbers came from (MODEL.json ``source``).

    Attributes:
        robot: the robot's name; ``robot_source``, ``drives_source`` its files (or None).
        trajectory: the trajectory's source; ``derivatives`` how its velocities were found.
        samples, duration_s, period_s: its length [-], duration [s] and median period [s].
        method: the inertia backend.
        tool: ``inertia-study <version>``.
        payload: the payload the robot carries (mass [kg], com [m], inertia [kg m^2] about
            its centre of mass, frame, description), or None.

    """

    robot: str
    robot_source: str | None
    drives_source: str | None
    trajectory: str
    derivatives: str
    samples: int
    duration_s: float
    period_s: float
    method: str
    tool: str
    payload: dict | None = None


@dataclass(frozen=True)
class SamplePoint:
    """The full inertia matrix at one sample of the trajectory, in the export frame.

    Attributes:
        index: sample index in the trajectory.
        t: its time [s].
        reason: why it was chosen (``"max |k_23|"``, ``"min h_11"``, ``"requested"``).
        q: joint positions ``(n,)``.
        inertia: ``(n, n)`` symmetric positive definite.

    """

    index: int
    t: float
    reason: str
    q: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class ControllerSpec:
    """Per-axis controllers tuned on the nominal inertia (:mod:`inertia_study.control.tuning`).

    Attributes:
        kind: ``pd`` or ``pid``.
        bandwidth: natural frequency of the placed pair [rad/s].
        damping: its damping ratio [-].
        integral_ratio: PID real pole at ``-integral_ratio * bandwidth``.
        gains: one :class:`~inertia_study.control.tuning.Gains` per axis (with the filter's ``tf``).
        poles: continuous closed-loop poles per bound (``min``, ``nominal``, ``max`` inertia),
            a list of ``(n,)``-long lists of complex arrays (the filter's pole included).
        filter_ratio: the derivative filter's closed-loop pole at ``-filter_ratio * bandwidth``.

    """

    kind: str
    bandwidth: float
    damping: float
    integral_ratio: float
    gains: tuple[Gains, ...]
    poles: dict[str, tuple[np.ndarray, ...]]
    filter_ratio: float = FILTER_RATIO

    @property
    def bandwidth_hz(self) -> float:
        """The natural frequency [Hz]."""
        return self.bandwidth / (2 * np.pi)


@dataclass(frozen=True)
class ModelExport:
    """Everything in MODEL.json (docs/model-format.md), SI units, in ``frame``.

    Attributes:
        frame: ``motor`` or ``link``.
        joint_names, joint_types: the axes, in model order.
        mask: ``(n, n)`` bool, the elements kept by the exported simplified model.
        elements: ``nominal``, ``min``, ``max``, ``mean``, ``std``, ``max_abs`` of every
            element over the trajectory, ``(n, n)`` each, NaN where the mask drops it.
        nominal: which statistic ``nominal`` is (``mean``, ``max`` or ``min``).
        gear_ratio, rotor_inertia: ``(n,)`` [-], [kg m^2 motor side].
        viscous: ``(n,)`` viscous friction in the frame [N m s/rad].
        rated_torque: ``(n,)`` motor rated torque [N m], NaN when unknown.
        reference_torque: ``(n,)`` link-side reference torque [N m]; ``reference_basis`` per axis.
        ratio, variation: ``max/min`` of each diagonal element and its wording.
        thresholds: the coupling thresholds, budget and options used.
        models: per simplified model its errors, the recommended and the exported one.
        dt, dt_source: the control period [s], at which every system is sampled, and where it
            came from (:data:`DT_GIVEN`: the caller's ``control_period``; :data:`DT_DEFAULT`).
        samples: the coupled model's operating points.
        controller: the tuned per-axis controllers.
        source: the run: robot, files, samples, duration, method, tool version.
        units: unit strings of the quantities.

    """

    frame: str
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    mask: np.ndarray
    elements: dict[str, np.ndarray]
    nominal: str
    gear_ratio: np.ndarray
    rotor_inertia: np.ndarray
    viscous: np.ndarray
    rated_torque: np.ndarray
    reference_torque: np.ndarray
    reference_basis: tuple[str, ...]
    ratio: np.ndarray
    variation: tuple[str, ...]
    thresholds: ExportThresholds
    models: ModelSelection
    dt: float
    dt_source: str
    samples: tuple[SamplePoint, ...]
    controller: ControllerSpec
    source: RunSource
    units: dict[str, str] = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of axes."""
        return len(self.joint_names)

    def inertia(self, bound: str) -> np.ndarray:
        """Per axis the ``min``, ``nominal`` or ``max`` diagonal element ``(n,)`` (effective inertia)."""
        return np.diag(self.elements[bound]).copy()


def require_drives(robot) -> None:
    """Raise :class:`MissingDriveData` unless every axis of ``robot`` has drive data."""
    missing = [name for name, known in zip(robot.joint_names, robot.drives.known, strict=True) if not known]
    if missing:
        raise MissingDriveData(robot.name, missing)


def chosen_samples(study, at: list[float] | None = None) -> list[tuple[int, str]]:
    """Operating points ``(sample, reason)`` for the coupled model.

    The samples nearest the times ``at`` [s]; by default the sample of the strongest
    normalised coupling and those of every axis' smallest and largest inertia.
    """
    t = study.trajectory.t
    if at:
        bad = [x for x in at if not (t[0] <= x <= t[-1])]
        if bad:
            raise ExportError(f"{{at}} {bad[0]!r} s lies outside the trajectory ({t[0]:.6g} .. {t[-1]:.6g} s)",
                              parameters=("at",))
        return [(int(np.abs(t - x).argmin()), f"requested t = {x:.6g} s") for x in at]
    k = study.coupling.k
    off = k.max_abs - np.eye(len(k.max_abs))
    i, j = np.unravel_index(int(np.argmax(off)), off.shape)
    picks = [(int(k.argmax_abs[i, j]), f"max |k_{i + 1}{j + 1}|")] if len(off) > 1 else []
    varying = study.ratio > 1.0 + 1e-9  # a constant inertia has no meaningful extreme sample
    for axis in np.flatnonzero(varying):
        picks.append((int(study.coupling.diagonal_argmin[axis]), f"min h_{axis + 1}{axis + 1}"))
        picks.append((int(study.elements.argmax_abs[axis, axis]), f"max h_{axis + 1}{axis + 1}"))
    merged: dict[int, list[str]] = {}
    for index, reason in picks:
        merged.setdefault(index, []).append(reason)
    return [(index, ", ".join(reasons)) for index, reasons in sorted(merged.items())]


def frame_statistics(study, frame: str, mask: np.ndarray, nominal: str) -> dict[str, np.ndarray]:
    """Element statistics in ``frame`` with NaN where ``mask`` drops the element."""
    stats = study.elements.referred(study.robot.drives, frame)
    values = {key: getattr(stats, key).copy() for key in ("min", "max", "mean", "std", "max_abs")}
    values["nominal"] = values[nominal].copy()
    for array in values.values():
        array[~mask] = np.nan
    return values


def tune_axes(inertia: dict[str, np.ndarray], viscous: np.ndarray, *, bandwidth: float, damping: float,
              controller: str, integral_ratio: float, filter_ratio: float = FILTER_RATIO) -> ControllerSpec:
    """Tune every axis on its nominal inertia (bandwidth [rad/s]); poles at the min, nominal and max inertia."""
    gains = tuple(
        tune(inertia["nominal"][i], viscous[i], bandwidth=bandwidth, damping=damping,
             controller=controller, integral_ratio=integral_ratio, filter_ratio=filter_ratio)
        for i in range(len(viscous))
    )
    poles = {
        bound: tuple(closed_loop_poles(inertia[bound][i], viscous[i], gains[i], controller) for i in range(len(viscous)))
        for bound in BOUNDS
    }
    return ControllerSpec(controller, float(bandwidth), float(damping), float(integral_ratio), gains, poles,
                          float(filter_ratio))


def bandwidth_in_rad(bandwidth_hz: float | None, bandwidth: float | None, default_hz: float) -> float:
    """The natural frequency [rad/s] from ``bandwidth_hz`` [Hz], or from the deprecated ``bandwidth`` [rad/s].

    Every public function takes the bandwidth in Hz as ``bandwidth_hz`` (the unit of the command
    line too); ``bandwidth=`` in rad/s still works, with a :class:`DeprecationWarning`.
    """
    if bandwidth is not None:
        if bandwidth_hz is not None:
            raise ExportError("give {bandwidth_hz} [Hz] or the deprecated bandwidth [rad/s], not both",
                              parameters=("bandwidth_hz",))
        warnings.warn("bandwidth= [rad/s] is deprecated: pass bandwidth_hz= [Hz]", DeprecationWarning, stacklevel=3)
        return float(bandwidth)
    return 2 * np.pi * float(default_hz if bandwidth_hz is None else bandwidth_hz)


def build_export(
    study,
    *,
    frame: str = "motor",
    at: list[float] | None = None,
    control_period: float | None = None,
    bandwidth_hz: float | None = None,
    damping: float = 0.7,
    controller: str = "pd",
    integral_ratio: float = 1.0,
    filter_ratio: float = FILTER_RATIO,
    mask: str = "recommended",
    dt: float | None = None,
    bandwidth: float | None = None,
    payload: dict | None = None,
) -> ModelExport:
    """The MODEL.json contents for ``study`` (a :class:`~inertia_study.analysis.coupling.study.CouplingStudy`).

    Args:
        frame: ``motor`` (needs drive data on every axis) or ``link``.
        at: times [s] of the coupled model's operating points (default: :func:`chosen_samples`).
        control_period: the controller's sample period, at which every system is sampled [s]
            (default :data:`DEFAULT_CONTROL_PERIOD`, 1 ms; not the trajectory's period).
        study: the coupling study.
        bandwidth_hz: natural frequency of the placed closed-loop pair [Hz] (default 10).
        damping: damping ratio of the pair [-].
        controller: ``pd`` or ``pid``.
        integral_ratio: the PID's real pole at ``-integral_ratio * bandwidth``.
        filter_ratio: the derivative filter's closed-loop pole at ``-filter_ratio * bandwidth``.
        mask: the simplified model whose mask is exported (``recommended`` or a model name).
        dt: deprecated name of ``control_period``.
        bandwidth: deprecated, the natural frequency in rad/s.
        payload: the payload the robot carries, recorded in ``source`` (as ``analyze --json`` gives it).

    """
    robot, trajectory, options = study.robot, study.trajectory, study.options
    if frame not in EXPORT_FRAMES:
        raise ExportError(f"export frame must be one of {', '.join(EXPORT_FRAMES)}, found {frame!r}")
    if frame == "motor":
        require_drives(robot)
    w = bandwidth_in_rad(bandwidth_hz, bandwidth, 10.0)
    check_request(w, damping, controller, integral_ratio, filter_ratio)
    if dt is not None:
        warnings.warn("dt= is deprecated: pass control_period=", DeprecationWarning, stacklevel=2)
        control_period = dt if control_period is None else control_period
    period = DEFAULT_CONTROL_PERIOD if control_period is None else float(control_period)
    if not (np.isfinite(period) and period > 0):
        raise ExportError(f"{{control_period}} must be > 0 s, found {control_period!r}", parameters=("control_period",))
    drives = robot.drives
    chosen = study.recommended if mask == "recommended" else mask
    names = [simplified.name for simplified in study.models]
    if chosen not in names:
        raise ExportError(f"{{mask}} must be 'recommended' or one of {', '.join(names)}, found {mask!r}",
                          parameters=("mask",))
    kept = study.model(chosen).mask.copy()
    elements = frame_statistics(study, frame, kept, options.nominal)
    viscous = drives.viscous_in(frame)
    inertia = {bound: np.diag(elements[bound]).copy() for bound in BOUNDS}
    spec = tune_axes(inertia, viscous, bandwidth=w, damping=damping, controller=controller,
                     integral_ratio=integral_ratio, filter_ratio=filter_ratio)
    check_sampling(w, period, spec.gains, robot.joint_names)
    picks = chosen_samples(study, at)
    index = np.array([k for k, _ in picks], dtype=np.int64)
    matrices = inertia_matrices(robot, trajectory.q[index], frame=frame, method=study.method)
    return ModelExport(
        frame=frame,
        joint_names=robot.joint_names,
        joint_types=robot.joint_types,
        mask=kept,
        elements=elements,
        nominal=options.nominal,
        gear_ratio=drives.gear_ratio.copy(),
        rotor_inertia=drives.rotor_inertia.copy(),
        viscous=viscous,
        rated_torque=drives.rated_torque.copy(),
        reference_torque=study.reference.values.copy(),
        reference_basis=study.reference.basis,
        ratio=study.ratio.copy(),
        variation=study.variation,
        thresholds=export_thresholds(options),
        models=model_selection(study, chosen),
        dt=period,
        dt_source=DT_DEFAULT if control_period is None else DT_GIVEN,
        samples=tuple(
            SamplePoint(int(k), float(trajectory.t[k]), reason, trajectory.q[k].copy(), matrices[m])
            for m, (k, reason) in enumerate(picks)
        ),
        controller=spec,
        source=run_source(study, payload),
        units=units_dict(frame, robot.joint_types),
    )


def export_thresholds(options) -> ExportThresholds:
    """The options of the study that decided the model (``options``: a ``CouplingOptions``)."""
    return ExportThresholds(
        torque_share=options.thresholds.torque_share,
        coupling=options.thresholds.coupling,
        error_budget=options.budget,
        budget_metric=options.budget_metric,
        reference=options.reference,
        variation=options.variation,
    )


def model_selection(study, exported: str) -> ModelSelection:
    """Per simplified model its errors in % of the reference torque, the recommendation and ``exported``."""
    ref = study.reference.values
    errors = {}
    for simplified in study.models:
        e = study.errors[simplified.name]
        errors[simplified.name] = SimplifiedSummary(
            label=simplified.label,
            kept_pairs=simplified.kept_pairs,
            max_percent=100 * e.max / ref,
            rms_percent=100 * e.rms / ref,
            pd_failures=e.pd_failures,
        )
    blocks = study.model("block").blocks
    return ModelSelection(recommended=study.recommended, blocks=tuple(tuple(i + 1 for i in b) for b in blocks),
                          errors=errors, exported=exported)


def run_source(study, payload: dict | None = None) -> RunSource:
    """Where the numbers came from (``payload``: the payload carried, as ``analyze --json`` gives it)."""
    robot, trajectory = study.robot, study.trajectory
    return RunSource(
        robot=robot.name,
        robot_source=str(robot.source) if robot.source else None,
        drives_source=robot.drives.source,
        trajectory=trajectory.source,
        derivatives=trajectory.derivatives,
        samples=trajectory.samples,
        duration_s=trajectory.duration,
        period_s=trajectory.period,
        method=study.method,
        tool=f"inertia-study {__version__}",
        payload=payload,
    )


def units_dict(frame: str, joint_types: tuple[str, ...]) -> dict:
    """Units of the exported quantities (a prismatic axis in the link frame is in m and N)."""
    prismatic = frame == "link" and "prismatic" in joint_types
    return {
        "time": "s",
        "angle": "rad (m for prismatic axes in the link frame)" if prismatic else "rad",
        "torque": "N m (N for prismatic axes in the link frame)" if prismatic else "N m",
        "inertia": "kg m^2 (kg m, kg with prismatic axes in the link frame)" if prismatic else "kg m^2",
        "viscous": "N m s/rad",
        "rotor_inertia": "kg m^2 (motor side)",
        "reference_torque": "N m (link side)",
        "bandwidth": "rad/s",
    }


def _close(a, b) -> bool:
    """Equal to :data:`RTOL`, relative to the largest magnitude in ``b``."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = float(np.abs(b).max()) if b.size else 0.0
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=RTOL, atol=RTOL * scale))


def check_export(export: ModelExport) -> None:
    """Raise :class:`InconsistentModel` naming the first contradiction in ``export``."""
    n = export.n
    fail = InconsistentModel
    if export.frame not in EXPORT_FRAMES:
        raise fail(f"frame must be one of {', '.join(EXPORT_FRAMES)}, found {export.frame!r}")
    _check_shapes(export)
    mask = export.mask
    if not np.array_equal(mask, mask.T) or not mask.diagonal().all():
        raise fail("mask must be symmetric with every diagonal element kept")
    for key, values in export.elements.items():
        if np.isnan(values[mask]).any() or not np.isnan(values[~mask]).all():
            raise fail(f"elements.{key} must have a number exactly where the mask keeps the element")
    lo, nom, hi = (export.elements[k] for k in BOUNDS)
    slack = RTOL * np.nanmax(np.abs(hi))
    for i, j in zip(*np.nonzero(mask), strict=True):
        if not (lo[i, j] - slack <= nom[i, j] <= hi[i, j] + slack):
            raise fail(f"element ({i + 1}, {j + 1}): nominal {nom[i, j]!r} is not within [min {lo[i, j]!r}, max {hi[i, j]!r}]")
    if not _close(nom[mask], export.elements[export.nominal][mask]):
        raise fail(f"elements.nominal differs from elements.{export.nominal} (nominal = {export.nominal!r})")
    _check_axes(export)
    _check_samples(export)
    _check_controller(export)
    if not (np.isfinite(export.dt) and export.dt > 0):
        raise fail(f"dt must be > 0 s, found {export.dt!r}")
    if len(export.variation) != n:
        raise fail(f"variation must have {n} entries")


def _check_shapes(export: ModelExport) -> None:
    n = export.n
    if n < 1 or len(export.joint_types) != n or len(set(export.joint_names)) != n:
        raise InconsistentModel("joint_names must be distinct and match joint_types in number")
    arrays = {"mask": export.mask, **{f"elements.{k}": v for k, v in export.elements.items()}}
    for name, array in arrays.items():
        if np.shape(array) != (n, n):
            raise InconsistentModel(f"{name} must be {n} x {n} (one row per joint), found {np.shape(array)}")
    for name in ("gear_ratio", "rotor_inertia", "viscous", "rated_torque", "reference_torque", "ratio"):
        if np.shape(getattr(export, name)) != (n,):
            raise InconsistentModel(f"{name} must have {n} entries (one per joint), found {np.shape(getattr(export, name))}")
    missing = [k for k in (*BOUNDS, "mean") if k not in export.elements]
    if missing:
        raise InconsistentModel(f"elements lacks {', '.join(missing)}")


def _check_axes(export: ModelExport) -> None:
    fail = InconsistentModel
    J = export.inertia("min")
    if not (J > 0).all():
        i = int(np.argmin(J))
        raise fail(f"axis {export.joint_names[i]!r}: minimum inertia {J[i]!r} must be > 0")
    if not (np.isfinite(export.gear_ratio).all() and (export.gear_ratio != 0).all()):
        raise fail("gear_ratio must be finite and non-zero on every axis")
    if (export.rotor_inertia < 0).any() or (export.viscous < 0).any():
        raise fail("rotor_inertia and viscous must be >= 0")
    if export.frame == "motor":
        below = np.flatnonzero(J < export.rotor_inertia * (1 - RTOL))
        if below.size:
            i = int(below[0])
            raise fail(
                f"axis {export.joint_names[i]!r}: effective motor inertia {J[i]!r} is below the rotor inertia "
                f"{export.rotor_inertia[i]!r} (the motor frame's diagonal is J_m + H_rigid,ii / r^2)"
            )
    ratio = export.inertia("max") / J
    if not _close(export.ratio, ratio):
        raise fail("ratio must be the max/min of each diagonal element")


def _check_samples(export: ModelExport) -> None:
    fail = InconsistentModel
    lo, hi = export.elements["min"], export.elements["max"]
    total = export.source.samples
    for point in export.samples:
        M = point.inertia
        if np.shape(M) != (export.n, export.n) or np.shape(point.q) != (export.n,):
            raise fail(f"sample {point.index}: inertia must be {export.n} x {export.n} and q {export.n} long")
        if not _close(M, M.T):
            raise fail(f"sample {point.index}: inertia matrix is not symmetric")
        if np.linalg.eigvalsh(M)[0] <= 0:
            raise fail(f"sample {point.index}: inertia matrix is not positive definite")
        slack = 1e-9 * np.abs(M).max()
        kept = export.mask
        outside = kept & ((M < lo - slack) | (M > hi + slack))
        if outside.any():
            i, j = (int(x) for x in np.argwhere(outside)[0])
            raise fail(f"sample {point.index}: element ({i + 1}, {j + 1}) = {M[i, j]!r} lies outside [min, max] of the trajectory")
        if isinstance(total, int) and not 0 <= point.index < total:
            raise fail(f"sample index {point.index} is outside the trajectory's {total} samples")


def _check_controller(export: ModelExport) -> None:
    spec = export.controller
    if spec.kind not in CONTROLLERS:
        raise InconsistentModel(f"controller.kind must be one of {', '.join(CONTROLLERS)}, found {spec.kind!r}")
    try:
        check_request(spec.bandwidth, spec.damping, spec.kind, spec.integral_ratio, spec.filter_ratio)
    except InertiaStudyError as err:
        raise InconsistentModel(f"controller: {err}") from None
    if len(spec.gains) != export.n:
        raise InconsistentModel(f"controller.gains must have {export.n} entries")
    nominal = export.inertia("nominal")
    for i, gains in enumerate(spec.gains):
        expected = tune(nominal[i], export.viscous[i], bandwidth=spec.bandwidth, damping=spec.damping,
                        controller=spec.kind, integral_ratio=spec.integral_ratio, filter_ratio=spec.filter_ratio)
        if not (_close([gains.kp, gains.kd, gains.ki], [expected.kp, expected.kd, expected.ki])
                and _close(gains.tf, expected.tf)):
            raise InconsistentModel(
                f"controller gains of axis {export.joint_names[i]!r} do not follow from its nominal inertia, "
                "viscous friction, bandwidth, damping and filter ratio"
            )



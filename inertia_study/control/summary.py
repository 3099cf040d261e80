"""A coupling study as one JSON-ready object (``report --json``) and the report's tuning.

Pure: takes a :class:`~inertia_study.analysis.coupling.study.CouplingStudy`, returns dicts of plain
numbers (``None`` for unknown or infinite values) and numpy arrays for the plots.
"""

from __future__ import annotations

import math

import numpy as np

from inertia_study.analysis.coupling.simplify import dropped_bound, meets_budget
from inertia_study.analysis.drive_check import check_drives, drive_check_summary
from inertia_study.analysis.torques import torque_summary
from inertia_study.control.export import BOUNDS, ControllerSpec, tune_axes
from inertia_study.control.tuning import FILTER_RATIO, closed_loop_poles, pair_frequency_damping
from inertia_study.model.drives import FRAMES
from inertia_study.model.units import element_units

SWEEP_STEPS = 25


def _num(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _list(values) -> list | float | None:
    array = np.asarray(values)
    if array.dtype == bool:
        return array.tolist()
    if array.ndim == 0:
        return _num(array)
    return [_list(v) for v in array]


def control_frame(study) -> str:
    """``motor`` when every axis has drive data, else ``link``."""
    return "motor" if study.robot.drives.known.all() else "link"


def report_tuning(study, *, bandwidth: float, damping: float, controller: str = "pd", integral_ratio: float = 1.0,
                  filter_ratio: float = FILTER_RATIO) -> tuple[str, ControllerSpec]:
    """The report's per-axis controllers, tuned on the nominal inertia in :func:`control_frame` (bandwidth [rad/s])."""
    frame = control_frame(study)
    stats = study.elements.referred(study.robot.drives, frame)
    inertia = {"min": np.diag(stats.min), "max": np.diag(stats.max), "nominal": np.diag(getattr(stats, study.options.nominal))}
    viscous = study.robot.drives.viscous_in(frame)
    spec = tune_axes(inertia, viscous, bandwidth=bandwidth, damping=damping, controller=controller,
                     integral_ratio=integral_ratio, filter_ratio=filter_ratio)
    return frame, spec


def pole_loci(study, frame: str, spec: ControllerSpec) -> list[np.ndarray]:
    """Per axis the closed-loop poles ``(SWEEP_STEPS, poles)`` as J sweeps from its min to max."""
    stats = study.elements.referred(study.robot.drives, frame)
    viscous = study.robot.drives.viscous_in(frame)
    loci = []
    for i, gains in enumerate(spec.gains):
        sweep = np.linspace(stats.min[i, i], stats.max[i, i], SWEEP_STEPS)
        loci.append(np.array([closed_loop_poles(J, viscous[i], gains, spec.kind) for J in sweep]))
    return loci


def _elements(study) -> dict:
    out = {}
    for frame in FRAMES:
        s = study.elements.referred(study.robot.drives, frame)
        out[frame] = {
            "units": element_units(study.robot, frame),
            "max_abs": _list(s.max_abs), "min": _list(s.min), "max": _list(s.max),
            "mean": _list(s.mean), "std": _list(s.std), "range": _list(s.max - s.min),
        }
    return out


def _coupling(study, frame: str) -> dict:
    c, ref = study.coupling, study.reference.values
    k = c.k_in_frame(study.robot.drives, frame)
    share, own = c.share(ref), c.own_ratio()
    required = None if study.torques is None else study.torques.share_of_required(c.torque_max, c.torque_rms)
    return {
        "k_max_abs": _list(k["max_abs"]), "k_min": _list(k["min"]), "k_max": _list(k["max"]),
        "torque_max": _list(c.torque_max), "torque_rms": _list(c.torque_rms),
        "share_max": _list(share["max"]), "share_rms": _list(share["rms"]),
        "own_ratio_max": _list(own["max"]), "own_ratio_rms": _list(own["rms"]),
        "share_required_max": None if required is None else _list(required["max"]),
        "share_required_rms": None if required is None else _list(required["rms"]),
        "pair_share": _list(study.flags.share),
        "droppable": _list(study.flags.droppable), "significant": _list(study.flags.significant),
    }


def _models(study) -> list[dict]:
    ref, options = study.reference.values, study.options
    share = study.coupling.share(ref)[options.budget_metric]
    rows = []
    for simplified in study.models:
        e = study.errors[simplified.name]
        rows.append({
            "name": simplified.name, "label": simplified.label, "kept_pairs": simplified.kept_pairs,
            "configuration_dependent": simplified.configuration_dependent,
            "blocks": [[i + 1 for i in b] for b in simplified.blocks] if simplified.blocks else None,
            "rms": _list(e.rms), "max": _list(e.max), "argmax": [int(x) for x in e.argmax],
            "rms_percent": _list(100 * e.rms / ref), "max_percent": _list(100 * e.max / ref),
            "bound_percent": None if simplified.constant is not None else _list(100 * dropped_bound(simplified.mask, share)),
            "pd_failures": e.pd_failures, "first_failure": e.first_failure,
            "meets_budget": meets_budget(e, ref, options.budget, metric=options.budget_metric),
        })
    return rows


def _controller(study, frame: str, spec: ControllerSpec) -> dict:
    stats = study.elements.referred(study.robot.drives, frame)
    axes = []
    for i, name in enumerate(study.robot.joint_names):
        inertia = {"min": stats.min[i, i], "max": stats.max[i, i], "nominal": getattr(stats, study.options.nominal)[i, i]}
        pairs = {b: pair_frequency_damping(spec.poles[b][i]) for b in BOUNDS}
        axes.append({
            "name": name, "inertia": {b: _num(inertia[b]) for b in BOUNDS},
            "gains": {"kp": spec.gains[i].kp, "kd": spec.gains[i].kd, "ki": spec.gains[i].ki, "tf": spec.gains[i].tf},
            "poles": {b: [[float(p.real), float(p.imag)] for p in spec.poles[b][i]] for b in BOUNDS},
            "natural_frequency": {b: pairs[b][0] for b in BOUNDS}, "damping": {b: pairs[b][1] for b in BOUNDS},
        })
    return {"frame": frame, "kind": spec.kind, "bandwidth": spec.bandwidth, "damping": spec.damping,
            "integral_ratio": spec.integral_ratio, "filter_ratio": _num(spec.filter_ratio), "axes": axes}


def coupling_summary(study, *, frame: str, tuning: tuple[str, ControllerSpec]) -> dict:
    """Everything the report shows, as one JSON-ready object (docs/coupling.md lists the keys)."""
    robot, trajectory, options = study.robot, study.trajectory, study.options
    stats = study.elements.referred(robot.drives, frame)
    diagonal = stats.diagonal()
    return {
        "robot": robot.name,
        "robot_source": str(robot.source) if robot.source else None,
        "joint_names": list(robot.joint_names),
        "drives_known": [bool(k) for k in robot.drives.known],
        "drives_source": robot.drives.source,
        "trajectory": {"source": trajectory.source, "samples": trajectory.samples, "duration_s": trajectory.duration,
                       "period_s": trajectory.period, "derivatives": trajectory.derivatives},
        "method": study.method,
        "frame": frame,
        "units": element_units(robot, frame),
        "elements": _elements(study),
        "diagonal": {"min": _list(diagonal["min"]), "max": _list(diagonal["max"]), "ratio": _list(study.ratio),
                     "variation": list(study.variation)},
        "reference_torque": {"values": _list(study.reference.values), "basis": list(study.reference.basis),
                             "side": "link"},
        "thresholds": {"torque_share": options.thresholds.torque_share, "coupling": options.thresholds.coupling,
                       "variation": {"somewhat": options.variation.somewhat,
                                     "significantly": options.variation.significantly},
                       "error_budget": options.budget, "budget_metric": options.budget_metric,
                       "nominal": options.nominal, "reference": options.reference},
        "coupling": _coupling(study, frame),
        "models": _models(study),
        "recommended": study.recommended,
        "controller": _controller(study, *tuning),
        **torque_entries(study),
    }


def torque_entries(study) -> dict:
    """``torque`` and ``drive_check`` of a coupling study (``None`` and ``[]`` without torques)."""
    if study.torques is None:
        return {"torque": None, "drive_check": []}
    checks = check_drives(study.robot.drives, study.torques, study.elements, study.robot.joint_names)
    return {"torque": torque_summary(study.torques), "drive_check": drive_check_summary(checks)}


LARGEST = 3  # couplings listed per payload mass


def sweep_summary(points: list, *, frame: str) -> dict:
    """The ``payload_sweep`` object of the report: per payload mass, what the study found.

    ``points`` are ``(mass, CouplingStudy)``. Each entry: ``mass`` [kg], ``diagonal``
    {``max`` in ``frame``, ``ratio``, ``variation``}, ``largest_couplings`` (the pairs with the
    largest torque share: ``pair`` 1-based, ``k_max``, ``share``), ``recommended`` {``name``,
    ``label``}, ``drive_check`` (as in the main summary) and ``drives_ok`` per axis.
    """
    out = []
    for mass, study in points:
        stats = study.elements.referred(study.robot.drives, frame)
        flags = study.flags
        n = study.robot.n
        rows, cols = np.triu_indices(n, 1)
        order = np.argsort(-flags.share[rows, cols], kind="stable")[:LARGEST]
        largest = [{"pair": [int(rows[k]) + 1, int(cols[k]) + 1], "k_max": _num(flags.k_max[rows[k], cols[k]]),
                    "share": _num(flags.share[rows[k], cols[k]]),
                    "droppable": bool(flags.droppable[rows[k], cols[k]])} for k in order]
        recommended = study.model(study.recommended)
        checks = torque_entries(study)["drive_check"]
        out.append({
            "mass": mass,
            "diagonal": {"max": _list(np.diag(stats.max)), "ratio": _list(study.ratio), "variation": list(study.variation)},
            "largest_couplings": largest,
            "recommended": {"name": recommended.name, "label": recommended.label},
            "drive_check": checks,
            "drives_ok": [c["ok"] for c in checks],
        })
    return {"frame": frame, "masses": [mass for mass, _ in points], "points": out}

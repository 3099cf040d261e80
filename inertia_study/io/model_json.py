"""MODEL.json: the exported control model (docs/model-format.md), written and read back.

The file is one JSON object with ``"format": "inertia-study-model"`` and an integer
``"version"``; this module reads version 1 only. Unknown numbers (a rated torque nobody
gave, an element the mask drops) are ``null``; complex poles are ``[re, im]`` pairs.
Reading checks the structure here and the numbers with
:func:`inertia_study.control.export.check_export`, so an edited file that contradicts itself
is refused with one line naming the field. :func:`load_model` (``inertia_study.load_model``)
reads a file and builds its python-control objects (:mod:`inertia_study.control.model`).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from inertia_study.analysis.coupling.metrics import VariationThresholds
from inertia_study.control.export import (
    BOUNDS,
    FORMAT,
    VERSION,
    ControllerSpec,
    ExportThresholds,
    InconsistentModel,
    ModelExport,
    ModelSelection,
    RunSource,
    SamplePoint,
    SimplifiedSummary,
    check_export,
)
from inertia_study.control.model import ControlModel, build_control_model
from inertia_study.control.tuning import Gains
from inertia_study.errors import InertiaStudyError
from inertia_study.io.writers.outputs import write_text_atomic

ELEMENT_KEYS = ("nominal", "min", "max", "mean", "std", "max_abs")


class ModelFormatError(InertiaStudyError, ValueError):
    """A MODEL.json that cannot be read: not JSON, another format or version, a bad field."""


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _vector(values: np.ndarray) -> list[float | None]:
    return [_num(float(x)) for x in values]


def _matrix(values: np.ndarray) -> list[list[float | None]]:
    return [_vector(row) for row in values]


def _poles(poles: np.ndarray) -> list[list[float]]:
    return [[float(p.real), float(p.imag)] for p in poles]


def _thresholds(thresholds: ExportThresholds) -> dict[str, Any]:
    variation = thresholds.variation
    return {
        "torque_share": thresholds.torque_share,
        "coupling": thresholds.coupling,
        "error_budget": thresholds.error_budget,
        "budget_metric": thresholds.budget_metric,
        "reference": thresholds.reference,
        "variation": {"somewhat": variation.somewhat, "significantly": variation.significantly},
    }


def _models(models: ModelSelection) -> dict[str, Any]:
    errors = {
        name: {
            "label": e.label,
            "kept_pairs": e.kept_pairs,
            "max_percent": [float(x) for x in e.max_percent],
            "rms_percent": [float(x) for x in e.rms_percent],
            "pd_failures": e.pd_failures,
        }
        for name, e in models.errors.items()
    }
    blocks = [list(block) for block in models.blocks]
    return {"recommended": models.recommended, "blocks": blocks, "errors": errors, "exported": models.exported}


def _source(source: RunSource) -> dict[str, Any]:
    return asdict(source)  # plain fields, in the file's key order


def model_to_dict(export: ModelExport) -> dict[str, Any]:
    """The JSON object of ``export``."""
    spec = export.controller
    return {
        "format": FORMAT,
        "version": VERSION,
        "frame": export.frame,
        "units": export.units,
        "joint_names": list(export.joint_names),
        "joint_types": list(export.joint_types),
        "source": _source(export.source),
        "thresholds": _thresholds(export.thresholds),
        "drives": {
            "gear_ratio": _vector(export.gear_ratio),
            "rotor_inertia": _vector(export.rotor_inertia),
            "viscous": _vector(export.viscous),
            "rated_torque": _vector(export.rated_torque),
        },
        "reference_torque": {"values": _vector(export.reference_torque), "basis": list(export.reference_basis)},
        "variation": {"ratio": _vector(export.ratio), "class": list(export.variation)},
        "nominal": export.nominal,
        "mask": [[bool(x) for x in row] for row in export.mask],
        "elements": {key: _matrix(export.elements[key]) for key in ELEMENT_KEYS},
        "models": _models(export.models),
        "dt": export.dt,
        "dt_source": export.dt_source,
        "samples": [
            {"index": p.index, "t": p.t, "reason": p.reason, "q": _vector(p.q), "inertia": _matrix(p.inertia)}
            for p in export.samples
        ],
        "controller": {
            "kind": spec.kind,
            "bandwidth": spec.bandwidth,
            "damping": spec.damping,
            "integral_ratio": spec.integral_ratio,
            "filter_ratio": _num(spec.filter_ratio),
            "gains": [{"kp": g.kp, "kd": g.kd, "ki": g.ki, "tf": g.tf} for g in spec.gains],
            "poles": {bound: [_poles(p) for p in spec.poles[bound]] for bound in BOUNDS},
        },
    }


def write_model(path: Path, export: ModelExport) -> None:
    """Write ``export`` to ``path`` atomically (a failed write leaves no file under ``path``)."""
    check_export(export)
    write_text_atomic(path, json.dumps(model_to_dict(export), indent=1, allow_nan=False) + "\n")


class _Fields:
    """Typed access to a JSON object that names the field path in its errors."""

    def __init__(self, data: Any, where: str) -> None:
        if not isinstance(data, dict):
            raise ModelFormatError(f"{where or 'the file'} must be a JSON object")
        self.data, self.where = data, where

    def _name(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def get(self, key: str) -> Any:
        if key not in self.data:
            raise ModelFormatError(f"missing field {self._name(key)!r}")
        return self.data[key]

    def sub(self, key: str) -> _Fields:
        return _Fields(self.get(key), self._name(key))

    def number(self, key: str) -> float:
        value = self.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ModelFormatError(f"{self._name(key)} must be a number, found {value!r}")
        return float(value)

    def integer(self, key: str) -> int:
        value = self.get(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ModelFormatError(f"{self._name(key)} must be an integer, found {value!r}")
        return value

    def text(self, key: str) -> str:
        value = self.get(key)
        if not isinstance(value, str):
            raise ModelFormatError(f"{self._name(key)} must be a string, found {value!r}")
        return value

    def optional_text(self, key: str) -> str | None:
        return None if self.get(key) is None else self.text(key)

    def items(self) -> list[tuple[str, _Fields]]:
        """The members of an object of objects, each as :class:`_Fields`."""
        return [(key, _Fields(value, self._name(key))) for key, value in self.data.items()]

    def array(self, key: str, ndim: int, *, dtype: type = float) -> np.ndarray:
        """A rectangular ``ndim``-dimensional list of numbers (``null`` is NaN) or of booleans."""
        value = self.get(key)
        try:
            shaped = np.array(value, dtype=object)
        except ValueError:
            shaped = np.array(None, dtype=object)
        if dtype is bool:
            ok = all(isinstance(x, bool) for x in shaped.ravel())
        else:
            ok = all(x is None or (isinstance(x, (int, float)) and not isinstance(x, bool)) for x in shaped.ravel())
        if shaped.ndim != ndim or not ok:
            kind = "true/false" if dtype is bool else "numbers (or null)"
            shape = "a list" if ndim == 1 else "a list of lists" if ndim == 2 else f"a {ndim}-level nested list"
            raise ModelFormatError(f"{self._name(key)} must be {shape} of {kind}")
        if dtype is bool:
            return shaped.astype(bool)
        return np.array([np.nan if x is None else x for x in shaped.ravel()], dtype=float).reshape(shaped.shape)


def _header(fields: _Fields) -> None:
    if fields.data.get("format") != FORMAT:
        raise ModelFormatError(f"not an inertia-study model (format {fields.data.get('format')!r}, expected {FORMAT!r})")
    version = fields.data.get("version")
    if version != VERSION:
        raise ModelFormatError(
            f"model format version {version!r} is not supported (this inertia-study reads version {VERSION}; "
            "export the model again)"
        )


def _controller(fields: _Fields) -> ControllerSpec:
    gains = fields.get("gains")
    if not isinstance(gains, list):
        raise ModelFormatError("controller.gains must be a list")
    parsed = []
    for k, item in enumerate(gains):
        g = _Fields(item, f"controller.gains[{k}]")
        parsed.append(Gains(kp=g.number("kp"), kd=g.number("kd"), ki=g.number("ki"), tf=g.number("tf")))
    poles_fields = fields.sub("poles")
    poles = {}
    for bound in BOUNDS:
        value = poles_fields.array(bound, 3)
        poles[bound] = tuple(p[:, 0] + 1j * p[:, 1] for p in value)
    return ControllerSpec(
        kind=fields.text("kind"),
        bandwidth=fields.number("bandwidth"),
        damping=fields.number("damping"),
        integral_ratio=fields.number("integral_ratio"),
        gains=tuple(parsed),
        poles=poles,
        filter_ratio=math.inf if fields.get("filter_ratio") is None else fields.number("filter_ratio"),
    )


def _thresholds_from(fields: _Fields) -> ExportThresholds:
    variation = fields.sub("variation")
    try:
        bounds = VariationThresholds(somewhat=variation.number("somewhat"), significantly=variation.number("significantly"))
    except (ValueError, TypeError) as err:
        raise ModelFormatError(f"thresholds.variation: {err}") from None
    return ExportThresholds(
        torque_share=fields.number("torque_share"),
        coupling=fields.number("coupling"),
        error_budget=fields.number("error_budget"),
        budget_metric=fields.text("budget_metric"),
        reference=fields.text("reference"),
        variation=bounds,
    )


def _models_from(fields: _Fields) -> ModelSelection:
    blocks = fields.get("blocks")
    if not (isinstance(blocks, list) and all(isinstance(b, list) and all(type(i) is int for i in b) for b in blocks)):
        raise ModelFormatError("models.blocks must be a list of lists of axis numbers")
    errors = {
        name: SimplifiedSummary(
            label=e.text("label"),
            kept_pairs=e.integer("kept_pairs"),
            max_percent=e.array("max_percent", 1),
            rms_percent=e.array("rms_percent", 1),
            pd_failures=e.integer("pd_failures"),
        )
        for name, e in fields.sub("errors").items()
    }
    return ModelSelection(
        recommended=fields.text("recommended"),
        blocks=tuple(tuple(b) for b in blocks),
        errors=errors,
        exported=fields.text("exported"),
    )


def _source_from(fields: _Fields) -> RunSource:
    return RunSource(
        robot=fields.text("robot"),
        robot_source=fields.optional_text("robot_source"),
        drives_source=fields.optional_text("drives_source"),
        trajectory=fields.text("trajectory"),
        derivatives=fields.text("derivatives"),
        samples=fields.integer("samples"),
        duration_s=fields.number("duration_s"),
        period_s=fields.number("period_s"),
        method=fields.text("method"),
        tool=fields.text("tool"),
        payload=_payload(fields.data.get("payload"), fields._name("payload")),
    )


def _payload(value: Any, where: str) -> dict | None:
    """The payload carried: an object (as ``analyze --json`` writes it) or null (none; older files lack it)."""
    if value is not None and not isinstance(value, dict):
        raise ModelFormatError(f"{where} must be an object or null")
    return value


def _samples(value: Any) -> tuple[SamplePoint, ...]:
    if not isinstance(value, list):
        raise ModelFormatError("samples must be a list")
    points = []
    for k, item in enumerate(value):
        f = _Fields(item, f"samples[{k}]")
        index = f.get("index")
        if isinstance(index, bool) or not isinstance(index, int):
            raise ModelFormatError(f"samples[{k}].index must be an integer")
        points.append(SamplePoint(index, f.number("t"), f.text("reason"), f.array("q", 1), f.array("inertia", 2)))
    return tuple(points)


def model_from_dict(data: Any) -> ModelExport:
    """A :class:`ModelExport` from the JSON object, checked for structure and consistency."""
    root = _Fields(data, "")
    _header(root)
    names = root.get("joint_names")
    types = root.get("joint_types")
    if not (isinstance(names, list) and all(isinstance(x, str) for x in names)):
        raise ModelFormatError("joint_names must be a list of strings")
    if not (isinstance(types, list) and all(isinstance(x, str) for x in types)):
        raise ModelFormatError("joint_types must be a list of strings")
    drives, reference, variation = root.sub("drives"), root.sub("reference_torque"), root.sub("variation")
    elements = root.sub("elements")
    dt_source = root.text("dt_source")
    export = ModelExport(
        frame=root.text("frame"),
        joint_names=tuple(names),
        joint_types=tuple(types),
        mask=root.array("mask", 2, dtype=bool),
        elements={key: elements.array(key, 2) for key in ELEMENT_KEYS},
        nominal=root.text("nominal"),
        gear_ratio=drives.array("gear_ratio", 1),
        rotor_inertia=drives.array("rotor_inertia", 1),
        viscous=drives.array("viscous", 1),
        rated_torque=drives.array("rated_torque", 1),
        reference_torque=reference.array("values", 1),
        reference_basis=tuple(reference.get("basis")),
        ratio=variation.array("ratio", 1),
        variation=tuple(variation.get("class")),
        thresholds=_thresholds_from(root.sub("thresholds")),
        models=_models_from(root.sub("models")),
        dt=root.number("dt"),
        dt_source=dt_source,
        samples=_samples(root.get("samples")),
        controller=_controller(root.sub("controller")),
        source=_source_from(root.sub("source")),
        units=root.sub("units").data,
    )
    if export.nominal not in ("mean", "max", "min"):
        raise ModelFormatError(f"nominal must be mean, max or min, found {export.nominal!r}")
    check_export(export)
    return export


def read_model(path: Path) -> ModelExport:
    """Read and check MODEL.json; every problem is one :class:`ModelFormatError` line naming ``path``."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as err:
        raise ModelFormatError(f"{path}: cannot read: {err.strerror or err}") from err
    except UnicodeDecodeError:
        raise ModelFormatError(f"{path}: not a text file") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise ModelFormatError(f"{path}:{err.lineno}: invalid JSON: {err.msg}") from None
    try:
        return model_from_dict(data)
    except (ModelFormatError, InconsistentModel) as err:
        raise ModelFormatError(f"{path}: {err}") from None


def load_model(
    path: str | Path,
    *,
    bandwidth_hz: float | None = None,
    damping: float | None = None,
    controller: str | None = None,
    integral_ratio: float | None = None,
    filter_ratio: float | None = None,
    bandwidth: float | None = None,
) -> ControlModel:
    """Read MODEL.json and build its python-control objects (:class:`~inertia_study.control.model.ControlModel`).

    Args:
        path: a file written by ``inertia-study export``.
        bandwidth_hz: re-tune every axis for this natural frequency [Hz] (default: the file's).
        damping: re-tune for this damping ratio (default: the file's).
        controller: ``pd`` or ``pid`` (default: the file's).
        integral_ratio: PID real pole at ``-integral_ratio * bandwidth`` (default: the file's).
        filter_ratio: derivative filter's closed-loop pole at ``-filter_ratio * bandwidth`` (default: the file's).
        bandwidth: deprecated: the natural frequency in rad/s (use ``bandwidth_hz``).

    """
    return build_control_model(
        read_model(Path(path)), bandwidth_hz=bandwidth_hz, damping=damping, controller=controller,
        integral_ratio=integral_ratio, filter_ratio=filter_ratio, bandwidth=bandwidth,
    )

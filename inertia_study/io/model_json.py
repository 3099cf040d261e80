"""MODEL.json: the exported control model (docs/model-format.md), written and read back.

The file is one JSON object with ``"format": "inertia-study-model"`` and an integer
``"version"``; this module reads version 1 only. Unknown numbers (a rated torque nobody
gave, an element the mask drops) are ``null``; complex poles are ``[re, im]`` pairs.
Reading checks the structure here and the numbers with
:func:`inertia_study.control.export.check_export`, so an edited file that contradicts itself
is refused with one line naming the field.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from inertia_study.control.export import (
    BOUNDS,
    FORMAT,
    VERSION,
    ControllerSpec,
    InconsistentModel,
    ModelExport,
    SamplePoint,
    check_export,
)
from inertia_study.control.tuning import Gains
from inertia_study.errors import InertiaStudyError
from inertia_study.io.writers.textfile import write_text_atomic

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


def model_to_dict(model: ModelExport) -> dict[str, Any]:
    """The JSON object of ``model``."""
    spec = model.controller
    return {
        "format": FORMAT,
        "version": VERSION,
        "frame": model.frame,
        "units": model.units,
        "joint_names": list(model.joint_names),
        "joint_types": list(model.joint_types),
        "source": model.source,
        "thresholds": model.thresholds,
        "drives": {
            "gear_ratio": _vector(model.gear_ratio),
            "rotor_inertia": _vector(model.rotor_inertia),
            "viscous": _vector(model.viscous),
            "rated_torque": _vector(model.rated_torque),
        },
        "reference_torque": {"values": _vector(model.reference_torque), "basis": list(model.reference_basis)},
        "variation": {"ratio": _vector(model.ratio), "class": list(model.variation)},
        "nominal": model.nominal,
        "mask": [[bool(x) for x in row] for row in model.mask],
        "elements": {key: _matrix(model.elements[key]) for key in ELEMENT_KEYS},
        "models": model.models,
        "dt": model.dt,
        "dt_source": model.dt_source,
        "samples": [
            {"index": p.index, "t": p.t, "reason": p.reason, "q": _vector(p.q), "inertia": _matrix(p.inertia)}
            for p in model.samples
        ],
        "controller": {
            "kind": spec.kind,
            "bandwidth": spec.bandwidth,
            "damping": spec.damping,
            "integral_ratio": spec.integral_ratio,
            "gains": [{"kp": g.kp, "kd": g.kd, "ki": g.ki} for g in spec.gains],
            "poles": {bound: [_poles(p) for p in spec.poles[bound]] for bound in BOUNDS},
        },
    }


def write_model(path: Path, model: ModelExport) -> None:
    """Write ``model`` to ``path`` atomically (a failed write leaves no file under ``path``)."""
    check_export(model)
    write_text_atomic(path, json.dumps(model_to_dict(model), indent=1, allow_nan=False) + "\n")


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

    def text(self, key: str) -> str:
        value = self.get(key)
        if not isinstance(value, str):
            raise ModelFormatError(f"{self._name(key)} must be a string, found {value!r}")
        return value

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
        parsed.append(Gains(kp=g.number("kp"), kd=g.number("kd"), ki=g.number("ki")))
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
    )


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
    model = ModelExport(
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
        thresholds=root.sub("thresholds").data,
        models=root.sub("models").data,
        dt=root.number("dt"),
        dt_source=root.text("dt_source"),
        samples=_samples(root.get("samples")),
        controller=_controller(root.sub("controller")),
        source=root.sub("source").data,
        units=root.sub("units").data,
    )
    if model.nominal not in ("mean", "max", "min"):
        raise ModelFormatError(f"nominal must be mean, max or min, found {model.nominal!r}")
    check_export(model)
    return model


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

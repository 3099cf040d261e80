"""Backends that compute the rigid-body joint-space inertia matrix H(q) for chunks of samples.

Each backend is a class built from a Pinocchio model with a ``compute(q, out)`` method that
fills ``out`` ``(T, n, n)`` from joint coordinates ``q`` ``(T, n)``. They compute the rigid
bodies only; the reflected rotor inertia is added once, by :mod:`inertia_study.dynamics.inertia`.
"""

from __future__ import annotations

import importlib

from inertia_study.errors import InertiaStudyError

# name -> "module:Class"; imported on first use so that numba and sympy load only when needed
BACKENDS = {
    "crba": "pinocchio_crba:PinocchioCRBA",
    "crba-batched": "batched:BatchedCRBA",
    "unit-acceleration": "unit_acceleration:UnitAcceleration",
    "composite-link": "composite_link:CompositeLink",
    "inverse-path": "inverse_path:InversePath",
    "central-path": "central_path:CentralPath",
    "symbolic": "symbolic:Symbolic",
    "symbolic-numpy": "symbolic:SymbolicNumpy",
    "symbolic-c": "symbolic:SymbolicC",
}
DEFAULT_METHOD = "crba-batched"


class UnknownMethod(InertiaStudyError, ValueError):
    """A ``method`` that no backend answers to."""

    def __init__(self, method: str) -> None:
        super().__init__(f"unknown method {method!r} (choose from {', '.join(BACKENDS)})")


def make_backend(model, method: str = DEFAULT_METHOD):
    """The backend called ``method`` for ``model``."""
    if method not in BACKENDS:
        raise UnknownMethod(method)
    module, name = BACKENDS[method].split(":")
    cls = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    return cls(model)

"""Backends that compute the rigid-body joint-space inertia matrix H(q) for chunks of samples.

Each backend is a class built from a Pinocchio model that meets :class:`Backend`: a
``compute(q, out)`` method fills ``out`` ``(T, n, n)`` from joint coordinates ``q`` ``(T, n)``.
They compute the rigid bodies only; the reflected rotor inertia is added once, by
:mod:`inertia_study.dynamics.inertia`. Those whose arithmetic can be counted also meet
:class:`CountingBackend`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Protocol, runtime_checkable

from inertia_study.errors import InertiaStudyError

if TYPE_CHECKING:
    import numpy as np
    import pinocchio as pin

    from inertia_study.dynamics.opcount import Operations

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


class Backend(Protocol):
    """What every backend offers."""

    name: str  # the method it is registered under in BACKENDS

    @property
    def size(self) -> int:
        """Rows of H: the model's velocity dimension (joints, plus 6 for a floating base)."""
        ...

    def compute(self, q: np.ndarray, out: np.ndarray) -> None:
        """Fill ``out`` ``(T, size, size)`` with H_rigid at coordinates ``q`` ``(T, nq)``."""
        ...


@runtime_checkable
class CountingBackend(Backend, Protocol):
    """A backend that can count the arithmetic of one sample by running its own code."""

    def count_operations(self, q: np.ndarray) -> Operations:
        """Multiplications, additions and trigonometric calls of one sample at ``q`` ``(nq,)``."""
        ...


def make_backend(model: pin.Model, method: str = DEFAULT_METHOD) -> Backend:
    """The backend called ``method`` for ``model``."""
    if method not in BACKENDS:
        raise UnknownMethod(method)
    from inertia_study.dynamics.backends.threads import configure_threads

    configure_threads()  # half the CPUs, dynamic scheduling (threads.py says why)
    module, name = BACKENDS[method].split(":")
    cls = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    return cls(model)

"""Pinocchio's own CRBA, one call per sample: the reference every other backend must match."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from inertia_study.model.pinocchio_model import pinocchio_configuration


class PinocchioCRBA:
    """``pin.crba`` in a Python loop over samples (about 2 us a sample for a UR5 here)."""

    name = "crba"

    def __init__(self, model) -> None:
        self.model = model.copy()
        self.model.armature[:] = 0.0
        self.data = self.model.createData()

    @property
    def size(self) -> int:
        """Rows of H (the model's velocity dimension)."""
        return self.model.nv

    def compute(self, q: np.ndarray, out: np.ndarray) -> None:
        """Fill ``out`` ``(T, n, n)`` with H at joint coordinates ``q`` ``(T, n)``."""
        model, data, crba = self.model, self.data, pin.crba
        for k, qk in enumerate(pinocchio_configuration(model, q)):
            out[k] = crba(model, data, qk)

"""Inertia-matrix elements as recorded: which ones, their names, couplings.

Pure numpy on chunks of the matrix series (time on axis 0). Element ``(i, j)`` is named
``h_<i+1>_<j+1>`` (1-based, row = the axis whose torque, column = the axis whose
acceleration). Symmetric frames (``link``, ``motor``) keep the upper triangle with the
diagonal, row by row (``h_1_1, h_1_2, ..., h_1_n, h_2_2, ...``); ``paper`` is not symmetric
and keeps all ``n^2`` elements row by row.

The normalised coupling of axes i < j is ``k_ij = h_ij / sqrt(h_ii h_jj)`` of the link-side
H (rotors included), in (-1, 1) since H is positive definite; the motor frame gives the same
number times ``sign(r_i r_j)`` (docs/coupling.md).
"""

from __future__ import annotations

import numpy as np

from inertia_study.model.drives import Frame


def frame_elements(n: int, frame: str) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices ``(rows, cols)`` of the unique elements of ``frame``, row-major."""
    if Frame.parse(frame).symmetric:
        return np.triu_indices(n)
    rows, cols = np.indices((n, n))
    return rows.ravel(), cols.ravel()


def coupling_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Axis pairs ``(i, j)``, ``i < j``, row-major: the couplings recorded."""
    return np.triu_indices(n, k=1)


def element_names(rows: np.ndarray, cols: np.ndarray, prefix: str = "h") -> list[str]:
    """``h_<i+1>_<j+1>`` for every index pair (1-based, as in the paper's tables)."""
    return [f"{prefix}_{i + 1}_{j + 1}" for i, j in zip(rows.tolist(), cols.tolist(), strict=True)]


def coupling(H: np.ndarray) -> np.ndarray:
    """``k_ij = h_ij / sqrt(h_ii h_jj)`` for ``i < j``, ``(k, n (n - 1) / 2)`` [-].

    Args:
        H: a chunk ``(k, n, n)`` of symmetric positive definite matrices (link side).

    """
    rows, cols = coupling_pairs(H.shape[1])
    diagonal = np.sqrt(np.diagonal(H, axis1=1, axis2=2))  # (k, n)
    return H[:, rows, cols] / (diagonal[:, rows] * diagonal[:, cols])

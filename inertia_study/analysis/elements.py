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


def coupling_matrix(H: np.ndarray) -> np.ndarray:
    """``k_ij = h_ij / sqrt(h_ii h_jj)`` of every element, same shape as ``H`` [-] (ones on the diagonal).

    The one place the normalised coupling is computed.

    Args:
        H: symmetric positive definite matrices ``(..., n, n)`` (link side, or motor side:
            the same number times ``sign(r_i r_j)``).

    """
    root = np.sqrt(np.diagonal(H, axis1=-2, axis2=-1))
    return H / (root[..., :, None] * root[..., None, :])


def coupling(H: np.ndarray) -> np.ndarray:
    """The couplings ``k_ij`` of the pairs ``i < j`` (:func:`coupling_pairs`), ``(k, n (n - 1) / 2)`` [-].

    Args:
        H: a chunk ``(k, n, n)`` of symmetric positive definite matrices (link side).

    """
    n = H.shape[1]
    rows, cols = coupling_pairs(n)
    flat = H.reshape(len(H), n * n)
    root = np.sqrt(flat[:, :: n + 1])
    # coupling_matrix's operations on the pairs only (take: a fraction of the time of H[:, rows, cols])
    return np.take(flat, rows * n + cols, axis=1) / (np.take(root, rows, axis=1) * np.take(root, cols, axis=1))


def normalised_coupling(H: np.ndarray) -> np.ndarray:
    """:func:`coupling_matrix` of a matrix referred to any frame: ``sign(h_ij) sqrt(h_ij h_ji / (h_ii h_jj))``.

    For a symmetric H with positive diagonal this is :func:`coupling_matrix`; the product
    form also holds for the ``paper`` frame, whose rows are scaled by ``1 / r_i`` (same
    shape as ``H`` ``(..., n, n)``).
    """
    diagonal = np.diagonal(H, axis1=-2, axis2=-1)
    product = H * np.swapaxes(H, -1, -2) / (diagonal[..., :, None] * diagonal[..., None, :])
    return np.sign(H) * np.sqrt(np.maximum(product, 0.0))

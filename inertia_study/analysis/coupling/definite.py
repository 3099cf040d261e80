"""Positive definiteness of a batch of small symmetric matrices, compiled with numba.

One Cholesky factorisation per sample, ``L L^T = H``, in a scratch copy: H is positive
definite exactly when every pivot ``H_jj - sum_k L_jk^2`` is > 0. About 20 times faster
than a batched ``numpy.linalg.cholesky`` for 6 x 6 matrices, which also cannot say which
sample failed.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

BLOCK = 256  # samples per parallel task; the scratch factor is allocated once per block


@njit(cache=True, parallel=True)
def _cholesky_ok(H, out):  # pragma: no cover - compiled
    samples, n = H.shape[0], H.shape[1]
    blocks = (samples + BLOCK - 1) // BLOCK
    for b in prange(blocks):
        L = np.empty((n, n))
        for t in range(b * BLOCK, min(samples, (b + 1) * BLOCK)):
            out[t] = cholesky_ok(H[t], L)


@njit(cache=True, inline="always")
def cholesky_ok(A, L):  # pragma: no cover - compiled
    """Whether the symmetric ``A`` ``(n, n)`` (lower triangle read) is positive definite; ``L`` is scratch.

    The one definiteness test of the package (numba inlines it into the compiled loops).
    """
    n = A.shape[0]
    for j in range(n):
        pivot = A[j, j]
        for k in range(j):
            pivot -= L[j, k] * L[j, k]
        if not pivot > 0.0:  # also catches NaN
            return False
        L[j, j] = np.sqrt(pivot)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    return True


def positive_definite(H: np.ndarray, *, diagonal: bool = False) -> np.ndarray:
    """Per sample whether the symmetric ``H`` ``(k, n, n)`` is positive definite, ``(k,)`` bool.

    Only the lower triangle is read. A diagonal ``H`` needs only its diagonal (> 0).
    """
    if diagonal:
        return np.asarray((np.diagonal(H, axis1=1, axis2=2) > 0).all(axis=1))
    out = np.empty(len(H), dtype=np.bool_)
    _cholesky_ok(np.ascontiguousarray(H, dtype=np.float64), out)
    return out

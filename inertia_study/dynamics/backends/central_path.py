"""Gehlot and Alsina's Central Path method (their Fig. 3), batched over time.

The central path ``[F, V]_ii`` of the block diagram (from the spatial acceleration of link i
to its spatial effort) splits into two parallel paths, through ``H_i`` and through
``X*_i+1 [F, V]_i+1,i+1 X*_i+1^T``; the path from ``qdd_i`` to the efforts further down is
``X*`` applied in series:

    [F, V]_NN = H_N,   [F, V]_ii = H_i + X*_i+1 [F, V]_i+1,i+1 X*_i+1^T       (6x6)
    [F, q]_ii = [F, V]_ii J_i,   M_ii = J_i^T [F, q]_ii
    [F, q]_j,i+1 = X*_j+1 [F, q]_j+1,i+1,   M_j,i+1 = J_j^T [F, q]_j,i+1   (j = i .. 1)

``[F, V]_ii`` is the spatial inertia of the composite of links i..N. Symmetry: only the
upper triangle of M is computed. As the paper counts it, the 6x6 congruence is a full
matrix product, ``X* [F, V]`` then ``(.) X*^T``, 6 column and 6 row products at 27m 21a
each (324m 252a), plus 24 additions for the non-zero entries of ``H_i``: in total the paper's
Table 2, ``(27N^2 + 621N - 648)/2`` products and ``(21N^2 + 531N - 552)/2`` additions, on top
of the link transforms. Serial chains only, as in the paper.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from inertia_study.dynamics.backends.kernel import SerialPathBackend
from inertia_study.dynamics.backends.spatial import (
    axis_index,
    cross_blocks,
    force_times_column,
    link_transforms,
    row_times_motion,
)

BLOCK = 256


@njit(cache=True, inline="always")
def _kinematics(q, prismatic, E, t, A, r, B):
    link_transforms(q, prismatic, E, t, A, r)
    cross_blocks(A, r, B)


@njit(cache=True, inline="always")
def _set_inertia(m, h, J, FV):
    """``FV = H`` (copies only)."""
    for i in range(3):
        for c in range(3):
            FV[i, c] = 0.0
            FV[3 + i, 3 + c] = J[i, c]
        FV[i, i] = m
    FV[0, 3], FV[0, 4], FV[0, 5] = 0.0, h[2], -h[1]
    FV[1, 3], FV[1, 4], FV[1, 5] = -h[2], 0.0, h[0]
    FV[2, 3], FV[2, 4], FV[2, 5] = h[1], -h[0], 0.0
    for i in range(3):
        for c in range(3):
            FV[3 + i, c] = FV[c, 3 + i]  # the lower-left block [h]x is the transpose of -[h]x


@njit(cache=True, inline="always")
def _add_inertia(m, h, J, FV):
    """``FV += H`` on the 24 non-zero entries of H (24a)."""
    for i in range(3):
        FV[i, i] = FV[i, i] + m
        for c in range(3):
            FV[3 + i, 3 + c] = FV[3 + i, 3 + c] + J[i, c]
    FV[0, 4] = FV[0, 4] + h[2]
    FV[0, 5] = FV[0, 5] - h[1]
    FV[1, 3] = FV[1, 3] - h[2]
    FV[1, 5] = FV[1, 5] + h[0]
    FV[2, 3] = FV[2, 3] + h[1]
    FV[2, 4] = FV[2, 4] - h[0]
    FV[4, 0] = FV[4, 0] + h[2]
    FV[5, 0] = FV[5, 0] - h[1]
    FV[3, 1] = FV[3, 1] - h[2]
    FV[5, 1] = FV[5, 1] + h[0]
    FV[3, 2] = FV[3, 2] + h[1]
    FV[4, 2] = FV[4, 2] - h[0]


@njit(cache=True, inline="always")
def _recursion(A, B, prismatic, mass, h, J, FV, T6, col, tmp, out):
    n = A.shape[0]
    _set_inertia(mass[n - 1], h[n - 1], J[n - 1], FV)
    a = axis_index(prismatic, n - 1)
    out[n - 1, n - 1] = FV[a, a]
    for i in range(n - 2, -1, -1):
        a = axis_index(prismatic, i + 1)
        for c in range(6):  # [F, q]_i+1,i+1 = [F, V]_i+1,i+1 J_i+1: a column, no arithmetic
            col[c] = FV[c, a]
        for j in range(i, -1, -1):  # down the chain: [F, q]_j,i+1 = X*_j+1 [F, q]_j+1,i+1
            force_times_column(A[j + 1], B[j + 1], col, tmp)
            for c in range(6):
                col[c] = tmp[c]
            value = col[axis_index(prismatic, j)]
            out[j, i + 1] = value
            out[i + 1, j] = value
        for c in range(6):  # T6 = X*_i+1 [F, V]_i+1,i+1, column by column
            force_times_column(A[i + 1], B[i + 1], FV[:, c], T6[:, c])
        for c in range(6):  # [F, V]_ii = T6 X*_i+1^T + H_i, row by row
            row_times_motion(T6[c], A[i + 1], B[i + 1], FV[c])
        _add_inertia(mass[i], h[i], J[i], FV)
        a = axis_index(prismatic, i)
        out[i, i] = FV[a, a]


@njit(cache=True, parallel=True)
def _batch(q, prismatic, E, t, mass, h, J, out):
    T, n = q.shape
    for b in prange((T + BLOCK - 1) // BLOCK):
        A = np.empty((n, 3, 3))
        r = np.empty((n, 3))
        B = np.empty((n, 3, 3))
        FV = np.empty((6, 6))
        T6 = np.empty((6, 6))
        col = np.empty(6)
        tmp = np.empty(6)
        for s in range(b * BLOCK, min(T, (b + 1) * BLOCK)):
            _kinematics(q[s], prismatic, E, t, A, r, B)
            _recursion(A, B, prismatic, mass, h, J, FV, T6, col, tmp, out[s])


class CentralPath(SerialPathBackend):
    """Gehlot and Alsina's Central Path method (serial chains)."""

    name = "central-path"
    batch = staticmethod(_batch)

    def stages(self, q, links, scratch):
        """The kinematics and the recursion of one sample (see :class:`LinkKernelBackend`)."""
        n, p = links.n, links.prismatic
        A, r, B, out = scratch((n, 3, 3)), scratch((n, 3)), scratch((n, 3, 3)), scratch((n, n))
        return [
            ("kinematics", lambda: _kinematics(q, p, links.rotation, links.translation, A, r, B)),
            ("recursion", lambda: _recursion(A, B, p, links.mass, links.first_moment, links.inertia,
                                             scratch((6, 6)), scratch((6, 6)), scratch(6), scratch(6), out)),
        ], out

"""Gehlot and Alsina's Inverse Path method (their Fig. 2), batched over time.

The block diagram of the Newton-Euler recursions with zero velocity and gravity
(``V_m,j = X_j V_m,p + J_j qdd_j``, ``F_m,j = X*_{j+1} F_m,j+1 + H_j V_m,j``,
``tau_m,j = J_j^T F_m,j``) gives the inertia matrix as transfer matrices along its paths.
Row i, from the torques back to the accelerations (1x6 rows, j, k >= i):

    [tau, F]_ii = J_i^T,   [tau, F]_i,j+1 = [tau, F]_ij X*_j+1                      (20)
    [tau, V]_iN = [tau, F]_iN H_N,
    [tau, V]_ik = [tau, F]_ik H_k + [tau, V]_i,k+1 X*_k+1^T                           (21)
    M_ik = [tau, V]_ik J_k = M_ki                                                     (22)

Symmetry: only k >= i is computed. ``[tau, F]_i,i+1 = J_i^T X*_i+1`` is a row of X*, taken
without arithmetic. With products by X* at 27m 21a and by H at 24m 18a this is exactly the
paper's Table 1, ``39N^2 - 42N + 27`` products and ``33N^2 - 36N + 21`` additions, on top
of the link transforms (``A_j``, ``B_j = [r_j]x A_j``, 30m 15a a revolute joint).
Serial chains only, as in the paper.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from inertia_study.dynamics.backends.kernel import SerialPathBackend
from inertia_study.dynamics.backends.spatial import (
    axis_index,
    cross_blocks,
    inertia_times,
    link_transforms,
    row_times_force,
    row_times_motion,
)

BLOCK = 256


@njit(cache=True, inline="always")
def _kinematics(q, prismatic, E, t, A, r, B):
    link_transforms(q, prismatic, E, t, A, r)
    cross_blocks(A, r, B)


@njit(cache=True, inline="always")
def _recursion(A, B, prismatic, mass, h, J, TF, TV, tmp, out):
    n = A.shape[0]
    for i in range(n):
        for c in range(6):
            TF[i, c] = 0.0
        TF[i, axis_index(prismatic, i)] = 1.0  # [tau, F]_ii = J_i^T
        if i < n - 1:  # [tau, F]_i,i+1 = J_i^T X*_i+1: row 2 or 5 of X*, no arithmetic
            for c in range(3):
                if prismatic[i]:
                    TF[i + 1, c] = A[i + 1, 2, c]
                    TF[i + 1, 3 + c] = 0.0
                else:
                    TF[i + 1, c] = B[i + 1, 2, c]
                    TF[i + 1, 3 + c] = A[i + 1, 2, c]
        for j in range(i + 2, n):
            row_times_force(TF[j - 1], A[j], B[j], TF[j])
        inertia_times(TF[n - 1], mass[n - 1], h[n - 1], J[n - 1], TV)
        value = TV[axis_index(prismatic, n - 1)]
        out[i, n - 1] = value
        out[n - 1, i] = value
        for k in range(n - 2, i - 1, -1):
            row_times_motion(TV, A[k + 1], B[k + 1], tmp)
            inertia_times(TF[k], mass[k], h[k], J[k], TV)
            for c in range(6):
                TV[c] = TV[c] + tmp[c]
            value = TV[axis_index(prismatic, k)]
            out[i, k] = value
            out[k, i] = value


@njit(cache=True, parallel=True)
def _batch(q, prismatic, E, t, mass, h, J, out):
    T, n = q.shape
    for b in prange((T + BLOCK - 1) // BLOCK):
        A = np.empty((n, 3, 3))
        r = np.empty((n, 3))
        B = np.empty((n, 3, 3))
        TF = np.empty((n, 6))
        TV = np.empty(6)
        tmp = np.empty(6)
        for s in range(b * BLOCK, min(T, (b + 1) * BLOCK)):
            _kinematics(q[s], prismatic, E, t, A, r, B)
            _recursion(A, B, prismatic, mass, h, J, TF, TV, tmp, out[s])


class InversePath(SerialPathBackend):
    """Gehlot and Alsina's Inverse Path method (serial chains)."""

    name = "inverse-path"
    batch = staticmethod(_batch)

    def stages(self, q, links, scratch):
        """The kinematics and the recursion of one sample (see :class:`LinkKernelBackend`)."""
        n, p = links.n, links.prismatic
        A, r, B, out = scratch((n, 3, 3)), scratch((n, 3)), scratch((n, 3, 3)), scratch((n, n))
        return [
            ("kinematics", lambda: _kinematics(q, p, links.rotation, links.translation, A, r, B)),
            ("recursion", lambda: _recursion(A, B, p, links.mass, links.first_moment, links.inertia,
                                             scratch((n, 6)), scratch(6), scratch(6), out)),
        ], out

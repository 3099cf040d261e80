"""Walker and Orin's unit-acceleration method: columns of H from Newton-Euler.

With zero velocity and zero gravity, the Newton-Euler inverse dynamics return ``H qdd``;
a unit acceleration of joint k (``qdd = e_k``) returns column k of H (Walker and Orin 1982,
their first method). The recursions, in link frames (:mod:`.spatial`):

    forward:   a_k = J_k,   a_j = X_j a_p(j)           (links carried by k; the others rest)
    wrench:    f_j = H_j a_j
    backward:  f_p(j) += X*_j f_j,   H_jk = J_j^T f_j

The links that k does not carry have zero acceleration, so the forward pass starts at k and
the backward pass stops at k: by symmetry, ``H_jk`` for j carried by k (the part of column k
on and below the diagonal) is all that is needed; the rest of the column is a row of an
earlier column. Trees are handled (the links carried by k, in increasing order, are listed
in the chain's ``subtree``). Cost per column of s links: 72s - 48 products, 60s - 42 additions.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from inertia_study.dynamics.backends.kernel import LinkKernelBackend
from inertia_study.dynamics.backends.spatial import (
    axis_index,
    force_to_parent,
    inertia_times,
    link_transforms,
    motion_to_child,
)

BLOCK = 256


@njit(cache=True, inline="always")
def _kinematics(q, prismatic, E, t, A, r):
    link_transforms(q, prismatic, E, t, A, r)


@njit(cache=True, inline="always")
def _recursion(A, r, parent, prismatic, start, subtree, mass, h, J, unrelated, acc, frc, tmp, out):
    n = A.shape[0]
    for k in range(n):
        first, stop = start[k], start[k + 1]  # subtree[first] is k itself
        for c in range(6):
            acc[k, c] = 0.0
        acc[k, axis_index(prismatic, k)] = 1.0  # a_k = J_k
        for m in range(first + 1, stop):
            j = subtree[m]
            motion_to_child(A[j], r[j], acc[parent[j]], acc[j])
        for m in range(first, stop):
            j = subtree[m]
            inertia_times(acc[j], mass[j], h[j], J[j], frc[j])
        for m in range(stop - 1, first, -1):
            j = subtree[m]
            force_to_parent(A[j], r[j], frc[j], tmp)
            p = parent[j]
            for c in range(6):
                frc[p, c] = frc[p, c] + tmp[c]
        for m in range(first, stop):
            j = subtree[m]
            value = frc[j, axis_index(prismatic, j)]
            out[j, k] = value
            out[k, j] = value
    for k in range(unrelated.shape[0]):  # joints on different branches
        out[unrelated[k, 0], unrelated[k, 1]] = 0.0
        out[unrelated[k, 1], unrelated[k, 0]] = 0.0


@njit(cache=True, parallel=True)
def _batch(q, parent, prismatic, start, subtree, E, t, mass, h, J, unrelated, out):
    T, n = q.shape
    for b in prange((T + BLOCK - 1) // BLOCK):
        A = np.empty((n, 3, 3))
        r = np.empty((n, 3))
        acc = np.empty((n, 6))
        frc = np.empty((n, 6))
        tmp = np.empty(6)
        for s in range(b * BLOCK, min(T, (b + 1) * BLOCK)):
            _kinematics(q[s], prismatic, E, t, A, r)
            _recursion(A, r, parent, prismatic, start, subtree, mass, h, J, unrelated, acc, frc, tmp, out[s])


class UnitAcceleration(LinkKernelBackend):
    """Walker and Orin's unit-acceleration method (trees, fixed base)."""

    name = "unit-acceleration"

    def compute(self, q: np.ndarray, out: np.ndarray) -> None:
        """Fill ``out`` ``(T, n, n)`` with H at joint coordinates ``q`` ``(T, n)``."""
        c = self.links
        _batch(self.coordinates(q), c.parent, c.prismatic, c.subtree_start, c.subtree, c.rotation, c.translation, c.mass,
               c.first_moment, c.inertia, self.unrelated, out)

    def stages(self, q, links, scratch):
        """The kinematics and the recursion of one sample (see :class:`LinkKernelBackend`)."""
        n, p = links.n, links.prismatic
        A, r, out = scratch((n, 3, 3)), scratch((n, 3)), scratch((n, n))
        return [
            ("kinematics", lambda: _kinematics(q, p, links.rotation, links.translation, A, r)),
            ("recursion", lambda: _recursion(A, r, links.parent, p, links.subtree_start, links.subtree, links.mass, links.first_moment,
                                             links.inertia, self.unrelated, scratch((n, 6)), scratch((n, 6)),
                                             scratch(6), out)),
        ], out

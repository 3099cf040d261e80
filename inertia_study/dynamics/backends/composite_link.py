"""Khalil's composite-link method: the inertia matrix from the Newton-Euler composite links.

The composite link j is link j with every link it carries, welded. With its standard
inertial parameters in frame j (mass ``M``, first moment ``MS = h``, inertia ``J`` about the
origin ``O_j``), Khalil's Eq. (95) ``^jI^c_j = ^jI_j + sum_k ^jT_k ^kI^c_k ^jT_k^T`` is
applied without 6x6 products, by the parallel-axis rules (children k of j, ``A = ^jR_k``,
``r = ^jP_k``, ``h' = A h_k``):

    M^c_j += M^c_k,   h^c_j += h' + M^c_k r,
    J^c_j += A J^c_k A^T + 2 (r . u) E - (r u^T + u r^T),   u = h' + M^c_k r / 2

(the symmetric 3x3 only). A unit acceleration of joint j moves the composite j as one body,
so the wrench on it is ``f_j = ^jI^c_j J_j`` and ``A_jj = J_j^T f_j``; carried down to every
ancestor i by the force transforms, ``A_ij = J_i^T ^if_j``.

Floating base (Khalil section 7): the base is composite link 0. ``A11 = ^0I^c_0``, the
6x6 inertia of the whole robot at the base; ``A12`` column j is ``f_j`` carried down to the
base frame; ``A22`` is the fixed-base matrix. The base axes come first, ordered as
Pinocchio's free-flyer velocity (linear, then angular velocity of the base, in the base frame).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from inertia_study.dynamics.backends.kernel import LinkKernelBackend
from inertia_study.dynamics.backends.linkframe import LinkChain
from inertia_study.dynamics.backends.spatial import axis_index, force_to_parent, link_transforms

BLOCK = 256


@njit(cache=True, inline="always")
def _kinematics(q, prismatic, E, t, A, r):
    link_transforms(q, prismatic, E, t, A, r)


@njit(cache=True, inline="always")
def _add_child(A, r, k, p, Mc, hc, Jc, hA, AJ):
    """Add composite k (in its own frame) into composite p (75m 66a)."""
    for i in range(3):
        hA[i] = A[i, 0] * hc[k, 0] + A[i, 1] * hc[k, 1] + A[i, 2] * hc[k, 2]
        for c in range(3):
            AJ[i, c] = A[i, 0] * Jc[k, 0, c] + A[i, 1] * Jc[k, 1, c] + A[i, 2] * Jc[k, 2, c]
    m = Mc[k]
    Mr0, Mr1, Mr2 = m * r[0], m * r[1], m * r[2]
    u0, u1, u2 = hA[0] + 0.5 * Mr0, hA[1] + 0.5 * Mr1, hA[2] + 0.5 * Mr2
    ru = r[0] * u0 + r[1] * u1 + r[2] * u2
    Mc[p] = Mc[p] + m
    hc[p, 0] = hc[p, 0] + (hA[0] + Mr0)
    hc[p, 1] = hc[p, 1] + (hA[1] + Mr1)
    hc[p, 2] = hc[p, 2] + (hA[2] + Mr2)
    for a in range(3):
        ua = u0 if a == 0 else (u1 if a == 1 else u2)
        rotated = AJ[a, 0] * A[a, 0] + AJ[a, 1] * A[a, 1] + AJ[a, 2] * A[a, 2]
        Jc[p, a, a] = Jc[p, a, a] + (rotated + 2.0 * (ru - r[a] * ua))
        for b in range(a + 1, 3):
            ub = u0 if b == 0 else (u1 if b == 1 else u2)
            rotated = AJ[a, 0] * A[b, 0] + AJ[a, 1] * A[b, 1] + AJ[a, 2] * A[b, 2]
            Jc[p, a, b] = Jc[p, a, b] + (rotated - (r[a] * ub + ua * r[b]))
            Jc[p, b, a] = Jc[p, a, b]


@njit(cache=True, inline="always")
def _recursion(A, r, parent, prismatic, mass, h, J, base_m, base_h, base_J, floating, unrelated,
               Mc, hc, Jc, hA, AJ, f, g, out):
    n = A.shape[0]
    o = 6 if floating else 0
    for j in range(n):  # the links themselves (copies)
        Mc[j] = mass[j]
        for i in range(3):
            hc[j, i] = h[j, i]
            for c in range(3):
                Jc[j, i, c] = J[j, i, c]
    if floating:
        Mc[n] = base_m
        for i in range(3):
            hc[n, i] = base_h[i]
            for c in range(3):
                Jc[n, i, c] = base_J[i, c]
    for k in range(n - 1, -1, -1):  # composites, from the leaves to the root
        p = parent[k]
        if p < 0 and not floating:
            continue
        _add_child(A[k], r[k], k, p if p >= 0 else n, Mc, hc, Jc, hA, AJ)
    for j in range(n):
        if prismatic[j]:  # f_j = I^c_j e_3
            f[0], f[1], f[2] = 0.0, 0.0, Mc[j]
            f[3], f[4], f[5] = hc[j, 1], -hc[j, 0], 0.0
        else:  # f_j = I^c_j e_6
            f[0], f[1], f[2] = -hc[j, 1], hc[j, 0], 0.0
            f[3], f[4], f[5] = Jc[j, 0, 2], Jc[j, 1, 2], Jc[j, 2, 2]
        out[o + j, o + j] = f[axis_index(prismatic, j)]
        i = j
        while parent[i] >= 0 or floating:
            force_to_parent(A[i], r[i], f, g)
            for c in range(6):
                f[c] = g[c]
            i = parent[i]
            if i < 0:  # reached the floating base: column j of A12
                for c in range(6):
                    out[c, o + j] = f[c]
                    out[o + j, c] = f[c]
                break
            value = f[axis_index(prismatic, i)]
            out[o + i, o + j] = value
            out[o + j, o + i] = value
    if floating:  # A11 = I^c_0 (copies)
        for i in range(3):
            for c in range(3):
                out[i, c] = 0.0
                out[3 + i, 3 + c] = Jc[n, i, c]
            out[i, i] = Mc[n]
        out[0, 3], out[0, 4], out[0, 5] = 0.0, hc[n, 2], -hc[n, 1]
        out[1, 3], out[1, 4], out[1, 5] = -hc[n, 2], 0.0, hc[n, 0]
        out[2, 3], out[2, 4], out[2, 5] = hc[n, 1], -hc[n, 0], 0.0
        for i in range(3):
            for c in range(3):
                out[3 + i, c] = out[c, 3 + i]
    for k in range(unrelated.shape[0]):  # joints on different branches
        out[o + unrelated[k, 0], o + unrelated[k, 1]] = 0.0
        out[o + unrelated[k, 1], o + unrelated[k, 0]] = 0.0


@njit(cache=True, parallel=True)
def _batch(q, parent, prismatic, E, t, mass, h, J, base_m, base_h, base_J, floating, unrelated, out):
    T, n = q.shape
    for b in prange((T + BLOCK - 1) // BLOCK):
        A = np.empty((n, 3, 3))
        r = np.empty((n, 3))
        Mc = np.empty(n + 1)
        hc = np.empty((n + 1, 3))
        Jc = np.empty((n + 1, 3, 3))
        hA = np.empty(3)
        AJ = np.empty((3, 3))
        f = np.empty(6)
        g = np.empty(6)
        for s in range(b * BLOCK, min(T, (b + 1) * BLOCK)):
            _kinematics(q[s], prismatic, E, t, A, r)
            _recursion(A, r, parent, prismatic, mass, h, J, base_m, base_h, base_J, floating, unrelated,
                       Mc, hc, Jc, hA, AJ, f, g, out[s])


class CompositeLink(LinkKernelBackend):
    """Khalil's composite-link method (trees, fixed or floating base)."""

    name = "composite-link"
    floating = True

    def _base(self, links: LinkChain) -> tuple[float, np.ndarray, np.ndarray, bool]:
        if links.base is None:
            return 0.0, np.zeros(3), np.zeros((3, 3)), False
        return (*links.base, True)

    def compute(self, q: np.ndarray, out: np.ndarray) -> None:
        """Fill ``out`` ``(T, s, s)`` with H at coordinates ``q`` ``(T, s)``.

        ``s = n`` joints, or ``n + 6`` with the base axes first for a floating base.
        """
        c = self.links
        _batch(self.coordinates(q), c.parent, c.prismatic, c.rotation, c.translation, c.mass, c.first_moment,
               c.inertia, *self._base(c), self.unrelated, out)

    def stages(self, q, links, scratch):
        """The kinematics and the recursion of one sample (see :class:`LinkKernelBackend`)."""
        n, p = links.n, links.prismatic
        A, r, out = scratch((n, 3, 3)), scratch((n, 3)), scratch((self.size, self.size))
        base = self._base(links)
        return [
            ("kinematics", lambda: _kinematics(q, p, links.rotation, links.translation, A, r)),
            ("recursion", lambda: _recursion(A, r, links.parent, p, links.mass, links.first_moment, links.inertia,
                                             *base, self.unrelated, scratch(n + 1), scratch((n + 1, 3)),
                                             scratch((n + 1, 3, 3)), scratch(3), scratch((3, 3)), scratch(6),
                                             scratch(6), out)),
        ], out

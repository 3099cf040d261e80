"""Link-frame kinematics and 6x1 spatial-vector products shared by the papers' backends.

Spatial vectors are ordered (linear, angular) (:mod:`inertia_study.dynamics.backends.linkframe`).
For link j with parent p, rotation ``A = ^pR_j`` and origin ``r = ^pP_j``:

* force transform j -> p:  ``X*_j = [[A, 0], [B, A]]`` with ``B = [r]x A``,
  ``f_p = A f_j``, ``n_p = A n_j + r x (A f_j)``;
* motion transform p -> j: ``X_j = X*_j^T``, ``w_j = A^T w_p``, ``v_j = A^T (v_p + w_p x r)``;
* link spatial inertia about the link origin: ``H_j = [[m E, -[h]x], [[h]x, J]]`` with
  ``h = m c`` (first moment) and ``J`` the rotational inertia about the origin.

Every function works on one sample and on numbers of any type, so that the operation
counter (:mod:`inertia_study.dynamics.opcount`) can run the very code numba compiles. Each docstring
gives the cost in multiplications (m) and additions (a).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def link_transforms(q, prismatic, E, t, A, r):
    """``A[j] = ^pR_j(q_j)`` and ``r[j] = ^pP_j(q_j)`` for every joint.

    Revolute: ``A = E Rz(q)``, 12m 6a and one sine and cosine; prismatic: ``r = t + q E e_z``, 3m 3a.
    """
    for j in range(q.shape[0]):
        if prismatic[j]:
            for i in range(3):
                A[j, i, 0] = E[j, i, 0]
                A[j, i, 1] = E[j, i, 1]
                A[j, i, 2] = E[j, i, 2]
                r[j, i] = t[j, i] + E[j, i, 2] * q[j]
        else:
            c = np.cos(q[j])
            s = np.sin(q[j])
            for i in range(3):
                A[j, i, 0] = E[j, i, 0] * c + E[j, i, 1] * s
                A[j, i, 1] = E[j, i, 1] * c - E[j, i, 0] * s
                A[j, i, 2] = E[j, i, 2]
                r[j, i] = t[j, i]


@njit(cache=True, inline="always")
def cross_blocks(A, r, B):
    """``B[j] = [r_j]x A_j``, the lower-left block of the force transform (18m 9a a joint)."""
    for j in range(A.shape[0]):
        for c in range(3):
            B[j, 0, c] = r[j, 1] * A[j, 2, c] - r[j, 2] * A[j, 1, c]
            B[j, 1, c] = r[j, 2] * A[j, 0, c] - r[j, 0] * A[j, 2, c]
            B[j, 2, c] = r[j, 0] * A[j, 1, c] - r[j, 1] * A[j, 0, c]


@njit(cache=True, inline="always")
def row_times_force(x, A, B, out):
    """``out = x X*`` for a 1x6 row x, with ``X* = [[A, 0], [B, A]]`` (27m 21a)."""
    for c in range(3):
        out[c] = (x[0] * A[0, c] + x[1] * A[1, c] + x[2] * A[2, c]
                  + x[3] * B[0, c] + x[4] * B[1, c] + x[5] * B[2, c])
        out[3 + c] = x[3] * A[0, c] + x[4] * A[1, c] + x[5] * A[2, c]


@njit(cache=True, inline="always")
def row_times_motion(x, A, B, out):
    """``out = x X*^T`` for a 1x6 row x: ``[x_l A^T, x_l B^T + x_a A^T]`` (27m 21a)."""
    for c in range(3):
        out[c] = x[0] * A[c, 0] + x[1] * A[c, 1] + x[2] * A[c, 2]
        out[3 + c] = (x[0] * B[c, 0] + x[1] * B[c, 1] + x[2] * B[c, 2]
                      + x[3] * A[c, 0] + x[4] * A[c, 1] + x[5] * A[c, 2])


@njit(cache=True, inline="always")
def force_times_column(A, B, x, out):
    """``out = X* x`` for a 6x1 column x: ``[A x_l, B x_l + A x_a]`` (27m 21a)."""
    for i in range(3):
        out[i] = A[i, 0] * x[0] + A[i, 1] * x[1] + A[i, 2] * x[2]
        out[3 + i] = (B[i, 0] * x[0] + B[i, 1] * x[1] + B[i, 2] * x[2]
                      + A[i, 0] * x[3] + A[i, 1] * x[4] + A[i, 2] * x[5])


@njit(cache=True, inline="always")
def inertia_times(x, m, h, J, out):
    """``out = H x`` (= ``x H``, H symmetric): ``[m x_l + x_a x h, h x x_l + J x_a]`` (24m 18a)."""
    out[0] = m * x[0] + (x[4] * h[2] - x[5] * h[1])
    out[1] = m * x[1] + (x[5] * h[0] - x[3] * h[2])
    out[2] = m * x[2] + (x[3] * h[1] - x[4] * h[0])
    out[3] = (h[1] * x[2] - h[2] * x[1]) + (J[0, 0] * x[3] + J[0, 1] * x[4] + J[0, 2] * x[5])
    out[4] = (h[2] * x[0] - h[0] * x[2]) + (J[1, 0] * x[3] + J[1, 1] * x[4] + J[1, 2] * x[5])
    out[5] = (h[0] * x[1] - h[1] * x[0]) + (J[2, 0] * x[3] + J[2, 1] * x[4] + J[2, 2] * x[5])


@njit(cache=True, inline="always")
def force_to_parent(A, r, x, out):
    """``out = X* x`` by cross products: ``f = A x_l``, ``n = A x_a + r x f`` (24m 18a)."""
    for i in range(3):
        out[i] = A[i, 0] * x[0] + A[i, 1] * x[1] + A[i, 2] * x[2]
    for i in range(3):
        out[3 + i] = A[i, 0] * x[3] + A[i, 1] * x[4] + A[i, 2] * x[5]
    out[3] = out[3] + (r[1] * out[2] - r[2] * out[1])
    out[4] = out[4] + (r[2] * out[0] - r[0] * out[2])
    out[5] = out[5] + (r[0] * out[1] - r[1] * out[0])


@njit(cache=True, inline="always")
def motion_to_child(A, r, x, out):
    """``out = X x`` by cross products: ``w = A^T x_a``, ``v = A^T (x_l + x_a x r)`` (24m 18a)."""
    u0 = x[0] + (x[4] * r[2] - x[5] * r[1])
    u1 = x[1] + (x[5] * r[0] - x[3] * r[2])
    u2 = x[2] + (x[3] * r[1] - x[4] * r[0])
    for c in range(3):
        out[c] = A[0, c] * u0 + A[1, c] * u1 + A[2, c] * u2
        out[3 + c] = A[0, c] * x[3] + A[1, c] * x[4] + A[2, c] * x[5]


@njit(cache=True, inline="always")
def axis_index(prismatic, j):
    """Index of the joint's unit motion vector ``J_j``: 2 (linear z) or 5 (angular z)."""
    return 2 if prismatic[j] else 5

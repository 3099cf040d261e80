"""Recursive Newton-Euler terms compiled with numba and batched over time.

For a chunk of samples, the joint torques that do not depend on the accelerations, each
``(T, n)`` [N m or N, link side]:

* ``coriolis`` ``C(q, qd) qd``: Coriolis and centrifugal (RNEA at zero acceleration and zero
  gravity), ``rnea(q, qd, 0) - g(q)`` in Pinocchio's terms;
* ``gravity`` ``g(q)``: the torque that holds the robot against gravity ``g0`` (RNEA with the
  base accelerating at ``-g0``), Pinocchio's ``computeGeneralizedGravity``;
* ``external`` ``J(q)^T k_e``: the torque that makes the tool exert the wrench
  ``k_e = (f, m)`` on its environment (the RL15 paper's Eq. 1), ``J`` the geometric Jacobian of
  a point fixed in a body, ``f`` and ``m`` in world axes, ``m`` about that point;

and, given H, the inertial torque split into its diagonal ``H_ii qdd_i`` and coupling
``sum_{j != i} H_ij qdd_j`` parts.

Everything is written in world coordinates about the world origin, like the batched CRBA
(:mod:`inertia_study.dynamics.backends.batched`): joint j's motion subspace is
``S_j = (v_j, w_j)``, body velocities ``V_j = V_parent + S_j qd_j`` and velocity-product
accelerations ``A_j = A_parent + V_j x S_j qd_j``; each body's force is
``F_j = I_j A_j + V_j x* (I_j V_j)``, forces add from the leaves to the root, and
``tau_j = S_j . F_j``. Gravity needs only the subtree masses and first moments:
``g_j = -(v_j . M_j g0 + w_j . (h_j x g0))``. Samples run in parallel over the cores.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from inertia_study.dynamics.backends.chain import Chain

BLOCK = 256  # samples per parallel task; scratch arrays are allocated once per block


@njit(cache=True, inline="always")
def _axis_rotation(u, angle, out):  # Rodrigues: R = E + s [u]x + (1 - c) [u]x^2
    c = np.cos(angle)
    s = np.sin(angle)
    k = 1.0 - c
    x, y, z = u[0], u[1], u[2]
    out[0, 0] = c + k * x * x
    out[0, 1] = k * x * y - s * z
    out[0, 2] = k * x * z + s * y
    out[1, 0] = k * y * x + s * z
    out[1, 1] = c + k * y * y
    out[1, 2] = k * y * z - s * x
    out[2, 0] = k * z * x - s * y
    out[2, 1] = k * z * y + s * x
    out[2, 2] = c + k * z * z


@njit(cache=True, parallel=True)
def _rnea_batch(parent, prismatic, axis, prot, ptra, mass, lever, inertia, q, qd, qdd, H, gravity,
                wrench, wrench_joint, wrench_point, diagonal, coupling, coriolis, gravity_out, external):
    n = parent.shape[0]
    T = q.shape[0]
    blocks = (T + BLOCK - 1) // BLOCK
    has_wrench = wrench_joint >= 0
    g0, g1, g2 = gravity[0], gravity[1], gravity[2]
    for b in prange(blocks):
        R = np.zeros((n + 1, 3, 3))  # world pose of joint j at j + 1; index 0 is the base
        P = np.zeros((n + 1, 3))
        R[0, 0, 0] = 1.0
        R[0, 1, 1] = 1.0
        R[0, 2, 2] = 1.0
        S = np.empty((n, 6))  # motion subspace (v, w) in world coordinates
        V = np.zeros((n + 1, 6))  # body velocities; index 0 is the base (at rest)
        A = np.zeros((n + 1, 6))  # velocity-product accelerations
        F = np.empty((n, 6))  # body forces (linear, moment about the origin)
        M = np.empty(n)  # subtree mass
        Hm = np.empty((n, 3))  # subtree first moment about the origin
        Ib = np.empty((3, 3))
        W = np.empty((3, 3))
        Q = np.empty((3, 3))
        for t in range(b * BLOCK, min(T, (b + 1) * BLOCK)):
            for j in range(n):
                p = parent[j] + 1
                w = j + 1
                for r in range(3):  # W = R_parent @ placement rotation; P_j = P_parent + R_parent @ placement translation
                    for c in range(3):
                        acc = 0.0
                        for k in range(3):
                            acc += R[p, r, k] * prot[j, k, c]
                        W[r, c] = acc
                    acc = P[p, r]
                    for k in range(3):
                        acc += R[p, r, k] * ptra[j, k]
                    P[w, r] = acc
                u0 = W[0, 0] * axis[j, 0] + W[0, 1] * axis[j, 1] + W[0, 2] * axis[j, 2]
                u1 = W[1, 0] * axis[j, 0] + W[1, 1] * axis[j, 1] + W[1, 2] * axis[j, 2]
                u2 = W[2, 0] * axis[j, 0] + W[2, 1] * axis[j, 1] + W[2, 2] * axis[j, 2]
                if prismatic[j]:
                    for r in range(3):
                        for c in range(3):
                            R[w, r, c] = W[r, c]
                    P[w, 0] += u0 * q[t, j]
                    P[w, 1] += u1 * q[t, j]
                    P[w, 2] += u2 * q[t, j]
                    S[j, 0], S[j, 1], S[j, 2] = u0, u1, u2
                    S[j, 3], S[j, 4], S[j, 5] = 0.0, 0.0, 0.0
                else:
                    _axis_rotation(axis[j], q[t, j], Q)
                    for r in range(3):
                        for c in range(3):
                            R[w, r, c] = W[r, 0] * Q[0, c] + W[r, 1] * Q[1, c] + W[r, 2] * Q[2, c]
                    # velocity of the world origin: w x (0 - P_j) = P_j x w
                    S[j, 0] = P[w, 1] * u2 - P[w, 2] * u1
                    S[j, 1] = P[w, 2] * u0 - P[w, 0] * u2
                    S[j, 2] = P[w, 0] * u1 - P[w, 1] * u0
                    S[j, 3], S[j, 4], S[j, 5] = u0, u1, u2
                # V_j = V_p + S_j qd_j; A_j = A_p + V_j x (S_j qd_j)
                rate = qd[t, j]
                s0, s1, s2 = S[j, 0] * rate, S[j, 1] * rate, S[j, 2] * rate
                s3, s4, s5 = S[j, 3] * rate, S[j, 4] * rate, S[j, 5] * rate
                for k in range(6):
                    V[w, k] = V[p, k] + S[j, k] * rate
                v0, v1, v2, o0, o1, o2 = V[w, 0], V[w, 1], V[w, 2], V[w, 3], V[w, 4], V[w, 5]
                A[w, 0] = A[p, 0] + o1 * s2 - o2 * s1 + v1 * s5 - v2 * s4
                A[w, 1] = A[p, 1] + o2 * s0 - o0 * s2 + v2 * s3 - v0 * s5
                A[w, 2] = A[p, 2] + o0 * s1 - o1 * s0 + v0 * s4 - v1 * s3
                A[w, 3] = A[p, 3] + o1 * s5 - o2 * s4
                A[w, 4] = A[p, 4] + o2 * s3 - o0 * s5
                A[w, 5] = A[p, 5] + o0 * s4 - o1 * s3
                # the body's spatial inertia about the world origin: mass m, first moment h, Ib
                m = mass[j]
                c0 = P[w, 0] + R[w, 0, 0] * lever[j, 0] + R[w, 0, 1] * lever[j, 1] + R[w, 0, 2] * lever[j, 2]
                c1 = P[w, 1] + R[w, 1, 0] * lever[j, 0] + R[w, 1, 1] * lever[j, 1] + R[w, 1, 2] * lever[j, 2]
                c2 = P[w, 2] + R[w, 2, 0] * lever[j, 0] + R[w, 2, 1] * lever[j, 1] + R[w, 2, 2] * lever[j, 2]
                h0, h1, h2 = m * c0, m * c1, m * c2
                M[j] = m
                Hm[j, 0], Hm[j, 1], Hm[j, 2] = h0, h1, h2
                for r in range(3):  # W = R I
                    for c in range(3):
                        W[r, c] = R[w, r, 0] * inertia[j, 0, c] + R[w, r, 1] * inertia[j, 1, c] + R[w, r, 2] * inertia[j, 2, c]
                cc = c0 * c0 + c1 * c1 + c2 * c2
                for r in range(3):  # Ib = R I R^T + m (|c|^2 E - c c^T)
                    cr = c0 if r == 0 else (c1 if r == 1 else c2)
                    for c in range(3):
                        cx = c0 if c == 0 else (c1 if c == 1 else c2)
                        val = W[r, 0] * R[w, c, 0] + W[r, 1] * R[w, c, 1] + W[r, 2] * R[w, c, 2] - m * cr * cx
                        if r == c:
                            val += m * cc
                        Ib[r, c] = val
                # momentum L = I V = (m v + w x h, h x v + Ib w)
                l0 = m * v0 + o1 * h2 - o2 * h1
                l1 = m * v1 + o2 * h0 - o0 * h2
                l2 = m * v2 + o0 * h1 - o1 * h0
                k0 = h1 * v2 - h2 * v1 + Ib[0, 0] * o0 + Ib[0, 1] * o1 + Ib[0, 2] * o2
                k1 = h2 * v0 - h0 * v2 + Ib[1, 0] * o0 + Ib[1, 1] * o1 + Ib[1, 2] * o2
                k2 = h0 * v1 - h1 * v0 + Ib[2, 0] * o0 + Ib[2, 1] * o1 + Ib[2, 2] * o2
                a0, a1, a2, e0, e1, e2 = A[w, 0], A[w, 1], A[w, 2], A[w, 3], A[w, 4], A[w, 5]
                # F = I A + V x* L, with (v, w) x* (f, n) = (w x f, w x n + v x f)
                F[j, 0] = m * a0 + e1 * h2 - e2 * h1 + o1 * l2 - o2 * l1
                F[j, 1] = m * a1 + e2 * h0 - e0 * h2 + o2 * l0 - o0 * l2
                F[j, 2] = m * a2 + e0 * h1 - e1 * h0 + o0 * l1 - o1 * l0
                F[j, 3] = (h1 * a2 - h2 * a1 + Ib[0, 0] * e0 + Ib[0, 1] * e1 + Ib[0, 2] * e2
                           + o1 * k2 - o2 * k1 + v1 * l2 - v2 * l1)
                F[j, 4] = (h2 * a0 - h0 * a2 + Ib[1, 0] * e0 + Ib[1, 1] * e1 + Ib[1, 2] * e2
                           + o2 * k0 - o0 * k2 + v2 * l0 - v0 * l2)
                F[j, 5] = (h0 * a1 - h1 * a0 + Ib[2, 0] * e0 + Ib[2, 1] * e1 + Ib[2, 2] * e2
                           + o0 * k1 - o1 * k0 + v0 * l1 - v1 * l0)
            if has_wrench:  # the wrench about the world origin: (f, m + p x f)
                wj = wrench_joint + 1
                px = P[wj, 0] + R[wj, 0, 0] * wrench_point[0] + R[wj, 0, 1] * wrench_point[1] + R[wj, 0, 2] * wrench_point[2]
                py = P[wj, 1] + R[wj, 1, 0] * wrench_point[0] + R[wj, 1, 1] * wrench_point[1] + R[wj, 1, 2] * wrench_point[2]
                pz = P[wj, 2] + R[wj, 2, 0] * wrench_point[0] + R[wj, 2, 1] * wrench_point[1] + R[wj, 2, 2] * wrench_point[2]
                f0, f1, f2 = wrench[0], wrench[1], wrench[2]
                n0 = wrench[3] + py * f2 - pz * f1
                n1 = wrench[4] + pz * f0 - px * f2
                n2 = wrench[5] + px * f1 - py * f0
                for j in range(n):
                    external[t, j] = 0.0
                j = wrench_joint
                while j >= 0:
                    external[t, j] = S[j, 0] * f0 + S[j, 1] * f1 + S[j, 2] * f2 + S[j, 3] * n0 + S[j, 4] * n1 + S[j, 5] * n2
                    j = parent[j]
            else:
                for j in range(n):
                    external[t, j] = 0.0
            for j in range(n - 1, -1, -1):  # leaves to root: subtree forces, masses, first moments
                coriolis[t, j] = S[j, 0] * F[j, 0] + S[j, 1] * F[j, 1] + S[j, 2] * F[j, 2] \
                    + S[j, 3] * F[j, 3] + S[j, 4] * F[j, 4] + S[j, 5] * F[j, 5]
                h0, h1, h2 = Hm[j, 0], Hm[j, 1], Hm[j, 2]
                gravity_out[t, j] = -(S[j, 0] * M[j] * g0 + S[j, 1] * M[j] * g1 + S[j, 2] * M[j] * g2
                                      + S[j, 3] * (h1 * g2 - h2 * g1) + S[j, 4] * (h2 * g0 - h0 * g2)
                                      + S[j, 5] * (h0 * g1 - h1 * g0))
                p = parent[j]
                if p >= 0:
                    M[p] += M[j]
                    for k in range(3):
                        Hm[p, k] += Hm[j, k]
                    for k in range(6):
                        F[p, k] += F[j, k]
            for i in range(n):  # inertial torque H qdd: diagonal and coupling parts
                own = H[t, i, i] * qdd[t, i]
                total = 0.0
                for j in range(n):
                    total += H[t, i, j] * qdd[t, j]
                diagonal[t, i] = own
                coupling[t, i] = total - own


def bias_terms(chain: Chain, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, H: np.ndarray, *, gravity: np.ndarray,
               wrench: np.ndarray | None, wrench_joint: int, wrench_point: np.ndarray, out: dict[str, np.ndarray]) -> None:
    """Fill the torque parts of a chunk that come from the rigid bodies (link side, [N m or N]).

    Args:
        chain: the fixed-base model as arrays.
        q: joint positions ``(k, n)``.
        qd: joint velocities ``(k, n)``.
        qdd: joint accelerations ``(k, n)``.
        H: the inertia matrices of these samples ``(k, n, n)``, link side, rotors included.
        gravity: ``(3,)`` gravity acceleration in world axes [m/s^2].
        wrench: ``(6,)`` ``(f, m)`` the tool exerts [N, N m], world axes, moment about the
            point; ``None`` for none.
        wrench_joint: 0-based chain index of the joint whose body holds the point (-1: none).
        wrench_point: ``(3,)`` the point in that joint's frame [m].
        out: ``(k, n)`` arrays ``diagonal``, ``coupling`` (of ``H qdd``), ``coriolis``,
            ``gravity``, ``external``, C-contiguous float64, filled in place.

    """
    c = chain
    _rnea_batch(c.parent, c.prismatic, c.axis, c.placement_rotation, c.placement_translation, c.mass, c.lever,
                c.inertia, np.ascontiguousarray(q, dtype=np.float64), np.ascontiguousarray(qd, dtype=np.float64),
                np.ascontiguousarray(qdd, dtype=np.float64), H, np.asarray(gravity, dtype=np.float64),
                np.zeros(6) if wrench is None else np.asarray(wrench, dtype=np.float64),
                -1 if wrench is None else int(wrench_joint), np.asarray(wrench_point, dtype=np.float64),
                out["diagonal"], out["coupling"], out["coriolis"], out["gravity"], out["external"])

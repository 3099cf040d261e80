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

from inertia_study.dynamics.backends.batched import axis_rotation_cs, chain_structure, sincos, unrelated_pairs
from inertia_study.dynamics.backends.chain import Chain
from inertia_study.dynamics.lanes import GENERIC, PRISMATIC, inertia_and_bias_lanes

BLOCK = 256  # samples per parallel task; scratch arrays are allocated once per block


@njit(cache=True, inline="always")
def _to_child(prot, Q, j, kind, c, s, x0, x1, x2):
    """``Q^T prot^T x``: a vector of the parent joint's frame in the child joint's frame."""
    y0 = prot[j, 0, 0] * x0 + prot[j, 1, 0] * x1 + prot[j, 2, 0] * x2
    y1 = prot[j, 0, 1] * x0 + prot[j, 1, 1] * x1 + prot[j, 2, 1] * x2
    y2 = prot[j, 0, 2] * x0 + prot[j, 1, 2] * x1 + prot[j, 2, 2] * x2
    if kind == 2:
        return c * y0 + s * y1, c * y1 - s * y0, y2
    if kind == 1:
        return c * y0 - s * y2, y1, s * y0 + c * y2
    if kind == 0:
        return y0, c * y1 + s * y2, c * y2 - s * y1
    if kind == GENERIC:
        return (Q[j, 0, 0] * y0 + Q[j, 1, 0] * y1 + Q[j, 2, 0] * y2, Q[j, 0, 1] * y0 + Q[j, 1, 1] * y1 + Q[j, 2, 1] * y2,
                Q[j, 0, 2] * y0 + Q[j, 1, 2] * y1 + Q[j, 2, 2] * y2)
    return y0, y1, y2


@njit(cache=True, inline="always")
def _to_parent(prot, Q, j, kind, c, s, x0, x1, x2):
    """``prot Q x``: a vector of the child joint's frame in the parent joint's frame."""
    if kind == 2:
        y0, y1, y2 = c * x0 - s * x1, s * x0 + c * x1, x2
    elif kind == 1:
        y0, y1, y2 = c * x0 + s * x2, x1, c * x2 - s * x0
    elif kind == 0:
        y0, y1, y2 = x0, c * x1 - s * x2, s * x1 + c * x2
    elif kind == GENERIC:
        y0 = Q[j, 0, 0] * x0 + Q[j, 0, 1] * x1 + Q[j, 0, 2] * x2
        y1 = Q[j, 1, 0] * x0 + Q[j, 1, 1] * x1 + Q[j, 1, 2] * x2
        y2 = Q[j, 2, 0] * x0 + Q[j, 2, 1] * x1 + Q[j, 2, 2] * x2
    else:
        y0, y1, y2 = x0, x1, x2
    return (prot[j, 0, 0] * y0 + prot[j, 0, 1] * y1 + prot[j, 0, 2] * y2, prot[j, 1, 0] * y0 + prot[j, 1, 1] * y1 + prot[j, 1, 2] * y2,
            prot[j, 2, 0] * y0 + prot[j, 2, 1] * y1 + prot[j, 2, 2] * y2)


@njit(cache=True, parallel=True, nogil=True)
def _rnea_batch(parent, kinds, axis, prot, ptra, mass, lever, inertia, q, qd, qdd, H, gravity,
                wrench, path, wrench_point, diagonal, coupling, coriolis, gravity_out, external, total_out):
    """The torque parts of every sample given its H ``(T, n, n)``."""
    n = parent.shape[0]
    T = q.shape[0]
    blocks = (T + BLOCK - 1) // BLOCK
    for b in prange(blocks):
        W = np.zeros((n + 1, 3))  # angular velocity of joint j's frame at j + 1, in that frame; 0 is the base
        Al = np.zeros((n + 1, 3))  # its angular acceleration (velocity products only)
        Ac = np.zeros((n + 1, 3))  # the linear acceleration of its origin
        G = np.zeros((n + 1, 3))  # the base's acceleration -g0 that stands for gravity
        C = np.empty((n, 2))  # cos, sin of each revolute joint
        Qm = np.zeros((n, 3, 3))  # rotation of a joint about a general axis
        P = np.empty((n, 3))  # the joint frame's origin in its parent's frame
        F = np.empty((n, 3))  # force and moment (about the joint frame's origin) the subtree needs
        N = np.empty((n, 3))
        Fg = np.empty((n, 3))
        Ng = np.empty((n, 3))
        G[0, 0], G[0, 1], G[0, 2] = -gravity[0], -gravity[1], -gravity[2]
        for t in range(b * BLOCK, min(T, (b + 1) * BLOCK)):
            for j in range(n):  # cos, sin of each revolute joint; the rotations the kernels need
                if kinds[j] == PRISMATIC:
                    C[j, 0], C[j, 1] = 1.0, 0.0
                else:
                    s, c = sincos(q[t, j])
                    C[j, 0], C[j, 1] = c, s
                    if kinds[j] == GENERIC:
                        axis_rotation_cs(axis[j], c, s, Qm[j])
            for j in range(n):
                p = parent[j] + 1
                w = j + 1
                kind = kinds[j]
                u0, u1, u2 = axis[j, 0], axis[j, 1], axis[j, 2]
                c, s = C[j, 0], C[j, 1]
                P[j, 0], P[j, 1], P[j, 2] = ptra[j, 0], ptra[j, 1], ptra[j, 2]
                if kind == PRISMATIC:
                    for r in range(3):
                        P[j, r] += (prot[j, r, 0] * u0 + prot[j, r, 1] * u1 + prot[j, r, 2] * u2) * q[t, j]
                o0, o1, o2 = W[p, 0], W[p, 1], W[p, 2]
                r0, r1, r2 = P[j, 0], P[j, 1], P[j, 2]
                # the parent's origin acceleration carried to this origin: a + alpha x r + omega x (omega x r)
                v0, v1, v2 = o1 * r2 - o2 * r1, o2 * r0 - o0 * r2, o0 * r1 - o1 * r0
                e0, e1, e2 = Al[p, 0], Al[p, 1], Al[p, 2]
                a0 = Ac[p, 0] + e1 * r2 - e2 * r1 + o1 * v2 - o2 * v1
                a1 = Ac[p, 1] + e2 * r0 - e0 * r2 + o2 * v0 - o0 * v2
                a2 = Ac[p, 2] + e0 * r1 - e1 * r0 + o0 * v1 - o1 * v0
                a0, a1, a2 = _to_child(prot, Qm, j, kind, c, s, a0, a1, a2)
                x0, x1, x2 = _to_child(prot, Qm, j, kind, c, s, o0, o1, o2)
                e0, e1, e2 = _to_child(prot, Qm, j, kind, c, s, e0, e1, e2)
                G[w, 0], G[w, 1], G[w, 2] = _to_child(prot, Qm, j, kind, c, s, G[p, 0], G[p, 1], G[p, 2])
                rate = qd[t, j]
                z0, z1, z2 = u0 * rate, u1 * rate, u2 * rate
                if kind == PRISMATIC:  # Coriolis: 2 omega x (u qd)
                    a0 += 2.0 * (x1 * z2 - x2 * z1)
                    a1 += 2.0 * (x2 * z0 - x0 * z2)
                    a2 += 2.0 * (x0 * z1 - x1 * z0)
                else:  # omega = E omega_p + u qd; alpha = E alpha_p + (E omega_p) x (u qd)
                    e0 += x1 * z2 - x2 * z1
                    e1 += x2 * z0 - x0 * z2
                    e2 += x0 * z1 - x1 * z0
                    x0 += z0
                    x1 += z1
                    x2 += z2
                W[w, 0], W[w, 1], W[w, 2] = x0, x1, x2
                Al[w, 0], Al[w, 1], Al[w, 2] = e0, e1, e2
                Ac[w, 0], Ac[w, 1], Ac[w, 2] = a0, a1, a2
                # the body: f = m a_c, moment about the origin c x f + I alpha + omega x I omega
                m = mass[j]
                l0, l1, l2 = lever[j, 0], lever[j, 1], lever[j, 2]
                v0, v1, v2 = x1 * l2 - x2 * l1, x2 * l0 - x0 * l2, x0 * l1 - x1 * l0
                f0 = m * (a0 + e1 * l2 - e2 * l1 + x1 * v2 - x2 * v1)
                f1 = m * (a1 + e2 * l0 - e0 * l2 + x2 * v0 - x0 * v2)
                f2 = m * (a2 + e0 * l1 - e1 * l0 + x0 * v1 - x1 * v0)
                k0 = inertia[j, 0, 0] * x0 + inertia[j, 0, 1] * x1 + inertia[j, 0, 2] * x2
                k1 = inertia[j, 1, 0] * x0 + inertia[j, 1, 1] * x1 + inertia[j, 1, 2] * x2
                k2 = inertia[j, 2, 0] * x0 + inertia[j, 2, 1] * x1 + inertia[j, 2, 2] * x2
                F[j, 0], F[j, 1], F[j, 2] = f0, f1, f2
                N[j, 0] = inertia[j, 0, 0] * e0 + inertia[j, 0, 1] * e1 + inertia[j, 0, 2] * e2 + x1 * k2 - x2 * k1 + l1 * f2 - l2 * f1
                N[j, 1] = inertia[j, 1, 0] * e0 + inertia[j, 1, 1] * e1 + inertia[j, 1, 2] * e2 + x2 * k0 - x0 * k2 + l2 * f0 - l0 * f2
                N[j, 2] = inertia[j, 2, 0] * e0 + inertia[j, 2, 1] * e1 + inertia[j, 2, 2] * e2 + x0 * k1 - x1 * k0 + l0 * f1 - l1 * f0
                g0, g1, g2 = m * G[w, 0], m * G[w, 1], m * G[w, 2]
                Fg[j, 0], Fg[j, 1], Fg[j, 2] = g0, g1, g2
                Ng[j, 0], Ng[j, 1], Ng[j, 2] = l1 * g2 - l2 * g1, l2 * g0 - l0 * g2, l0 * g1 - l1 * g0
            for j in range(n - 1, -1, -1):  # leaves to root
                u0, u1, u2 = axis[j, 0], axis[j, 1], axis[j, 2]
                if kinds[j] == PRISMATIC:
                    coriolis[t, j] = u0 * F[j, 0] + u1 * F[j, 1] + u2 * F[j, 2]
                    gravity_out[t, j] = u0 * Fg[j, 0] + u1 * Fg[j, 1] + u2 * Fg[j, 2]
                else:
                    coriolis[t, j] = u0 * N[j, 0] + u1 * N[j, 1] + u2 * N[j, 2]
                    gravity_out[t, j] = u0 * Ng[j, 0] + u1 * Ng[j, 1] + u2 * Ng[j, 2]
                p = parent[j]
                if p >= 0:
                    kind, c, s = kinds[j], C[j, 0], C[j, 1]
                    r0, r1, r2 = P[j, 0], P[j, 1], P[j, 2]
                    f0, f1, f2 = _to_parent(prot, Qm, j, kind, c, s, F[j, 0], F[j, 1], F[j, 2])
                    n0, n1, n2 = _to_parent(prot, Qm, j, kind, c, s, N[j, 0], N[j, 1], N[j, 2])
                    F[p, 0] += f0
                    F[p, 1] += f1
                    F[p, 2] += f2
                    N[p, 0] += n0 + r1 * f2 - r2 * f1
                    N[p, 1] += n1 + r2 * f0 - r0 * f2
                    N[p, 2] += n2 + r0 * f1 - r1 * f0
                    f0, f1, f2 = _to_parent(prot, Qm, j, kind, c, s, Fg[j, 0], Fg[j, 1], Fg[j, 2])
                    n0, n1, n2 = _to_parent(prot, Qm, j, kind, c, s, Ng[j, 0], Ng[j, 1], Ng[j, 2])
                    Fg[p, 0] += f0
                    Fg[p, 1] += f1
                    Fg[p, 2] += f2
                    Ng[p, 0] += n0 + r1 * f2 - r2 * f1
                    Ng[p, 1] += n1 + r2 * f0 - r0 * f2
                    Ng[p, 2] += n2 + r0 * f1 - r1 * f0
            for j in range(n):
                external[t, j] = 0.0
            if path.shape[0] > 0:  # the tool's wrench on its environment, carried from the tool to the root
                f0, f1, f2 = wrench[0], wrench[1], wrench[2]  # world axes, turned into each frame of the path
                m0, m1, m2 = wrench[3], wrench[4], wrench[5]
                for k in range(path.shape[0]):
                    j = path[k]
                    kind, c, s = kinds[j], C[j, 0], C[j, 1]
                    f0, f1, f2 = _to_child(prot, Qm, j, kind, c, s, f0, f1, f2)
                    m0, m1, m2 = _to_child(prot, Qm, j, kind, c, s, m0, m1, m2)
                r0, r1, r2 = wrench_point[0], wrench_point[1], wrench_point[2]
                n0, n1, n2 = m0 + r1 * f2 - r2 * f1, m1 + r2 * f0 - r0 * f2, m2 + r0 * f1 - r1 * f0
                for k in range(path.shape[0] - 1, -1, -1):
                    j = path[k]
                    u0, u1, u2 = axis[j, 0], axis[j, 1], axis[j, 2]
                    if kinds[j] == PRISMATIC:
                        external[t, j] = u0 * f0 + u1 * f1 + u2 * f2
                    else:
                        external[t, j] = u0 * n0 + u1 * n1 + u2 * n2
                    kind, c, s = kinds[j], C[j, 0], C[j, 1]
                    r0, r1, r2 = P[j, 0], P[j, 1], P[j, 2]
                    f0, f1, f2 = _to_parent(prot, Qm, j, kind, c, s, f0, f1, f2)
                    n0, n1, n2 = _to_parent(prot, Qm, j, kind, c, s, n0, n1, n2)
                    n0, n1, n2 = n0 + r1 * f2 - r2 * f1, n1 + r2 * f0 - r0 * f2, n2 + r0 * f1 - r1 * f0
            for i in range(n):  # inertial torque H qdd: diagonal and coupling parts
                own = H[t, i, i] * qdd[t, i]
                total = 0.0
                for j in range(n):
                    total += H[t, i, j] * qdd[t, j]
                diagonal[t, i] = own
                coupling[t, i] = total - own
                total_out[t, i] = total + coriolis[t, i] + gravity_out[t, i] + external[t, i]


def joint_kinds(chain: Chain) -> np.ndarray:
    """Per joint: 0, 1, 2 for a revolute joint about its frame's x, y or z axis, 3 about another axis, -1 prismatic."""
    kinds = np.full(chain.n, GENERIC, dtype=np.int64)
    for j in range(chain.n):
        if chain.prismatic[j]:
            kinds[j] = PRISMATIC
        else:
            for k in range(3):
                if np.array_equal(chain.axis[j], np.eye(3)[k]):
                    kinds[j] = k
    return kinds


def chain_path(chain: Chain, joint: int) -> np.ndarray:
    """The joints from the root to ``joint`` (0-based), root first; empty for -1."""
    path = []
    while joint >= 0:
        path.append(joint)
        joint = int(chain.parent[joint])
    return np.array(path[::-1], dtype=np.int64)


def bias_terms(chain: Chain, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, H: np.ndarray, *, gravity: np.ndarray,
               wrench: np.ndarray | None, wrench_joint: int, wrench_point: np.ndarray, out: dict[str, np.ndarray],
               kinds: np.ndarray | None = None) -> None:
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
        kinds: :func:`joint_kinds` of ``chain``, when the caller keeps them between chunks.
        out: ``(k, n)`` arrays ``diagonal``, ``coupling`` (of ``H qdd``), ``coriolis``,
            ``gravity``, ``external`` and their sum ``total``, C-contiguous float64, filled in place.

    """
    c = chain
    path = chain_path(c, -1 if wrench is None else int(wrench_joint))
    _rnea_batch(c.parent, joint_kinds(c) if kinds is None else kinds, c.axis, c.placement_rotation, c.placement_translation, c.mass, c.lever,
                c.inertia, np.ascontiguousarray(q, dtype=np.float64), np.ascontiguousarray(qd, dtype=np.float64),
                np.ascontiguousarray(qdd, dtype=np.float64), H, np.asarray(gravity, dtype=np.float64),
                np.zeros(6) if wrench is None else np.asarray(wrench, dtype=np.float64), path,
                np.asarray(wrench_point, dtype=np.float64),
                out["diagonal"], out["coupling"], out["coriolis"], out["gravity"], out["external"], out["total"])


def inertia_and_bias_terms(chain: Chain, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, *, reflected: np.ndarray,
                           H: np.ndarray, gravity: np.ndarray, wrench: np.ndarray | None, wrench_joint: int,
                           wrench_point: np.ndarray, out: dict[str, np.ndarray], kinds: np.ndarray | None = None,
                           unrelated: np.ndarray | None = None,
                           structure: tuple[np.ndarray, np.ndarray] | None = None) -> None:
    """:func:`bias_terms` with H computed in the same compiled pass (fixed base), into ``H`` ``(k, n, n)``.

    ``H`` is the batched CRBA's (:mod:`inertia_study.dynamics.backends.batched`) plus ``reflected``
    ``(n,)`` (the rotors, link side) on its diagonal, as
    :func:`~inertia_study.dynamics.inertia.inertia_function` gives it, and the torque parts are
    :func:`bias_terms`' of that H: the same numbers as the two routes one after the other (the
    same operations in the same order), with the kinematics' cosines and sines taken once, for
    :data:`~inertia_study.dynamics.lanes.LANES` samples at a time in vector instructions
    (:mod:`inertia_study.dynamics.lanes`). ``unrelated``, ``structure``: :func:`~inertia_study.dynamics.backends.batched.unrelated_pairs`
    and :func:`~inertia_study.dynamics.backends.batched.chain_structure` of the chain, when the
    caller keeps them.
    """
    c = chain
    path = chain_path(c, -1 if wrench is None else int(wrench_joint))
    inertia_and_bias_lanes(
        c.parent, joint_kinds(c) if kinds is None else kinds, c.axis, c.placement_rotation, c.placement_translation,
        c.mass, c.lever, c.inertia, np.ascontiguousarray(q, dtype=np.float64), np.ascontiguousarray(qd, dtype=np.float64),
        np.ascontiguousarray(qdd, dtype=np.float64), H, np.asarray(gravity, dtype=np.float64),
        np.zeros(6) if wrench is None else np.asarray(wrench, dtype=np.float64), path,
        np.asarray(wrench_point, dtype=np.float64),
        out["diagonal"], out["coupling"], out["coriolis"], out["gravity"], out["external"], out["total"], c.prismatic,
        unrelated_pairs(c.parent) if unrelated is None else unrelated, np.asarray(reflected, dtype=np.float64),
        *(chain_structure(c) if structure is None else structure))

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

The kernel (:mod:`inertia_study.dynamics.lanes`, 32 samples side by side, in parallel over
the cores) works in each joint's frame: angular velocities and velocity-product accelerations
from the base out, ``omega_j = E omega_parent + u_j qd_j``; each body's force ``f = m a_c`` and
moment about the frame's origin ``c x f + I alpha + omega x I omega``; forces carried back
from the leaves to the root, ``tau_j = u_j . n_j`` (``u_j . f_j`` for a prismatic joint);
gravity as a second set of forces in the same passes, from the base accelerating at ``-g0``;
the wrench carried along the path from the tool to the base.
"""

from __future__ import annotations

import numpy as np

from inertia_study.dynamics.backends.batched import chain_structure, unrelated_pairs
from inertia_study.dynamics.backends.chain import Chain
from inertia_study.dynamics.lanes import GENERIC, PRISMATIC, inertia_and_bias_lanes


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
    inertia_and_bias_lanes(
        c.parent, joint_kinds(c) if kinds is None else kinds, c.axis, c.placement_rotation, c.placement_translation,
        c.mass, c.lever, c.inertia, np.ascontiguousarray(q, dtype=np.float64), np.ascontiguousarray(qd, dtype=np.float64),
        np.ascontiguousarray(qdd, dtype=np.float64), np.ascontiguousarray(H, dtype=np.float64),
        np.asarray(gravity, dtype=np.float64), np.zeros(6) if wrench is None else np.asarray(wrench, dtype=np.float64),
        path, np.asarray(wrench_point, dtype=np.float64),
        out["diagonal"], out["coupling"], out["coriolis"], out["gravity"], out["external"], out["total"], c.prismatic,
        np.zeros((0, 2), dtype=np.int64), np.zeros(c.n), *chain_structure(c, general=True), False)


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
        *(chain_structure(c) if structure is None else structure), True)

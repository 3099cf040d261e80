"""The robot's rigid-body dynamics compiled with numba: forward and inverse dynamics, tool position.

One sample at a time, for the closed-loop simulator's inner loop (a Python call to
``pin.aba`` costs about 3 us plus the interpreter's overhead, four times per integration
step). Featherstone's articulated-body algorithm (ABA) and recursive Newton-Euler (RNEA) in
body coordinates, spatial vectors ordered (angular, linear), on the arrays of
:class:`~inertia_study.dynamics.backends.chain.Chain` (revolute and prismatic joints of any
fixed axis, serial chains and trees, fixed base). For joint j with parent p, placement
``(R0, p0)`` and the joint's own motion ``Rj(q)`` (revolute) or ``a q`` (prismatic):

* ``^pR_j = R0 Rj``, ``^pP_j = p0 (+ R0 a q)``; the motion transform p -> j is
  ``X = [[E, 0], [-E [r]x, E]]`` with ``E = ^pR_j^T`` and ``r = ^pP_j``;
* ``S_j = (a, 0)`` (revolute) or ``(0, a)`` (prismatic), constant in frame j;
* the body's spatial inertia about the joint origin ``[[Ic + m [c]x [c]x^T, m [c]x], [m [c]x^T, m E]]``.

Rotor inertia enters as Pinocchio's ``armature`` does: ``J_m r^2`` added to ``D_j = S^T I^A S``
(ABA) and ``armature qdd`` to the joint torque (RNEA); no gyroscopic rotor coupling, as in
:mod:`inertia_study.dynamics.inertia`. Gravity is a base acceleration ``a_0 = -g``. Tests
compare every kernel with Pinocchio (``pin.aba``, ``pin.rnea`` on a copy of the model with
``armature = J_m r^2``, ``pin.updateFramePlacements``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from inertia_study.dynamics.backends.chain import chain_from_model, is_floating
from inertia_study.errors import InertiaStudyError, UnsupportedModel
from inertia_study.model.robot import Robot

TOOL_FRAME = "tool"  # the frame whose origin is the tool point, when the model has one


class SimulationError(InertiaStudyError, ValueError):
    """A simulation request that cannot be met (period, model, controller, reference)."""


@dataclass(frozen=True)
class RigidModel:
    """The arrays the kernels take (SI units, joint order).

    Attributes:
        parent: ``(n,)`` parent joint, -1 on the base.
        prismatic: ``(n,)`` 1 for a prismatic joint.
        axis: ``(n, 3)`` joint axis in the joint frame.
        rotation, translation: ``(n, 3, 3)``, ``(n, 3)`` placement of each joint frame in its parent's.
        body: ``(n, 6, 6)`` spatial inertia of the bodies on each joint, about its origin.
        armature: ``(n,)`` reflected rotor inertia ``J_m r^2`` [kg m^2 or kg], link side.
        gravity: ``(6,)`` base acceleration ``-g`` as a spatial vector.
        tool_joint: the joint carrying the tool point; ``tool_offset`` ``(3,)`` its position in that joint's frame [m].
        tool_name: the frame the tool point is the origin of.

    """

    parent: np.ndarray
    prismatic: np.ndarray
    axis: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    body: np.ndarray
    armature: np.ndarray
    gravity: np.ndarray
    tool_joint: int
    tool_offset: np.ndarray
    tool_name: str

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.parent)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                              np.ndarray]:
        """The arrays in the order the kernels take them."""
        return (self.parent, self.prismatic, self.axis, self.rotation, self.translation, self.body,
                self.armature, self.gravity)


def spatial_inertia(mass: float, lever: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """``(6, 6)`` spatial inertia about the frame origin of a body with centre of mass ``lever``."""
    c = np.asarray(lever, dtype=float)
    cx = np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])
    out = np.zeros((6, 6))
    out[:3, :3] = inertia + mass * cx @ cx.T
    out[:3, 3:] = mass * cx
    out[3:, :3] = mass * cx.T
    out[3:, 3:] = mass * np.eye(3)
    return out


def rigid_model(robot: Robot, *, rotors: bool = True, tool: str | None = None) -> RigidModel:
    """The kernels' arrays for ``robot`` (fixed base only), rotors reflected unless ``rotors`` is False.

    ``tool``: the frame whose origin is the tool point; default the frame named ``tool``,
    else the model's last frame.
    """
    model = robot.model
    if is_floating(model):
        raise UnsupportedModel(f"robot {robot.name!r} has a floating base: the closed-loop simulation is for fixed-base arms")
    chain = chain_from_model(model)
    body = np.array([spatial_inertia(m, c, inertia) for m, c, inertia in
                     zip(chain.mass, chain.lever, chain.inertia, strict=True)]).reshape(-1, 6, 6)
    gravity = np.zeros(6)
    gravity[3:] = -np.asarray(model.gravity.linear, dtype=float)
    names = [frame.name for frame in model.frames]
    name = tool or (TOOL_FRAME if TOOL_FRAME in names else names[-1])
    if name not in names:
        raise SimulationError(f"{{tool}} frame {name!r} is not in the model (frames: {', '.join(names)})",
                              parameters=("tool",))
    frame = model.frames[model.getFrameId(name)]
    joint = int(frame.parentJoint) - 1
    offset = np.asarray(frame.placement.translation, dtype=float).copy()
    if joint < 0:  # a frame on the base does not move
        joint, offset = -1, np.asarray(frame.placement.translation, dtype=float).copy()
    armature = robot.drives.reflected_inertia.astype(float) if rotors else np.zeros(robot.n)
    return RigidModel(chain.parent, chain.prismatic, chain.axis, chain.placement_rotation,
                      chain.placement_translation, body, armature, gravity, joint, offset, name)


@njit(cache=True, inline="always")
def _joint_transform(j, qj, prismatic, axis, rotation, translation, E, r):
    """``E = (^pR_j)^T`` and ``r = ^pP_j`` of joint j at coordinate ``qj``."""
    x, y, z = axis[j, 0], axis[j, 1], axis[j, 2]
    if prismatic[j]:
        for a in range(3):
            for b in range(3):
                E[b, a] = rotation[j, a, b]
            r[a] = translation[j, a] + (rotation[j, a, 0] * x + rotation[j, a, 1] * y + rotation[j, a, 2] * z) * qj
        return
    c = np.cos(qj)
    s = np.sin(qj)
    k = 1.0 - c
    q00, q01, q02 = c + k * x * x, k * x * y - s * z, k * x * z + s * y
    q10, q11, q12 = k * y * x + s * z, c + k * y * y, k * y * z - s * x
    q20, q21, q22 = k * z * x - s * y, k * z * y + s * x, c + k * z * z
    for a in range(3):
        R0, R1, R2 = rotation[j, a, 0], rotation[j, a, 1], rotation[j, a, 2]
        E[0, a] = R0 * q00 + R1 * q10 + R2 * q20
        E[1, a] = R0 * q01 + R1 * q11 + R2 * q21
        E[2, a] = R0 * q02 + R1 * q12 + R2 * q22
        r[a] = translation[j, a]


@njit(cache=True, inline="always")
def _motion(E, r, m, out):
    """``out = X m`` for a motion vector m (angular, linear) of the parent's frame."""
    w0, w1, w2 = m[0], m[1], m[2]
    v0 = m[3] - (r[1] * w2 - r[2] * w1)
    v1 = m[4] - (r[2] * w0 - r[0] * w2)
    v2 = m[5] - (r[0] * w1 - r[1] * w0)
    for a in range(3):
        out[a] = E[a, 0] * w0 + E[a, 1] * w1 + E[a, 2] * w2
        out[3 + a] = E[a, 0] * v0 + E[a, 1] * v1 + E[a, 2] * v2


@njit(cache=True, inline="always")
def _force_add(E, r, f, out):
    """``out += X^T f`` for a force f (moment, force) of the child's frame, into the parent's."""
    f0 = E[0, 0] * f[3] + E[1, 0] * f[4] + E[2, 0] * f[5]
    f1 = E[0, 1] * f[3] + E[1, 1] * f[4] + E[2, 1] * f[5]
    f2 = E[0, 2] * f[3] + E[1, 2] * f[4] + E[2, 2] * f[5]
    out[0] += E[0, 0] * f[0] + E[1, 0] * f[1] + E[2, 0] * f[2] + r[1] * f2 - r[2] * f1
    out[1] += E[0, 1] * f[0] + E[1, 1] * f[1] + E[2, 1] * f[2] + r[2] * f0 - r[0] * f2
    out[2] += E[0, 2] * f[0] + E[1, 2] * f[1] + E[2, 2] * f[2] + r[0] * f1 - r[1] * f0
    out[3] += f0
    out[4] += f1
    out[5] += f2


@njit(cache=True, inline="always")
def _cross_motion(v, m, out):
    """``out = v x m`` (spatial cross product of motion vectors)."""
    out[0] = v[1] * m[2] - v[2] * m[1]
    out[1] = v[2] * m[0] - v[0] * m[2]
    out[2] = v[0] * m[1] - v[1] * m[0]
    out[3] = v[1] * m[5] - v[2] * m[4] + v[4] * m[2] - v[5] * m[1]
    out[4] = v[2] * m[3] - v[0] * m[5] + v[5] * m[0] - v[3] * m[2]
    out[5] = v[0] * m[4] - v[1] * m[3] + v[3] * m[1] - v[4] * m[0]


@njit(cache=True, inline="always")
def _cross_force(v, f, out):
    """``out = v x* f`` (spatial cross product of a motion with a force)."""
    out[0] = v[1] * f[2] - v[2] * f[1] + v[4] * f[5] - v[5] * f[4]
    out[1] = v[2] * f[0] - v[0] * f[2] + v[5] * f[3] - v[3] * f[5]
    out[2] = v[0] * f[1] - v[1] * f[0] + v[3] * f[4] - v[4] * f[3]
    out[3] = v[1] * f[5] - v[2] * f[4]
    out[4] = v[2] * f[3] - v[0] * f[5]
    out[5] = v[0] * f[4] - v[1] * f[3]


@njit(cache=True, inline="always")
def _subspace(j, prismatic, axis, S):
    for a in range(6):
        S[a] = 0.0
    o = 3 if prismatic[j] else 0
    S[o] = axis[j, 0]
    S[o + 1] = axis[j, 1]
    S[o + 2] = axis[j, 2]


@njit(cache=True)
def aba(q, qd, tau, parent, prismatic, axis, rotation, translation, body, armature, gravity, qdd, work):
    """Forward dynamics: ``qdd`` ``(n,)`` of torques ``tau`` at state ``(q, qd)``.

    ``work`` is scratch from :func:`aba_work` (no allocation per call).
    """
    n = q.shape[0]
    E, r, S, v, c, IA, pA, U, a, tmp, tmp2, X, Y = work
    D = tmp2[:, 0]
    u = tmp2[:, 1]
    for j in range(n):
        _joint_transform(j, q[j], prismatic, axis, rotation, translation, E[j], r[j])
        _subspace(j, prismatic, axis, S[j])
        p = parent[j]
        if p >= 0:
            _motion(E[j], r[j], v[p], v[j])
        else:
            for k in range(6):
                v[j, k] = 0.0
        for k in range(6):
            tmp[j, k] = S[j, k] * qd[j]
            v[j, k] += tmp[j, k]
        _cross_motion(v[j], tmp[j], c[j])
        for a0 in range(6):
            acc = 0.0
            for b0 in range(6):
                IA[j, a0, b0] = body[j, a0, b0]
                acc += body[j, a0, b0] * v[j, b0]
            tmp[j, a0] = acc
        _cross_force(v[j], tmp[j], pA[j])
    for j in range(n - 1, -1, -1):
        d = armature[j]
        uj = tau[j]
        o = 3 if prismatic[j] else 0  # S is zero outside its angular (revolute) or linear (prismatic) half
        s0, s1, s2 = axis[j, 0], axis[j, 1], axis[j, 2]
        for a0 in range(6):
            U[j, a0] = IA[j, a0, o] * s0 + IA[j, a0, o + 1] * s1 + IA[j, a0, o + 2] * s2
        d += U[j, o] * s0 + U[j, o + 1] * s1 + U[j, o + 2] * s2
        uj -= pA[j, o] * s0 + pA[j, o + 1] * s1 + pA[j, o + 2] * s2
        D[j] = d
        u[j] = uj
        p = parent[j]
        if p < 0:
            continue
        # Ia = IA - U U^T / D (in place), pa = pA + Ia c + U u / D
        for a0 in range(6):
            for b0 in range(6):
                IA[j, a0, b0] -= U[j, a0] * U[j, b0] / d
        for a0 in range(6):
            acc = pA[j, a0] + U[j, a0] * uj / d
            for b0 in range(6):
                acc += IA[j, a0, b0] * c[j, b0]
            tmp[j, a0] = acc
        _force_add(E[j], r[j], tmp[j], pA[p])
        _inertia_add(E[j], r[j], IA[j], X, Y, IA[p])
    for j in range(n):
        p = parent[j]
        if p >= 0:
            _motion(E[j], r[j], a[p], tmp[j])
        else:
            _motion(E[j], r[j], gravity, tmp[j])
        acc = u[j]
        for k in range(6):
            tmp[j, k] += c[j, k]
            acc -= U[j, k] * tmp[j, k]
        qdd[j] = acc / D[j]
        for k in range(6):
            a[j, k] = tmp[j, k] + S[j, k] * qdd[j]


@njit(cache=True, inline="always")
def _inertia_add(E, r, Ia, X, Y, out):
    """``out += X^T Ia X`` for the motion transform ``X = rot(E) xlt(r)``, by 3 x 3 blocks.

    With ``Ia = [[A, B], [B^T, C]]`` rotated to ``A1 = E^T A E`` (likewise B1, C1) and
    ``D = [r]x C1``: ``C2 = C1``, ``B2 = B1 + D``, ``A2 = A1 + [r]x B1^T - B2 [r]x``: about
    half the work of the 6 x 6 products. ``X``, ``Y`` are 6 x 6 scratch.
    """
    for a0 in range(3):  # Y = blocks times E
        for b0 in range(3):
            Y[a0, b0] = Ia[a0, 0] * E[0, b0] + Ia[a0, 1] * E[1, b0] + Ia[a0, 2] * E[2, b0]
            Y[a0, 3 + b0] = Ia[a0, 3] * E[0, b0] + Ia[a0, 4] * E[1, b0] + Ia[a0, 5] * E[2, b0]
            Y[3 + a0, 3 + b0] = Ia[3 + a0, 3] * E[0, b0] + Ia[3 + a0, 4] * E[1, b0] + Ia[3 + a0, 5] * E[2, b0]
    for a0 in range(3):  # X = E^T Y: A1, B1, C1
        for b0 in range(3):
            X[a0, b0] = E[0, a0] * Y[0, b0] + E[1, a0] * Y[1, b0] + E[2, a0] * Y[2, b0]
            X[a0, 3 + b0] = E[0, a0] * Y[0, 3 + b0] + E[1, a0] * Y[1, 3 + b0] + E[2, a0] * Y[2, 3 + b0]
            X[3 + a0, 3 + b0] = E[0, a0] * Y[3, 3 + b0] + E[1, a0] * Y[4, 3 + b0] + E[2, a0] * Y[5, 3 + b0]
    r0, r1, r2 = r[0], r[1], r[2]
    for b0 in range(3):  # B2 = B1 + r x (columns of C1), into Y[:3, 3:]
        c0, c1, c2 = X[3, 3 + b0], X[4, 3 + b0], X[5, 3 + b0]
        Y[0, 3 + b0] = X[0, 3 + b0] + r1 * c2 - r2 * c1
        Y[1, 3 + b0] = X[1, 3 + b0] + r2 * c0 - r0 * c2
        Y[2, 3 + b0] = X[2, 3 + b0] + r0 * c1 - r1 * c0
    for a0 in range(3):
        # row a0 of B2 [r]x is (row a0 of B2) x r; column b of [r]x B1^T is r x (row b of B1)
        u0, u1, u2 = Y[a0, 3], Y[a0, 4], Y[a0, 5]
        m0, m1, m2 = u1 * r2 - u2 * r1, u2 * r0 - u0 * r2, u0 * r1 - u1 * r0
        for b0 in range(3):
            w0, w1, w2 = X[b0, 3], X[b0, 4], X[b0, 5]
            if a0 == 0:
                rb = r1 * w2 - r2 * w1
            elif a0 == 1:
                rb = r2 * w0 - r0 * w2
            else:
                rb = r0 * w1 - r1 * w0
            mb = m0 if b0 == 0 else (m1 if b0 == 1 else m2)
            out[a0, b0] += X[a0, b0] + rb - mb
            out[a0, 3 + b0] += Y[a0, 3 + b0]
            out[3 + b0, a0] += Y[a0, 3 + b0]
            out[3 + a0, 3 + b0] += X[3 + a0, 3 + b0]


def aba_work(n: int) -> tuple:
    """Scratch arrays for :func:`aba` and :func:`rnea` of an n-joint model."""
    return (np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6)),
            np.zeros((n, 6, 6)), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6)),
            np.zeros((n, 2)), np.zeros((6, 6)), np.zeros((6, 6)))


@njit(cache=True)
def rnea(q, qd, qdd, parent, prismatic, axis, rotation, translation, body, armature, gravity, tau, work):
    """Inverse dynamics: ``tau`` ``(n,)`` giving ``qdd`` at ``(q, qd)`` (gravity included)."""
    n = q.shape[0]
    E, r, S, v, c, IA, f, U, a, tmp, tmp2, X, Y = work
    for j in range(n):
        _joint_transform(j, q[j], prismatic, axis, rotation, translation, E[j], r[j])
        _subspace(j, prismatic, axis, S[j])
        p = parent[j]
        if p >= 0:
            _motion(E[j], r[j], v[p], v[j])
            _motion(E[j], r[j], a[p], a[j])
        else:
            for k in range(6):
                v[j, k] = 0.0
            _motion(E[j], r[j], gravity, a[j])
        for k in range(6):
            tmp[j, k] = S[j, k] * qd[j]
            v[j, k] += tmp[j, k]
        _cross_motion(v[j], tmp[j], c[j])
        for k in range(6):
            a[j, k] += c[j, k] + S[j, k] * qdd[j]
        for a0 in range(6):
            acc = 0.0
            acc2 = 0.0
            for b0 in range(6):
                acc += body[j, a0, b0] * a[j, b0]
                acc2 += body[j, a0, b0] * v[j, b0]
            f[j, a0] = acc
            tmp[j, a0] = acc2
        _cross_force(v[j], tmp[j], U[j])
        for k in range(6):
            f[j, k] += U[j, k]
    for j in range(n - 1, -1, -1):
        acc = armature[j] * qdd[j]
        for k in range(6):
            acc += S[j, k] * f[j, k]
        tau[j] = acc
        p = parent[j]
        if p >= 0:
            _force_add(E[j], r[j], f[j], f[p])


@njit(cache=True)
def rnea_batch(q, qd, qdd, parent, prismatic, axis, rotation, translation, body, armature, gravity, tau):
    """:func:`rnea` at every sample of ``(T, n)`` arrays into ``tau`` ``(T, n)``."""
    n = q.shape[1]
    work = (np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6)),
            np.zeros((n, 6, 6)), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6)),
            np.zeros((n, 2)), np.zeros((6, 6)), np.zeros((6, 6)))
    for t in range(q.shape[0]):
        rnea(q[t], qd[t], qdd[t], parent, prismatic, axis, rotation, translation, body, armature, gravity, tau[t], work)


@njit(cache=True)
def tool_positions(q, parent, prismatic, axis, rotation, translation, tool_joint, tool_offset, out):
    """Base-frame position ``out`` ``(T, 3)`` [m] of the tool point at every sample of ``q`` ``(T, n)``."""
    n = q.shape[1]
    R = np.zeros((n, 3, 3))
    P = np.zeros((n, 3))
    E = np.zeros((3, 3))
    r = np.zeros(3)
    for t in range(q.shape[0]):
        for j in range(n):
            _joint_transform(j, q[t, j], prismatic, axis, rotation, translation, E, r)
            p = parent[j]
            for a0 in range(3):
                for b0 in range(3):  # ^0R_j = ^0R_p ^pR_j, ^pR_j = E^T
                    acc = 0.0
                    for k in range(3):
                        acc += (R[p, a0, k] if p >= 0 else (1.0 if a0 == k else 0.0)) * E[b0, k]
                    R[j, a0, b0] = acc
                acc = P[p, a0] if p >= 0 else 0.0
                for k in range(3):
                    acc += (R[p, a0, k] if p >= 0 else (1.0 if a0 == k else 0.0)) * r[k]
                P[j, a0] = acc
        for a0 in range(3):
            if tool_joint < 0:
                out[t, a0] = tool_offset[a0]
                continue
            acc = P[tool_joint, a0]
            for k in range(3):
                acc += R[tool_joint, a0, k] * tool_offset[k]
            out[t, a0] = acc


def tool_path(model: RigidModel, q: np.ndarray) -> np.ndarray:
    """Tool-point positions ``(T, 3)`` [m] in the base frame along ``q`` ``(T, n)``."""
    out = np.empty((len(q), 3))
    tool_positions(np.ascontiguousarray(q, dtype=float), model.parent, model.prismatic, model.axis, model.rotation,
                   model.translation, model.tool_joint, model.tool_offset, out)
    return out


def inverse_dynamics(model: RigidModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """Joint torques ``(T, n)`` [N m or N, link side] of the motion ``(q, qd, qdd)`` ``(T, n)`` each."""
    tau = np.empty((len(q), model.n))
    q, qd, qdd = (np.ascontiguousarray(x, dtype=float) for x in (q, qd, qdd))
    rnea_batch(q, qd, qdd, *model.arrays(), tau)
    return tau


def forward_dynamics(model: RigidModel, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Accelerations ``(n,)`` of one state: a convenience around :func:`aba` (tests, references)."""
    qdd = np.empty(model.n)
    aba(np.asarray(q, dtype=float), np.asarray(qd, dtype=float), np.asarray(tau, dtype=float), *model.arrays(),
        qdd, aba_work(model.n))
    return qdd

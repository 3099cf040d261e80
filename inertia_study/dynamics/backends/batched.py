"""Composite-rigid-body algorithm compiled with numba and batched over time.

The same algorithm as Pinocchio's CRBA (Featherstone's composite rigid bodies), written in
world coordinates so that the composite inertias add without transforms: for every joint j,
with motion subspace ``S_j = (v_j, w_j)`` (velocity of the world origin and angular velocity
per unit joint rate) and composite spatial inertia ``Ic_j`` of the subtree it carries,

    F_j = Ic_j S_j = (M v + w x h,  h x v + Ibar w),     H_ij = S_i . F_j  (i ancestor of j)

with ``M`` the subtree mass, ``h`` its first mass moment and ``Ibar`` its rotational inertia,
all about the world origin. Samples are independent, so they run in parallel over the cores.

Floating base: the world frame is the base frame (H of a free-flying robot does not depend
on the base pose when the base twist is taken in the base frame, Pinocchio's convention), so
``A11`` is the composite of every body with the base's own, ``[[M E, -[h]x], [[h]x, Ibar]]``,
and column j of ``A12`` is ``F_j``; the base axes come first.
"""

from __future__ import annotations

import sys

import numba
import numpy as np
from numba import njit, prange

from inertia_study.dynamics import opcount
from inertia_study.dynamics.backends.chain import Chain, chain_from_model
from inertia_study.dynamics.opcount import Operations

BLOCK = 256  # samples per parallel task; scratch arrays are allocated once per block


def sincos(x):
    """``(sin x, cos x)``; in compiled code C's ``sincos`` (glibc) where there is one.

    One call gives both for about the price of one of ``np.sin``/``np.cos`` (146 against 199 ns
    for a six-joint sample here), the same numbers as the two (glibc computes them with the same
    reduction and polynomials). Linked by name, so numba caches the kernels that call it; run
    as Python (the operation counts), it is the two numpy calls.
    """
    return np.sin(x), np.cos(x)


def _compiled_sincos() -> None:
    from numba import types
    from numba.extending import intrinsic, overload

    if not sys.platform.startswith("linux"):
        @overload(sincos, inline="always")
        def _numpy(x):
            return lambda x: (np.sin(x), np.cos(x))
        return

    from llvmlite import ir  # type: ignore[import-untyped]
    from numba.core import cgutils

    @intrinsic
    def _libm(typingctx, x):
        signature = types.UniTuple(types.float64, 2)(types.float64)

        def codegen(context, builder, sig, args):
            double = ir.DoubleType()
            function = cgutils.get_or_insert_function(
                builder.module, ir.FunctionType(ir.VoidType(), [double, double.as_pointer(), double.as_pointer()]), "sincos")
            sine, cosine = cgutils.alloca_once(builder, double), cgutils.alloca_once(builder, double)
            builder.call(function, [args[0], sine, cosine])
            return context.make_tuple(builder, sig.return_type, [builder.load(sine), builder.load(cosine)])

        return signature, codegen

    @overload(sincos, inline="always")
    def _glibc(x):
        return lambda x: _libm(x)


_compiled_sincos()


@njit(cache=True, fastmath=False, inline="always")
def axis_rotation(u, angle, out):
    """Rodrigues: ``out`` = R = E + s [u]x + (1 - c) [u]x^2, the turn by ``angle`` about the unit ``u`` (compiled)."""
    s, c = sincos(angle)
    axis_rotation_cs(u, c, s, out)


@njit(cache=True, fastmath=False, inline="always")
def axis_rotation_cs(u, c, s, out):
    """:func:`axis_rotation` given the angle's cosine ``c`` and sine ``s`` (a kernel that needs them too takes them once)."""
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


@njit(cache=True, inline="always")
def other_axes(a):
    """The two axes besides ``a`` (0, 1 or 2), in order: where a rotation about ``a`` is not 0 or 1 (compiled)."""
    return (1, 2) if a == 0 else ((0, 2) if a == 1 else (0, 1))


@njit(cache=True, inline="always")
def crba_scratch(n):
    """The scratch of :func:`crba_sample` for ``n`` joints, allocated once per block of samples (compiled).

    ``R``, ``P``: world pose of joint j at j + 1, index 0 the base (identity, origin); then
    ``Sv``, ``Sw``, ``M``, ``Hm``, ``Ib``, ``A``.
    """
    R = np.zeros((n + 1, 3, 3))
    P = np.zeros((n + 1, 3))
    R[0, 0, 0] = 1.0
    R[0, 1, 1] = 1.0
    R[0, 2, 2] = 1.0
    return R, P, np.empty((n, 3)), np.empty((n, 3)), np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((3, 3))


@njit(cache=True, parallel=True, nogil=True)
def _crba_batch(parent, prismatic, axis, prot, ptra, mass, lever, inertia, unrelated, q, out,
                base_mass, base_lever, base_inertia, floating, perm, along):
    n = parent.shape[0]
    T = q.shape[0]
    blocks = (T + BLOCK - 1) // BLOCK
    for b in prange(blocks):
        R, P, Sv, Sw, M, Hm, Ib, A = crba_scratch(n)
        Qr = np.empty((n, 3, 3))
        for t in range(b * BLOCK, min(T, (b + 1) * BLOCK)):
            for j in range(n):
                if not prismatic[j]:
                    axis_rotation(axis[j], q[t, j], Qr[j])
            crba_sample(parent, prismatic, axis, prot, ptra, mass, lever, inertia, unrelated, q[t], Qr, out[t], R, P, Sv,
                        Sw, M, Hm, Ib, A, base_mass, base_lever, base_inertia, floating, perm, along)


@njit(cache=True, inline="always")
def crba_sample(parent, prismatic, axis, prot, ptra, mass, lever, inertia, unrelated, q, Qr, out, R, P, Sv, Sw, M, Hm,
                Ib, A, base_mass, base_lever, base_inertia, floating, perm, along):
    """H_rigid of one sample into ``out`` ``(size, size)`` at joint coordinates ``q`` ``(n,)``.

    ``Qr[j]`` is the rotation of each revolute joint j (:func:`axis_rotation`, filled by the
    caller); ``perm`` and ``along`` are :func:`chain_structure`'s (the products by 0 and +-1
    it finds are skipped: the same numbers); the rest is scratch. The body of :func:`_crba_batch`, shared with the kernel that computes H and the joint torques in one
    pass (:mod:`inertia_study.dynamics.rnea`).
    """
    n = parent.shape[0]
    o = 6 if floating else 0  # the base axes come first
    for j in range(n):
        p = parent[j] + 1
        w = j + 1
        # A = R_parent @ placement rotation; P_j = P_parent + R_parent @ placement translation
        for r in range(3):
            if perm[j, 0] >= 0:  # a signed permutation: each column of A is one of R_parent's, signed
                for c in range(3):
                    A[r, c] = R[p, r, perm[j, c]] * prot[j, perm[j, c], c]
            else:
                for c in range(3):
                    acc = 0.0
                    for k in range(3):
                        acc += R[p, r, k] * prot[j, k, c]
                    A[r, c] = acc
            acc = P[p, r]
            for k in range(3):
                acc += R[p, r, k] * ptra[j, k]
            P[w, r] = acc
        a = along[j]
        if a >= 0:  # the axis is the frame's x, y or z: the world axis is that column of A
            uw0, uw1, uw2 = A[0, a], A[1, a], A[2, a]
        else:
            uw0 = A[0, 0] * axis[j, 0] + A[0, 1] * axis[j, 1] + A[0, 2] * axis[j, 2]
            uw1 = A[1, 0] * axis[j, 0] + A[1, 1] * axis[j, 1] + A[1, 2] * axis[j, 2]
            uw2 = A[2, 0] * axis[j, 0] + A[2, 1] * axis[j, 1] + A[2, 2] * axis[j, 2]
        if prismatic[j]:
            for r in range(3):
                for c in range(3):
                    R[w, r, c] = A[r, c]
            P[w, 0] += uw0 * q[j]
            P[w, 1] += uw1 * q[j]
            P[w, 2] += uw2 * q[j]
            Sw[j, 0] = 0.0
            Sw[j, 1] = 0.0
            Sw[j, 2] = 0.0
            Sv[j, 0] = uw0
            Sv[j, 1] = uw1
            Sv[j, 2] = uw2
        else:
            if a >= 0:  # Qr is 0 in row a and column a but for Qr[a, a]: only the products that are not 0
                e, f = other_axes(a)
                for r in range(3):
                    for c in range(3):
                        if c == a:
                            R[w, r, c] = A[r, a] * Qr[j, a, a]
                        else:
                            R[w, r, c] = A[r, e] * Qr[j, e, c] + A[r, f] * Qr[j, f, c]
            else:
                for r in range(3):
                    for c in range(3):
                        R[w, r, c] = A[r, 0] * Qr[j, 0, c] + A[r, 1] * Qr[j, 1, c] + A[r, 2] * Qr[j, 2, c]
            Sw[j, 0] = uw0
            Sw[j, 1] = uw1
            Sw[j, 2] = uw2
            # velocity of the world origin: w x (0 - P_j) = P_j x w
            Sv[j, 0] = P[w, 1] * uw2 - P[w, 2] * uw1
            Sv[j, 1] = P[w, 2] * uw0 - P[w, 0] * uw2
            Sv[j, 2] = P[w, 0] * uw1 - P[w, 1] * uw0
        # the body's spatial inertia about the world origin
        m = mass[j]
        cw0 = P[w, 0] + R[w, 0, 0] * lever[j, 0] + R[w, 0, 1] * lever[j, 1] + R[w, 0, 2] * lever[j, 2]
        cw1 = P[w, 1] + R[w, 1, 0] * lever[j, 0] + R[w, 1, 1] * lever[j, 1] + R[w, 1, 2] * lever[j, 2]
        cw2 = P[w, 2] + R[w, 2, 0] * lever[j, 0] + R[w, 2, 1] * lever[j, 1] + R[w, 2, 2] * lever[j, 2]
        M[j] = m
        Hm[j, 0] = m * cw0
        Hm[j, 1] = m * cw1
        Hm[j, 2] = m * cw2
        for r in range(3):  # A = R I
            for c in range(3):
                A[r, c] = R[w, r, 0] * inertia[j, 0, c] + R[w, r, 1] * inertia[j, 1, c] + R[w, r, 2] * inertia[j, 2, c]
        c2 = cw0 * cw0 + cw1 * cw1 + cw2 * cw2
        for r in range(3):  # Ib = A R^T + m (|c|^2 E - c c^T)
            cr = cw0 if r == 0 else (cw1 if r == 1 else cw2)
            for c in range(3):
                cc = cw0 if c == 0 else (cw1 if c == 1 else cw2)
                val = A[r, 0] * R[w, c, 0] + A[r, 1] * R[w, c, 1] + A[r, 2] * R[w, c, 2]
                val -= m * cr * cc
                if r == c:
                    val += m * c2
                Ib[j, r, c] = val
    for j in range(n - 1, -1, -1):  # composite inertias, leaves to root
        p = parent[j]
        if p >= 0:
            M[p] += M[j]
            for r in range(3):
                Hm[p, r] += Hm[j, r]
                for c in range(3):
                    Ib[p, r, c] += Ib[j, r, c]
    if floating:  # A11: the base body and every composite on it, about the base origin
        _floating_block(parent, M, Hm, Ib, base_mass, base_lever, base_inertia, out)
    for j in range(n):
        v0, v1, v2 = Sv[j, 0], Sv[j, 1], Sv[j, 2]
        w0, w1, w2 = Sw[j, 0], Sw[j, 1], Sw[j, 2]
        h0, h1, h2 = Hm[j, 0], Hm[j, 1], Hm[j, 2]
        L0 = M[j] * v0 + w1 * h2 - w2 * h1
        L1 = M[j] * v1 + w2 * h0 - w0 * h2
        L2 = M[j] * v2 + w0 * h1 - w1 * h0
        K0 = h1 * v2 - h2 * v1 + Ib[j, 0, 0] * w0 + Ib[j, 0, 1] * w1 + Ib[j, 0, 2] * w2
        K1 = h2 * v0 - h0 * v2 + Ib[j, 1, 0] * w0 + Ib[j, 1, 1] * w1 + Ib[j, 1, 2] * w2
        K2 = h0 * v1 - h1 * v0 + Ib[j, 2, 0] * w0 + Ib[j, 2, 1] * w1 + Ib[j, 2, 2] * w2
        i = j
        while i >= 0:
            val = (Sv[i, 0] * L0 + Sv[i, 1] * L1 + Sv[i, 2] * L2
                   + Sw[i, 0] * K0 + Sw[i, 1] * K1 + Sw[i, 2] * K2)
            out[o + i, o + j] = val
            out[o + j, o + i] = val
            i = parent[i]
        if floating:  # A12 column j: the wrench F_j in the base frame
            out[0, o + j], out[1, o + j], out[2, o + j] = L0, L1, L2
            out[3, o + j], out[4, o + j], out[5, o + j] = K0, K1, K2
            for r in range(6):
                out[o + j, r] = out[r, o + j]
    for k in range(unrelated.shape[0]):  # joints on different branches
        out[o + unrelated[k, 0], o + unrelated[k, 1]] = 0.0
        out[o + unrelated[k, 1], o + unrelated[k, 0]] = 0.0


@njit(cache=True)
def _floating_block(parent, M, Hm, Ib, base_mass, base_lever, base_inertia, out):
    """Write A11 into ``out[:6, :6]`` from the root composites and the base body."""
    m = base_mass
    h0, h1, h2 = m * base_lever[0], m * base_lever[1], m * base_lever[2]
    c2 = base_lever[0] ** 2 + base_lever[1] ** 2 + base_lever[2] ** 2
    for r in range(3):
        for c in range(3):
            out[3 + r, 3 + c] = base_inertia[r, c] - m * base_lever[r] * base_lever[c] + (m * c2 if r == c else 0.0)
    for j in range(parent.shape[0]):
        if parent[j] < 0:
            m += M[j]
            h0, h1, h2 = h0 + Hm[j, 0], h1 + Hm[j, 1], h2 + Hm[j, 2]
            for r in range(3):
                for c in range(3):
                    out[3 + r, 3 + c] += Ib[j, r, c]
    for r in range(3):
        for c in range(3):
            out[r, c] = m if r == c else 0.0
    out[0, 3], out[0, 4], out[0, 5] = 0.0, h2, -h1
    out[1, 3], out[1, 4], out[1, 5] = -h2, 0.0, h0
    out[2, 3], out[2, 4], out[2, 5] = h1, -h0, 0.0
    for r in range(3):
        for c in range(3):
            out[3 + r, c] = out[c, 3 + r]


def chain_structure(chain: Chain, *, general: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """What the CRBA kernel need not multiply: ``(perm (n, 3), along (n,))``.

    ``perm[j, c]`` is the row of the one nonzero (+-1) entry in column c of joint j's placement
    rotation when that rotation is a signed permutation (a frame turned by multiples of
    90 degrees, as in URDF arms), else -1 (row 0); ``along[j]`` is 0, 1 or 2 when the joint's
    axis is exactly its frame's x, y or z, else -1. The products with the zeros are left out
    and those with +-1 taken as they are, which gives the same numbers bit for bit (adding an
    exact zero changes no sum). ``general``: every entry -1, the kernel's general path (the
    operation counts are the general kernel's).
    """
    n = chain.n
    perm = np.full((n, 3), -1, dtype=np.int64)
    along = np.full(n, -1, dtype=np.int64)
    if general:
        return perm, along
    for j in range(n):
        rotation = chain.placement_rotation[j]
        nonzero = rotation != 0.0
        if np.all(nonzero.sum(axis=0) == 1) and np.all(nonzero.sum(axis=1) == 1) and np.all(np.abs(rotation[nonzero]) == 1.0):
            perm[j] = np.argmax(nonzero, axis=0)
        for k in range(3):
            if np.array_equal(chain.axis[j], np.eye(3)[k]):
                along[j] = k
    return perm, along


def unrelated_pairs(parent: np.ndarray) -> np.ndarray:
    """``(k, 2)`` pairs ``i < j`` where neither joint carries the other (H_ij = 0)."""
    pairs = []
    for j in range(len(parent)):
        ancestors = set()
        k = parent[j]
        while k >= 0:
            ancestors.add(k)
            k = parent[k]
        pairs += [(i, j) for i in range(j) if i not in ancestors]
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


class BatchedCRBA:
    """Inertia matrices of a chunk of samples at once, compiled and parallel over samples."""

    name = "crba-batched"

    def __init__(self, model) -> None:
        self.chain: Chain = chain_from_model(model)
        self.unrelated = unrelated_pairs(self.chain.parent)
        self.structure = chain_structure(self.chain)

    @property
    def size(self) -> int:
        """Rows of H: the joints, plus 6 for a floating base."""
        return self.chain.n + (6 if self.chain.base is not None else 0)

    def compute(self, q: np.ndarray, out: np.ndarray) -> None:
        """Fill ``out`` ``(T, n, n)`` with H at joint coordinates ``q`` ``(T, n)``.

        For a floating base, ``q`` and H start with the six base axes (the base pose is not
        needed: H does not depend on it).
        """
        c = self.chain
        floating = c.base is not None
        mass, lever, inertia = c.base if c.base is not None else (0.0, np.zeros(3), np.zeros((3, 3)))
        joints = q[:, 6:] if floating else q
        threads = numba.get_num_threads()
        if len(q) <= BLOCK:  # one block runs on one thread; waking the others costs more than the work
            numba.set_num_threads(1)
        try:
            _crba_batch(c.parent, c.prismatic, c.axis, c.placement_rotation, c.placement_translation, c.mass,
                        c.lever, c.inertia, self.unrelated, np.ascontiguousarray(joints, dtype=np.float64), out,
                        float(mass), np.asarray(lever, dtype=float), np.asarray(inertia, dtype=float), floating,
                        *self.structure)
        finally:
            numba.set_num_threads(threads)

    def count_operations(self, q: np.ndarray) -> Operations:
        """Count one sample at ``q`` ``(size,)`` by running the kernel's Python source on counted numbers.

        The general path's count: the products by 0 and +-1 that :func:`chain_structure` lets the
        compiled kernel skip for a robot's frames are counted as the general kernel does them.

        The kernel allocates its own scratch, so numpy's ``empty``/``zeros`` make object arrays while it runs.
        """
        c = self.chain
        floating = c.base is not None
        mass, lever, inertia = c.base if c.base is not None else (0.0, np.zeros(3), np.zeros((3, 3)))
        joints = np.asarray(q, dtype=float)[6:] if floating else np.asarray(q, dtype=float)
        out = opcount.scratch((1, self.size, self.size))
        with opcount.python_mode(sys.modules[__name__], object_numpy=True), opcount.counting() as tally:
            _crba_batch(c.parent, c.prismatic, opcount.counted(c.axis), opcount.counted(c.placement_rotation),
                        opcount.counted(c.placement_translation), opcount.counted(c.mass),
                        opcount.counted(c.lever), opcount.counted(c.inertia), self.unrelated,
                        opcount.counted(joints[None]), out, opcount.Counted(mass), opcount.counted(lever),
                        opcount.counted(inertia), floating, *chain_structure(c, general=True))
        return Operations({"all": tally}, opcount.values(out[0]))

"""H and the joint torques in one compiled pass, samples side by side in SIMD lanes.

The batched CRBA's operations in its order (:func:`~inertia_study.dynamics.backends.batched.crba_sample`,
fixed base), with the rotors on the diagonal, so the same H bit for bit (a test checks it on
arms, and on trees with prismatic and unaligned joints), then the recursive Newton-Euler terms
given that H (:mod:`inertia_study.dynamics.rnea`; or given an H computed elsewhere), the
cosines and sines taken once for both, computed for ``LANES`` samples at once: every
scalar of one sample (a cosine, a rotation's entry, a body's force) becomes a row of
``LANES`` values, one per sample, and every step is a loop over such rows, which the compiler
turns into vector instructions (LLVM's loop vectoriser, four doubles an instruction with
AVX2). Nothing is reordered, fused or reassociated (no fast-math), so each lane rounds as the
scalar code does.

What lets the loops vectorise:

* each step is a function of the rows it reads and writes (views of the scratch, never two
  views of one row where one is written), compiled with every array argument ``noalias``
  (:class:`_NoAlias`), so the compiler needs no run-time overlap checks;
* rows are indexed from 0 within a view, so no index can be negative (numba's wrap-around of
  negative indices would make the addresses non-affine);
* the joint's kind (revolute about its frame's x, y or z, about another axis, prismatic)
  picks a version of the Newton-Euler steps compiled for that kind (``literally``), so their
  loops hold no branch;
* ``LANES`` = 32: with 8 or 16 the compiler unrolls each loop completely before it vectorises
  and then leaves the products scalar (measured on a 3 x 3 rotation product: 8 and 16 lanes as
  fast as the scalar code, 32 lanes 3.3x faster).

The last group of a chunk repeats its last sample in the lanes beyond it, whose results are
not stored. Fixed base only (the floating base keeps the scalar CRBA).
"""

from __future__ import annotations

import numpy as np
from numba import literally, njit, prange
from numba.core.compiler import CompilerBase, DefaultPassBuilder

from inertia_study.dynamics.backends.batched import other_axes, sincos

LANES = 32  # samples computed side by side
GROUPS = 8  # groups of LANES samples per parallel task (256 samples, the scalar kernels' block)
L = LANES
GENERIC, PRISMATIC = 3, -1  # joint kinds beside 0, 1, 2: revolute about the joint frame's x, y, z (rnea.joint_kinds)


class _NoAlias(CompilerBase):
    """numba's nopython pipeline with every array argument marked ``noalias`` (LLVM's ``restrict``).

    True of the steps below: their arguments are distinct rows of the scratch, or read-only.
    """

    def define_pipelines(self):
        self.state.flags.noalias = True
        return [DefaultPassBuilder.define_nopython_pipeline(self.state)]


def _step(function):
    """A step compiled on its own (not inlined by numba, whose inlining copies the IR: the first compilation took twice as long)."""
    return njit(pipeline_class=_NoAlias, cache=True, nogil=True)(function)


@njit(cache=True, inline="always")
def _to_child(prot, j, kind, Q, c, s, x0, x1, x2, ln):
    """``Q^T prot^T x`` in lane ``ln``: a vector of the parent joint's frame in joint j's (``Q`` its rotation rows)."""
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
        return (Q[ln] * y0 + Q[3 * L + ln] * y1 + Q[6 * L + ln] * y2,
                Q[L + ln] * y0 + Q[4 * L + ln] * y1 + Q[7 * L + ln] * y2,
                Q[2 * L + ln] * y0 + Q[5 * L + ln] * y1 + Q[8 * L + ln] * y2)
    return y0, y1, y2


@njit(cache=True, inline="always")
def _to_parent(prot, j, kind, Q, c, s, x0, x1, x2, ln):
    """``prot Q x`` in lane ``ln``: a vector of joint j's frame in its parent's."""
    if kind == 2:
        y0, y1, y2 = c * x0 - s * x1, s * x0 + c * x1, x2
    elif kind == 1:
        y0, y1, y2 = c * x0 + s * x2, x1, c * x2 - s * x0
    elif kind == 0:
        y0, y1, y2 = x0, c * x1 - s * x2, s * x1 + c * x2
    elif kind == GENERIC:
        y0 = Q[ln] * x0 + Q[L + ln] * x1 + Q[2 * L + ln] * x2
        y1 = Q[3 * L + ln] * x0 + Q[4 * L + ln] * x1 + Q[5 * L + ln] * x2
        y2 = Q[6 * L + ln] * x0 + Q[7 * L + ln] * x1 + Q[8 * L + ln] * x2
    else:
        y0, y1, y2 = x0, x1, x2
    return (prot[j, 0, 0] * y0 + prot[j, 0, 1] * y1 + prot[j, 0, 2] * y2,
            prot[j, 1, 0] * y0 + prot[j, 1, 1] * y1 + prot[j, 1, 2] * y2,
            prot[j, 2, 0] * y0 + prot[j, 2, 1] * y1 + prot[j, 2, 2] * y2)


@njit(cache=True, inline="always")
def _rotation(axis, j, C, S, Q):
    """Joint j's rotation rows ``Q`` (9 rows: entry (r, c) at row 3 r + c) from its cosines and sines: ``axis_rotation_cs``."""
    x, y, z = axis[j, 0], axis[j, 1], axis[j, 2]
    for ln in range(L):
        c, s = C[ln], S[ln]
        k = 1.0 - c
        Q[ln] = c + k * x * x
        Q[L + ln] = k * x * y - s * z
        Q[2 * L + ln] = k * x * z + s * y
        Q[3 * L + ln] = k * y * x + s * z
        Q[4 * L + ln] = c + k * y * y
        Q[5 * L + ln] = k * y * z - s * x
        Q[6 * L + ln] = k * z * x - s * y
        Q[7 * L + ln] = k * z * y + s * x
        Q[8 * L + ln] = c + k * z * z


@_step
def _crba_joint(prismatic, axis, prot, ptra, mass, lever, inertia, perm, along, j, qj, Qr, Rp, Pp, Rw, Pw, Sv, Sw, Hm,
                Ib, A, U):
    """Joint j's step of :func:`~inertia_study.dynamics.backends.batched.crba_sample`'s forward loop.

    From its parent's world pose (``Rp``, ``Pp``) its own (``Rw``, ``Pw``), its motion
    subspace (``Sv``, ``Sw``) and its body's first moment ``Hm`` and inertia ``Ib`` about the
    world origin; ``A``, ``U`` scratch.
    """
    for r in range(3):  # A = R_parent @ placement rotation; P_j = P_parent + R_parent @ placement translation
        if perm[j, 0] >= 0:
            for c in range(3):
                pc = perm[j, c]
                pv = prot[j, pc, c]
                for ln in range(L):
                    A[(3 * r + c) * L + ln] = Rp[(3 * r + pc) * L + ln] * pv
        else:
            for c in range(3):
                p0, p1, p2 = prot[j, 0, c], prot[j, 1, c], prot[j, 2, c]
                for ln in range(L):
                    acc = 0.0
                    acc += Rp[3 * r * L + ln] * p0
                    acc += Rp[(3 * r + 1) * L + ln] * p1
                    acc += Rp[(3 * r + 2) * L + ln] * p2
                    A[(3 * r + c) * L + ln] = acc
        t0, t1, t2 = ptra[j, 0], ptra[j, 1], ptra[j, 2]
        for ln in range(L):
            acc = Pp[r * L + ln]
            acc += Rp[3 * r * L + ln] * t0
            acc += Rp[(3 * r + 1) * L + ln] * t1
            acc += Rp[(3 * r + 2) * L + ln] * t2
            Pw[r * L + ln] = acc
    a = along[j]
    if a >= 0:  # the axis is the frame's x, y or z: the world axis is that column of A
        for r in range(3):
            for ln in range(L):
                U[r * L + ln] = A[(3 * r + a) * L + ln]
    else:
        x0, x1, x2 = axis[j, 0], axis[j, 1], axis[j, 2]
        for r in range(3):
            for ln in range(L):
                U[r * L + ln] = A[3 * r * L + ln] * x0 + A[(3 * r + 1) * L + ln] * x1 + A[(3 * r + 2) * L + ln] * x2
    if prismatic[j]:
        for k in range(9):
            for ln in range(L):
                Rw[k * L + ln] = A[k * L + ln]
        for r in range(3):
            for ln in range(L):
                Pw[r * L + ln] += U[r * L + ln] * qj[ln]
                Sw[r * L + ln] = 0.0
                Sv[r * L + ln] = U[r * L + ln]
    else:
        if a >= 0:  # Qr[a, a] alone in row and column a: the products with the other axes e, f only
            e, f = other_axes(a)
            for c in range(3):
                for r in range(3):
                    if c == a:
                        for ln in range(L):
                            Rw[(3 * r + c) * L + ln] = A[(3 * r + a) * L + ln] * Qr[(3 * a + a) * L + ln]
                    else:
                        for ln in range(L):
                            Rw[(3 * r + c) * L + ln] = (A[(3 * r + e) * L + ln] * Qr[(3 * e + c) * L + ln]
                                                        + A[(3 * r + f) * L + ln] * Qr[(3 * f + c) * L + ln])
        else:
            for r in range(3):
                for c in range(3):
                    for ln in range(L):
                        Rw[(3 * r + c) * L + ln] = (A[3 * r * L + ln] * Qr[c * L + ln] + A[(3 * r + 1) * L + ln] * Qr[(3 + c) * L + ln]
                                                    + A[(3 * r + 2) * L + ln] * Qr[(6 + c) * L + ln])
        for ln in range(L):  # velocity of the world origin: w x (0 - P_j) = P_j x w
            uw0, uw1, uw2 = U[ln], U[L + ln], U[2 * L + ln]
            Sw[ln], Sw[L + ln], Sw[2 * L + ln] = uw0, uw1, uw2
            Sv[ln] = Pw[L + ln] * uw2 - Pw[2 * L + ln] * uw1
            Sv[L + ln] = Pw[2 * L + ln] * uw0 - Pw[ln] * uw2
            Sv[2 * L + ln] = Pw[ln] * uw1 - Pw[L + ln] * uw0
    # the body's spatial inertia about the world origin
    m = mass[j]
    l0, l1, l2 = lever[j, 0], lever[j, 1], lever[j, 2]
    for r in range(3):  # A = R I
        for c in range(3):
            i0, i1, i2 = inertia[j, 0, c], inertia[j, 1, c], inertia[j, 2, c]
            for ln in range(L):
                A[(3 * r + c) * L + ln] = Rw[3 * r * L + ln] * i0 + Rw[(3 * r + 1) * L + ln] * i1 + Rw[(3 * r + 2) * L + ln] * i2
    for ln in range(L):
        cw0 = Pw[ln] + Rw[ln] * l0 + Rw[L + ln] * l1 + Rw[2 * L + ln] * l2
        cw1 = Pw[L + ln] + Rw[3 * L + ln] * l0 + Rw[4 * L + ln] * l1 + Rw[5 * L + ln] * l2
        cw2 = Pw[2 * L + ln] + Rw[6 * L + ln] * l0 + Rw[7 * L + ln] * l1 + Rw[8 * L + ln] * l2
        Hm[ln] = m * cw0
        Hm[L + ln] = m * cw1
        Hm[2 * L + ln] = m * cw2
        c2 = cw0 * cw0 + cw1 * cw1 + cw2 * cw2
        for r in range(3):  # Ib = A R^T + m (|c|^2 E - c c^T)
            cr = cw0 if r == 0 else (cw1 if r == 1 else cw2)
            for c in range(3):
                cc = cw0 if c == 0 else (cw1 if c == 1 else cw2)
                val = (A[3 * r * L + ln] * Rw[3 * c * L + ln] + A[(3 * r + 1) * L + ln] * Rw[(3 * c + 1) * L + ln]
                       + A[(3 * r + 2) * L + ln] * Rw[(3 * c + 2) * L + ln])
                val -= m * cr * cc
                if r == c:
                    val += m * c2
                Ib[(3 * r + c) * L + ln] = val


@njit(cache=True, inline="always")
def _add_rows(into, rows):
    """``into += rows`` (a subtree's composite onto its parent's)."""
    for k in range(rows.shape[0] // L):
        for ln in range(L):
            into[k * L + ln] += rows[k * L + ln]


@njit(cache=True, inline="always")
def _composite_force(mj, Sv, Sw, Hm, Ib, LK):
    """``LK`` = F_j = Ic_j S_j (6 rows) from joint j's composite inertia and motion subspace."""
    for ln in range(L):
        v0, v1, v2 = Sv[ln], Sv[L + ln], Sv[2 * L + ln]
        w0, w1, w2 = Sw[ln], Sw[L + ln], Sw[2 * L + ln]
        h0, h1, h2 = Hm[ln], Hm[L + ln], Hm[2 * L + ln]
        LK[ln] = mj * v0 + w1 * h2 - w2 * h1
        LK[L + ln] = mj * v1 + w2 * h0 - w0 * h2
        LK[2 * L + ln] = mj * v2 + w0 * h1 - w1 * h0
        LK[3 * L + ln] = h1 * v2 - h2 * v1 + Ib[ln] * w0 + Ib[L + ln] * w1 + Ib[2 * L + ln] * w2
        LK[4 * L + ln] = h2 * v0 - h0 * v2 + Ib[3 * L + ln] * w0 + Ib[4 * L + ln] * w1 + Ib[5 * L + ln] * w2
        LK[5 * L + ln] = h0 * v1 - h1 * v0 + Ib[6 * L + ln] * w0 + Ib[7 * L + ln] * w1 + Ib[8 * L + ln] * w2


@njit(cache=True, inline="always")
def _inertia_element(Sv, Sw, LK, out):
    """``out`` = H_ij = S_i . F_j."""
    for ln in range(L):
        out[ln] = (Sv[ln] * LK[ln] + Sv[L + ln] * LK[L + ln] + Sv[2 * L + ln] * LK[2 * L + ln]
                   + Sw[ln] * LK[3 * L + ln] + Sw[L + ln] * LK[4 * L + ln] + Sw[2 * L + ln] * LK[5 * L + ln])


@_step
def _forward_body(kind, axis, prot, ptra, mass, lever, inertia, j, qj, rate, C, S, Q, Wp, Alp, Acp, Gp, Ww, Alw, Acw, Gw,
                  Pj, F, N, Fg, Ng):
    """:func:`_forward` for one ``kind``, a compile-time constant."""
    literally(kind)
    u0, u1, u2 = axis[j, 0], axis[j, 1], axis[j, 2]
    m = mass[j]
    l0, l1, l2 = lever[j, 0], lever[j, 1], lever[j, 2]
    for ln in range(L):
        c, s = C[ln], S[ln]
        r0, r1, r2 = ptra[j, 0], ptra[j, 1], ptra[j, 2]
        if kind == PRISMATIC:
            r0 += (prot[j, 0, 0] * u0 + prot[j, 0, 1] * u1 + prot[j, 0, 2] * u2) * qj[ln]
            r1 += (prot[j, 1, 0] * u0 + prot[j, 1, 1] * u1 + prot[j, 1, 2] * u2) * qj[ln]
            r2 += (prot[j, 2, 0] * u0 + prot[j, 2, 1] * u1 + prot[j, 2, 2] * u2) * qj[ln]
        Pj[ln], Pj[L + ln], Pj[2 * L + ln] = r0, r1, r2
        o0, o1, o2 = Wp[ln], Wp[L + ln], Wp[2 * L + ln]
        # the parent's origin acceleration carried to this origin: a + alpha x r + omega x (omega x r)
        v0, v1, v2 = o1 * r2 - o2 * r1, o2 * r0 - o0 * r2, o0 * r1 - o1 * r0
        e0, e1, e2 = Alp[ln], Alp[L + ln], Alp[2 * L + ln]
        a0 = Acp[ln] + e1 * r2 - e2 * r1 + o1 * v2 - o2 * v1
        a1 = Acp[L + ln] + e2 * r0 - e0 * r2 + o2 * v0 - o0 * v2
        a2 = Acp[2 * L + ln] + e0 * r1 - e1 * r0 + o0 * v1 - o1 * v0
        a0, a1, a2 = _to_child(prot, j, kind, Q, c, s, a0, a1, a2, ln)
        x0, x1, x2 = _to_child(prot, j, kind, Q, c, s, o0, o1, o2, ln)
        e0, e1, e2 = _to_child(prot, j, kind, Q, c, s, e0, e1, e2, ln)
        gw0, gw1, gw2 = _to_child(prot, j, kind, Q, c, s, Gp[ln], Gp[L + ln], Gp[2 * L + ln], ln)
        Gw[ln], Gw[L + ln], Gw[2 * L + ln] = gw0, gw1, gw2
        z0, z1, z2 = u0 * rate[ln], u1 * rate[ln], u2 * rate[ln]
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
        Ww[ln], Ww[L + ln], Ww[2 * L + ln] = x0, x1, x2
        Alw[ln], Alw[L + ln], Alw[2 * L + ln] = e0, e1, e2
        Acw[ln], Acw[L + ln], Acw[2 * L + ln] = a0, a1, a2
        # the body: f = m a_c, moment about the origin c x f + I alpha + omega x I omega
        v0, v1, v2 = x1 * l2 - x2 * l1, x2 * l0 - x0 * l2, x0 * l1 - x1 * l0
        f0 = m * (a0 + e1 * l2 - e2 * l1 + x1 * v2 - x2 * v1)
        f1 = m * (a1 + e2 * l0 - e0 * l2 + x2 * v0 - x0 * v2)
        f2 = m * (a2 + e0 * l1 - e1 * l0 + x0 * v1 - x1 * v0)
        k0 = inertia[j, 0, 0] * x0 + inertia[j, 0, 1] * x1 + inertia[j, 0, 2] * x2
        k1 = inertia[j, 1, 0] * x0 + inertia[j, 1, 1] * x1 + inertia[j, 1, 2] * x2
        k2 = inertia[j, 2, 0] * x0 + inertia[j, 2, 1] * x1 + inertia[j, 2, 2] * x2
        F[ln], F[L + ln], F[2 * L + ln] = f0, f1, f2
        N[ln] = inertia[j, 0, 0] * e0 + inertia[j, 0, 1] * e1 + inertia[j, 0, 2] * e2 + x1 * k2 - x2 * k1 + l1 * f2 - l2 * f1
        N[L + ln] = inertia[j, 1, 0] * e0 + inertia[j, 1, 1] * e1 + inertia[j, 1, 2] * e2 + x2 * k0 - x0 * k2 + l2 * f0 - l0 * f2
        N[2 * L + ln] = inertia[j, 2, 0] * e0 + inertia[j, 2, 1] * e1 + inertia[j, 2, 2] * e2 + x0 * k1 - x1 * k0 + l0 * f1 - l1 * f0
        g0, g1, g2 = m * gw0, m * gw1, m * gw2
        Fg[ln], Fg[L + ln], Fg[2 * L + ln] = g0, g1, g2
        Ng[ln], Ng[L + ln], Ng[2 * L + ln] = l1 * g2 - l2 * g1, l2 * g0 - l0 * g2, l0 * g1 - l1 * g0


@njit(cache=True, inline="always")
def _forward(kind, axis, prot, ptra, mass, lever, inertia, j, qj, rate, C, S, Q, Wp, Alp, Acp, Gp, Ww, Alw, Acw, Gw, Pj,
             F, N, Fg, Ng):
    """Joint j's step of the Newton-Euler forward loop: its frame's motion from its parent's, its body's force and moment."""
    if kind == 2:
        _forward_body(2, axis, prot, ptra, mass, lever, inertia, j, qj, rate, C, S, Q, Wp, Alp, Acp, Gp, Ww, Alw, Acw, Gw,
                      Pj, F, N, Fg, Ng)
    elif kind == 1:
        _forward_body(1, axis, prot, ptra, mass, lever, inertia, j, qj, rate, C, S, Q, Wp, Alp, Acp, Gp, Ww, Alw, Acw, Gw,
                      Pj, F, N, Fg, Ng)
    elif kind == 0:
        _forward_body(0, axis, prot, ptra, mass, lever, inertia, j, qj, rate, C, S, Q, Wp, Alp, Acp, Gp, Ww, Alw, Acw, Gw,
                      Pj, F, N, Fg, Ng)
    elif kind == GENERIC:
        _forward_body(GENERIC, axis, prot, ptra, mass, lever, inertia, j, qj, rate, C, S, Q, Wp, Alp, Acp, Gp, Ww, Alw,
                      Acw, Gw, Pj, F, N, Fg, Ng)
    else:
        _forward_body(PRISMATIC, axis, prot, ptra, mass, lever, inertia, j, qj, rate, C, S, Q, Wp, Alp, Acp, Gp, Ww, Alw,
                      Acw, Gw, Pj, F, N, Fg, Ng)


@_step
def _backward_body(kind, prot, j, C, S, Q, Pj, F, N, Fp, Np):
    """:func:`_backward` for one ``kind``, a compile-time constant."""
    literally(kind)
    for ln in range(L):
        c, s = C[ln], S[ln]
        r0, r1, r2 = Pj[ln], Pj[L + ln], Pj[2 * L + ln]
        f0, f1, f2 = _to_parent(prot, j, kind, Q, c, s, F[ln], F[L + ln], F[2 * L + ln], ln)
        n0, n1, n2 = _to_parent(prot, j, kind, Q, c, s, N[ln], N[L + ln], N[2 * L + ln], ln)
        Fp[ln] += f0
        Fp[L + ln] += f1
        Fp[2 * L + ln] += f2
        Np[ln] += n0 + r1 * f2 - r2 * f1
        Np[L + ln] += n1 + r2 * f0 - r0 * f2
        Np[2 * L + ln] += n2 + r0 * f1 - r1 * f0


@njit(cache=True, inline="always")
def _backward(kind, prot, j, C, S, Q, Pj, F, N, Fp, Np):
    """A force ``F`` and moment ``N`` of joint j's frame added to its parent's (``Fp``, ``Np``)."""
    if kind == 2:
        _backward_body(2, prot, j, C, S, Q, Pj, F, N, Fp, Np)
    elif kind == 1:
        _backward_body(1, prot, j, C, S, Q, Pj, F, N, Fp, Np)
    elif kind == 0:
        _backward_body(0, prot, j, C, S, Q, Pj, F, N, Fp, Np)
    elif kind == GENERIC:
        _backward_body(GENERIC, prot, j, C, S, Q, Pj, F, N, Fp, Np)
    else:
        _backward_body(PRISMATIC, prot, j, C, S, Q, Pj, F, N, Fp, Np)


@njit(cache=True, inline="always")
def _project(axis, j, V, out):
    """``out`` = u_j . V, the joint's axis on a force or moment."""
    u0, u1, u2 = axis[j, 0], axis[j, 1], axis[j, 2]
    for ln in range(L):
        out[ln] = u0 * V[ln] + u1 * V[L + ln] + u2 * V[2 * L + ln]


@njit(cache=True, inline="always")
def _rows(a, i, k):
    """Rows ``i k`` to ``(i + 1) k`` of lane array ``a``: the view a step takes."""
    return a[i * k * L:(i + 1) * k * L]


@_step
def _group(parent, kinds, axis, prot, ptra, mass, lever, inertia, q, qd, qdd, H, gravity, wrench, path, wrench_point,
           diagonal, coupling, coriolis, gravity_out, external, total_out, prismatic, unrelated, reflected, perm, along,
           with_inertia, t0, Ql, QD, QDD, C, S, Qm, R, P, Sv, Sw, Hm, Ib, A, U, LK, Hl, W, Al, Ac, G, Pj, F, N, Fg, Ng, Cor, Grav, Ext,
           M):
    """Samples ``t0`` to ``t0 + LANES`` (or the end) of :func:`inertia_and_bias_lanes`, in the task's scratch."""
    n = parent.shape[0]
    T = q.shape[0]
    used = min(L, T - t0)
    for ln in range(L):  # the samples into lanes; past the end, the last sample again
        t = t0 + min(ln, used - 1)
        for j in range(n):
            Ql[j * L + ln] = q[t, j]
            QD[j * L + ln] = qd[t, j]
            QDD[j * L + ln] = qdd[t, j]
    for j in range(n):  # cos, sin of each revolute joint and its rotation
        if kinds[j] == PRISMATIC:
            for ln in range(L):
                C[j * L + ln], S[j * L + ln] = 1.0, 0.0
        else:
            for ln in range(L):
                s, c = sincos(Ql[j * L + ln])
                C[j * L + ln], S[j * L + ln] = c, s
            _rotation(axis, j, _rows(C, j, 1), _rows(S, j, 1), _rows(Qm, j, 9))
    if with_inertia:
        for j in range(n):  # the CRBA (backends/batched.py crba_sample), root to leaves
            p = parent[j] + 1
            M[j] = mass[j]
            _crba_joint(prismatic, axis, prot, ptra, mass, lever, inertia, perm, along, j, _rows(Ql, j, 1),
                        _rows(Qm, j, 9), _rows(R, p, 9), _rows(P, p, 3), _rows(R, j + 1, 9), _rows(P, j + 1, 3),
                        _rows(Sv, j, 3), _rows(Sw, j, 3), _rows(Hm, j, 3), _rows(Ib, j, 9), A, U)
        for j in range(n - 1, -1, -1):  # composite inertias, leaves to root
            p = parent[j]
            if p >= 0:
                M[p] += M[j]
                _add_rows(_rows(Hm, p, 3), _rows(Hm, j, 3))
                _add_rows(_rows(Ib, p, 9), _rows(Ib, j, 9))
        for j in range(n):
            _composite_force(M[j], _rows(Sv, j, 3), _rows(Sw, j, 3), _rows(Hm, j, 3), _rows(Ib, j, 9), LK)
            i = j
            while i >= 0:
                _inertia_element(_rows(Sv, i, 3), _rows(Sw, i, 3), LK, _rows(Hl, i * n + j, 1))
                i = parent[i]
        for k in range(unrelated.shape[0]):  # joints on different branches
            i, j = unrelated[k, 0], unrelated[k, 1]
            for ln in range(L):
                Hl[(i * n + j) * L + ln] = 0.0
        for j in range(n):  # the rotors
            rj = reflected[j]
            for ln in range(L):
                Hl[(j * n + j) * L + ln] += rj
    for j in range(n):  # Newton-Euler, root to leaves
        p = parent[j] + 1
        _forward(kinds[j], axis, prot, ptra, mass, lever, inertia, j, _rows(Ql, j, 1), _rows(QD, j, 1),
                 _rows(C, j, 1), _rows(S, j, 1), _rows(Qm, j, 9), _rows(W, p, 3), _rows(Al, p, 3),
                 _rows(Ac, p, 3), _rows(G, p, 3), _rows(W, j + 1, 3), _rows(Al, j + 1, 3), _rows(Ac, j + 1, 3),
                 _rows(G, j + 1, 3), _rows(Pj, j, 3), _rows(F, j, 3), _rows(N, j, 3), _rows(Fg, j, 3),
                 _rows(Ng, j, 3))
    for j in range(n - 1, -1, -1):  # leaves to root
        if kinds[j] == PRISMATIC:
            _project(axis, j, _rows(F, j, 3), _rows(Cor, j, 1))
            _project(axis, j, _rows(Fg, j, 3), _rows(Grav, j, 1))
        else:
            _project(axis, j, _rows(N, j, 3), _rows(Cor, j, 1))
            _project(axis, j, _rows(Ng, j, 3), _rows(Grav, j, 1))
        p = parent[j]
        if p >= 0:
            _backward(kinds[j], prot, j, _rows(C, j, 1), _rows(S, j, 1), _rows(Qm, j, 9), _rows(Pj, j, 3),
                      _rows(F, j, 3), _rows(N, j, 3), _rows(F, p, 3), _rows(N, p, 3))
            _backward(kinds[j], prot, j, _rows(C, j, 1), _rows(S, j, 1), _rows(Qm, j, 9), _rows(Pj, j, 3),
                      _rows(Fg, j, 3), _rows(Ng, j, 3), _rows(Fg, p, 3), _rows(Ng, p, 3))
    Ext[:] = 0.0
    if path.shape[0] > 0:  # the tool's wrench on its environment, carried from the tool to the root
        for ln in range(L):
            f0, f1, f2 = wrench[0], wrench[1], wrench[2]  # world axes, turned into each frame of the path
            m0, m1, m2 = wrench[3], wrench[4], wrench[5]
            for k in range(path.shape[0]):
                j = path[k]
                Q = _rows(Qm, j, 9)
                kind, c, s = kinds[j], C[j * L + ln], S[j * L + ln]
                f0, f1, f2 = _to_child(prot, j, kind, Q, c, s, f0, f1, f2, ln)
                m0, m1, m2 = _to_child(prot, j, kind, Q, c, s, m0, m1, m2, ln)
            r0, r1, r2 = wrench_point[0], wrench_point[1], wrench_point[2]
            n0, n1, n2 = m0 + r1 * f2 - r2 * f1, m1 + r2 * f0 - r0 * f2, m2 + r0 * f1 - r1 * f0
            for k in range(path.shape[0] - 1, -1, -1):
                j = path[k]
                u0, u1, u2 = axis[j, 0], axis[j, 1], axis[j, 2]
                if kinds[j] == PRISMATIC:
                    Ext[j * L + ln] = u0 * f0 + u1 * f1 + u2 * f2
                else:
                    Ext[j * L + ln] = u0 * n0 + u1 * n1 + u2 * n2
                Q = _rows(Qm, j, 9)
                kind, c, s = kinds[j], C[j * L + ln], S[j * L + ln]
                r0, r1, r2 = Pj[3 * j * L + ln], Pj[(3 * j + 1) * L + ln], Pj[(3 * j + 2) * L + ln]
                f0, f1, f2 = _to_parent(prot, j, kind, Q, c, s, f0, f1, f2, ln)
                n0, n1, n2 = _to_parent(prot, j, kind, Q, c, s, n0, n1, n2, ln)
                n0, n1, n2 = n0 + r1 * f2 - r2 * f1, n1 + r2 * f0 - r0 * f2, n2 + r0 * f1 - r1 * f0
    for ln in range(used):  # out of the lanes: H, and the inertial torque H qdd with its parts
        t = t0 + ln
        if with_inertia:
            for i in range(n):
                for j in range(n):
                    H[t, i, j] = Hl[((i * n + j) if i <= j else (j * n + i)) * L + ln]
        for i in range(n):
            own = H[t, i, i] * QDD[i * L + ln]
            total = 0.0
            for j in range(n):
                total += H[t, i, j] * QDD[j * L + ln]
            diagonal[t, i] = own
            coupling[t, i] = total - own
            coriolis[t, i] = Cor[i * L + ln]
            gravity_out[t, i] = Grav[i * L + ln]
            external[t, i] = Ext[i * L + ln]
            total_out[t, i] = total + Cor[i * L + ln] + Grav[i * L + ln] + Ext[i * L + ln]


@njit(cache=True, parallel=True, nogil=True)
def inertia_and_bias_lanes(parent, kinds, axis, prot, ptra, mass, lever, inertia, q, qd, qdd, H, gravity, wrench, path,
                           wrench_point, diagonal, coupling, coriolis, gravity_out, external, total_out, prismatic,
                           unrelated, reflected, perm, along, with_inertia):
    """The torque parts ``(T, n)`` of every sample, ``LANES`` at a time; with ``with_inertia`` H ``(T, n, n)`` first.

    Arguments: the chain's arrays (``parent``, :func:`~inertia_study.dynamics.rnea.joint_kinds`,
    axes, placements, masses, levers, inertias), ``q``, ``qd``, ``qdd`` ``(T, n)``, ``H``, the
    loads (``gravity``, ``wrench``, the joints ``path`` to the wrench's body and its
    ``wrench_point``), the six outputs, then ``prismatic``, the ``unrelated`` pairs, the rotors'
    ``reflected`` inertia ``(n,)`` and the CRBA's ``perm``, ``along``
    (:func:`~inertia_study.dynamics.backends.batched.chain_structure`). With ``with_inertia``,
    ``H`` is filled with the CRBA's H plus ``reflected`` on its diagonal; without, ``H`` is
    given and only read (the last five arguments unused). ``H`` and the six outputs must not
    overlap one another or the inputs (the steps are compiled ``noalias``).
    """
    n = parent.shape[0]
    T = q.shape[0]
    groups = (T + L - 1) // L
    tasks = (groups + GROUPS - 1) // GROUPS
    for b in prange(tasks):
        Ql, QD, QDD = np.empty(n * L), np.empty(n * L), np.empty(n * L)
        C, S = np.empty(n * L), np.empty(n * L)
        Qm = np.zeros(n * 9 * L)  # each revolute joint's rotation
        R = np.zeros((n + 1) * 9 * L)  # world pose of joint j at j + 1, index 0 the base
        P = np.zeros((n + 1) * 3 * L)
        for ln in range(L):
            R[ln] = 1.0
            R[4 * L + ln] = 1.0
            R[8 * L + ln] = 1.0
        Sv, Sw, Hm = np.empty(n * 3 * L), np.empty(n * 3 * L), np.empty(n * 3 * L)
        Ib = np.empty(n * 9 * L)
        A, U, LK = np.empty(9 * L), np.empty(3 * L), np.empty(6 * L)
        Hl = np.empty(n * n * L)  # H_ij, i <= j, at rows i n + j
        W = np.zeros((n + 1) * 3 * L)  # angular velocity of joint j's frame at j + 1, in that frame; 0 is the base
        Al = np.zeros((n + 1) * 3 * L)  # its angular acceleration (velocity products only)
        Ac = np.zeros((n + 1) * 3 * L)  # the linear acceleration of its origin
        G = np.zeros((n + 1) * 3 * L)  # the base's acceleration -g0 that stands for gravity
        Pj = np.empty(n * 3 * L)  # the joint frame's origin in its parent's frame
        F, N = np.empty(n * 3 * L), np.empty(n * 3 * L)  # force and moment (about the frame's origin) the subtree needs
        Fg, Ng = np.empty(n * 3 * L), np.empty(n * 3 * L)
        Cor, Grav, Ext = np.empty(n * L), np.empty(n * L), np.empty(n * L)
        M = np.empty(n)
        for r in range(3):
            for ln in range(L):
                G[r * L + ln] = -gravity[r]
        for g in range(b * GROUPS, min(groups, (b + 1) * GROUPS)):
            _group(parent, kinds, axis, prot, ptra, mass, lever, inertia, q, qd, qdd, H, gravity, wrench, path,
                   wrench_point, diagonal, coupling, coriolis, gravity_out, external, total_out, prismatic, unrelated,
                   reflected, perm, along, with_inertia, g * L, Ql, QD, QDD, C, S, Qm, R, P, Sv, Sw, Hm, Ib, A, U, LK, Hl, W, Al, Ac, G,
                   Pj, F, N, Fg, Ng, Cor, Grav, Ext, M)

"""The closed-form Lagrange-Euler inertia matrix (Uicker-Kahn), derived by computer algebra.

Uicker-Kahn (the VIBRAN paper's Eq. 7): with ``W_j`` the 4x4 transform from link j to the
reference frame and ``J_j`` the link's 4x4 pseudo-inertia in its own frame,

    H_ik = sum_{j >= max(i, k)} trace(dW_j/dq_i  J_j  dW_j/dq_k^T),
    J_j = [[S_j, h_j], [h_j^T, m_j]],   S_j = int x x^T dm = (tr(I_j) / 2) E - I_j

(``I_j`` the rotational inertia about the link origin, ``h_j`` the first moment). As in the
paper, the robot's constants are numbers and only the joint functions are symbols:
``C_j = cos q_j``, ``S_j = sin q_j`` (revolute) or ``Q_j = q_j`` (prismatic). Constants are
exact rationals (each float's exact binary value), so cancellations are exact.

Each trace is unchanged when every ``W`` is premultiplied by the same rigid transform, so row
i is derived in the frame of link i (``frame="link"``, the default): ``W_j`` becomes
``^iT_j`` and ``dW_j/dq_i`` becomes ``G_i ^iT_j`` with the constant generator ``G_i`` of
joint i; H_ik then involves only the joints beyond i. ``frame="base"`` derives in the
base frame literally; both give the same polynomials up to the rounding of the float
constants (a rotation matrix is orthonormal only to 1e-16; tested).

Normal form: every ``S_j^2`` is replaced by ``1 - C_j^2`` until none is left. The monomials
``C^a`` and ``C^a S`` are linearly independent functions, so the result is unique: two
derivations of the same matrix give identical polynomials, and an element that vanishes
identically is exactly zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from inertia_study.dynamics.backends.linkframe import LinkChain


@dataclass(frozen=True)
class ClosedForm:
    """Upper-triangle elements of H as polynomials in the joint functions.

    Attributes:
        variables: the symbol names, e.g. ``("C1", "S1", "Q2")``.
        sources: per variable ``(joint index, "cos" | "sin" | "q")``.
        elements: ``{(i, k): {exponents: Fraction}}`` for ``i <= k`` (absent when zero).
        n: number of joints.

    """

    variables: tuple[str, ...]
    sources: tuple[tuple[int, str], ...]
    elements: dict[tuple[int, int], dict[tuple[int, ...], Fraction]]
    n: int


def exact(x: float):
    """The exact rational value of a float, in sympy's QQ."""
    from sympy import QQ

    return QQ(*float(x).as_integer_ratio())


class _Algebra:
    """4x4 homogeneous matrices over a polynomial ring, as nested lists (last row implied)."""

    def __init__(self, links: LinkChain) -> None:
        from sympy import QQ
        from sympy.polys.rings import ring

        names: list[str] = []
        sources: list[tuple[int, str]] = []
        for j in range(links.n):
            if links.prismatic[j]:
                names.append(f"Q{j + 1}")
                sources.append((j, "q"))
            else:
                names += [f"C{j + 1}", f"S{j + 1}"]
                sources += [(j, "cos"), (j, "sin")]
        self.ring, *gens = ring(",".join(names), QQ)
        self.gens = dict(zip(names, gens, strict=True))
        self.names, self.sources = tuple(names), tuple(sources)
        self.links = links
        self._pseudo: dict[int, list] = {}

    def const(self, x: float):
        """A constant of the ring."""
        return self.ring(exact(x))

    def joint(self, j: int):
        """``A_j`` (3x4: rotation | origin) of link j in its parent's frame."""
        L = self.links
        E = [[self.const(L.rotation[j, a, b]) for b in range(3)] for a in range(3)]
        t = [self.const(L.translation[j, a]) for a in range(3)]
        if L.prismatic[j]:
            Q = self.gens[f"Q{j + 1}"]
            return [[E[a][0], E[a][1], E[a][2], t[a] + Q * E[a][2]] for a in range(3)]
        C, S = self.gens[f"C{j + 1}"], self.gens[f"S{j + 1}"]
        return [[E[a][0] * C + E[a][1] * S, E[a][1] * C - E[a][0] * S, E[a][2], t[a]] for a in range(3)]

    def joint_derivative(self, j: int):
        """``dA_j / dq_j`` (3x4; its last row is zero)."""
        L = self.links
        E = [[self.const(L.rotation[j, a, b]) for b in range(3)] for a in range(3)]
        zero = self.ring.zero
        if L.prismatic[j]:
            return [[zero, zero, zero, E[a][2]] for a in range(3)]
        C, S = self.gens[f"C{j + 1}"], self.gens[f"S{j + 1}"]
        return [[E[a][1] * C - E[a][0] * S, -(E[a][0] * C + E[a][1] * S), zero, zero] for a in range(3)]

    def generator(self, j: int):
        """``A_j^-1 dA_j/dq_j``, constant: d/dq of Rz(q) or of a z translation at q = 0."""
        one, zero = self.ring.one, self.ring.zero
        if self.links.prismatic[j]:
            return [[zero, zero, zero, zero], [zero, zero, zero, zero], [zero, zero, zero, one]]
        return [[zero, -one, zero, zero], [one, zero, zero, zero], [zero, zero, zero, zero]]

    def identity(self):
        """The 3x4 identity transform."""
        one, zero = self.ring.one, self.ring.zero
        return [[one if a == b else zero for b in range(4)] for a in range(3)]

    @staticmethod
    def product(X, Y, *, last_row: bool = True):
        """``X Y`` of 3x4 transforms; ``last_row=False`` when Y's implied row is zero."""
        out = []
        for a in range(3):
            row = []
            for b in range(4):
                acc = X[a][0] * Y[0][b] + X[a][1] * Y[1][b] + X[a][2] * Y[2][b]
                if b == 3 and last_row:
                    acc += X[a][3]
                row.append(acc)
            out.append(row)
        return out

    def pseudo_inertia(self, j: int):
        """``J_j`` (4x4 constants) from the link's inertia about its origin."""
        if j in self._pseudo:
            return self._pseudo[j]
        L = self.links
        inertia = L.inertia[j]
        S = np.trace(inertia) / 2.0 * np.eye(3) - inertia
        J = np.zeros((4, 4))
        J[:3, :3], J[:3, 3], J[3, :3], J[3, 3] = S, L.first_moment[j], L.first_moment[j], L.mass[j]
        self._pseudo[j] = [[exact(J[a, b]) for b in range(4)] for a in range(4)]
        return self._pseudo[j]

    @staticmethod
    def trace(X, J, Y):
        """``trace(X J Y^T)`` for 3x4 X, Y (implied last rows zero) and constant 4x4 J."""
        acc = 0
        for a in range(3):
            for c in range(4):
                z = X[a][0] * J[0][c] + X[a][1] * J[1][c] + X[a][2] * J[2][c] + X[a][3] * J[3][c]
                acc = Y[a][c] * z + acc
        return acc


def ancestors(parent: np.ndarray, j: int) -> list[int]:
    """Joints from the root to ``j``, inclusive."""
    path = []
    while j >= 0:
        path.append(j)
        j = parent[j]
    return path[::-1]


def row_link_frame(alg: _Algebra, i: int) -> dict[int, object]:
    """Row i of H (``k >= i`` carried by i) derived in the frame of link i."""
    L = alg.links
    members = list(L.subtree[L.subtree_start[i]:L.subtree_start[i + 1]])
    T = {i: alg.identity()}  # ^iT_j
    D = {}  # (k, j): d ^iT_j / dq_k for k in (i, j]
    for j in members[1:]:
        p = L.parent[j]
        A = alg.joint(j)
        T[j] = alg.product(T[p], A)
        D[(j, j)] = alg.product(T[p], alg.joint_derivative(j), last_row=False)
        for k in ancestors(L.parent, p):
            if (k, p) in D:
                D[(k, j)] = alg.product(D[(k, p)], A)
    G = alg.generator(i)
    row = {}
    for k in members:
        total = alg.ring.zero
        for j in members:
            if k == i or (k, j) in D:
                Xi = alg.product(G, T[j])
                Xk = Xi if k == i else D[(k, j)]
                total += alg.trace(Xi, alg.pseudo_inertia(j), Xk)
        row[k] = total
    return row


def row_base_frame(alg: _Algebra, i: int) -> dict[int, object]:
    """Row i of H derived literally in the base frame (for checking the link-frame route)."""
    L = alg.links
    W: dict[int, list] = {}  # W_j
    dW: dict[tuple[int, int], list] = {}  # (k, j): dW_j/dq_k
    for j in range(L.n):
        p = L.parent[j]
        A = alg.joint(j)
        W[j] = alg.product(W[p], A) if p >= 0 else A
        dW[(j, j)] = alg.product(W[p], alg.joint_derivative(j), last_row=False) if p >= 0 else alg.joint_derivative(j)
        for k in ancestors(L.parent, p) if p >= 0 else []:
            dW[(k, j)] = alg.product(dW[(k, p)], A)
    row = {}
    for k in range(i, L.n):
        total = alg.ring.zero
        for j in range(L.n):
            if (i, j) in dW and (k, j) in dW:
                total += alg.trace(dW[(i, j)], alg.pseudo_inertia(j), dW[(k, j)])
        row[k] = total
    return row


def trig_normal_form(poly, alg: _Algebra) -> dict[tuple[int, ...], Fraction]:
    """``poly`` with ``S^2 -> 1 - C^2`` applied until no sine has an exponent above 1."""
    pairs = [(alg.names.index(f"C{j + 1}"), alg.names.index(f"S{j + 1}"))
             for j, kind in alg.sources if kind == "cos"]
    terms = {monom: coeff for monom, coeff in poly.terms()}
    for c_at, s_at in pairs:
        reduced: dict[tuple[int, ...], object] = {}
        for monom, coeff in terms.items():
            e = monom[s_at]
            half, odd = divmod(e, 2)
            binomial = 1
            for m in range(half + 1):  # (1 - C^2)^half = sum_m binom(half, m) (-C^2)^m
                new = list(monom)
                new[s_at] = odd
                new[c_at] = monom[c_at] + 2 * m
                key = tuple(new)
                reduced[key] = reduced.get(key, 0) + coeff * binomial * (-1) ** m
                binomial = binomial * (half - m) // (m + 1)
        terms = {k: v for k, v in reduced.items() if v != 0}
    return {monom: Fraction(int(coeff.numerator), int(coeff.denominator)) for monom, coeff in terms.items()}


def derive(links: LinkChain, *, frame: str = "link") -> ClosedForm:
    """The closed-form H of a fixed-base chain or tree (upper triangle, normal form)."""
    if links.base is not None:
        raise ValueError("the closed form is derived for fixed-base robots only")
    alg = _Algebra(links)
    elements = {}
    for i in range(links.n):
        row = row_link_frame(alg, i) if frame == "link" else row_base_frame(alg, i)
        for k, poly in row.items():
            terms = trig_normal_form(poly, alg)
            if terms:
                elements[(i, k)] = terms
    return ClosedForm(variables=alg.names, sources=alg.sources, elements=elements, n=links.n)

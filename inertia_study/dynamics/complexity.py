"""Operation counts of every backend beside the published ones.

Counts are measured, not estimated: each backend's own code runs once on
:class:`~inertia_study.dynamics.opcount.Counted` numbers (:meth:`count_operations`), or, for the
generated closed form, its straight-line code is counted line by line (and checked by the
same counted run). Pinocchio's ``crba`` is compiled C++ and cannot be counted this way.

The published formulas (N joints, products / additions per inertia matrix):

* Gehlot and Alsina, Table 1 (Inverse Path) and Table 2 (Central Path);
* Walker and Orin 1982, Angeles and Ma, Mata et al., as quoted in the VIBRAN paper's Table 3
  (the Walker-Orin figures are those of their third method, the composite rigid body);
* VIBRAN (Uicker-Kahn closed form): 144 products and 186 sums for the 6-joint robot of its
  Table 1.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from inertia_study.dynamics.backends import CountingBackend, make_backend
from inertia_study.dynamics.opcount import Operations
from inertia_study.model.dh import dh_split
from inertia_study.model.random_robot import random_dh_model, random_inertia


@dataclass(frozen=True)
class Formula:
    """A published operation count as a function of the number of joints N."""

    source: str
    products: Callable[[int], float]
    additions: Callable[[int], float]

    def applies(self, N: int) -> bool:
        """Whether ``N`` joints is inside the formula's range of validity.

        The papers fit their counts to chains of several joints and state no lower bound;
        extrapolated to small N some give zero or negative counts (Mata et al.: -18 products
        at N = 1; Gehlot & Alsina's central path: 0 at N = 1), which no algorithm achieves.
        So a formula applies where it counts at least one product and one addition.
        """
        return self.products(N) > 0 and self.additions(N) > 0


PUBLISHED = {
    "inverse-path": Formula("Gehlot & Alsina Table 1: 39N^2-42N+27, 33N^2-36N+21",
                            lambda N: 39 * N**2 - 42 * N + 27, lambda N: 33 * N**2 - 36 * N + 21),
    "central-path": Formula("Gehlot & Alsina Table 2: (27N^2+621N-648)/2, (21N^2+531N-552)/2",
                            lambda N: (27 * N**2 + 621 * N - 648) / 2, lambda N: (21 * N**2 + 531 * N - 552) / 2),
    "walker-orin": Formula("Walker & Orin (VIBRAN Table 3): 12N^2+56N-27, 7N^2+67N-56",
                           lambda N: 12 * N**2 + 56 * N - 27, lambda N: 7 * N**2 + 67 * N - 56),
    "angeles-ma": Formula("Angeles & Ma (VIBRAN Table 3): N^3+17N^2-21N+8, N^3+14N^2-16N+5",
                          lambda N: N**3 + 17 * N**2 - 21 * N + 8, lambda N: N**3 + 14 * N**2 - 16 * N + 5),
    "mata": Formula("Mata et al. (VIBRAN Table 3): 11.5N^2+19.5N-49, 8.5N^2+31.5N-69",
                    lambda N: 11.5 * N**2 + 19.5 * N - 49, lambda N: 8.5 * N**2 + 31.5 * N - 69),
}
VIBRAN_PUBLISHED = (144, 186)  # products, sums: the VIBRAN paper, section 4, for its Table 1 robot


def count_backend(method: str, model, q: np.ndarray) -> Operations | None:
    """The operations of backend ``method`` for one sample at ``q`` ``(n,)`` (None: not countable)."""
    backend = make_backend(model, method)
    if isinstance(backend, CountingBackend):
        return backend.count_operations(q)
    return None


def generic_chain(n: int, *, seed: int = 0) -> pin.Model:
    """An all-revolute chain with random DH parameters and inertias: no zero to exploit."""
    return random_dh_model(n, seed=seed, prismatic=0.0, convention="modified_dh")


def vibran_model(parameters: str = "spheres", *, alpha2: float = 0.0, seed: int = 0) -> pin.Model:
    """The 6-joint robot of the VIBRAN paper's Table 1 (standard DH, all revolute).

    Kinematics as the issue reads the table: alpha = 0, 0, 0, -90, -90, 0 deg; a3 = 0.04 m;
    d6 = 0.04 m; every other a and d zero. Then joints 1, 2 and 3 share one axis, and H11
    cannot depend on q3, yet the paper's Fig. 3 gives H11 with C3**2 terms; the garbled
    ``o0`` in row 2 of the OCR text may be 90 deg, which ``alpha2`` [deg] lets one try.
    Its masses and inertias are not published; ours:

    * ``spheres``: every link a steel sphere (7850 kg/m^3) of radius 10 mm, 32.9 g, centred on
      its link frame, inertia 2/5 m r^2 about every axis;
    * ``generic``: masses 20..50 g, centres of mass within 20 mm of the link frame, full
      inertia tensors (seeded random, physically valid).
    """
    alpha = np.radians([0.0, alpha2, 0.0, -90.0, -90.0, 0.0])
    a = [0.0, 0.0, 0.04, 0.0, 0.0, 0.0]
    d = [0.0, 0.0, 0.0, 0.0, 0.0, 0.04]
    rng = np.random.default_rng(seed)
    model = pin.Model()
    model.name = f"vibran-{parameters}" + (f"-alpha2-{alpha2:g}" if alpha2 else "")
    parent, post = 0, pin.SE3.Identity()
    for j in range(6):
        pre, new_post = dh_split("standard_dh", a[j], alpha[j], d[j], 0.0)
        jid = model.addJoint(parent, pin.JointModelRZ(), post * pre, f"joint{j + 1}")
        if parameters == "spheres":
            radius = 0.01
            mass = 7850.0 * 4.0 / 3.0 * np.pi * radius**3
            body = pin.Inertia(mass, np.zeros(3), 0.4 * mass * radius**2 * np.eye(3))
        else:
            body = random_inertia(rng)
            scale = rng.uniform(0.02, 0.05) / body.mass
            body = pin.Inertia(body.mass * scale, body.lever / 15.0, body.inertia * scale / 225.0)
        model.appendBodyToJoint(jid, body, new_post)
        parent, post = jid, new_post
    return model


def sample_configuration(n: int, *, seed: int = 0) -> np.ndarray:
    """A seeded configuration ``(n,)`` in [-1, 1] (counts do not depend on it)."""
    return np.random.default_rng(seed).uniform(-1.0, 1.0, n)


def crossover(products: dict[int, float], others: dict[int, float]) -> int | None:
    """The smallest N from which ``others`` stays below ``products`` (None if never)."""
    keys = sorted(products)
    for k, N in enumerate(keys):
        if all(others[M] < products[M] for M in keys[k:]):
            return N
    return None


@dataclass(frozen=True)
class CountRow:
    """Products and additions per matrix for one N: ``{column: (products, additions)}``."""

    joints: int
    values: dict[str, tuple[float, float]]
    outside: frozenset[str] = frozenset()  # published columns whose formula does not apply at this N


COLUMNS = (  # (label, kind, method); kind: paper (published formula), recursion or total (counted)
    ("IP paper", "paper", "inverse-path"),
    ("IP rec", "recursion", "inverse-path"),
    ("IP total", "total", "inverse-path"),
    ("CP paper", "paper", "central-path"),
    ("CP rec", "recursion", "central-path"),
    ("CP total", "total", "central-path"),
    ("WO paper", "paper", "walker-orin"),
    ("UA total", "total", "unit-acceleration"),
    ("CL rec", "recursion", "composite-link"),
    ("CL total", "total", "composite-link"),
    ("CRBA-b", "total", "crba-batched"),
    ("AM paper", "paper", "angeles-ma"),
    ("Mata paper", "paper", "mata"),
    ("symbolic", "total", "symbolic"),
)
LEGEND = ("IP inverse-path, CP central-path (Gehlot & Alsina), WO Walker & Orin, UA unit-acceleration, "
          "CL composite-link (Khalil), CRBA-b crba-batched, AM Angeles & Ma, Mata Mata et al.; "
          "paper = published formula, rec = the recursion given the link transforms, total = all of one sample; "
          "n/a = outside the published formula's range (it gives no positive count at this N)")


def generic_counts(max_joints: int = 20, *, symbolic_joints: int = 5, seed: int = 0) -> list[CountRow]:
    """Counted and published operations for generic chains of 1..``max_joints`` joints.

    The closed form is derived up to ``symbolic_joints`` only: for a generic chain its size
    grows about fivefold per joint (N = 6 takes about 20 s, N = 7 about 3 min here).
    """
    rows = []
    for N in range(1, max_joints + 1):
        model, q = generic_chain(N, seed=seed), sample_configuration(N, seed=seed)
        counted = {m: count_backend(m, model, q) for m in {c[2] for c in COLUMNS if c[1] != "paper"}
                   if m != "symbolic" or N <= symbolic_joints}
        values, outside = {}, set()
        for label, kind, method in COLUMNS:
            if kind == "paper":
                if PUBLISHED[method].applies(N):
                    values[label] = (PUBLISHED[method].products(N), PUBLISHED[method].additions(N))
                else:
                    outside.add(label)
            elif (ops := counted.get(method)) is not None:
                tally = ops.stages["recursion"] if kind == "recursion" else ops.total
                values[label] = (tally.mul, tally.add)
        rows.append(CountRow(N, values, frozenset(outside)))
    return rows


def vibran_counts() -> list[tuple[str, int, int, int]]:
    """``(robot, products, additions, sin+cos)`` of the closed form for the VIBRAN robot.

    For each reading and parameter set (:func:`vibran_model`); published: 144 and 186.
    """
    from inertia_study.dynamics.backends.symbolic import SymbolicNumpy

    out = []
    for alpha2 in (0.0, 90.0):
        for parameters in ("spheres", "generic"):
            model = vibran_model(parameters, alpha2=alpha2)
            tally = SymbolicNumpy(model).static_operations()
            out.append((model.name, tally.mul, tally.add, tally.trig))
    return out

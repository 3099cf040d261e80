"""Bounds of every inertia-matrix element over the joint limits, not only along one trajectory.

For the box ``lower <= q <= upper`` (Robot.lower/upper; a revolute axis without limits spans
``[-pi, pi]``) this finds, for every element of the link-side H (rotors included), its minimum
and maximum and the configuration where each is reached, and the same for every normalised
coupling ``|k_ij|`` (:func:`~inertia_study.analysis.elements.coupling_matrix`). Each frame is a
constant elementwise scaling of H (:meth:`~inertia_study.model.drives.Drives.scale`), so the
link-frame extremes map exactly onto ``paper`` and ``motor`` (:meth:`WorkspaceBounds.referred`);
the motor-frame diagonal is the effective inertia of each motor.

Method (docs/bounds.md):

1. Structure. H of a fixed-base serial arm does not depend on the first joint, nor on the
   last joint's angle when the last body is symmetric about its axis. This is checked, not
   assumed: an axis whose coordinate changes no element of H (:data:`INDEPENDENCE_PAIRS`
   random pairs of configurations that differ in that coordinate only, to
   :data:`INDEPENDENCE_RTOL` of the largest element) is held fixed; the others are searched.
2. Global: a scrambled Sobol sequence over the searched axes (the number of points rounded up
   to a power of two), evaluated chunk by chunk with the batched kernel; the
   :data:`CANDIDATES` best samples of each extreme are kept.
3. Local: from the best sample, and from up to ``starts - 1`` more of the kept samples that lie
   at least :data:`SEPARATION` of the box apart from it and from each other, a bounded
   quasi-Newton method (scipy.optimize SLSQP) with central-difference gradients, the points of
   one gradient evaluated in one batch.
4. Couplings: where ``h_ij`` changes sign between its extremes, ``min |k_ij| = 0`` exactly; the
   zero is found by Brent's method on the segment between them.

Every reported extreme is a value H actually takes inside the box, so it is an inner bound:
the true minimum is at most, the true maximum at least, the value given. How close it is:
:attr:`Extremes.sampled_min`/``sampled_max`` (before refinement) and the agreement of the
starts (:attr:`Extremes.agreeing_min`/``agreeing_max``) say, per element.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from inertia_study.analysis.elements import coupling_matrix, coupling_pairs
from inertia_study.dynamics.backends import DEFAULT_METHOD
from inertia_study.dynamics.inertia import CHUNK_SIZE, InertiaFunction, inertia_function
from inertia_study.errors import InertiaStudyError
from inertia_study.model.drives import Drives, Frame
from inertia_study.model.robot import Robot

DEFAULT_SAMPLES = 2**18  # Sobol points (rounded up to a power of two)
DEFAULT_STARTS = 4  # local refinements per extreme
CANDIDATES = 256  # best samples kept per extreme, among which the starts are chosen
SEPARATION = 0.1  # least distance between two starts, as a fraction of every axis' range (max-norm)
INDEPENDENCE_PAIRS = 64  # random configuration pairs that test whether H depends on an axis
INDEPENDENCE_RTOL = 1e-12  # ... relative to the largest |h_ij| seen
AGREEMENT = 1e-9  # two refined extremes agree within this fraction of the element's range
UNBOUNDED_PRISMATIC = 1.0  # [m] half-range that tests a prismatic axis without limits
CONSTANT = 1e-12  # an element whose sampled range is below this times the largest |h_ij| (1 for k^2) is constant
STEP = 1e-5  # central-difference step, as a fraction of every axis' range


class BoundsError(InertiaStudyError, ValueError):
    """Bounds that cannot be computed: bad sample or start counts, an axis without limits."""


@dataclass(frozen=True)
class Extremes:
    """Minimum and maximum over the box of every element of an ``(n, n)`` quantity.

    Attributes:
        min, max: the extremes found (refined), ``(n, n)``.
        argmin, argmax: the configuration where each is reached, ``(n, n, n)`` [rad or m]
            (``argmax[i, j]`` is a joint vector); held axes are at their fixed value.
        sampled_min, sampled_max: the best Sobol sample before refinement, ``(n, n)``.
        starts_min, starts_max: local refinements run for each extreme, ``(n, n)`` int.
        agreeing_min, agreeing_max: how many of them reached the extreme, within
            :data:`AGREEMENT` of the element's range, ``(n, n)`` int.

    Elements without a value (the diagonal of a coupling) are NaN, with zero starts.

    """

    min: np.ndarray
    max: np.ndarray
    argmin: np.ndarray
    argmax: np.ndarray
    sampled_min: np.ndarray
    sampled_max: np.ndarray
    starts_min: np.ndarray
    starts_max: np.ndarray
    agreeing_min: np.ndarray
    agreeing_max: np.ndarray

    @property
    def max_abs(self) -> np.ndarray:
        """``max |x|`` over the box, ``(n, n)``."""
        return np.maximum(np.abs(self.min), np.abs(self.max))

    @property
    def argmax_abs(self) -> np.ndarray:
        """Where ``|x|`` peaks, ``(n, n, n)``."""
        upper = (np.abs(self.max) >= np.abs(self.min))[..., None]
        return np.where(upper, self.argmax, self.argmin)

    def scaled(self, scale: np.ndarray) -> Extremes:
        """The extremes of ``scale * x`` for a constant ``(n, n)`` scale (a negative one swaps min and max)."""
        neg = scale < 0
        flip = neg[..., None]
        lo, hi = self.min * scale, self.max * scale
        slo, shi = self.sampled_min * scale, self.sampled_max * scale
        return Extremes(
            min=np.where(neg, hi, lo), max=np.where(neg, lo, hi),
            argmin=np.where(flip, self.argmax, self.argmin), argmax=np.where(flip, self.argmin, self.argmax),
            sampled_min=np.where(neg, shi, slo), sampled_max=np.where(neg, slo, shi),
            starts_min=np.where(neg, self.starts_max, self.starts_min),
            starts_max=np.where(neg, self.starts_min, self.starts_max),
            agreeing_min=np.where(neg, self.agreeing_max, self.agreeing_min),
            agreeing_max=np.where(neg, self.agreeing_min, self.agreeing_max),
        )

    def gap(self) -> np.ndarray:
        """``(n, n, 2)``: how far refinement moved each extreme (min, max), as a fraction of the element's range."""
        span = self.max - self.min
        span = np.where(span > 0, span, 1.0)
        return np.stack([(self.sampled_min - self.min) / span, (self.max - self.sampled_max) / span], axis=-1)


@dataclass(frozen=True)
class WorkspaceBounds:
    """Bounds over the joint limits of H in one frame and of the normalised couplings.

    Attributes:
        frame: the frame of :attr:`inertia` (``link``, ``paper`` or ``motor``).
        inertia: extremes of every element of H in ``frame``.
        coupling: extremes of every ``|k_ij|`` (symmetric; NaN diagonal); frame-independent.
        lower, upper: the box searched, ``(n,)`` [rad or m].
        held: axes H was verified not to depend on, ``(n,)`` bool; held at :attr:`held_at`.
        held_at: the value of each held axis in every configuration given, ``(n,)``.
        samples: Sobol points evaluated.
        seed: the seed of the scrambled Sobol sequence and of the independence test.

    """

    frame: str
    inertia: Extremes
    coupling: Extremes
    lower: np.ndarray
    upper: np.ndarray
    held: np.ndarray
    held_at: np.ndarray
    samples: int
    seed: int

    def referred(self, drives: Drives, frame: str) -> WorkspaceBounds:
        """These link-frame bounds in another ``frame`` (exact: a constant scaling)."""
        assert self.frame == Frame.LINK, "bounds are referred from the link frame"
        return replace(self, frame=str(Frame.parse(frame)), inertia=self.inertia.scaled(drives.scale(frame)))

    def effective_inertia(self, drives: Drives) -> dict[str, np.ndarray]:
        """Per motor: ``min``, ``max``, ``ratio`` ``(n,)`` of the effective inertia, ``argmin``, ``argmax`` ``(n, n)``.

        The effective inertia is the motor-frame diagonal ``J_m,i + H_rigid,ii / r_i^2`` [kg m^2];
        without drive data it is the link-side ``h_ii``.
        """
        assert self.frame == Frame.LINK, "bounds are referred from the link frame"
        motor = self.inertia.scaled(drives.scale(Frame.MOTOR))
        axes = np.arange(len(self.lower))
        lo, hi = motor.min[axes, axes], motor.max[axes, axes]
        return {"min": lo, "max": hi, "ratio": hi / lo, "argmin": motor.argmin[axes, axes], "argmax": motor.argmax[axes, axes]}


@dataclass(frozen=True)
class Box:
    """The configurations searched: ``q = lower + x (upper - lower)`` on the free axes, ``x`` in ``[0, 1]^d``."""

    lower: np.ndarray
    upper: np.ndarray
    held: np.ndarray
    held_at: np.ndarray

    @property
    def free(self) -> np.ndarray:
        """Indices of the searched axes."""
        return np.flatnonzero(~self.held)

    def configurations(self, x: np.ndarray) -> np.ndarray:
        """Joint vectors ``(k, n)`` of unit-cube points ``x`` ``(k, d)``."""
        q = np.repeat(self.held_at[None, :], len(x), axis=0)
        free = self.free
        q[:, free] = self.lower[free] + x * (self.upper[free] - self.lower[free])
        return q


def joint_box(robot: Robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(lower, upper, unbounded)`` of every axis: the joint limits, ``[-pi, pi]`` for a revolute axis without.

    A prismatic axis without limits gets ``[-1, 1]`` m (:data:`UNBOUNDED_PRISMATIC`), good
    only for testing whether H depends on it; ``unbounded`` marks those axes.
    """
    revolute = np.array([kind == "revolute" for kind in robot.joint_types])
    half = np.where(revolute, np.pi, UNBOUNDED_PRISMATIC)
    finite = np.isfinite(robot.lower) & np.isfinite(robot.upper)
    lower = np.where(finite, robot.lower, -half)
    upper = np.where(finite, robot.upper, half)
    return lower, upper, ~finite & ~revolute


def independent_axes(evaluate: InertiaFunction, lower: np.ndarray, upper: np.ndarray, rng: np.random.Generator,
                     *, pairs: int = INDEPENDENCE_PAIRS, rtol: float = INDEPENDENCE_RTOL) -> np.ndarray:
    """``(n,)`` bool: the axes whose coordinate changes no element of H.

    For each axis, ``pairs`` random configurations in the box and the same with that axis'
    coordinate redrawn; the axis is independent when no element moves by more than ``rtol``
    of the largest ``|h_ij|``.
    """
    n = len(lower)
    q = rng.uniform(lower, upper, size=(pairs, n))
    H = evaluate(q)
    floor = rtol * float(np.abs(H).max())
    held = np.zeros(n, dtype=bool)
    for axis in range(n):
        moved = q.copy()
        moved[:, axis] = rng.uniform(lower[axis], upper[axis], size=pairs)
        held[axis] = float(np.abs(evaluate(moved) - H).max()) <= floor
    return held


def workspace_box(robot: Robot, evaluate: InertiaFunction, rng: np.random.Generator) -> Box:
    """The box of :func:`joint_box` with the axes H does not depend on held (at 0, or the nearest limit)."""
    lower, upper, unbounded = joint_box(robot)
    held = independent_axes(evaluate, lower, upper, rng)
    needed = unbounded & ~held
    if needed.any():
        names = ", ".join(robot.joint_names[k] for k in np.flatnonzero(needed))
        raise BoundsError(f"H depends on the prismatic axes {names}, which have no position limits: "
                          "give them limits to bound H over the workspace")
    return Box(lower=lower, upper=upper, held=held, held_at=np.clip(0.0, lower, upper))


class Targets:
    """The quantities whose extremes are sought, as columns: unique elements of H, then ``k_ij^2``.

    ``k^2`` is smooth where ``k`` changes sign, and has the extremes of ``|k|``.
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self.rows, self.cols = np.triu_indices(n)
        self.pair_rows, self.pair_cols = coupling_pairs(n)
        self.elements = len(self.rows)

    def __len__(self) -> int:
        return self.elements + len(self.pair_rows)

    def values(self, H: np.ndarray) -> np.ndarray:
        """``(k, m)`` values of every target in a chunk ``H`` ``(k, n, n)``."""
        K = coupling_matrix(H)[:, self.pair_rows, self.pair_cols]
        return np.concatenate([H[:, self.rows, self.cols], K * K], axis=1)

    def value(self, H: np.ndarray, t: int) -> np.ndarray:
        """``(k,)`` values of target ``t`` only."""
        if t < self.elements:
            return H[:, self.rows[t], self.cols[t]]
        i, j = self.pair_rows[t - self.elements], self.pair_cols[t - self.elements]
        return H[:, i, j] ** 2 / (H[:, i, i] * H[:, j, j])

    def matrices(self, per_target: np.ndarray, *, coupling: bool) -> np.ndarray:
        """Symmetric ``(n, n, ...)`` arrays of per-target values ``(m, ...)`` of H or of the couplings."""
        n = self.n
        if coupling:
            rows, cols, values = self.pair_rows, self.pair_cols, per_target[self.elements:]
        else:
            rows, cols, values = self.rows, self.cols, per_target[: self.elements]
        out = np.full((n, n, *values.shape[1:]), np.nan if values.dtype.kind == "f" else 0, dtype=values.dtype)
        out[rows, cols] = values
        out[cols, rows] = values
        return out


class BestSamples:
    """The ``keep`` best samples (largest values) of every target, folded in chunk by chunk."""

    def __init__(self, targets: int, dims: int, keep: int) -> None:
        self.keep = keep
        self.values = np.full((0, targets), -np.inf)
        self.points = np.zeros((0, targets, dims))

    def add(self, values: np.ndarray, points: np.ndarray) -> None:
        """Fold in ``values`` ``(k, m)`` at unit-cube points ``points`` ``(k, d)``."""
        k = min(self.keep, len(values))
        best = np.argpartition(-values, k - 1, axis=0)[:k]
        pool = np.concatenate([self.values, np.take_along_axis(values, best, axis=0)])
        pool_points = np.concatenate([self.points, points[best]])
        k = min(self.keep, len(pool))
        keep = np.argpartition(-pool, k - 1, axis=0)[:k]
        self.values = np.take_along_axis(pool, keep, axis=0)
        self.points = np.take_along_axis(pool_points, keep[..., None], axis=0)

    def ranked(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """Values ``(K,)`` and points ``(K, d)`` of target ``t``, best first."""
        order = np.argsort(-self.values[:, t], kind="stable")
        return self.values[order, t], self.points[order, t]


def spread_starts(points: np.ndarray, starts: int, separation: float = SEPARATION) -> np.ndarray:
    """Up to ``starts`` of ``points`` ``(K, d)`` (best first), each ``separation`` (max-norm) from those before."""
    chosen = [0]
    for k in range(1, len(points)):
        if len(chosen) >= starts:
            break
        if np.abs(points[chosen] - points[k]).max(axis=1).min() >= separation:
            chosen.append(k)
    return points[chosen[:starts]]


def refine(objective, x0: np.ndarray, scale: float) -> tuple[np.ndarray, float]:
    """Maximise ``objective`` (``(k, d) -> (k,)``) over ``[0, 1]^d`` from ``x0``: SLSQP with bounds.

    (SLSQP rather than L-BFGS-B: scipy 1.17's L-BFGS-B calls the threaded BLAS on every
    iteration, 40 times slower for these 1-6 dimensional problems on a busy 2-core machine;
    both reach the same extremes to 1e-13.)

    The optimiser sees ``(objective - objective(x0)) / scale``, so its tolerances are
    fractions of ``scale`` (the element's sampled range). The gradient is a central
    difference of step :data:`STEP`; the ``2 d + 1`` points of one step are evaluated in one call.
    """
    from scipy.optimize import minimize

    d = len(x0)
    offsets = np.vstack([np.zeros(d), STEP * np.eye(d), -STEP * np.eye(d)])
    start = float(objective(x0[None, :])[0])

    def negative(x: np.ndarray) -> tuple[float, np.ndarray]:
        f = (objective(x[None, :] + offsets) - start) / scale
        return -float(f[0]), -(f[1 : d + 1] - f[d + 1 :]) / (2.0 * STEP)

    result = minimize(negative, x0, jac=True, method="SLSQP", bounds=[(0.0, 1.0)] * d,
                      options={"maxiter": 200, "ftol": 1e-14})
    x = np.clip(result.x, 0.0, 1.0)
    return x, float(objective(x[None, :])[0])


def zero_between(value, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A point of the segment from ``a`` to ``b`` (unit cube) where ``value`` ``((k, d) -> (k,))`` is zero.

    ``value`` must change sign between the ends; Brent's method on the segment (the box is
    convex, so the segment stays inside).
    """
    from scipy.optimize import brentq

    def along(s: float) -> float:
        return float(value(((1.0 - s) * a + s * b)[None, :])[0])

    s = brentq(along, 0.0, 1.0, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
    return (1.0 - s) * a + s * b


def workspace_bounds(
    robot: Robot,
    *,
    samples: int = DEFAULT_SAMPLES,
    starts: int = DEFAULT_STARTS,
    seed: int = 0,
    method: str = DEFAULT_METHOD,
    chunk_size: int = CHUNK_SIZE,
) -> WorkspaceBounds:
    """Link-frame bounds of H (rotors included) and of ``|k_ij|`` over the joint limits of ``robot``.

    A payload is a robot transformation: pass the robot with its payload merged into it.

    Args:
        robot: the robot; its limits are the box (``[-pi, pi]`` for a revolute axis without).
        samples: Sobol points, rounded up to a power of two (>= 1).
        starts: local refinements per extreme (0: the sampled extremes only).
        seed: seeds the scrambled Sobol sequence and the independence test.
        method: the inertia backend.
        chunk_size: Sobol points per batch.

    """
    if not (isinstance(samples, int) and samples >= 1):
        raise BoundsError(f"{{samples}} must be a positive whole number, found {samples!r}", parameters=["samples"])
    if not (isinstance(starts, int) and starts >= 0):
        raise BoundsError(f"{{starts}} must be a whole number >= 0, found {starts!r}", parameters=["starts"])
    evaluate = inertia_function(robot, method=method)
    box = workspace_box(robot, evaluate, np.random.default_rng(seed))
    targets = Targets(robot.n)
    dims = len(box.free)
    total = 2 ** math.ceil(math.log2(samples)) if dims else 1
    highest, lowest = BestSamples(len(targets), dims, CANDIDATES), BestSamples(len(targets), dims, CANDIDATES)
    sequence = sobol(dims, seed)
    for start in range(0, total, chunk_size):
        x = sequence(min(chunk_size, total - start))
        values = targets.values(evaluate(box.configurations(x)))
        highest.add(values, x)
        lowest.add(-values, x)

    def objective(t: int, sign: float):
        return lambda x: sign * targets.value(evaluate(box.configurations(x)), t)

    top, bottom = highest.values.max(axis=0), -lowest.values.max(axis=0)
    scale = np.abs(np.concatenate([top[: targets.elements], bottom[: targets.elements]])).max()
    floor = np.concatenate([np.full(targets.elements, scale), np.ones(len(targets) - targets.elements)])
    varies = top - bottom > CONSTANT * floor  # else constant up to rounding: nothing to refine
    found = {}
    for sign, best in ((1.0, highest), (-1.0, lowest)):
        rows = [search(objective(t, sign), *best.ranked(t), starts, scale=float(top[t] - bottom[t]),
                       refined=bool(dims and varies[t])) for t in range(len(targets))]
        found[sign] = [np.array(column) for column in zip(*rows, strict=True)]
    for pair, (i, j) in enumerate(zip(targets.pair_rows, targets.pair_cols, strict=True)):
        crossing(found, targets, pair, int(np.flatnonzero((targets.rows == i) & (targets.cols == j))[0]),
                 lambda x, t: targets.value(evaluate(box.configurations(x)), t))
    span = found[1.0][1] + found[-1.0][1]  # per target: max - min (the minima are negated)
    for sign in found:
        sampled, extreme, point, runs, reached = found[sign]
        tolerance = AGREEMENT * np.where(span > 0, span, np.abs(extreme))
        agreeing = (reached >= (extreme - tolerance)[:, None]).sum(axis=1)
        found[sign] = [sign * sampled, sign * extreme, box.configurations(point), runs, agreeing]
    return WorkspaceBounds(
        frame=str(Frame.LINK),
        inertia=extremes(targets, found, coupling=False),
        coupling=extremes(targets, found, coupling=True),
        lower=box.lower, upper=box.upper, held=box.held, held_at=box.held_at, samples=total, seed=seed,
    )


def crossing(found: dict, targets: Targets, pair: int, element: int, value) -> None:
    """Where ``h_ij`` changes sign in the box, ``min |k_ij|`` is 0: put the zero found between its extremes.

    ``found`` holds the signed per-target results (minima negated, unit-cube points);
    ``value(x, t)`` evaluates target ``t`` at points ``x`` ``(k, d)``.
    """
    t = targets.elements + pair
    low, high = -found[-1.0][1][element], found[1.0][1][element]
    if not low < 0.0 < high:
        return
    x = zero_between(lambda points: value(points, element), found[-1.0][2][element], found[1.0][2][element])
    k2 = float(value(x[None, :], t)[0])
    if -k2 >= found[-1.0][1][t]:
        found[-1.0][1][t], found[-1.0][2][t] = -k2, x


def sobol(dims: int, seed: int):
    """``draw(k)``: the next ``k`` points ``(k, dims)`` of a scrambled Sobol sequence in ``[0, 1]^dims``."""
    if dims == 0:
        return lambda k: np.zeros((k, 0))
    from scipy.stats import qmc

    engine = qmc.Sobol(dims, scramble=True, seed=seed)
    return engine.random


def search(objective, values: np.ndarray, points: np.ndarray, starts: int, *, scale: float = 1.0, refined: bool = True):
    """``(sampled, best, point, runs, reached)`` of one extreme (a maximum of ``objective``).

    ``values`` ``(K,)`` and ``points`` ``(K, d)`` are the best samples, best first; up to
    ``starts`` refinements run when ``refined``, with tolerances relative to ``scale``. ``reached`` ``(max(starts, 1),)`` holds the
    value each refinement ended at (``-inf`` where none ran).
    """
    best, point = values[0], points[0]
    reached = np.full(max(starts, 1), -np.inf)
    chosen = spread_starts(points, starts) if starts and refined else points[:0]
    for k, x0 in enumerate(chosen):
        x, value = refine(objective, x0, scale)
        reached[k] = value
        if value > best:
            best, point = value, x
    return values[0], best, point, len(chosen), reached


def extremes(targets: Targets, found: dict, *, coupling: bool) -> Extremes:
    """The :class:`Extremes` of H (or of ``|k|``) from the per-target results of :func:`workspace_bounds`."""
    (smax, hi, qhi, nhi, ahi), (smin, lo, qlo, nlo, alo) = found[1.0], found[-1.0]
    if coupling:  # the targets are k^2
        smax, hi, smin, lo = (np.sqrt(np.maximum(a, 0.0)) for a in (smax, hi, smin, lo))

    def m(a: np.ndarray) -> np.ndarray:
        return targets.matrices(a, coupling=coupling)

    return Extremes(min=m(lo), max=m(hi), argmin=m(qlo), argmax=m(qhi), sampled_min=m(smin), sampled_max=m(smax),
                    starts_min=m(nlo), starts_max=m(nhi), agreeing_min=m(alo), agreeing_max=m(ahi))

"""Simplified inertia matrices for control design, and their validation along a trajectory.

A simplified model ``H_s(q)`` keeps some elements of H (a symmetric ``mask``) and may
replace the diagonal by constants. It is judged by the inertial-torque error along the
trajectory, ``e(t) = H_s(q) qdd - H(q) qdd`` [N m, link side], and by whether ``H_s`` stays
positive definite at every sample (docs/coupling.md).

The models of the issue, from the most to the least detailed:
(a) ``full`` H(q); (b) ``masked``: H(q) without the droppable pairs; (e) ``block``:
block-diagonal H(q); (c) ``diagonal`` H_ii(q); (d) ``constant``: a constant diagonal.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from inertia_study.analysis.coupling.metrics import ThresholdError
from inertia_study.errors import InertiaStudyError

NOMINALS = ("mean", "max", "min")
BUDGET_METRICS = ("max", "rms")
FULL, DIAGONAL, CONSTANT, MASKED = 0, 1, 2, 3  # how the compiled accumulator evaluates a model


class PartitionError(InertiaStudyError, ValueError):
    """A block partition that does not split the axes into disjoint, covering blocks."""


@dataclass(frozen=True)
class SimplifiedModel:
    """One simplified inertia matrix.

    Attributes:
        name: ``full``, ``masked``, ``block``, ``diagonal`` or ``constant``.
        label: a line for tables, e.g. ``(c) diagonal H_ii(q)``.
        mask: ``(n, n)`` symmetric bool, the elements of H(q) kept (diagonal always True).
        constant: ``(n,)`` constant diagonal [link side, kg m^2 or kg], or None.
        blocks: the partition of a block-diagonal model (0-based axes), or None.

    """

    name: str
    label: str
    mask: np.ndarray
    constant: np.ndarray | None = None
    blocks: tuple[tuple[int, ...], ...] | None = None

    @property
    def kept_pairs(self) -> int:
        """Number of off-diagonal pairs (i < j) kept."""
        return int((self.mask.sum() - len(self.mask)) // 2)

    @property
    def diagonal(self) -> bool:
        """True when no off-diagonal element is kept."""
        return self.kept_pairs == 0

    @property
    def configuration_dependent(self) -> bool:
        """False for a constant matrix."""
        return self.constant is None

    @property
    def simplicity(self) -> tuple[int, bool]:
        """Sort key, simplest first: fewer coupling pairs, then constant before H(q)."""
        return (self.kept_pairs, self.configuration_dependent)

    def apply(self, H: np.ndarray) -> np.ndarray:
        """``H_s`` for a chunk ``H`` ``(k, n, n)`` (link side), a new array of the same shape."""
        if self.constant is not None:
            return np.broadcast_to(np.diag(self.constant), H.shape).copy()
        return H * self.mask


def full_model(n: int) -> SimplifiedModel:
    """(a) H(q) itself."""
    return SimplifiedModel("full", "(a) full H(q)", np.ones((n, n), dtype=bool))


def masked_model(mask: np.ndarray) -> SimplifiedModel:
    """(b) H(q) with the pairs outside ``mask`` ``(n, n)`` removed."""
    keep = np.asarray(mask, dtype=bool) | np.eye(len(mask), dtype=bool)
    if not np.array_equal(keep, keep.T):
        raise PartitionError("a coupling mask must be symmetric")
    return SimplifiedModel("masked", "(b) H(q) without droppable couplings", keep)


def diagonal_model(n: int) -> SimplifiedModel:
    """(c) the diagonal H_ii(q)."""
    return SimplifiedModel("diagonal", "(c) diagonal H_ii(q)", np.eye(n, dtype=bool))


def constant_model(values: np.ndarray, nominal: str) -> SimplifiedModel:
    """(d) a constant diagonal ``values`` ``(n,)`` (the ``nominal`` statistic of H_ii)."""
    values = np.asarray(values, dtype=float)
    return SimplifiedModel(
        "constant", f"(d) constant diagonal ({nominal} H_ii)", np.eye(len(values), dtype=bool), constant=values
    )


def block_model(blocks: Sequence[Sequence[int]], n: int) -> SimplifiedModel:
    """(e) block-diagonal H(q) over a partition of the axes (0-based)."""
    blocks = check_partition(blocks, n)
    mask = _block_mask(blocks, n)
    return SimplifiedModel("block", f"(e) block-diagonal H(q), axes {partition_text(blocks)}", mask, blocks=blocks)


def partition_text(blocks: Sequence[Sequence[int]]) -> str:
    """``1-3/4-6`` for 0-based blocks ``((0, 1, 2), (3, 4, 5))``; the form :func:`parse_partition` reads."""

    def one(block: Sequence[int]) -> str:
        if len(block) > 1 and list(block) == list(range(block[0], block[-1] + 1)):
            return f"{block[0] + 1}-{block[-1] + 1}"
        return ",".join(str(i + 1) for i in block)

    return "/".join(one(b) for b in blocks)


def check_partition(blocks: Sequence[Sequence[int]], n: int) -> tuple[tuple[int, ...], ...]:
    """``blocks`` as sorted tuples if they split axes ``0..n-1`` exactly once each."""
    seen: list[int] = []
    for block in blocks:
        if len(block) == 0:
            raise PartitionError("a block of the partition is empty")
        seen.extend(int(i) for i in block)
    outside = sorted({i + 1 for i in seen if not 0 <= i < n})
    if outside:
        raise PartitionError(f"block partition names axes {outside} but the robot has axes 1..{n}")
    twice = sorted({i + 1 for i in seen if seen.count(i) > 1})
    if twice:
        raise PartitionError(f"block partition puts axes {twice} in more than one block")
    missing = sorted(set(range(1, n + 1)) - {i + 1 for i in seen})
    if missing:
        raise PartitionError(f"block partition does not cover axes {missing} (every axis 1..{n} must be in one block)")
    return tuple(sorted(tuple(sorted(int(i) for i in b)) for b in blocks))


def parse_partition(text: str, n: int) -> tuple[tuple[int, ...], ...]:
    """Blocks from text such as ``1-3/4-6`` or ``1,2,3/4,5,6`` (1-based axes, ``/`` between blocks)."""
    blocks = []
    for part in text.split("/"):
        block: list[int] = []
        for item in part.split(","):
            item = item.strip()
            match = re.fullmatch(r"(\d+)(?:\s*-\s*(\d+))?", item)
            if not match:
                raise PartitionError(f"block partition {text!r}: cannot read {item!r} (write e.g. 1-3/4-6)")
            lo, hi = int(match[1]), int(match[2] or match[1])
            if hi < lo:
                raise PartitionError(f"block partition {text!r}: range {item!r} runs backwards")
            block.extend(range(lo - 1, hi))
        blocks.append(block)
    return check_partition(blocks, n)


def coupling_blocks(significant: np.ndarray) -> tuple[tuple[int, ...], ...]:
    """The connected components of the graph of significant pairs ``(n, n)`` bool.

    Every significant coupling lies inside a block, so the block model drops only
    droppable pairs (those between blocks).
    """
    n = len(significant)
    label = list(range(n))

    def root(i: int) -> int:
        while label[i] != i:
            i = label[i]
        return i

    for i, j in zip(*np.nonzero(np.triu(significant, 1))):
        label[root(int(j))] = root(int(i))
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(root(i), []).append(i)
    return tuple(sorted(tuple(g) for g in groups.values()))


def dropped_bound(mask: np.ndarray, share: np.ndarray) -> np.ndarray:
    """Per axis, ``sum_j share_ij`` over the dropped pairs ``(n,)``: a bound on the model's error.

    ``share`` ``(n, n)`` is ``max_t |h_ij qdd_j|`` (or its RMS) over the reference torque of
    axis i; by the triangle (Minkowski) inequality the dropped terms together cannot exceed it.
    """
    return np.where(np.asarray(mask, dtype=bool), 0.0, share).sum(axis=1)


def choose_blocks(strong: np.ndarray, share: np.ndarray, budget: float) -> tuple[tuple[int, ...], ...]:
    """Blocks from the coupling structure, merged until the dropped terms fit the budget.

    Start from the connected components of the strongly coupled pairs ``strong`` ``(n, n)``
    (``max |k_ij|`` above the coupling threshold: a structural coupling, whatever the
    trajectory), so no strong pair is ever split. While some axis' bound on the dropped
    coupling torque (:func:`dropped_bound` of ``share``) exceeds ``budget``, merge the two
    blocks joined by the largest pair share. The result meets the budget, or is one block.
    """
    blocks = [list(b) for b in coupling_blocks(strong)]
    while len(blocks) > 1 and dropped_bound(_block_mask(blocks, len(strong)), share).max() > budget:
        pair_share = share + share.T
        a, b = max(
            ((a, b) for a in range(len(blocks)) for b in range(a + 1, len(blocks))),
            key=lambda ab: pair_share[np.ix_(blocks[ab[0]], blocks[ab[1]])].max(),
        )
        blocks[a] = sorted(blocks[a] + blocks.pop(b))
    return tuple(sorted(tuple(b) for b in blocks))


def _block_mask(blocks: Sequence[Sequence[int]], n: int) -> np.ndarray:
    mask = np.zeros((n, n), dtype=bool)
    for block in blocks:
        mask[np.ix_(block, block)] = True
    return mask


def check_budget(budget: float) -> float:
    """An error budget (fraction of the reference torque) must be a finite number > 0."""
    if not (isinstance(budget, (int, float)) and np.isfinite(budget) and budget > 0):
        raise ThresholdError("error budget", budget, "> 0 (a fraction of the rated torque, e.g. 0.05)")
    return float(budget)


@dataclass(frozen=True)
class ModelErrors:
    """Inertial-torque error of one model against the full H along the trajectory.

    Attributes:
        rms: RMS over time of ``e_i = (H_s qdd - H qdd)_i`` [N m, link side], ``(n,)``.
        max: ``max_t |e_i|`` [N m], ``(n,)``.
        argmax: sample of that maximum, ``(n,)``.
        pd_failures: number of samples where ``H_s`` is not positive definite.
        first_failure: the first such sample, or None.

    """

    rms: np.ndarray
    max: np.ndarray
    argmax: np.ndarray
    pd_failures: int
    first_failure: int | None

    def relative(self, reference: np.ndarray) -> dict[str, np.ndarray]:
        """``rms`` and ``max`` as fractions of the reference torque ``(n,)``."""
        return {"rms": self.rms / reference, "max": self.max / reference}


class ModelErrorAccumulator:
    """Streams chunks of H into :class:`ModelErrors` for each model; memory one chunk."""

    def __init__(self, models: Sequence[SimplifiedModel], qdd: np.ndarray) -> None:
        n = qdd.shape[1]
        self.models = tuple(models)
        self.qdd = qdd
        self.count = 0
        self.sumsq = np.zeros((len(models), n))
        self.max = np.zeros((len(models), n))
        self.argmax = np.zeros((len(models), n), dtype=np.int64)
        self.failures = np.zeros(len(models), dtype=np.int64)
        self.first: list[int | None] = [None] * len(models)
        self.kinds = np.array([self._kind(m) for m in self.models], dtype=np.int64)
        self.masks = np.array([m.mask for m in self.models], dtype=np.bool_).reshape(len(models), n, n)
        self.constants = np.array([np.zeros(n) if m.constant is None else m.constant for m in self.models],
                                  dtype=np.float64).reshape(len(models), n)

    def add(self, samples: slice, H: np.ndarray) -> None:
        """Accumulate one chunk ``H`` ``(k, n, n)`` (link side) for ``samples``.

        One compiled pass over the chunk for every model (:func:`_add_errors`), without
        building ``H_s``: ``e = H_s qdd - H qdd`` per sample and model, its running sum of
        squares and first largest ``|e_i|``, and the definiteness of ``H_s`` (Cholesky).
        """
        if len(H) == 0:
            return
        first = np.array([-1 if f is None else f for f in self.first], dtype=np.int64)
        _add_errors(np.ascontiguousarray(H, dtype=np.float64), np.ascontiguousarray(self.qdd[samples], dtype=np.float64),
                    samples.start, self.kinds, self.masks, self.constants, self.sumsq, self.max, self.argmax,
                    self.failures, first)
        self.first = [None if f < 0 else int(f) for f in first]
        self.count += len(H)

    @staticmethod
    def _kind(simplified: SimplifiedModel) -> int:
        """How :func:`_add_errors` evaluates a model, without building ``H_s`` where its form allows.

        The same numbers as ``einsum(H_s, a) - tau``: a diagonal ``H_s`` times ``a`` is
        ``diag(H_s) * a`` exactly (the other terms of each sum are zeros); ``H_s = H`` gives
        zero; a constant diagonal is positive definite at every sample or at none.
        """
        if simplified.constant is not None:
            return CONSTANT
        if simplified.diagonal:
            return DIAGONAL
        if simplified.mask.all():
            return FULL
        return MASKED

    def merge(self, other: ModelErrorAccumulator) -> None:
        """Fold in ``other``, the accumulator of the samples that follow these (another range)."""
        self.count += other.count
        self.sumsq += other.sumsq
        better = other.max > self.max  # a tie keeps the earlier sample
        self.max[better] = other.max[better]
        self.argmax[better] = other.argmax[better]
        self.failures += other.failures
        self.first = [mine if mine is not None else theirs for mine, theirs in zip(self.first, other.first)]

    def __getstate__(self) -> dict:
        return {**self.__dict__, "qdd": None}  # shipped between processes without the trajectory

    def result(self) -> dict[str, ModelErrors]:
        """Errors by model name."""
        return {
            simplified.name: ModelErrors(
                rms=np.sqrt(self.sumsq[m] / self.count),
                max=self.max[m].copy(),
                argmax=self.argmax[m].copy(),
                pd_failures=int(self.failures[m]),
                first_failure=self.first[m],
            )
            for m, simplified in enumerate(self.models)
        }


LANES = 64  # samples evaluated side by side (SIMD lanes of the compiled loops)


@njit(cache=True, error_model="numpy")
def _einsum_lanes(X, a, w, out, even, odd):  # pragma: no cover - compiled
    """Per lane t < ``w``: ``sum_j X[j, t] a[j, t]`` in :func:`~inertia_study.analysis.coupling.sums.einsum_sum`'s order."""
    n = X.shape[0]
    even[:w] = 0.0
    odd[:w] = 0.0
    j = 0
    while n - j >= 8:
        for q in range(3, -1, -1):
            for t in range(w):
                even[t] += X[j + 2 * q, t] * a[j + 2 * q, t]
                odd[t] += X[j + 2 * q + 1, t] * a[j + 2 * q + 1, t]
        j += 8
    while j < n:
        if j + 1 < n:
            for t in range(w):
                even[t] += X[j, t] * a[j, t]
                odd[t] += X[j + 1, t] * a[j + 1, t]
        else:
            for t in range(w):
                even[t] += X[j, t] * a[j, t]
                odd[t] += 0.0
        j += 2
    for t in range(w):
        out[t] = (even[t] + odd[t]) + 0.0


@njit(cache=True, error_model="numpy")
def _cholesky_lanes(A, w, L, ok, s):  # pragma: no cover - compiled
    """Per lane t < ``w``: whether ``A[:, :, t]`` is positive definite (``L``, ``s``: scratch).

    The arithmetic of :func:`~inertia_study.analysis.coupling.definite.cholesky_ok`, lane by
    lane; a lane that fails runs on in NaN and stays failed.
    """
    n = A.shape[0]
    ok[:w] = True
    for j in range(n):
        for t in range(w):
            s[t] = A[j, j, t]
        for k in range(j):
            for t in range(w):
                s[t] -= L[j, k, t] * L[j, k, t]
        for t in range(w):
            ok[t] = ok[t] and s[t] > 0.0
            L[j, j, t] = np.sqrt(s[t])
        for i in range(j + 1, n):
            for t in range(w):
                s[t] = A[i, j, t]
            for k in range(j):
                for t in range(w):
                    s[t] -= L[i, k, t] * L[j, k, t]
            for t in range(w):
                L[i, j, t] = s[t] / L[j, j, t]


@njit(cache=True, error_model="numpy")
def _add_errors(H, a, start, kinds, masks, constants, sumsq, peak, peak_at, failures, first):  # pragma: no cover
    """:meth:`ModelErrorAccumulator.add`: every model's error and definiteness on a chunk ``H`` ``(k, n, n)``.

    Sums in the order of ``einsum("kij,kj->ki", H_s, a) - einsum("kij,kj->ki", H, a)`` and of
    the chunk's ``einsum("ki,ki->i", e, e)`` (:mod:`~inertia_study.analysis.coupling.sums`),
    so the errors are those of the numpy expressions. :data:`LANES` samples at a time, laid
    out sample-last so every step runs on all of them at once.
    """
    samples, n = H.shape[0], H.shape[1]
    models = kinds.shape[0]
    X = np.empty((n, n, LANES))
    A = np.empty((n, n, LANES))
    L = np.empty((n, n, LANES))
    acc = np.empty((n, LANES))
    tau = np.empty((n, LANES))
    e = np.empty((n, LANES))
    even = np.empty(LANES)
    odd = np.empty(LANES)
    ok = np.empty(LANES, dtype=np.bool_)
    squares = np.zeros((models, n))
    constant_ok = np.empty(models, dtype=np.bool_)
    for m in range(models):
        constant_ok[m] = True
        for i in range(n):
            if not constants[m, i] > 0:
                constant_ok[m] = False
    for b in range(0, samples, LANES):
        w = min(LANES, samples - b)
        for t in range(w):
            for i in range(n):
                acc[i, t] = a[b + t, i]
                for j in range(n):
                    X[i, j, t] = H[b + t, i, j]
        for i in range(n):
            _einsum_lanes(X[i], acc, w, tau[i], even, odd)
        for m in range(models):
            kind = kinds[m]
            if kind == FULL:
                _cholesky_lanes(X, w, L, ok, even)
                e[:, :w] = 0.0
            elif kind == DIAGONAL:
                ok[:w] = True
                for i in range(n):
                    for t in range(w):
                        e[i, t] = X[i, i, t] * acc[i, t] - tau[i, t]
                        ok[t] = ok[t] and X[i, i, t] > 0
            elif kind == CONSTANT:
                ok[:w] = constant_ok[m]
                for i in range(n):
                    for t in range(w):
                        e[i, t] = constants[m, i] * acc[i, t] - tau[i, t]
            else:
                for i in range(n):
                    for j in range(n):
                        keep = 1.0 if masks[m, i, j] else 0.0  # H * mask: a dropped term is +-0
                        for t in range(w):
                            A[i, j, t] = X[i, j, t] * keep
                for i in range(n):
                    _einsum_lanes(A[i], acc, w, e[i], even, odd)
                    for t in range(w):
                        e[i, t] -= tau[i, t]
                _cholesky_lanes(A, w, L, ok, even)
            for t in range(w):
                for i in range(n):
                    v = e[i, t]
                    squares[m, i] += v * v
                    if abs(v) > peak[m, i]:
                        peak[m, i] = abs(v)
                        peak_at[m, i] = start + b + t
                if not ok[t]:
                    failures[m] += 1
                    if first[m] < 0:
                        first[m] = start + b + t
    for m in range(models):
        for i in range(n):
            sumsq[m, i] += squares[m, i]


def meets_budget(errors: ModelErrors, reference: np.ndarray, budget: float, *, metric: str = "max") -> bool:
    """Whether the model is positive definite at every sample and within the budget.

    Every axis' error (``max`` or ``rms``) must be at most ``budget * reference``.
    """
    relative = errors.relative(reference)[metric]
    return errors.pd_failures == 0 and bool(np.all(relative <= budget))


def recommend(
    models: Sequence[SimplifiedModel],
    errors: dict[str, ModelErrors],
    reference: np.ndarray,
    budget: float,
    *,
    metric: str = "max",
) -> str:
    """The name of the simplest model meeting the budget (the full model always does)."""
    passing = [m for m in models if meets_budget(errors[m.name], reference, budget, metric=metric)]
    if not passing:
        return "full"
    return min(passing, key=lambda m: m.simplicity).name

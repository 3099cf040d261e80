"""Inertial coupling between axes along a trajectory: metrics, reference torques and flags.

Definitions (docs/coupling.md), with ``H`` the link-side inertia matrix (rotors included)
and ``qdd`` the link accelerations of the trajectory:

* normalised coupling ``k_ij = h_ij / sqrt(h_ii h_jj)`` [-]; ``|k_ij| < 1`` for a positive
  definite H. It is the same in the ``link`` and ``motor`` frames up to the sign of
  ``r_i r_j`` (a congruence ``R^-1 H R^-1``); for the non-symmetric ``paper`` frame the
  same number is ``sign(h_aij) sqrt(h_aij h_aji / (h_aii h_ajj))`` (:func:`inertia_study.analysis.elements.normalised_coupling`).
* coupling torque ``c_ij(t) = h_ij(t) qdd_j(t)`` [N m, link side]: the part of axis i's
  inertial torque caused by the acceleration of axis j; ``c_ii`` is the axis' own inertial
  torque. On the motor side it is ``c_ij / r_i``, so every ratio of torques of the same
  axis is the same on both sides of the gearbox.
* reference torque of axis i, link side: ``|r_i| tau_rated,i`` (an ideal gearbox), i.e.
  ``(h_ij / r_i) qdd_j`` is compared with the motor's rated torque (:func:`reference_torque`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from inertia_study.analysis.coupling.sums import pairwise_sum
from inertia_study.analysis.elements import coupling_matrix
from inertia_study.analysis.statistics import ElementAccumulator, ElementStats
from inertia_study.errors import InertiaStudyError
from inertia_study.model.drives import Drives

REFERENCES = ("rated", "max", "inertial")
VARIATION_CLASSES = ("negligibly", "somewhat", "significantly")


class ThresholdError(InertiaStudyError, ValueError):
    """A threshold or budget outside its valid range."""

    def __init__(self, name: str, value: float, valid: str) -> None:
        self.name = name
        self.value = value
        super().__init__(f"{name} must be {valid}, found {value!r}")


def check_fraction(name: str, value: float) -> float:
    """``value`` if it lies in (0, 1], else :class:`ThresholdError`."""
    if not (isinstance(value, (int, float)) and np.isfinite(value) and 0.0 < value <= 1.0):
        raise ThresholdError(name, value, "in (0, 1]")
    return float(value)


@dataclass(frozen=True)
class CouplingThresholds:
    """When an off-diagonal pair (i, j) of H may be dropped (docs/coupling.md).

    Attributes:
        torque_share: largest allowed ``max_t |h_ij qdd_j| / tau_ref,i`` (both rows) [-].
        coupling: largest allowed ``max_t |k_ij|`` [-].

    """

    torque_share: float = 0.01
    coupling: float = 0.1

    def __post_init__(self) -> None:
        check_fraction("torque-share threshold", self.torque_share)
        check_fraction("coupling threshold", self.coupling)


@dataclass(frozen=True)
class VariationThresholds:
    """``max/min`` of a diagonal element from which it varies somewhat, significantly."""

    somewhat: float = 1.1
    significantly: float = 1.5

    def __post_init__(self) -> None:
        if not (np.isfinite(self.somewhat) and self.somewhat > 1.0):
            raise ThresholdError("variation threshold 'somewhat'", self.somewhat, "> 1 (a max/min ratio)")
        if not (np.isfinite(self.significantly) and self.significantly > self.somewhat):
            raise ThresholdError(
                "variation threshold 'significantly'", self.significantly, f"> the 'somewhat' threshold {self.somewhat}"
            )

    def classify(self, ratio: np.ndarray) -> tuple[str, ...]:
        """The paper's wording for each ``max/min`` ratio: negligibly, somewhat, significantly."""
        levels = np.searchsorted([self.somewhat, self.significantly], np.asarray(ratio), side="right")
        return tuple(VARIATION_CLASSES[k] for k in levels)


@dataclass(frozen=True)
class CouplingStats:
    """Coupling metrics along a trajectory; all are the same in every frame (see module doc).

    Attributes:
        samples: number of samples T.
        k: statistics of ``k_ij(t)`` in the link frame, ``(n, n)`` each (diagonal 1).
        torque: statistics of ``c_ij(t) = h_ij qdd_j`` [N m, link side], ``(n, n)`` each.
        inertial_max: ``max_t |(H qdd)_i|`` [N m, link side], ``(n,)``.
        inertial_rms: RMS over time of ``(H qdd)_i`` [N m, link side], ``(n,)``.
        diagonal_argmin: sample where ``h_ii`` is smallest, ``(n,)``.

    """

    samples: int
    k: ElementStats
    torque: ElementStats
    inertial_max: np.ndarray
    inertial_rms: np.ndarray
    diagonal_argmin: np.ndarray

    @property
    def torque_max(self) -> np.ndarray:
        """``max_t |c_ij|`` [N m], ``(n, n)``; the diagonal is the own inertial torque."""
        return self.torque.max_abs

    @property
    def torque_rms(self) -> np.ndarray:
        """RMS over time of ``c_ij`` [N m], ``(n, n)``."""
        return np.sqrt(self.torque.mean**2 + self.torque.std**2)

    def own_ratio(self) -> dict[str, np.ndarray]:
        """Coupling torque relative to the axis' own inertial torque ``h_ii qdd_i``, ``(n, n)``.

        ``rms``: ``RMS(c_ij) / RMS(c_ii)``; ``max``: ``max|c_ij| / max|c_ii|``. A pointwise
        ratio is not used: ``qdd_i`` crosses zero while other axes accelerate. Infinite where
        axis i never accelerates but j does.
        """
        with np.errstate(divide="ignore", invalid="ignore"):
            rms = self.torque_rms / np.diag(self.torque_rms)[:, None]
            peak = self.torque_max / np.diag(self.torque_max)[:, None]
        return {"rms": np.nan_to_num(rms, nan=0.0), "max": np.nan_to_num(peak, nan=0.0)}

    def share(self, reference: np.ndarray) -> dict[str, np.ndarray]:
        """Coupling torque relative to the reference torque of its row axis, ``(n, n)``.

        ``max``: ``max_t |c_ij| / tau_ref,i``; ``rms``: ``RMS(c_ij) / tau_ref,i``.
        """
        ref = np.asarray(reference, dtype=float)[:, None]
        return {"max": self.torque_max / ref, "rms": self.torque_rms / ref}

    def k_in_frame(self, drives: Drives, frame: str) -> dict[str, np.ndarray]:
        """``max_abs``, ``min`` and ``max`` of ``k_ij`` in ``frame``.

        The sign of element (i, j) of the frame's scaling applies: ``r_i r_j`` for ``motor``,
        ``r_i`` for ``paper`` (:func:`~inertia_study.analysis.elements.normalised_coupling` takes the sign of ``h_aij``).
        """
        sign = np.sign(drives.scale(frame))
        lo, hi = self.k.min * sign, self.k.max * sign
        return {"max_abs": self.k.max_abs, "min": np.minimum(lo, hi), "max": np.maximum(lo, hi)}


class CouplingAccumulator:
    """Streams chunks of H (link side) into :class:`CouplingStats`; memory one chunk.

    Use as a sink of :func:`inertia_study.analysis.statistics.study_inertia`: ``add(samples, H)`` takes the
    accelerations of those samples from ``qdd`` ``(T, n)`` [rad/s^2 or m/s^2].
    """

    def __init__(self, qdd: np.ndarray) -> None:
        n = qdd.shape[1]
        self.qdd = qdd
        self.k = ElementAccumulator(n)
        self.torque = ElementAccumulator(n)
        self.inertial_max = np.zeros(n)
        self.inertial_sumsq = np.zeros(n)
        self.diagonal_min = np.full(n, np.inf)
        self.diagonal_argmin = np.zeros(n, dtype=np.int64)

    def add(self, samples: slice, H: np.ndarray) -> None:
        """Accumulate one chunk: ``H`` ``(k, n, n)`` for ``samples``.

        One compiled pass over the chunk (:func:`_add_chunk`), no ``(k, n, n)`` temporaries:
        the same ``k_ij`` (:func:`~inertia_study.analysis.elements.coupling_matrix`'s formula),
        ``c_ij`` and extremes as the numpy expressions, sums in sample order.
        """
        if len(H) == 0:
            return
        H = np.ascontiguousarray(H, dtype=np.float64)
        a = np.ascontiguousarray(self.qdd[samples], dtype=np.float64)
        k, c = self.k, self.torque
        if k.shift is None or c.shift is None:  # shifting by a typical value keeps sumsq accurate
            k.shift = coupling_matrix(H[:1])[0]
            c.shift = H[0] * a[0]
        _add_chunk(H, a, samples.start, k.shift, k.min, k.max, k.max_abs, k.argmax_abs, k.sum, k.sumsq,
                   c.shift, c.min, c.max, c.max_abs, c.argmax_abs, c.sum, c.sumsq,
                   self.inertial_max, self.inertial_sumsq, self.diagonal_min, self.diagonal_argmin)
        k.count += len(H)
        c.count += len(H)

    def merge(self, other: CouplingAccumulator) -> None:
        """Fold in ``other``, the accumulator of the samples that follow these (another range)."""
        self.k.merge(other.k)
        self.torque.merge(other.torque)
        np.maximum(self.inertial_max, other.inertial_max, out=self.inertial_max)
        self.inertial_sumsq += other.inertial_sumsq
        lower = other.diagonal_min < self.diagonal_min  # a tie keeps the earlier sample
        self.diagonal_min[lower] = other.diagonal_min[lower]
        self.diagonal_argmin[lower] = other.diagonal_argmin[lower]

    def __getstate__(self) -> dict:
        return {**self.__dict__, "qdd": None}  # shipped between processes without the trajectory

    def result(self) -> CouplingStats:
        """The accumulated metrics."""
        count = self.k.count
        return CouplingStats(
            samples=count,
            k=self.k.result(),
            torque=self.torque.result(),
            inertial_max=self.inertial_max.copy(),
            inertial_rms=np.sqrt(self.inertial_sumsq / count),
            diagonal_argmin=self.diagonal_argmin.copy(),
        )


@njit(cache=True)
def _add_chunk(H, a, start, ks, klo, khi, kpeak, kat, ksum, ksq, cs, clo, chi, cpeak, cat, csum, csq,
               inertial_max, inertial_sumsq, diagonal_min, diagonal_argmin):  # pragma: no cover - compiled
    """:meth:`CouplingAccumulator.add` on a chunk ``H`` ``(k, n, n)`` with accelerations ``a`` ``(k, n)``.

    ``tau_i`` is summed in the order of ``C.sum(axis=2)`` and its squares per chunk as
    ``einsum("ki,ki->i")`` does (:mod:`~inertia_study.analysis.coupling.sums`).
    """
    samples, n = H.shape[0], H.shape[1]
    root = np.empty(n)
    c = np.empty(n)
    squares = np.zeros(n)
    for t in range(samples):
        at = start + t
        for i in range(n):
            root[i] = np.sqrt(H[t, i, i])
        for i in range(n):
            for j in range(n):
                h = H[t, i, j]
                v = h / (root[i] * root[j])
                if v < klo[i, j]:
                    klo[i, j] = v
                if v > khi[i, j]:
                    khi[i, j] = v
                if abs(v) > kpeak[i, j]:
                    kpeak[i, j] = abs(v)
                    kat[i, j] = at
                d = v - ks[i, j]
                ksum[i, j] += d
                ksq[i, j] += d * d
                v = h * a[t, j]
                c[j] = v
                if v < clo[i, j]:
                    clo[i, j] = v
                if v > chi[i, j]:
                    chi[i, j] = v
                if abs(v) > cpeak[i, j]:
                    cpeak[i, j] = abs(v)
                    cat[i, j] = at
                d = v - cs[i, j]
                csum[i, j] += d
                csq[i, j] += d * d
            tau = pairwise_sum(c, n)
            if abs(tau) > inertial_max[i]:
                inertial_max[i] = abs(tau)
            squares[i] += tau * tau
            if H[t, i, i] < diagonal_min[i]:
                diagonal_min[i] = H[t, i, i]
                diagonal_argmin[i] = at
    for i in range(n):
        inertial_sumsq[i] += squares[i]


@dataclass(frozen=True)
class ReferenceTorque:
    """Per axis the torque errors and coupling torques are measured against.

    Attributes:
        values: ``(n,)`` [N m, link side] (``|r_i|`` times the motor-side torque).
        basis: per axis ``"rated"``, ``"max"`` or ``"inertial"`` (the full model's peak
            inertial torque along the trajectory, used where the drive data lacks the torque).

    """

    values: np.ndarray
    basis: tuple[str, ...]

    @property
    def motor_side(self) -> bool:
        """True when every axis is referred to a motor torque (rated or max)."""
        return all(b != "inertial" for b in self.basis)


def reference_torque(drives: Drives, inertial_max: np.ndarray, *, kind: str = "rated") -> ReferenceTorque:
    """Link-side reference torque per axis: ``|r_i| tau_rated,i`` (or ``tau_max`` for ``max``).

    An axis without that motor torque (or with ``kind="inertial"``) falls back to
    ``inertial_max``, the full model's ``max_t |(H qdd)_i|``, and says so in ``basis``.
    Gearbox efficiency is taken as 1.
    """
    if kind not in REFERENCES:
        raise ThresholdError("reference", kind, f"one of {', '.join(REFERENCES)}")  # type: ignore[arg-type]
    motor = {"rated": drives.rated_torque, "max": drives.max_torque}.get(kind)
    link = None if motor is None else np.abs(drives.link_torque(motor))
    values, basis = np.array(inertial_max, dtype=float), []
    for i in range(len(values)):
        if link is not None and drives.known[i] and np.isfinite(link[i]):
            values[i] = link[i]
            basis.append(kind)
        else:
            basis.append("inertial")
    values[values <= 0] = np.inf  # an axis that never accelerates: every share is 0
    return ReferenceTorque(values=values, basis=tuple(basis))


@dataclass(frozen=True)
class CouplingFlags:
    """Which off-diagonal pairs of H may be dropped.

    Attributes:
        thresholds: the thresholds used.
        share: ``max(share_ij, share_ji)`` per pair, ``(n, n)`` symmetric, diagonal 0.
        k_max: ``max_t |k_ij|``, ``(n, n)``.
        droppable: ``(n, n)`` symmetric bool, False on the diagonal.

    """

    thresholds: CouplingThresholds
    share: np.ndarray
    k_max: np.ndarray
    droppable: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        """Elements kept by the simplified model: the diagonal and every significant pair."""
        return ~self.droppable

    @property
    def significant(self) -> np.ndarray:
        """Off-diagonal pairs that must stay, ``(n, n)`` bool."""
        off = ~np.eye(len(self.droppable), dtype=bool)
        return off & ~self.droppable


def flag_couplings(stats: CouplingStats, reference: ReferenceTorque, thresholds: CouplingThresholds) -> CouplingFlags:
    """Mark pair (i, j) droppable when both rows' torque shares and ``|k_ij|`` are small.

    Dropping h_ij also drops h_ji (H stays symmetric), so the pair is judged on the larger
    share: ``max_t |h_ij qdd_j| / tau_ref,i`` and ``max_t |h_ji qdd_i| / tau_ref,j``.
    """
    share = stats.share(reference.values)["max"]
    pair_share = np.maximum(share, share.T)
    np.fill_diagonal(pair_share, 0.0)
    k_max = stats.k.max_abs.copy()
    droppable = (pair_share <= thresholds.torque_share) & (k_max <= thresholds.coupling)
    np.fill_diagonal(droppable, False)
    return CouplingFlags(thresholds=thresholds, share=pair_share, k_max=k_max, droppable=droppable)

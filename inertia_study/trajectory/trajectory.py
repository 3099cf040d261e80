"""Trajectories: joint positions, velocities and accelerations on a time axis.

Shapes (docs/conventions.md): ``t`` is ``(T,)`` in [s], strictly increasing; ``q``, ``qd``,
``qdd`` are ``(T, n)`` in joint order, in [rad], [rad/s], [rad/s^2] (or [m], [m/s], [m/s^2]
for prismatic joints).
"""

from __future__ import annotations

import os
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

from inertia_study import pages
from inertia_study.errors import TrajectoryError
from inertia_study.model.limits import MAX_MAGNITUDE
from inertia_study.stages import stage

DERIVATIVE_HALF_WIDTH = 3  # samples either side of the local fit (a 7-sample window)
DERIVATIVE_DEGREE = 3  # cubic: exact for cubic motion, unbiased qdd for quadratic motion
GAP_FACTOR = 5.0  # a step longer than this many median periods is a gap: no derivative window spans it
MAX_TIME = 1e12  # [s] the largest |t| a trajectory may have (epoch seconds are about 1.8e9)
MIN_STEP = 1e-9  # [s] the smallest time step (closer samples make derivatives overflow)
MAX_VALUE = 1e12  # the largest |q|, |qd|, |qdd| [SI] (beyond, derivatives and H overflow or mean nothing)
_CHUNK = 65536


@dataclass(frozen=True)
class Trajectory:
    """A joint trajectory.

    Attributes:
        t: sample times ``(T,)`` [s], strictly increasing.
        q: joint positions ``(T, n)``.
        qd: joint velocities ``(T, n)``.
        qdd: joint accelerations ``(T, n)``.
        joint_names: the ``n`` joints, in the robot's order.
        source: where it came from (a path or a description), for reports.
        derivatives: how ``qd`` and ``qdd`` were obtained, said in the output.
        notes: what reading it found worth saying (ignored joints, dropped duplicates, gaps).
        start_time_ns: the absolute time of ``t = 0`` [ns since the epoch] when the source has
            one (a recording's first stamp), else ``None``.

    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    joint_names: tuple[str, ...]
    source: str = ""
    derivatives: str = "given"
    notes: tuple[str, ...] = ()
    start_time_ns: int | None = None

    @property
    def samples(self) -> int:
        """Number of samples T."""
        return len(self.t)

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]`` [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def period(self) -> float:
        """Median sample period [s]."""
        return float(np.median(np.diff(self.t)))


def check_time(t: np.ndarray, context: str = "") -> None:
    """Raise unless ``t`` has at least 2 finite, strictly increasing samples."""
    if t.ndim != 1 or len(t) < 2:
        raise TrajectoryError(f"{context}a trajectory needs at least 2 samples, found {t.size}")
    if use_compiled(len(t)):
        from inertia_study.trajectory.compiled import time_faults

        bad, backwards, small = time_faults(t, MIN_STEP)  # one pass, no temporaries
        steps = None
    else:
        steps = np.diff(t)
        bad = int(np.flatnonzero(~np.isfinite(t))[0]) if not np.all(np.isfinite(t)) else -1
        backwards = int(np.flatnonzero(steps <= 0)[0]) + 1 if np.any(steps <= 0) else -1
        small = int(np.flatnonzero(steps < MIN_STEP)[0]) + 1 if np.any(steps < MIN_STEP) else -1
    if bad >= 0:
        raise TrajectoryError(f"{context}time is not finite at sample {bad}")
    if backwards >= 0:
        k = backwards
        raise TrajectoryError(
            f"{context}time must be strictly increasing: sample {k} at t = {t[k]:.9g} s follows t = {t[k - 1]:.9g} s"
        )
    if small >= 0:
        k = small
        raise TrajectoryError(
            f"{context}time steps must be at least {MIN_STEP:g} s: sample {k} at t = {t[k]:.9g} s comes "
            f"{t[k] - t[k - 1] if steps is None else steps[k - 1]:.3g} s after the one before (are the times in seconds?)"
        )


def first_beyond(values: np.ndarray, limit: float) -> tuple[int, int] | None:
    """The first ``(sample, axis)`` of ``values`` ``(T, n)`` (row-major order) where ``|value| <= limit`` fails (NaN too)."""
    if use_compiled(len(values)) and values.ndim == 2 and values.flags.c_contiguous:
        from inertia_study.trajectory.compiled import first_beyond as scan

        at = int(scan(values.reshape(-1), limit))  # row-major: the first sample first
        return divmod(at, values.shape[1]) if at >= 0 else None
    bad = ~(np.abs(values) <= limit)
    if not bad.any():
        return None
    k, axis = np.argwhere(bad)[0]
    return int(k), int(axis)


FINITE = float(np.finfo(float).max)  # |x| <= FINITE: x is finite


def local_polynomial_derivatives(
    t: np.ndarray, q: np.ndarray, *, half_width: int = DERIVATIVE_HALF_WIDTH, degree: int = DERIVATIVE_DEGREE,
    compiled: bool | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivatives by local least-squares polynomials (Savitzky-Golay).

    At each sample a polynomial of ``degree`` is fitted by least squares to the
    ``2 * half_width + 1`` nearest samples (the window slides inwards at the ends) in the
    true, possibly non-uniform, times; its derivatives at the sample are the estimates. The
    fit is exact for polynomials up to ``degree``; a wider window averages more noise away
    (noise in qd falls roughly as ``w^-1.5``, in qdd as ``w^-2.5`` for ``w`` samples). No
    window spans a gap (a step longer than ``GAP_FACTOR`` median steps: a recorder paused),
    each stretch between gaps is fitted on its own with its windows sliding inwards at its
    ends, so a gap of an hour cannot make the normal equations ill-conditioned.

    The normal equations ``G c = V^T y`` (``G`` the Hankel matrix of the moments of the
    window's time offsets) are solved by a Cholesky factorisation written out for the small
    ``(degree + 1)`` system: in one compiled pass over the samples
    (:func:`inertia_study.trajectory.compiled.fit_stretch`, no temporaries, parts of long
    stretches on :func:`fit_threads` threads), or with ``compiled=False`` by the same
    arithmetic vectorised with numpy over whole arrays of samples: the same numbers bit for
    bit (the reference the compiled loop is tested against). By default (``None``) the
    compiled loop runs from :data:`COMPILED_FROM` samples on (below, numba's import would
    cost more than it saves).

    Args:
        t: times ``(T,)`` [s], strictly increasing.
        q: positions ``(T, n)``.
        half_width: samples either side of the centre.
        degree: polynomial degree (at least 2; reduced when there are too few samples).
        compiled: the compiled loop, the numpy route, or ``None``: by the number of samples.

    Returns:
        ``(qd, qdd)``, each ``(T, n)``.

    """
    steps = np.diff(t)
    median = float(np.median(steps)) if len(t) > 1 else 0.0
    gaps = np.flatnonzero(steps > GAP_FACTOR * median) + 1 if len(t) > 2 else np.zeros(0, int)
    if not (compiled if compiled is not None else use_compiled(len(t))):
        if gaps.size:
            qd, qdd = np.zeros_like(q, dtype=float), np.zeros_like(q, dtype=float)
            for lo, hi in zip(np.r_[0, gaps], np.r_[gaps, len(t)]):
                if hi - lo >= 2:  # an isolated sample between gaps keeps zero derivatives
                    qd[lo:hi], qdd[lo:hi] = _derivatives(t[lo:hi], q[lo:hi], half_width, degree)
            return qd, qdd
        return _derivatives(t, q, half_width, degree)
    return _fit(t, q, steps, median, gaps, half_width, degree, second=True)


def local_polynomial_slope(t: np.ndarray, y: np.ndarray, *, half_width: int = DERIVATIVE_HALF_WIDTH,
                           degree: int = DERIVATIVE_DEGREE, compiled: bool | None = None) -> np.ndarray:
    """The first derivative of :func:`local_polynomial_derivatives` alone ``(T, n)`` (the same numbers).

    The compiled loop then solves for one coefficient and allocates one array (``qdd`` from
    given ``qd`` needs no second derivative of ``qd``).
    """
    if not (compiled if compiled is not None else use_compiled(len(t))):
        return local_polynomial_derivatives(t, y, half_width=half_width, degree=degree, compiled=False)[0]
    steps = np.diff(t)
    median = float(np.median(steps)) if len(t) > 1 else 0.0
    gaps = np.flatnonzero(steps > GAP_FACTOR * median) + 1 if len(t) > 2 else np.zeros(0, int)
    return _fit(t, y, steps, median, gaps, half_width, degree, second=False)[0]


def _fit(t, q, steps, median: float, gaps, half_width: int, degree: int, *, second: bool) -> tuple[np.ndarray, np.ndarray]:
    """The compiled route of :func:`local_polynomial_derivatives` (``second``: the second derivative too)."""
    from inertia_study.trajectory.compiled import fit_stretch

    y = q if q.dtype == np.float64 else q.astype(float)
    qd = pages.empty(q.shape)  # as long as the trajectory, written once: small pages (inertia_study.pages)
    qdd = pages.empty(q.shape) if second else np.empty((0, q.shape[1]))
    parts = []
    for lo, hi in zip(np.r_[0, gaps].tolist(), np.r_[gaps, len(t)].tolist()):
        if hi - lo < 2:
            qd[lo:hi] = 0.0  # an isolated sample between gaps keeps zero derivatives
            qdd[lo:hi] = 0.0
            continue
        scale = median if not gaps.size else float(np.median(steps[lo:hi - 1]))  # keeps the normal equations well conditioned
        cuts = np.linspace(lo, hi, min(fit_threads(), max(1, (hi - lo) // _PART)) + 1).astype(int)
        parts += [(lo, hi, int(a), int(b), scale) for a, b in zip(cuts[:-1], cuts[1:])]

    def fit(part) -> None:
        lo, hi, a, b, scale = part
        fit_stretch(t, y, lo, hi, a, b, half_width, degree, scale, scale**2, qd, qdd, second)

    run_parts(fit, parts)
    return qd, qdd


def run_parts(function, parts: list) -> list:
    """``[function(part) for part in parts]``, on :func:`fit_threads` threads when there are several parts.

    For compiled loops that release the GIL (:mod:`.compiled`).
    """
    if len(parts) < 2:
        return [function(part) for part in parts]
    with ThreadPoolExecutor(max_workers=fit_threads(), thread_name_prefix="trajectory") as pool:
        return list(pool.map(function, parts))


_PART = 1 << 18  # samples: a stretch is cut into parts of at least this many for threads
COMPILED_FROM = 1 << 14  # samples: shorter trajectories are built with numpy (the same numbers)
IMPORT_NUMBA_FROM = 1 << 20  # samples: from here on the compiled loops pay for numba's start-up (0.5 s, 100 MB)


def use_compiled(samples: int) -> bool:
    """Whether to build a trajectory of ``samples`` with the compiled loops (:mod:`.compiled`).

    From :data:`COMPILED_FROM` samples when numba is already imported (``analyze``'s kernels,
    a reader's compiled walk), else from :data:`IMPORT_NUMBA_FROM`: below, numba's start-up
    costs more than the loops save.
    """
    return samples >= COMPILED_FROM and (samples >= IMPORT_NUMBA_FROM or "numba" in sys.modules)


def fit_threads() -> int:
    """Threads that fit the derivatives of a long trajectory: the CPUs the process may use, at most 2.

    The fit is independent per sample, so the parts need no barrier but the end.
    """
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cpus = os.cpu_count() or 1
    return max(1, min(2, cpus))


def _derivatives(t: np.ndarray, q: np.ndarray, half_width: int, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`local_polynomial_derivatives` of samples with no gap."""
    T = len(t)
    width = min(2 * half_width + 1, T)
    degree = min(degree, width - 1)
    half = width // 2
    qd = np.empty_like(q, dtype=float)
    qdd = np.zeros_like(q, dtype=float)
    scale = float(np.median(np.diff(t)))  # keeps the normal equations well conditioned
    lo_in, hi_in = half, T - (width - 1 - half)  # samples whose window is centred on them
    edges = np.r_[0:lo_in, max(lo_in, hi_in):T]
    if edges.size:
        start = np.clip(edges - half, 0, T - width)
        qd[edges], qdd[edges] = _fit_window(t, q, edges, [start + j for j in range(width)], degree, scale)
    for lo in range(lo_in, hi_in, _CHUNK):
        hi = min(hi_in, lo + _CHUNK)
        window = [slice(lo - half + j, hi - half + j) for j in range(width)]
        qd[lo:hi], qdd[lo:hi] = _fit_window(t, q, slice(lo, hi), window, degree, scale)
    return qd, qdd


def _fit_window(t, q, centre, window, degree: int, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Derivatives at the samples ``centre`` from the samples ``window[j]``.

    ``window`` holds one index array or slice per window position; moments, Cholesky, then
    ``c_r = e_r^T G^-1 V^T y``.
    """
    xs = [(t[w] - t[centre]) / scale for w in window]
    moments = [np.zeros_like(xs[0]) for _ in range(2 * degree + 1)]
    for x in xs:
        power = np.ones_like(x)
        moments[0] += power
        for p in range(1, 2 * degree + 1):
            power = power * x
            moments[p] += power
    rows = (1, 2) if degree >= 2 else (1,)
    estimates = []
    for z in _hankel_cholesky_solve(moments, degree + 1, rows):
        estimate = np.zeros(())  # broadcasts to the first term, like 0.0
        for x, w in zip(xs, window):
            weight = z[degree]
            for a in range(degree - 1, -1, -1):  # Horner: sum_a z_a x^a
                weight = weight * x + z[a]
            estimate = estimate + weight[:, None] * q[w]
        estimates.append(estimate)
    qd = estimates[0] / scale
    qdd = 2.0 * estimates[1] / scale**2 if degree >= 2 else np.zeros_like(qd)
    return qd, qdd


def _hankel_cholesky_solve(moments: list[np.ndarray], size: int, rows: tuple[int, ...]) -> list[list[np.ndarray]]:
    """Solve ``G z = e_r`` for each ``r`` in ``rows``, ``G[a][b] = moments[a + b]``.

    Every entry is an array over samples: a batch of small symmetric positive definite systems.
    """
    L = [[np.zeros(0)] * size for _ in range(size)]
    for i in range(size):
        for j in range(i + 1):
            s = moments[i + j]
            for p in range(j):
                s = s - L[i][p] * L[j][p]
            L[i][j] = np.sqrt(s) if i == j else s / L[j][j]
    solutions = []
    for r in rows:
        y: list[np.ndarray] = []
        for i in range(size):
            s = (1.0 if i == r else 0.0) - sum((L[i][p] * y[p] for p in range(i)), np.zeros_like(moments[0]))
            y.append(s / L[i][i])
        z: list[np.ndarray] = [np.zeros(0)] * size
        for i in reversed(range(size)):
            s = y[i] - sum((L[p][i] * z[p] for p in range(i + 1, size)), np.zeros_like(moments[0]))
            z[i] = s / L[i][i]
        solutions.append(z)
    return solutions


def make_trajectory(
    t: np.ndarray,
    q: np.ndarray,
    joint_names: tuple[str, ...],
    *,
    qd: np.ndarray | None = None,
    qdd: np.ndarray | None = None,
    source: str = "",
    half_width: int = DERIVATIVE_HALF_WIDTH,
) -> Trajectory:
    """A validated trajectory; missing derivatives are estimated and the method recorded.

    Given velocities without accelerations: ``qdd`` comes from fitting ``qd``.
    """
    context = f"{source}: " if source else ""
    check_time(t, context)
    within = set()  # the given arrays already known to be within MAX_MAGNITUDE (so finite)
    for name, array in (("q", q), ("qd", qd), ("qdd", qdd)):
        if array is not None and array.shape != (len(t), len(joint_names)):
            raise TrajectoryError(
                f"{context}{name} has shape {array.shape}, expected ({len(t)}, {len(joint_names)}) for joints "
                f"{', '.join(joint_names)}"
            )
        if array is None or first_beyond(array, MAX_MAGNITUDE) is None:
            within.add(name)  # one pass answers both checks
            continue
        found = first_beyond(array, FINITE)
        if found is not None:
            k, axis = found
            raise TrajectoryError(f"{context}{name} of joint {joint_names[axis]!r} is not finite at sample {k}")
    given = {"q": q, "qd": qd, "qdd": qdd}
    with np.errstate(all="ignore"):  # an overflow is found and named below
        qd, qdd, how = _derive(t, q, qd, qdd, half_width)
    arrays = {name: array for name, array in (("q", q), ("qd", qd), ("qdd", qdd))
              if not (name in within and array is given[name])}  # derived ones, and given ones beyond the limit
    check_magnitudes(t, arrays, joint_names, context, derived=how != "given")
    return Trajectory(t=t, q=q, qd=qd, qdd=qdd, joint_names=tuple(joint_names), source=source, derivatives=how)


def _derive(t, q, qd, qdd, half_width: int) -> tuple[np.ndarray, np.ndarray, str]:
    """The missing derivatives, and how they were obtained."""
    how = "given"
    if qd is None:
        with stage("derivatives"):
            qd, qdd_fit = local_polynomial_derivatives(t, q, half_width=half_width)
        how = f"derived: local cubic least-squares fit over {2 * half_width + 1} samples"
        if qdd is None:
            qdd = qdd_fit
        else:
            how = "qd " + how + "; qdd given"
    elif qdd is None:
        with stage("derivatives"):
            qdd = local_polynomial_slope(t, qd, half_width=half_width)
        how = f"qd given; qdd derived: local cubic least-squares fit of qd over {2 * half_width + 1} samples"
    return qd, qdd, how


def check_magnitudes(t: np.ndarray, arrays: dict[str, np.ndarray], joint_names: tuple[str, ...], context: str,
                     derived: bool) -> None:
    """Raise unless every value is finite and within :data:`MAX_MAGNITUDE` (no motion has more)."""
    for name, array in arrays.items():
        found = first_beyond(array, MAX_MAGNITUDE)
        if found is not None:
            k, axis = found
            how = " once derived from the positions" if derived and name != "q" else ""
            raise TrajectoryError(
                f"{context}{name} of joint {joint_names[axis]!r} is {array[k, axis]:.3g} at sample {k} "
                f"(t = {t[k]:.6g} s){how}: beyond {MAX_MAGNITUDE:g} in SI units, not a motion (wrong units or time steps?)"
            )


@dataclass(frozen=True)
class LimitExcursion:
    """How one axis leaves its position limits along a trajectory.

    Attributes:
        axis: the axis (0-based, model order).
        first: the first sample outside the limits.
        samples: how many samples are outside.
        excess: the largest distance beyond a limit [rad or m].
        worst: the sample of that largest distance.
        value: the position there [rad or m].
        bound: the limit it passes there [rad or m].

    """

    axis: int
    first: int
    samples: int
    excess: float
    worst: int
    value: float
    bound: float


def limit_excursions(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> list[LimitExcursion]:
    """One :class:`LimitExcursion` per axis of ``q`` ``(T, n)`` that leaves ``[lower, upper]`` ``(n,)``."""
    found = []
    for axis in range(q.shape[1]):
        x = q[:, axis]
        below = np.maximum(lower[axis] - x, 0.0)
        above = np.maximum(x - upper[axis], 0.0)
        outside = np.flatnonzero((below > 0) | (above > 0))
        if not outside.size:
            continue
        excess = np.maximum(below, above)
        worst = int(np.argmax(excess))
        bound = lower[axis] if below[worst] > 0 else upper[axis]
        found.append(LimitExcursion(axis, int(outside[0]), int(outside.size), float(excess[worst]), worst,
                                    float(x[worst]), float(bound)))
    return found


FULL_TURN = 2 * np.pi  # [rad]
DEGREES_MARGIN = 1.5  # a revolute position beyond this many times its largest |limit| (and a full turn) looks like degrees


def looks_like_degrees(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, revolute: np.ndarray) -> tuple[int, int] | None:
    """The first ``(sample, axis)`` whose position looks like degrees, or None.

    A revolute axis with limits whose value is beyond a full turn and beyond
    ``DEGREES_MARGIN`` times its largest limit in magnitude: recordings leave their limits
    by small margins, degrees by a factor of up to 57. Axes without limits (continuous
    joints, which may turn many times) and prismatic axes are not judged.

    Args:
        q: positions ``(T, n)``.
        lower: lower position limits ``(n,)`` [rad or m] (infinite: none).
        upper: upper position limits ``(n,)``.
        revolute: ``(n,)`` True for revolute axes.

    """
    first: tuple[int, int] | None = None
    for axis in np.flatnonzero(revolute):
        bound = max(abs(float(lower[axis])), abs(float(upper[axis])))
        if not np.isfinite(bound):
            continue
        beyond = np.flatnonzero(np.abs(q[:, axis]) > max(FULL_TURN, DEGREES_MARGIN * bound))
        if beyond.size and (first is None or beyond[0] < first[0]):
            first = (int(beyond[0]), int(axis))
    return first


def window_trajectory(trajectory: Trajectory, start: float | None = None, end: float | None = None) -> Trajectory:
    """The samples with ``start <= t <= end`` [s] (either bound may be ``None``)."""
    t = trajectory.t
    keep = np.ones(len(t), dtype=bool)
    if start is not None:
        keep &= t >= start
    if end is not None:
        keep &= t <= end
    if keep.sum() < 2:
        raise TrajectoryError(
            f"{trajectory.source}: the window [{start}, {end}] s keeps {int(keep.sum())} sample(s) of "
            f"t = {t[0]:.6g} .. {t[-1]:.6g} s; a trajectory needs at least 2"
        )
    return replace(trajectory, t=t[keep], q=trajectory.q[keep], qd=trajectory.qd[keep], qdd=trajectory.qdd[keep])

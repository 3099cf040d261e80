"""Comparing the inertia-matrix backends on one robot: agreement, arithmetic, speed.

For each backend: the largest difference from Pinocchio's CRBA relative to the largest
element of H (on ``check_samples`` random configurations), the multiplications and additions
one sample costs (counted, :mod:`inertia_study.dynamics.complexity`), and the wall time per sample
over ``samples`` random configurations, computed chunk by chunk as the study does (after a
warm-up call, so compilation is not timed; best of three passes).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from inertia_study.dynamics.backends import BACKENDS, make_backend
from inertia_study.dynamics.complexity import count_backend
from inertia_study.dynamics.inertia import CHUNK_SIZE
from inertia_study.errors import InertiaStudyError
from inertia_study.model.limits import MAX_SAMPLES, MAX_SYMBOLIC_JOINTS
from inertia_study.model.robot import Robot
from inertia_study.progress import SILENT, Stages


@dataclass(frozen=True)
class MethodReport:
    """One backend on one robot.

    Attributes:
        method: the backend's name.
        supported: False when the backend refuses the robot (``note`` says why).
        max_difference: ``max |H - H_crba| / max |H_crba|`` [-].
        products, additions, trig: per sample (None when not countable).
        seconds_per_sample: measured wall time per sample [s].
        setup_seconds: building the backend (derivation, compilation, cache) [s].
        note: why unsupported, or a remark.
        error: the backend's refusal, when it refused the robot (its message is ``note``).

    """

    method: str
    supported: bool
    max_difference: float = float("nan")
    products: int | None = None
    additions: int | None = None
    trig: int | None = None
    seconds_per_sample: float = float("nan")
    setup_seconds: float = float("nan")
    note: str = ""
    error: InertiaStudyError | None = None


def random_configurations(robot: Robot, samples: int, *, seed: int = 0) -> np.ndarray:
    """``(samples, n)`` uniform within the joint limits (+-pi rad or +-0.5 m where none)."""
    default = np.where(np.array(robot.joint_types) == "prismatic", 0.5, np.pi)
    lower = np.where(np.isfinite(robot.lower), robot.lower, -default)
    upper = np.where(np.isfinite(robot.upper), robot.upper, default)
    return np.random.default_rng(seed).uniform(lower, upper, (samples, robot.n))


def time_backend(backend, q: np.ndarray, size: int, *, repeat: int = 3) -> float:
    """Seconds per sample of ``backend.compute`` over ``q`` in study-sized chunks.

    The best of ``repeat`` passes (other processes may share the machine).
    """
    buffer = np.empty((min(CHUNK_SIZE, len(q)), size, size))
    backend.compute(q[:8], buffer[:8])  # warm-up: compilation and caches
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        for lo in range(0, len(q), CHUNK_SIZE):
            hi = min(lo + CHUNK_SIZE, len(q))
            backend.compute(q[lo:hi], buffer[: hi - lo])
        best = min(best, time.perf_counter() - start)
    return best / len(q)


def compare_method(robot: Robot, method: str, q: np.ndarray, reference: np.ndarray, check: np.ndarray) -> MethodReport:
    """The report of one backend (``reference`` is CRBA at the configurations ``check``)."""
    limit = MAX_SYMBOLIC_JOINTS.value()  # beyond it the generic closed form takes minutes to derive
    if method.startswith("symbolic") and robot.base_dofs == 0 and robot.n > limit:
        return MethodReport(method, False, note=f"skipped: closed form of more than {limit} joints")
    start = time.perf_counter()
    try:
        backend = make_backend(robot.model, method)
    except InertiaStudyError as err:
        return MethodReport(method, False, note=str(err), error=err)
    setup = time.perf_counter() - start
    size = reference.shape[1]
    H = np.empty_like(reference)
    backend.compute(check, H)
    difference = float(np.abs(H - reference).max() / np.abs(reference).max())
    ops = count_backend(method, robot.model, check[0])
    total = ops.total if ops is not None else None
    return MethodReport(
        method=method,
        supported=True,
        max_difference=difference,
        products=total.mul if total else None,
        additions=total.add if total else None,
        trig=total.trig if total else None,
        seconds_per_sample=time_backend(backend, q, size),
        setup_seconds=setup,
        note="" if total else ("compiled C++: not countable" if method == "crba" else "not counted here"),
    )


def compare_methods(robot: Robot, *, samples: int = 100_000, check_samples: int = 1000,
                    methods: list[str] | None = None, seed: int = 0, progress: Stages = SILENT) -> list[MethodReport]:
    """Every backend (or ``methods``) on ``robot``: agreement with CRBA, counts, speed (one stage of ``progress``)."""
    MAX_SAMPLES.check(samples, "the timed trajectory of random configurations would have ")
    q = random_configurations(robot, samples, seed=seed)
    check = random_configurations(robot, check_samples, seed=seed + 1)
    crba = make_backend(robot.model, "crba")
    size = crba.size
    reference = np.empty((check_samples, size, size))
    crba.compute(check, reference)
    chosen = methods or list(BACKENDS)
    reports = []
    with progress.stage("timing backends", total=len(chosen), unit="backends") as advance:
        for method in chosen:
            reports.append(compare_method(robot, method, q, reference, check))
            advance(1)
    return reports

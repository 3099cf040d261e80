"""The compiled loops that build a trajectory against the plain numpy route, on random non-uniform times.

The compiled loops do the numpy route's floating-point operations in its order, so the
numbers must be equal bit for bit (the tolerance of the issue is 1e-12 relative; equality is
asserted, and the largest relative difference is printed on failure).
"""

from __future__ import annotations

import mmap

import numpy as np
import pytest

from inertia_study.errors import TrajectoryError
from inertia_study.trajectory import compiled, trajectory
from inertia_study.trajectory.recorded import velocity_consistency
from inertia_study.trajectory.trajectory import (
    local_polynomial_derivatives,
    local_polynomial_slope,
    make_trajectory,
)

JOINTS = ("a", "b", "c", "d")


def jittered(rng, samples: int, *, gaps: bool = False) -> np.ndarray:
    t = np.cumsum(1e-3 * rng.uniform(0.3, 1.7, samples))
    if gaps and samples > 20:  # two gaps, one of them around an isolated sample
        t[samples // 3:] += 2.0
        t[samples // 2:] += 0.5
        t[samples // 2 + 1:] += 0.5
    return t


def assert_same(a: np.ndarray, b: np.ndarray) -> None:
    scale = np.maximum(np.abs(a), 1e-300)
    assert np.array_equal(a, b), f"largest relative difference {np.max(np.abs(a - b) / scale):.3g}"


@pytest.mark.parametrize("samples", [2, 3, 4, 7, 8, 9, 31, 500, 20011])
@pytest.mark.parametrize("half_width", [1, 3, 6])
def test_fit_equals_the_numpy_route(rng, samples, half_width):
    t = jittered(rng, samples, gaps=True)
    q = np.column_stack([np.sin(7 * t), t**3, rng.standard_normal(samples), np.zeros(samples)])
    expected = local_polynomial_derivatives(t, q, half_width=half_width, compiled=False)
    found = local_polynomial_derivatives(t, q, half_width=half_width, compiled=True)
    for e, f in zip(expected, found):
        assert_same(e, f)
    assert_same(expected[0], local_polynomial_slope(t, q, half_width=half_width, compiled=True))
    assert_same(expected[0], local_polynomial_slope(t, q, half_width=half_width, compiled=False))


def test_fit_in_parts_on_threads_equals_one_part(rng, monkeypatch):
    t = jittered(rng, 3000)
    q = rng.standard_normal((3000, 3))
    whole = local_polynomial_derivatives(t, q, compiled=True)
    monkeypatch.setattr(trajectory, "_PART", 100)  # cut into parts, run on the threads
    monkeypatch.setattr(trajectory, "fit_threads", lambda: 2)
    for e, f in zip(whole, local_polynomial_derivatives(t, q, compiled=True)):
        assert_same(e, f)


def test_fit_into_small_pages_equals_the_numpy_route(rng, monkeypatch):
    """Derivatives as long as the trajectory come in small pages (inertia_study.pages): the same numbers."""
    from inertia_study import pages

    t = jittered(rng, 5000, gaps=True)
    q = rng.standard_normal((5000, 4))
    expected = local_polynomial_derivatives(t, q, compiled=False)
    monkeypatch.setattr(pages, "SMALL_PAGES_FROM", 0)
    found = local_polynomial_derivatives(t, q, compiled=True)
    for e, f in zip(expected, found):
        assert isinstance(owner(f), mmap.mmap)  # a view of its own mapping
        assert_same(e, f)
    assert not pages.empty((0, 4)).size and pages.empty((3, 2)).shape == (3, 2)


def owner(array):
    """The object that holds an array's memory."""
    while isinstance(array, np.ndarray) and array.base is not None:
        array = array.base
    return array.obj if isinstance(array, memoryview) else array


def test_small_pages_are_a_private_writable_mapping(monkeypatch):
    from inertia_study import pages

    monkeypatch.setattr(pages, "SMALL_PAGES_FROM", 0)
    a = pages.empty((1000, 6))
    assert a.flags.writeable and a.dtype == np.float64 and a.shape == (1000, 6)
    a[:] = 2.5
    assert float(a.sum()) == 15000.0
    monkeypatch.setattr(pages, "SMALL_PAGES_FROM", 1 << 40)
    assert pages.empty((1000, 6)).base is None  # numpy's own allocation below the threshold
    assert isinstance(owner(a), mmap.mmap)


@pytest.mark.parametrize("samples", [2, 3, 9, 11, 12, 130, 1000, 40009])
def test_velocity_spread_equals_the_numpy_route(rng, samples):
    t = jittered(rng, samples)
    q = np.column_stack([np.sin(3 * t), 0.2 * t, 1e-4 * rng.standard_normal(samples), np.cos(t)])
    qd = np.column_stack([3 * np.cos(3 * t), -0.2 + 0 * t, np.zeros(samples), np.sin(t)])  # two consistent, two not
    assert_same(velocity_consistency(t, q, qd, compiled=False), velocity_consistency(t, q, qd, compiled=True))


def test_value_checks_equal_numpy(rng, monkeypatch):
    values = rng.standard_normal((5000, 3))
    assert trajectory.first_beyond(values, 1e12) is None
    for k, i, bad in [(4999, 2, np.nan), (1234, 1, np.inf), (3, 0, 2e12), (1365, 1, -np.inf)]:
        copy = values.copy()
        copy[k, i] = bad
        copy[k + 1:, :] = np.nan  # later ones do not count
        expected = tuple(np.argwhere(~(np.abs(copy) <= 1e12))[0])
        assert trajectory.first_beyond(copy, 1e12) == expected == (k, i)
        monkeypatch.setattr(trajectory, "COMPILED_FROM", 0)
        assert trajectory.first_beyond(copy, 1e12) == expected
        assert trajectory.first_beyond(copy[:, 1:], 1e12) == (tuple(np.argwhere(~(np.abs(copy[:, 1:]) <= 1e12))[0])
                                                              if i else (k + 1, 0))  # a strided view: numpy's route
        monkeypatch.undo()
    t = np.array([0.0, 1.0, 1.0, 1.0 + 1e-12, np.nan, 3.0])
    assert compiled.time_faults(t, 1e-9) == (4, 2, 2)
    t_ns = np.array([5, 7, 7, 6, 9, 9, 9], np.int64)
    assert compiled.step_counts(t_ns) == (1, 3)
    stamps = 1_767_225_600 * 10**9 + np.cumsum(rng.integers(900_000, 1_100_000, 1000))
    assert_same((stamps - stamps[0]) * 1e-9, compiled.seconds_since_first(stamps))
    out = np.full((1000, 3), 7.5)
    compiled.copy_columns(values[:1000], np.array([2, -1, 0], np.int64), out, 0)
    assert_same(out, np.column_stack([values[:1000, 2], np.full(1000, 7.5), values[:1000, 0]]))


def error_of(function) -> str:
    with pytest.raises(TrajectoryError) as caught:
        function()
    return str(caught.value)


@pytest.mark.parametrize("fault", ["nan q", "inf qd", "beyond", "backwards", "small step", "nan t"])
def test_errors_are_the_same_either_route(rng, monkeypatch, fault):
    t = jittered(rng, 40)
    q = rng.standard_normal((40, 4))
    qd = rng.standard_normal((40, 4))
    if fault == "nan q":
        q[17, 2] = np.nan
    elif fault == "inf qd":
        qd[30, 1] = np.inf
        qd[31, 0] = 5e12
    elif fault == "beyond":
        qd[12, 3] = -3e12
    elif fault == "backwards":
        t[20] = t[19]
    elif fault == "small step":
        t[25] = t[24] + 1e-11
    else:
        t[33] = np.nan

    def build():
        return make_trajectory(t, q, JOINTS, qd=qd, source="test.csv")

    monkeypatch.setattr(trajectory, "COMPILED_FROM", 10**9)
    numpy_message = error_of(build)
    monkeypatch.setattr(trajectory, "COMPILED_FROM", 0)
    assert error_of(build) == numpy_message


def test_trajectories_are_the_same_either_route(rng, monkeypatch):
    t = jittered(rng, 300, gaps=True)
    q = np.sin(np.outer(t, [1.0, 2.0, 3.0, 4.0]))
    built = []
    for threshold in (10**9, 0):
        monkeypatch.setattr(trajectory, "COMPILED_FROM", threshold)
        built.append(make_trajectory(t, q, JOINTS, source="test"))
    for name in ("t", "q", "qd", "qdd"):
        assert_same(getattr(built[0], name), getattr(built[1], name))

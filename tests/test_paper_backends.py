"""The seed papers' backends against Pinocchio's CRBA (an independent implementation).

Agreement is asked to 1e-12 relative to the largest element of H (``atol``) and 1e-12 per
element (``rtol``), on the shipped robots, UR5, random DH chains of 1..20 joints (mixed
revolute and prismatic, both DH conventions) and random trees.
"""

from __future__ import annotations

import numpy as np
import pytest

from inertia_study.dynamics.backends import BACKENDS, make_backend
from inertia_study.dynamics.backends.pinocchio_crba import PinocchioCRBA
from inertia_study.errors import InertiaStudyError, UnsupportedModel
from inertia_study.io.readers.robots import load_robot
from inertia_study.model.random_robot import random_dh_model, random_tree_model

NUMERIC = ["unit-acceleration", "composite-link", "inverse-path", "central-path"]
TREES = ["unit-acceleration", "composite-link"]
RTOL = 1e-12


def reference(model, q: np.ndarray) -> np.ndarray:
    out = np.empty((len(q), q.shape[1], q.shape[1]))
    PinocchioCRBA(model).compute(q, out)
    return out


def computed(model, method: str, q: np.ndarray) -> np.ndarray:
    out = np.full((len(q), q.shape[1], q.shape[1]), np.nan)
    make_backend(model, method).compute(q, out)
    return out


def assert_agrees(H: np.ndarray, ref: np.ndarray) -> None:
    np.testing.assert_allclose(H, ref, rtol=RTOL, atol=RTOL * np.abs(ref).max())


def random_q(n: int, samples: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (samples, n))


@pytest.fixture(scope="module")
def shipped():
    return {name: load_robot(name) for name in ("rl15", "puma560", "ur5")}


@pytest.mark.parametrize("method", NUMERIC)
@pytest.mark.parametrize("name", ["rl15", "puma560", "ur5"])
def test_numeric_backends_match_crba_on_shipped_robots(shipped, name, method):
    robot = shipped[name]
    q = random_q(robot.n, 300, seed=1)
    assert_agrees(computed(robot.model, method, q), reference(robot.model, q))


@pytest.mark.parametrize("method", NUMERIC)
def test_numeric_backends_match_crba_on_random_chains(method):
    for n in range(1, 21):
        model = random_dh_model(n, seed=n, prismatic=0.3, convention="standard_dh" if n % 2 else "modified_dh")
        q = random_q(n, 20, seed=100 + n)
        assert_agrees(computed(model, method, q), reference(model, q))


@pytest.mark.parametrize("method", TREES)
def test_tree_backends_match_crba_on_random_trees(method):
    for n in range(2, 16):
        model = random_tree_model(n, seed=n, branching=0.5)
        q = random_q(n, 20, seed=n)
        assert_agrees(computed(model, method, q), reference(model, q))


@pytest.mark.parametrize("method", ["inverse-path", "central-path"])
def test_path_methods_refuse_trees(method):
    model = random_tree_model(5, seed=3, branching=1.0)  # joints hang from the base: a tree
    with pytest.raises(UnsupportedModel, match="serial chains only") as info:
        make_backend(model, method)
    assert isinstance(info.value, InertiaStudyError) and isinstance(info.value, ValueError)


@pytest.mark.parametrize("method", NUMERIC)
def test_counted_run_is_the_kernel(method):
    """The op-counting run executes the same code: it produces the compiled kernel's H."""
    model = random_dh_model(7, seed=7, prismatic=0.4)
    q = random_q(7, 1, seed=7)
    backend = make_backend(model, method)
    ops = backend.count_operations(q[0])
    np.testing.assert_allclose(ops.H, computed(model, method, q)[0], rtol=1e-14, atol=1e-14)


def test_every_backend_is_registered():
    assert {"unit-acceleration", "composite-link", "inverse-path", "central-path", "symbolic"} <= set(BACKENDS)

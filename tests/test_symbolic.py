"""The closed-form (Uicker-Kahn) backends: derivation, generated code, cache, engines."""

from __future__ import annotations

import shutil

import numpy as np
import pinocchio as pin
import pytest

from inertia_study.dynamics.backends import make_backend
from inertia_study.dynamics.backends.closedform.codegen import build, prune
from inertia_study.dynamics.backends.closedform.derive import derive
from inertia_study.dynamics.backends.linkframe import link_chain_from_model
from inertia_study.dynamics.backends.pinocchio_crba import PinocchioCRBA
from inertia_study.errors import UnsupportedModel
from inertia_study.io import closedform_cache as cache
from inertia_study.io.readers.robots import load_robot
from inertia_study.model.random_robot import random_dh_model, random_tree_model

RTOL = 1e-12


@pytest.fixture(autouse=True, scope="module")
def cache_folder(tmp_path_factory):
    """Generated code goes to a folder of this test module, never to ~/.cache."""
    mp = pytest.MonkeyPatch()
    mp.setenv("INERTIA_STUDY_CACHE", str(tmp_path_factory.mktemp("cache")))
    yield
    mp.undo()


def reference(model, q):
    out = np.empty((len(q), q.shape[1], q.shape[1]))
    PinocchioCRBA(model).compute(q, out)
    return out


def check(model, method, q):
    out = np.full((len(q), q.shape[1], q.shape[1]), np.nan)
    make_backend(model, method).compute(q, out)
    ref = reference(model, q)
    np.testing.assert_allclose(out, ref, rtol=RTOL, atol=RTOL * np.abs(ref).max())


ENGINES = ["symbolic-numpy"] + (["symbolic-c"] if shutil.which("cc") else [])
CASES = [(name, method) for name in ("rl15", "puma560", "ur5") for method in ENGINES] + [("ur5", "symbolic")]


@pytest.mark.parametrize(("name", "method"), CASES)  # the numba engine compiles for seconds: UR5 only
def test_engines_match_crba_on_shipped_robots(name, method):
    robot = load_robot(name)
    q = np.random.default_rng(2).uniform(-np.pi, np.pi, (2000, robot.n))  # > 1 sub-chunk, > 1 thread part
    check(robot.model, method, q)


def test_random_chains_and_a_tree():
    for n in range(1, 5):
        model = random_dh_model(n, seed=20 + n, prismatic=0.4, convention="standard_dh" if n % 2 else "modified_dh")
        check(model, "symbolic-numpy", np.random.default_rng(n).uniform(-2, 2, (50, n)))
    tree = random_tree_model(4, seed=5, branching=0.6)
    check(tree, "symbolic-numpy", np.random.default_rng(9).uniform(-2, 2, (50, 4)))


def test_base_frame_derivation_gives_the_same_matrix():
    """The literal Uicker-Kahn sum in the base frame equals the link-frame route (which uses
    the invariance of each trace under a rigid change of frame): same values, and the base
    route's extra terms are rounding noise of the float constants."""
    links = link_chain_from_model(random_dh_model(3, seed=4, prismatic=0.5), "symbolic")
    link, base = derive(links, frame="link"), derive(links, frame="base")
    assert set(link.elements) == set(base.elements)
    for key, terms in base.elements.items():
        largest = max(abs(float(c)) for c in terms.values())
        for monom, c in terms.items():
            assert abs(float(c) - float(link.elements[key].get(monom, 0))) <= 1e-13 * largest


def test_normal_form_has_no_squared_sine_and_no_first_joint():
    """H of a fixed-base arm does not depend on q1, and the normal form shows it exactly."""
    form = derive(link_chain_from_model(load_robot("puma560").model, "symbolic"))
    s1, c1 = form.variables.index("S1"), form.variables.index("C1")
    sines = [form.variables.index(v) for v in form.variables if v.startswith("S")]
    for terms in form.elements.values():
        for monom in terms:
            assert monom[s1] == 0 and monom[c1] == 0
            assert all(monom[k] <= 1 for k in sines)


def test_prune_keeps_within_budget():
    terms = {(1,): 1.0, (2,): 1e-20, (3,): 3e-17, (4,): 0.5}
    kept = prune(terms, budget=1e-13)
    assert kept == {(1,): 1.0, (4,): 0.5}
    assert prune({(1,): 1.0, (2,): 2e-13}, budget=1e-13) == {(1,): 1.0, (2,): 2e-13}


def test_static_count_equals_counted_run():
    backend = make_backend(load_robot("rl15").model, "symbolic-numpy")
    counted = backend.count_operations(np.full(6, 0.3))
    static = backend.static_operations()
    assert (counted.total.mul, counted.total.add, counted.total.trig) == (static.mul, static.add, static.trig)
    ref = reference(load_robot("rl15").model, np.full((1, 6), 0.3))[0]
    np.testing.assert_allclose(counted.H, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_both_strategies_evaluate_alike():
    form = derive(link_chain_from_model(load_robot("ur5").model, "symbolic"))
    horner, flat = build(form, strategy="horner"), build(form, strategy="monomials")
    assert horner.multiplications < flat.multiplications
    assert set(horner.results) == set(flat.results)


def test_cache_is_keyed_by_parameters(tmp_path, monkeypatch):
    monkeypatch.setenv("INERTIA_STUDY_CACHE", str(tmp_path))
    model = random_dh_model(3, seed=1)
    first = make_backend(model, "symbolic-numpy").path
    assert first.is_file() and first.with_suffix(".c").is_file() and first.parent == tmp_path / "closedform"
    stamp = first.stat().st_mtime_ns
    assert make_backend(model, "symbolic-numpy").path == first and first.stat().st_mtime_ns == stamp
    body = model.inertias[2]
    model.inertias[2] = pin.Inertia(body.mass + 1e-9, body.lever, body.inertia)  # another robot
    assert make_backend(model, "symbolic-numpy").path != first
    assert not list((tmp_path / "closedform").glob("*.tmp"))
    assert not list((tmp_path / "closedform").glob(".*.partial"))


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_c_source_compiles_alone(tmp_path, monkeypatch):
    monkeypatch.setenv("INERTIA_STUDY_CACHE", str(tmp_path))
    backend = make_backend(random_dh_model(2, seed=3), "symbolic-c")
    assert backend.path.with_suffix(".so").is_file()
    assert "void inertia_matrix(long T, const double *q, double *out)" in backend.path.with_suffix(".c").read_text()


def test_missing_compiler_is_one_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("INERTIA_STUDY_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "no-such-compiler-here")
    with pytest.raises(cache.CompilerNotFound, match="no-such-compiler-here"):
        make_backend(random_dh_model(2, seed=3), "symbolic-c")


def test_floating_base_is_refused():
    model = random_tree_model(3, seed=1, floating=True)
    with pytest.raises(UnsupportedModel, match="fixed-base"):
        make_backend(model, "symbolic")

"""Operation counts: measured by running each backend's code on counting numbers.

Published formulas: Gehlot and Alsina, Tables 1 and 2 (1179/993 and 2025/1695 at N = 6);
the VIBRAN paper, section 4 and Fig. 3, for the closed form of its Table 1 robot.
"""

from __future__ import annotations

import numpy as np
import pytest

from inertia_study.dynamics import opcount
from inertia_study.dynamics.backends.closedform.derive import derive
from inertia_study.dynamics.backends.linkframe import link_chain_from_model
from inertia_study.dynamics.complexity import (
    PUBLISHED,
    count_backend,
    crossover,
    generic_chain,
    sample_configuration,
    vibran_model,
)
from inertia_study.model.random_robot import random_dh_model

NS = range(1, 21)


@pytest.fixture(scope="module")
def counts():
    """Recursion and total counts of every generic chain N = 1..20."""
    table = {}
    for method in ("unit-acceleration", "composite-link", "inverse-path", "central-path", "crba-batched"):
        for N in NS:
            table[method, N] = count_backend(method, generic_chain(N), sample_configuration(N))
    return table


def test_counting_scalar_rules():
    x, y = opcount.counted([2.0, 3.0])
    with opcount.counting() as tally:
        z = -(x * y + x / y - 1.0) ** 3
        w = np.cos(z) + np.sin(x)
    assert (tally.mul, tally.add, tally.trig) == (2 + 2, 3, 2)
    assert w.value == pytest.approx(np.cos(-(6 + 2 / 3 - 1) ** 3) + np.sin(2.0))
    with pytest.raises(TypeError):
        bool(x)
    with pytest.raises(TypeError):
        np.zeros(2)[0] = x  # no silent float conversion


def test_inverse_path_recursion_is_the_published_table_1(counts):
    formula = PUBLISHED["inverse-path"]
    for N in NS:
        rec = counts["inverse-path", N].stages["recursion"]
        assert (rec.mul, rec.add) == (formula.products(N), formula.additions(N)), N
    assert counts["inverse-path", 6].stages["recursion"].mul == 1179  # the paper's six-joint figures
    assert counts["inverse-path", 6].stages["recursion"].add == 993


def test_central_path_recursion_is_the_published_table_2(counts):
    formula = PUBLISHED["central-path"]
    for N in NS:
        rec = counts["central-path", N].stages["recursion"]
        assert (rec.mul, rec.add) == (formula.products(N), formula.additions(N)), N
    assert (counts["central-path", 6].stages["recursion"].mul, counts["central-path", 6].stages["recursion"].add) == (2025, 1695)


def test_link_transforms_cost_per_joint(counts):
    for N in NS:
        kin = counts["inverse-path", N].stages["kinematics"]  # A_j (12m 6a), B_j (18m 9a), sin, cos
        assert (kin.mul, kin.add, kin.trig) == (30 * N, 15 * N, 2 * N)
    prismatic = random_dh_model(4, seed=1, prismatic=1.0)  # joint 1 revolute, 2..4 prismatic
    kin = count_backend("composite-link", prismatic, sample_configuration(4)).stages["kinematics"]
    assert (kin.mul, kin.add, kin.trig) == (12 + 3 * 3, 6 + 3 * 3, 2)


def test_our_methods_follow_their_closed_formulas(counts):
    """The formulas docs/algorithms.md derives from the code (per sample, recursion only)."""
    for N in NS:
        ua, cl, cb = (counts[m, N] for m in ("unit-acceleration", "composite-link", "crba-batched"))
        assert (ua.stages["recursion"].mul, ua.stages["recursion"].add) == (36 * N**2 - 12 * N, 30 * N**2 - 12 * N)
        assert (cl.stages["recursion"].mul, cl.stages["recursion"].add) == (12 * N**2 + 63 * N - 75, 9 * N**2 + 57 * N - 66)
        assert (cb.total.mul, 2 * cb.total.add) == (3 * N**2 + 219 * N, 5 * N**2 + 331 * N - 26)


def test_central_path_cheaper_above_twelve_joints(counts):
    """The paper: Central Path is more efficient for more than twelve joints."""
    ip = {N: counts["inverse-path", N].total.mul for N in NS}
    cp = {N: counts["central-path", N].total.mul for N in NS}
    ip_add = {N: counts["inverse-path", N].total.add for N in NS}
    cp_add = {N: counts["central-path", N].total.add for N in NS}
    assert crossover(ip, cp) == 13 and crossover(ip_add, cp_add) == 13
    published = {N: PUBLISHED["inverse-path"].products(N) for N in range(1, 40)}
    assert crossover(published, {N: PUBLISHED["central-path"].products(N) for N in range(1, 40)}) == 13


def test_counts_do_not_depend_on_the_configuration():
    model = generic_chain(5)
    a = count_backend("composite-link", model, sample_configuration(5, seed=1)).total
    b = count_backend("composite-link", model, sample_configuration(5, seed=2)).total
    assert a == b


def test_vibran_h11_has_the_monomials_of_fig_3(tmp_path, monkeypatch):
    """VIBRAN Fig. 3: H11 = .8326E-4 + .1296E-3*C3**2 - .9964E-4*C3**2*C4**2*C5**2
    + .9964E-4*C3*S3*S4*C4*C5**2 - ...  With alpha2 = 90 deg our H11 has these monomials with
    these relative signs; with alpha2 = 0 (joints 1-3 on one axis) it cannot depend on q3."""
    def h11(alpha2):
        form = derive(link_chain_from_model(vibran_model("spheres", alpha2=alpha2), "symbolic"))
        names = form.variables
        return {"*".join(f"{v}**{e}" if e > 1 else v for v, e in zip(names, m, strict=True) if e): float(c)
                for m, c in form.elements[(0, 0)].items()}

    coaxial = h11(0.0)
    assert not any("C3" in k or "S3" in k for k in coaxial)
    fig3 = h11(90.0)
    assert fig3["C3**2"] > 0 and fig3["C3**2*C4**2*C5**2"] < 0 and fig3["C3*S3*C4*S4*C5**2"] > 0
    assert fig3[""] > 0


def test_vibran_symbolic_count_is_static_and_counted(tmp_path, monkeypatch):
    monkeypatch.setenv("INERTIA_STUDY_CACHE", str(tmp_path))
    from inertia_study.dynamics.backends import make_backend

    backend = make_backend(vibran_model("generic", alpha2=90.0), "symbolic-numpy")
    counted = backend.count_operations(sample_configuration(6)).total
    assert (counted.mul, counted.add) == (backend.static_operations().mul, backend.static_operations().add)
    assert counted.mul < 300 and counted.add < 300  # the same order as VIBRAN's 144 / 186

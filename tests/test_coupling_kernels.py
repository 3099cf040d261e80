"""The compiled accumulators of the coupling study against the numpy expressions they replace.

The reference is the plain numpy route of the study before it was compiled (coupling_matrix,
``H * qdd``, ``einsum`` errors, eigenvalues for definiteness), on random robots of 7 and 9
axes (so every branch of the summation orders of analysis/coupling/sums.py runs) and chunks
that are not a multiple of the lane width. On x86-64 (numpy's wheels at the x86-64-v2
baseline) the numbers are the same bit for bit; elsewhere numpy may take other SIMD kernels,
and they agree to rounding: 1e-12 relative, or 1e-12 of the inertial torque's scale for
errors that are differences of nearly equal sums.
"""

from __future__ import annotations

import platform

import numpy as np
import pytest

from inertia_study.analysis.coupling.metrics import CouplingAccumulator
from inertia_study.analysis.coupling.series import EnvelopeRecorder
from inertia_study.analysis.coupling.simplify import (
    ModelErrorAccumulator,
    SimplifiedModel,
    block_model,
    constant_model,
    diagonal_model,
    full_model,
    masked_model,
)
from inertia_study.analysis.elements import coupling_matrix
from inertia_study.analysis.statistics import ElementAccumulator, update_extreme
from inertia_study.analysis.torques import SeriesAccumulator
from inertia_study.dynamics.inertia import inertia_matrices
from inertia_study.model.random_robot import random_dh_model, random_robot

EXACT = platform.machine().lower() in ("x86_64", "amd64")
CHUNKS = (slice(0, 1), slice(1, 150), slice(150, 401))


def same(got, want, *, scale=None):
    got, want = np.asarray(got), np.asarray(want)
    if EXACT:
        np.testing.assert_array_equal(got, want)
    else:
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=0.0 if scale is None else 1e-12 * scale)


@pytest.fixture(scope="module", params=[7, 9])
def chunks(request):
    rng = np.random.default_rng(request.param)
    robot = random_robot(random_dh_model(request.param, seed=request.param, prismatic=0.3))
    q = rng.uniform(-2, 2, (401, robot.n))
    qdd = rng.normal(0.0, 3.0, (401, robot.n))
    return robot, inertia_matrices(robot, q), qdd


def reference_coupling(H, qdd):
    """The numpy route: element accumulators of k and H * qdd, inertial torque, diagonal minimum."""
    n = H.shape[1]
    k, c = ElementAccumulator(n), ElementAccumulator(n)
    peak, sumsq = np.zeros(n), np.zeros(n)
    low, at = np.full(n, np.inf), np.zeros(n, dtype=np.int64)
    for s in CHUNKS:
        a = qdd[s]
        k.add(s, coupling_matrix(H[s]))
        C = H[s] * a[:, None, :]
        c.add(s, C)
        tau = C.sum(axis=2)
        np.maximum(peak, np.abs(tau).max(axis=0), out=peak)
        sumsq += np.einsum("ki,ki->i", tau, tau)
        update_extreme(low, at, np.diagonal(H[s], axis1=1, axis2=2), s.start, lowest=True)
    return k.result(), c.result(), peak, sumsq, at


def test_coupling_accumulator_equals_the_numpy_route(chunks):
    _, H, qdd = chunks
    acc = CouplingAccumulator(qdd)
    for s in CHUNKS:
        acc.add(s, H[s])
    k, c, peak, sumsq, at = reference_coupling(H, qdd)
    got = acc.result()
    for name in ("min", "max", "max_abs", "mean", "std", "argmax_abs"):
        same(getattr(got.k, name), getattr(k, name))
        same(getattr(got.torque, name), getattr(c, name))
    same(got.inertial_max, peak)
    same(got.inertial_rms, np.sqrt(sumsq / len(H)))
    same(got.diagonal_argmin, at)


def models_of(H):
    n = H.shape[1]
    rng = np.random.default_rng(n)
    mask = rng.random((n, n)) < 0.5
    mask = mask | mask.T
    half = n // 2
    diagonal = np.diagonal(H, axis1=1, axis2=2)
    negative = diagonal.mean(axis=0).copy()
    negative[0] = -1.0  # a constant diagonal that is never positive definite
    return (full_model(n), masked_model(mask), block_model((tuple(range(half)), tuple(range(half, n))), n),
            diagonal_model(n), constant_model(diagonal.mean(axis=0), "mean"),
            SimplifiedModel("negative", "negative", np.eye(n, dtype=bool), constant=negative))


def test_model_errors_equal_the_numpy_route(chunks):
    _, H, qdd = chunks
    n = H.shape[1]
    H = H.copy()
    H[200:260, 0, 1] = H[200:260, 1, 0] = 3 * np.sqrt(H[200:260, 0, 0] * H[200:260, 1, 1])  # not positive definite
    models = models_of(H)
    acc = ModelErrorAccumulator(models, qdd)
    for s in CHUNKS:
        acc.add(s, H[s])
    got = acc.result()
    tau_scale = np.abs(np.einsum("kij,kj->ki", H, qdd)).max()
    for model in models:
        Hs = np.broadcast_to(np.diag(model.constant), H.shape) if model.constant is not None else H * model.mask
        sumsq, peak, where = np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int64)
        for s in CHUNKS:  # the numpy expressions, chunk by chunk as the study fed them
            e = np.einsum("kij,kj->ki", Hs[s], qdd[s]) - np.einsum("kij,kj->ki", H[s], qdd[s])
            if model.mask.all() and model.constant is None:
                e = np.zeros_like(e)
            sumsq += np.einsum("ki,ki->i", e, e)
            update_extreme(peak, where, np.abs(e), s.start)
        same(got[model.name].rms, np.sqrt(sumsq / len(H)), scale=tau_scale)
        same(got[model.name].max, peak, scale=tau_scale)
        if EXACT:
            same(got[model.name].argmax, where)
        failing = np.flatnonzero(np.linalg.eigvalsh(np.ascontiguousarray(Hs))[:, 0] <= 0)
        assert got[model.name].pd_failures == failing.size, model.name
        assert got[model.name].first_failure == (int(failing[0]) if failing.size else None), model.name
    assert got["full"].pd_failures == 60 and got["negative"].pd_failures == len(H)


def test_series_accumulator_equals_the_numpy_route(chunks):
    _, H, qdd = chunks
    x = np.einsum("kij,kj->ki", H, qdd)
    acc = SeriesAccumulator(x.shape[1])
    peak, where, sumsq = np.full(x.shape[1], -1.0), np.zeros(x.shape[1], dtype=np.int64), np.zeros(x.shape[1])
    for s in CHUNKS:
        acc.add(s, x[s])
        update_extreme(peak, where, np.abs(x[s]), s.start)
        sumsq += np.einsum("ki,ki->i", x[s], x[s])
    got = acc.result()
    same(got.peak, peak)
    same(got.argmax, where)
    same(got.rms, np.sqrt(sumsq / len(x)))



def reference_envelope(H, elements, points, chunks):
    """The numpy route: per chunk, the values gathered, reduced per bucket with reduceat and folded in."""
    rows, cols = np.array([e[0] for e in elements]), np.array([e[1] for e in elements])
    bucket = max(1, -(-len(H) // points))
    low = np.full((-(-len(H) // bucket), len(elements)), np.inf)
    high = np.full_like(low, -np.inf)
    for s in chunks:
        values = H[s][:, rows, cols]
        ids = np.arange(s.start, s.stop) // bucket
        starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
        touched = ids[starts]
        low[touched] = np.minimum(low[touched], np.minimum.reduceat(values, starts, axis=0))
        high[touched] = np.maximum(high[touched], np.maximum.reduceat(values, starts, axis=0))
    return low, high


@pytest.mark.parametrize("points", [7, 100, 401, 5000])
def test_envelope_recorder_equals_the_numpy_route(chunks, points):
    _, H, _ = chunks
    H = H.copy()
    H[200, 0, 1] = H[200, 1, 0] = np.nan  # a NaN stays in its bucket, as np.minimum keeps it
    elements = [(i, i) for i in range(H.shape[1])] + [(0, 1), (2, 5), (6, 3)]
    recorder = EnvelopeRecorder(elements, np.arange(len(H)) * 0.001, points=points)
    for s in CHUNKS:
        recorder.add(s, H[s])
    low, high = reference_envelope(H, elements, points, CHUNKS)
    assert np.isnan(low).any() and np.isnan(high).any()
    np.testing.assert_array_equal(recorder.low, low)  # min and max are exact on every machine
    np.testing.assert_array_equal(recorder.high, high)

"""The vectorised local polynomial filter against a per-window np.polyfit reference."""

from __future__ import annotations

import numpy as np
import pytest

from inertia_study.trajectory.trajectory import local_polynomial_derivatives


def reference(t, q, half_width, degree):
    """Fit each window with np.polyfit (the window slides inwards at the ends)."""
    T = len(t)
    width = min(2 * half_width + 1, T)
    degree = min(degree, width - 1)
    qd, qdd = np.zeros_like(q), np.zeros_like(q)
    for k in range(T):
        start = min(max(k - width // 2, 0), T - width)
        x = t[start:start + width] - t[k]
        for i in range(q.shape[1]):
            c = np.polyfit(x, q[start:start + width, i], degree)[::-1]
            qd[k, i] = c[1]
            qdd[k, i] = 2 * c[2] if degree >= 2 else 0.0
    return qd, qdd


@pytest.mark.parametrize("samples, half_width", [(200, 3), (9, 3), (5, 3), (3, 1), (60, 5)])
def test_matches_polyfit_on_jittered_noisy_samples(rng, samples, half_width):
    t = np.cumsum(0.005 * rng.uniform(0.5, 1.5, samples))
    q = np.column_stack([np.sin(7 * t), t**3]) + 1e-4 * rng.standard_normal((samples, 2))
    qd, qdd = local_polynomial_derivatives(t, q, half_width=half_width)
    ref_qd, ref_qdd = reference(t, q, half_width, 3)
    np.testing.assert_allclose(qd, ref_qd, rtol=1e-7, atol=1e-7 * np.abs(ref_qd).max())
    np.testing.assert_allclose(qdd, ref_qdd, rtol=1e-6, atol=1e-6 * np.abs(ref_qdd).max())

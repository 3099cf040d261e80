"""CSV trajectories and the derivative estimate for non-uniform, noisy samples."""

from __future__ import annotations

import numpy as np
import pytest

from inertia_study.errors import TrajectoryError
from inertia_study.io.readers.trajectory_csv import read_csv_trajectory
from inertia_study.io.writers.trajectory_csv import write_csv_trajectory
from inertia_study.trajectory.trajectory import local_polynomial_derivatives, make_trajectory

JOINTS = ("a", "b")


def jittered_time(rng, samples=400, period=0.005):
    return np.cumsum(period * rng.uniform(0.5, 1.5, size=samples))


def test_cubic_motion_exact_on_non_uniform_time(rng):
    """A cubic fit reproduces cubic motion exactly, whatever the spacing."""
    t = jittered_time(rng)
    coeffs = np.array([[0.3, -1.2], [1.5, 0.4], [-2.0, 0.7], [0.8, -0.25]])  # c0..c3 per joint
    q = sum(coeffs[k] * t[:, None] ** k for k in range(4))
    qd = sum(k * coeffs[k] * t[:, None] ** (k - 1) for k in range(1, 4))
    qdd = sum(k * (k - 1) * coeffs[k] * t[:, None] ** (k - 2) for k in range(2, 4))
    est_qd, est_qdd = local_polynomial_derivatives(t, q)
    np.testing.assert_allclose(est_qd, qd, rtol=0, atol=1e-8)
    np.testing.assert_allclose(est_qdd, qdd, rtol=0, atol=1e-5)


def test_smooth_motion_error_within_discretisation(rng):
    t = jittered_time(rng, samples=1000)
    w = 2 * np.pi * 0.5
    q = np.column_stack([np.sin(w * t), np.cos(2 * w * t)])
    qd = np.column_stack([w * np.cos(w * t), -2 * w * np.sin(2 * w * t)])
    qdd = np.column_stack([-(w**2) * np.sin(w * t), -4 * w**2 * np.cos(2 * w * t)])
    est_qd, est_qdd = local_polynomial_derivatives(t, q)
    # truncation of a cubic fit over ~7 samples of <= 7.5 ms: O((2 w)^4 h^3) and O((2 w)^4 h^2)
    # (the window is one-sided in the first and last 3 samples, hence larger errors there)
    inner = slice(3, -3)
    assert np.abs(est_qd - qd).max() < 1e-4 * np.abs(qd).max()
    assert np.abs(est_qdd - qdd)[inner].max() < 2e-3 * np.abs(qdd).max()
    assert np.abs(est_qdd - qdd).max() < 1e-2 * np.abs(qdd).max()


def test_wider_window_averages_noise(rng):
    t = np.arange(4000) * 0.001
    q = np.column_stack([np.sin(t), np.sin(t)]) + rng.normal(scale=1e-5, size=(4000, 2))
    narrow, _ = local_polynomial_derivatives(t, q, half_width=3)
    wide, _ = local_polynomial_derivatives(t, q, half_width=25)
    truth = np.cos(t)[:, None]
    assert np.std(wide - truth) < 0.05 * np.std(narrow - truth)


def write_csv(tmp_path, text):
    path = tmp_path / "traj.csv"
    path.write_text(text)
    return path


def test_read_with_and_without_derivatives(tmp_path, rng):
    t = np.linspace(0, 1, 50)
    q = np.column_stack([t**2, 1 - t])
    derived = make_trajectory(t, q, JOINTS)
    assert derived.derivatives.startswith("derived")
    path = tmp_path / "full.csv"
    write_csv_trajectory(path, derived)
    back = read_csv_trajectory(path, JOINTS)
    assert back.derivatives == "given"
    for name in ("t", "q", "qd", "qdd"):
        np.testing.assert_array_equal(getattr(back, name), getattr(derived, name))
    positions = write_csv(tmp_path, "# comment\nt,b,a\n" + "".join(f"{ti!r},{qb!r},{qa!r}\n" for ti, qa, qb in zip(t.tolist(), *q.T.tolist())))
    loaded = read_csv_trajectory(positions, JOINTS)
    np.testing.assert_array_equal(loaded.q, q)  # columns follow the model's order, not the file's
    np.testing.assert_allclose(loaded.qd[:, 0], 2 * t, atol=1e-10)


BAD_CSV = [
    ("t,a\n0,1\n1,2\n", "missing joint column(s): b", ":1:"),
    ("t,a,b,c\n0,1,2,3\n1,2,3,4\n", "unknown column 'c'", ":1 (column 'c')"),
    ("t,a,b\n0,1,2\n1,x,3\n", "not a number: 'x'", ":3 (column 'a')"),
    ("t,a,b\n0,1,2\n1,nan,3\n", "must be finite, found 'nan'", ":3 (column 'a')"),
    ("t,a,b\n0,1,2\n1,2,inf\n", "must be finite, found 'inf'", ":3 (column 'b')"),
    ("t,a,b\n0,1,2\n1,2,3\n1,2,3\n", "strictly increasing: sample 2", ""),
    ("t,a,b\n0,1,2\n", "at least 2 samples, found 1", ""),
    ("t,a,b\n0,1,2\n1,2\n", "expected 3 values, found 2", ":3:"),
    ("a,b\n0,1\n", "no time column 't'", ":1:"),
    ("", "empty file", ""),
]


@pytest.mark.parametrize(("text", "message", "location"), BAD_CSV)
def test_bad_csv(tmp_path, text, message, location):
    path = write_csv(tmp_path, text)
    with pytest.raises(TrajectoryError) as err:
        read_csv_trajectory(path, JOINTS)
    assert message in str(err.value)
    assert f"{path}{location}" in str(err.value)

"""CSV trajectories and the derivative estimate for non-uniform, noisy samples."""

from __future__ import annotations

import re
import warnings
from dataclasses import replace
from pathlib import Path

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


def rows_text(t, q):
    return "".join(f"{ti!r},{qa!r},{qb!r}\n" for ti, qa, qb in zip(t.tolist(), *q.T.tolist()))


def smooth(samples=400, period=0.005):
    t = np.arange(samples) * period
    return t, np.column_stack([np.sin(t), np.cos(2 * t)])


def test_numbers_equal_an_independent_parser(tmp_path, rng):
    """pyarrow's numbers are Python's float() of the same text, bit for bit (random values, all exponents)."""
    t = np.cumsum(rng.uniform(1e-3, 2e-3, 5000))
    q = rng.normal(size=(5000, 2)) * 10.0 ** rng.integers(-12, 5, size=(5000, 2))
    path = write_csv(tmp_path, "t,a,b\n" + rows_text(t, q))
    loaded = read_csv_trajectory(path, JOINTS)
    expected = np.array([[float(x) for x in line.split(",")] for line in path.read_text().splitlines()[1:]])
    np.testing.assert_array_equal(loaded.t, expected[:, 0])
    np.testing.assert_array_equal(loaded.q, expected[:, 1:])


LEGITIMATE = {
    "byte-order mark": lambda body: "\ufeff" + "t,a,b\n" + body,
    "comments before the header": lambda body: '# robot: "x"\n#\nt,a,b\n' + body,
    "comments and blank lines between rows": lambda body: "t,a,b\n\n" + body.replace("\n", "\n# a, b, c\n\n   \n", 3),
    "a comment after the numbers": lambda body: "t,a,b\n" + body.replace("\n", "  # note\n", 1),
    "CRLF line ends": lambda body: "t,a,b\r\n" + body.replace("\n", "\r\n"),
    "spaces around cells": lambda body: "t, a, b\n" + body.replace(",", " , "),
}


@pytest.mark.parametrize("name", list(LEGITIMATE))
def test_legitimate_variants_are_read(tmp_path, name):
    t, q = smooth()
    path = tmp_path / "v.csv"
    path.write_bytes(LEGITIMATE[name](rows_text(t, q)).encode("utf-8"))
    loaded = read_csv_trajectory(path, JOINTS)
    np.testing.assert_array_equal(loaded.t, t)
    np.testing.assert_array_equal(loaded.q, q)


def late(text, line, row):
    """``text`` (a CSV with a header) with data line ``line`` (1-based in the file) replaced by ``row``."""
    lines = text.splitlines(keepends=True)
    lines[line - 1] = row
    return "".join(lines)


@pytest.mark.parametrize(("row", "message", "column"), [
    ("1.25,x,3\n", "not a number: 'x'", "a"),
    ("1.25,1\n", "expected 3 values, found 2", None),
    ("1.25,1e400,3\n", "value must be finite, found '1e400'", "a"),
    ("1.25,2,1e308\n", "value 1e308 is beyond the limit of 1e+12", "b"),
    ("1e308,2,3\n", "time 1e308 is beyond the limit of 1e+12 s", "t"),
    ("0.005,2,3\n", "time must be strictly increasing: sample 250 at t = 0.005 s follows t = 1.245 s", "t"),
])
def test_a_bad_row_far_into_the_file_is_located(tmp_path, row, message, column):
    """Past pyarrow's first blocks (the streaming re-read finds the block, Python scans only that)."""
    t, q = smooth(samples=60000, period=0.005)
    text = "t,a,b\n" + rows_text(t, q)
    line = 50002 if "increasing" not in message else 252
    path = write_csv(tmp_path, late(text, line, row))
    assert path.stat().st_size > 2 * (1 << 20)
    with pytest.raises(TrajectoryError) as err:
        read_csv_trajectory(path, JOINTS)
    location = f"{path}:{line}" + (f" (column {column!r})" if column else "") + ": "
    assert str(err.value).startswith(location) and message in str(err.value)


def test_a_byte_that_is_not_utf8_names_its_line(tmp_path):
    t, q = smooth(samples=2000)
    text = ("t,a,b\n" + rows_text(t, q)).encode()
    for where_, data in (("a cell", text.replace(b"\n1.0,", b"\n1.\xe9,", 1)),
                         ("a comment", text.replace(b"\n1.0,", b"\n# M\xfcller\n1.0,", 1))):
        path = tmp_path / "latin1.csv"
        path.write_bytes(data)
        line = data[:data.index(b"\xe9" if "cell" in where_ else b"\xfc")].count(b"\n") + 1
        with pytest.raises(TrajectoryError, match=rf"{re.escape(str(path))}:{line}: not UTF-8 text: byte 0x"):
            read_csv_trajectory(path, JOINTS)


def test_header_only_says_no_samples_and_warns_nothing(tmp_path):
    path = write_csv(tmp_path, "# made by hand\nt,a,b\n\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(TrajectoryError, match=r":2: a trajectory needs at least 2 samples, found 0"):
            read_csv_trajectory(path, JOINTS)


def test_degrees_are_refused_on_limited_revolute_joints(tmp_path):
    t, q = smooth()
    path = write_csv(tmp_path, "t,a,b\n" + rows_text(t, np.degrees(q)))
    with pytest.raises(TrajectoryError, match=r"\.csv:2 \(column 'b'\): 57.2958 .* far beyond a full turn .*positions are radians"):
        read_csv_trajectory(path, JOINTS, revolute={"a": (-3.0, 3.0), "b": (-3.0, 3.0)})
    read_csv_trajectory(path, JOINTS, revolute={"a": (-np.inf, np.inf), "b": (-np.inf, np.inf)})  # continuous joints
    read_csv_trajectory(path, JOINTS)  # prismatic (or unknown) joints: metres may be large


@pytest.mark.parametrize(("scale", "suffix", "message"), [
    (np.degrees(1.0), "qd", "velocities of joint 'a' disagree .* 57.3 times too large: degrees while positions are radians"),
    (-1.0, "qd", "velocities of joint 'a' disagree .* wrong sign"),
    (np.degrees(1.0), "qdd", "accelerations of joint 'a' disagree .* 57.3 times too large"),
])
def test_given_derivatives_must_agree_with_the_positions(tmp_path, scale, suffix, message):
    t, q = smooth()
    qd = np.column_stack([np.cos(t), -2 * np.sin(2 * t)])
    qdd = np.column_stack([-np.sin(t), -4 * np.cos(2 * t)])
    values = {"qd": qd, "qdd": qdd}
    values[suffix] = values[suffix] * np.array([scale, 1.0])
    table = np.column_stack([t, q, values["qd"], values["qdd"]])
    header = "t,a,b,a.qd,b.qd,a.qdd,b.qdd\n"
    path = write_csv(tmp_path, header + "".join(",".join(repr(float(x)) for x in row) + "\n" for row in table))
    with pytest.raises(TrajectoryError, match=rf"\.csv:1 \(column 'a\.{suffix}'\): {message}"):
        read_csv_trajectory(path, JOINTS)
    values[suffix] = values[suffix] / np.array([scale, 1.0])  # the true ones are read
    table = np.column_stack([t, q, values["qd"], values["qdd"]])
    path = write_csv(tmp_path, header + "".join(",".join(repr(float(x)) for x in row) + "\n" for row in table))
    assert read_csv_trajectory(path, JOINTS).derivatives == "given"


def test_a_robot_csv_in_degrees_is_refused_by_load_trajectory(tmp_path):
    """The shipped RL15 demo (radians, with qd and qdd) is read; the same numbers in degrees are not."""
    from inertia_study.io.readers.robots import load_robot
    from inertia_study.io.readers.trajectories import load_trajectory
    from inertia_study.io.resources import TRAJECTORIES

    robot = load_robot("rl15")
    demo = Path(TRAJECTORIES) / "rl15-demo.csv"
    trajectory = load_trajectory(demo, robot)
    assert trajectory.derivatives == "given"
    degrees = tmp_path / "demo-deg.csv"
    write_csv_trajectory(degrees, replace(trajectory, q=np.degrees(trajectory.q), qd=np.degrees(trajectory.qd),
                                          qdd=np.degrees(trajectory.qdd)))
    with pytest.raises(TrajectoryError, match=r"demo-deg\.csv:\d+ \(column 'A\d'\): .*positions are radians"):
        load_trajectory(degrees, robot)


def test_seeded_mutations_give_one_line_errors_or_a_trajectory(tmp_path):
    """Byte flips, insertions, deletions, dropped and swapped lines, cuts (fixed seed): never another exception."""
    t, q = smooth(samples=300)
    qd = np.column_stack([np.cos(t), -2 * np.sin(2 * t)])
    clean = ("# robot: x\nt,a,b,a.qd,b.qd\n" + "".join(",".join(repr(float(x)) for x in row) + "\n"
                                                    for row in np.column_stack([t, q, qd]))).encode()
    rng = np.random.default_rng(20261215)
    path = tmp_path / "m.csv"
    errors = 0
    for trial in range(120):
        data = bytearray(clean)
        kind = trial % 6
        at = int(rng.integers(0, len(data)))
        if kind == 0:
            data[at] ^= 1 << int(rng.integers(0, 8))
        elif kind == 1:
            data[at:at] = rng.bytes(int(rng.integers(1, 5)))
        elif kind == 2:
            del data[at:at + int(rng.integers(1, 20))]
        elif kind in (3, 4):
            lines = bytes(data).split(b"\n")
            i, j = rng.integers(2, len(lines) - 1, 2)
            if kind == 3:
                del lines[i]
            else:
                lines[i], lines[j] = lines[j], lines[i]
            data = bytearray(b"\n".join(lines))
        else:
            data = data[:at]
        path.write_bytes(bytes(data))
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                read_csv_trajectory(path, JOINTS)
            except TrajectoryError as err:
                assert "\n" not in str(err) and str(err).startswith(str(path))
                errors += 1
    assert 40 < errors < 120

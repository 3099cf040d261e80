"""The min/max envelope against a plain per-bucket numpy route, and its display properties."""

from __future__ import annotations

import numpy as np
import pytest

from inertia_study.analysis.envelope import Envelope, envelope


def reference(t: np.ndarray, values: np.ndarray, bucket: float):
    """Bucket by bucket with numpy: two points (extremes in the order they occur), one for a lone sample."""
    ids = np.floor((t - t[0]) / bucket)
    times, points = [], []
    for b in np.unique(ids):
        idx = np.flatnonzero(ids == b)
        block = values[idx]
        if len(idx) == 1:
            times.append(t[idx[0]])
            points.append(block[0])
            continue
        lo, hi = block.argmin(axis=0), block.argmax(axis=0)
        first = np.where(lo <= hi, block.min(axis=0), block.max(axis=0))
        second = np.where(lo <= hi, block.max(axis=0), block.min(axis=0))
        times += [t[idx[0]], t[idx[-1]]]
        points += [first, second]
    return np.array(times), np.array(points)


@pytest.fixture
def series():
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.0005, 0.0015, 5000))  # irregular steps
    values = np.column_stack([np.sin(7 * t), np.cos(3 * t) + 0.01 * rng.normal(size=t.size), rng.normal(size=t.size)])
    return t, values


def test_equals_the_bucket_by_bucket_route(series):
    t, values = series
    got_t, got_v = envelope(t, values, 0.05)
    ref_t, ref_v = reference(t, values, 0.05)
    np.testing.assert_array_equal(got_t, ref_t)
    np.testing.assert_array_equal(got_v, ref_v)


def test_streaming_in_any_chunks_equals_one_call(series):
    t, values = series
    whole = envelope(t, values, 0.05)
    env = Envelope(values.shape[1], 0.05, float(t[0]))
    parts = [env.add(t[a:a + 333], values[a:a + 333]) for a in range(0, len(t), 333)] + [env.finish()]
    np.testing.assert_array_equal(np.concatenate([p[0] for p in parts]), whole[0])
    np.testing.assert_array_equal(np.concatenate([p[1] for p in parts]), whole[1])


def test_no_peak_is_lost_and_every_point_is_a_value_of_its_bucket(series):
    t, values = series
    got_t, got_v = envelope(t, values, 0.05)
    assert got_v.max(axis=0).tolist() == values.max(axis=0).tolist()
    assert got_v.min(axis=0).tolist() == values.min(axis=0).tolist()
    ids = np.floor((t - t[0]) / 0.05)
    for k, when in enumerate(got_t):
        bucket = values[ids == ids[np.searchsorted(t, when)]]
        for j in range(values.shape[1]):
            assert got_v[k, j] in bucket[:, j]  # a value the series takes, less than one bucket away


def test_monotonic_buckets_are_exact_and_sparse_series_kept_whole():
    t = np.arange(100) * 0.01
    rising = np.column_stack([t**2])
    got_t, got_v = envelope(t, rising, 0.05)
    np.testing.assert_array_equal(got_v[:, 0], got_t**2)  # first and last sample of each bucket
    slow = np.arange(10) * 0.1  # one sample per bucket: the series itself
    np.testing.assert_array_equal(envelope(slow, slow[:, None], 0.05)[1][:, 0], slow)


def test_abs_argmax_is_the_first_row_of_the_largest_magnitude():
    from inertia_study.analysis.envelope import abs_argmax

    rng = np.random.default_rng(3)
    x = rng.normal(size=(500, 7))
    x[10, 2], x[20, 2] = -9.0, 9.0  # a tie in magnitude: the first one
    np.testing.assert_array_equal(abs_argmax(x), np.argmax(np.abs(x), axis=0))
    assert abs_argmax(x)[2] == 10

"""Unit tests of geosense.eval.metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from geosense.eval import metrics
from geosense.geo import LocalFrame


def test_position_errors_match_local_frame_distance() -> None:
    f = LocalFrame(60.17, 24.94)
    rng = np.random.default_rng(0)
    xy = rng.uniform(-500, 500, size=(50, 2))
    d = rng.uniform(0, 80, size=(50, 2))
    lat0, lon0 = f.to_latlon(xy[:, 0], xy[:, 1])
    lat1, lon1 = f.to_latlon(xy[:, 0] + d[:, 0], xy[:, 1] + d[:, 1])
    e = metrics.position_errors_m(lat1, lon1, lat0, lon0)
    assert e.shape == (50,)
    np.testing.assert_allclose(e, np.hypot(d[:, 0], d[:, 1]), rtol=5e-3, atol=0.05)


def test_angular_errors_wrap() -> None:
    e = metrics.angular_errors_deg([359.0, 0.0, 180.0, 725.0], [1.0, 359.5, 0.0, 0.0])
    np.testing.assert_allclose(e, [2.0, 0.5, 180.0, 5.0])
    assert np.all((e >= 0) & (e <= 180))


def test_summarize_ignores_nan_but_counts_it() -> None:
    s = metrics.summarize([1.0, 2.0, 3.0, 10.0, np.nan])
    assert (s.n, s.n_finite) == (5, 4)
    assert s.mean == pytest.approx(4.0)
    assert s.median == pytest.approx(2.5)
    assert s.std == pytest.approx(np.std([1, 2, 3, 10]))
    assert s.max == 10.0
    d = metrics.summarize([np.nan]).to_dict()
    assert d["mean"] is None and d["n"] == 1 and d["n_finite"] == 0


def test_within_fraction_counts_failures_as_misses() -> None:
    e = [0.0, 10.0, 10.0001, np.nan]
    assert metrics.within_fraction(e, 10.0) == 0.5
    assert metrics.within_fraction(e, 10.0, count_missing=False) == pytest.approx(2 / 3)
    assert math.isnan(metrics.within_fraction([], 10.0))


def test_cdf_monotone_and_tops_out_at_success_rate() -> None:
    rng = np.random.default_rng(1)
    e = rng.exponential(10.0, 200)
    e[:20] = np.nan
    x, y = metrics.cdf(e)
    assert x.size == 180
    assert np.all(np.diff(x) >= 0) and np.all(np.diff(y) > 0)
    assert y[-1] == pytest.approx(0.9)
    # the curve agrees with within_fraction at every point
    for t in (1.0, 5.0, 20.0):
        k = np.searchsorted(x, t, side="right")
        assert (y[k - 1] if k else 0.0) == pytest.approx(metrics.within_fraction(e, t))


def test_fraction_better_and_length_check() -> None:
    assert metrics.fraction_better([1, 1, 1], [2, 0, 1]) == pytest.approx(1 / 3)
    with pytest.raises(ValueError):
        metrics.fraction_better([1.0], [1.0, 2.0])


def test_json_float() -> None:
    assert metrics.json_float(None) is None
    assert metrics.json_float(float("inf")) is None
    assert metrics.json_float(np.float32(1.5)) == 1.5

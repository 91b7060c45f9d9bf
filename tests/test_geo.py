import numpy as np
import pytest

from geosense.errors import InputError
from geosense.geo import LocalFrame, angle_diff_deg, bearing_deg, haversine_m, unit_vector, wrap_deg


@pytest.mark.parametrize(
    "lat0,lon0", [(48.137, 11.575), (60.17, 24.94), (-33.86, 151.21), (0.0, 179.9)]
)
def test_round_trip(lat0, lon0):
    f = LocalFrame(lat0, lon0)
    rng = np.random.default_rng(0)
    lat = lat0 + rng.uniform(-0.05, 0.05, 200)
    lon = lon0 + rng.uniform(-0.05, 0.05, 200)
    x, y = f.to_xy(lat, lon)
    lat2, lon2 = f.to_latlon(x, y)
    assert np.max(np.abs(lat2 - lat)) < 1e-9
    assert np.max(np.abs(lon2 - lon)) < 1e-9


def test_axes_and_scale():
    f = LocalFrame(48.137, 11.575)
    x, y = f.to_xy(48.137 + 0.001, 11.575)
    assert abs(x) < 1e-6 and 110.0 < y < 112.0  # 0.001 deg of latitude is ~111 m north
    x, y = f.to_xy(48.137, 11.575 + 0.001)
    assert y == pytest.approx(0.0, abs=0.01) and x == pytest.approx(
        111.2 * np.cos(np.radians(48.137)), rel=0.01
    )
    # metric distance agrees with haversine to < 0.5%
    x, y = f.to_xy(48.14, 11.58)
    assert np.hypot(x, y) == pytest.approx(
        float(haversine_m(48.137, 11.575, 48.14, 11.58)), rel=5e-3
    )


def test_extent_and_bad_values():
    f = LocalFrame(48.137, 11.575)
    with pytest.raises(InputError):
        f.to_xy(50.0, 11.575)  # ~200+ km away
    with pytest.raises(InputError):
        f.to_xy(np.nan, 11.0)
    with pytest.raises(InputError):
        f.to_latlon(1e7, 0.0)
    with pytest.raises(InputError):
        LocalFrame(float("nan"), 0.0)


def test_bearings():
    assert bearing_deg([0, 0], [1, 1]) == pytest.approx(45.0)
    assert bearing_deg([0, 0], [-1, -1]) == pytest.approx(225.0)
    assert wrap_deg(-0.0) == 0.0
    assert np.allclose(angle_diff_deg(359.0, 1.0), -2.0)
    v = unit_vector([0.0, 90.0])
    assert np.allclose(v, [[0, 1], [1, 0]])
    b = np.random.default_rng(1).uniform(0, 360, 100)
    assert np.allclose(bearing_deg([0, 0], unit_vector(b)), b)

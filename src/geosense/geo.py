"""Geodesy: a local metric frame, compass bearings and great-circle distances.

Conventions: WGS84 ``lat, lon`` in degrees for everything a user sees; a local
frame with ``x`` metres east and ``y`` metres north for computation; bearings in degrees clockwise
from north in ``[0, 360)``, like a compass.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pyproj import Transformer

from geosense.errors import InputError

EARTH_RADIUS_M = 6_371_008.8
"""Mean Earth radius (IUGG), metres."""

MAX_EXTENT_M = 200_000.0
"""Largest distance from the origin a :class:`LocalFrame` accepts (distortion stays < 0.05%)."""


@dataclass(frozen=True)
class LocalFrame:
    """A local tangent frame: azimuthal equidistant projection centred on ``(lat0, lon0)``.

    ``x`` is metres east, ``y`` metres north of the origin. Points farther than ``max_extent_m``
    from the origin raise :class:`~geosense.errors.InputError`: a local frame is for a city, not
    a continent.

    >>> f = LocalFrame(60.17, 24.94)
    >>> x, y = f.to_xy(60.17, 24.94)
    >>> bool(abs(x) < 1e-6 and abs(y) < 1e-6)
    True
    >>> lat, lon = f.to_latlon(*f.to_xy(60.171, 24.945))
    >>> round(float(lat), 9), round(float(lon), 9)
    (60.171, 24.945)
    """

    lat0: float
    lon0: float
    max_extent_m: float = MAX_EXTENT_M
    _fwd: Transformer = field(init=False, repr=False, compare=False)
    _inv: Transformer = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.lat0) and np.isfinite(self.lon0)):
            raise InputError(f"frame origin is not a finite coordinate: {self.lat0}, {self.lon0}")
        if not (-85.0 <= self.lat0 <= 85.0 and -180.0 <= self.lon0 <= 180.0):
            raise InputError(f"frame origin out of range: lat {self.lat0}, lon {self.lon0}")
        proj = (
            f"+proj=aeqd +lat_0={self.lat0!r} +lon_0={self.lon0!r} +x_0=0 +y_0=0 "
            "+ellps=WGS84 +units=m +no_defs"
        )
        object.__setattr__(self, "_fwd", Transformer.from_crs("EPSG:4326", proj, always_xy=True))
        object.__setattr__(self, "_inv", Transformer.from_crs(proj, "EPSG:4326", always_xy=True))

    @classmethod
    def around(cls, lat: ArrayLike, lon: ArrayLike) -> LocalFrame:
        """A frame centred on the middle of the bounding box of the given points (degrees)."""
        lat = np.asarray(lat, dtype=np.float64)
        lon = np.asarray(lon, dtype=np.float64)
        if lat.size == 0:
            raise InputError("cannot centre a local frame on zero points")
        return cls(float((lat.min() + lat.max()) / 2), float((lon.min() + lon.max()) / 2))

    def to_xy(
        self, lat: ArrayLike, lon: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """WGS84 degrees -> local metres ``(x_east, y_north)``, same shape as the input."""
        lat = np.asarray(lat, dtype=np.float64)
        lon = np.asarray(lon, dtype=np.float64)
        if not (np.all(np.isfinite(lat)) and np.all(np.isfinite(lon))):
            raise InputError("latitude/longitude must be finite numbers")
        if np.any(np.abs(lat) > 90) or np.any(np.abs(lon) > 180):
            raise InputError("latitude must be in [-90, 90] and longitude in [-180, 180]")
        x, y = self._fwd.transform(lon, lat)
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        self._check_extent(x, y)
        return x, y

    def to_latlon(
        self, x: ArrayLike, y: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Local metres -> WGS84 degrees ``(lat, lon)``, same shape as the input."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise InputError("local coordinates must be finite numbers")
        self._check_extent(x, y)
        lon, lat = self._inv.transform(x, y)
        return np.asarray(lat, dtype=np.float64), np.asarray(lon, dtype=np.float64)

    def xy(self, lat: ArrayLike, lon: ArrayLike) -> NDArray[np.float64]:
        """Stacked form of :meth:`to_xy`: ``(..., 2)`` array of ``[x_east, y_north]`` metres."""
        x, y = self.to_xy(lat, lon)
        return np.stack([x, y], axis=-1)

    def _check_extent(self, x: NDArray[np.float64], y: NDArray[np.float64]) -> None:
        if x.size and float(np.max(np.hypot(x, y))) > self.max_extent_m:
            raise InputError(
                f"point more than {self.max_extent_m / 1000:.0f} km from the local frame origin "
                f"({self.lat0:.5f}, {self.lon0:.5f})"
            )


def wrap_deg(angle_deg: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles to ``[0, 360)`` degrees.

    >>> wrap_deg([-90.0, 360.0, 725.0]).tolist()
    [270.0, 0.0, 5.0]
    """
    a = np.mod(np.asarray(angle_deg, dtype=np.float64), 360.0)
    return np.where(a >= 360.0, 0.0, a)


def angle_diff_deg(a_deg: ArrayLike, b_deg: ArrayLike) -> NDArray[np.float64]:
    """Signed smallest difference ``a - b`` in ``[-180, 180)`` degrees.

    >>> angle_diff_deg([10.0, 350.0, 180.0], [350.0, 10.0, 0.0]).tolist()
    [20.0, -20.0, -180.0]
    """
    d = np.asarray(a_deg, dtype=np.float64) - np.asarray(b_deg, dtype=np.float64)
    return np.mod(d + 180.0, 360.0) - 180.0


def bearing_deg(from_xy: ArrayLike, to_xy: ArrayLike) -> NDArray[np.float64]:
    """Compass bearing from ``from_xy`` to ``to_xy`` in a local frame, degrees in ``[0, 360)``.

    Both are ``(..., 2)`` arrays of metres ``[x_east, y_north]``; they broadcast.

    >>> bearing_deg([0, 0], [[0, 1], [1, 0], [0, -1], [-1, 0]]).tolist()
    [0.0, 90.0, 180.0, 270.0]
    """
    d = np.asarray(to_xy, dtype=np.float64) - np.asarray(from_xy, dtype=np.float64)
    return wrap_deg(np.degrees(np.arctan2(d[..., 0], d[..., 1])))


def unit_vector(bearing: ArrayLike) -> NDArray[np.float64]:
    """``(..., 2)`` unit vectors ``[east, north]`` pointing along compass bearings (degrees)."""
    b = np.radians(np.asarray(bearing, dtype=np.float64))
    return np.stack([np.sin(b), np.cos(b)], axis=-1)


def haversine_m(
    lat1: ArrayLike, lon1: ArrayLike, lat2: ArrayLike, lon2: ArrayLike
) -> NDArray[np.float64]:
    """Great-circle distance in metres on a sphere of radius :data:`EARTH_RADIUS_M`.

    >>> round(float(haversine_m(0.0, 0.0, 0.0, 1.0)))
    111195
    """
    p1, p2 = (
        np.radians(np.asarray(lat1, dtype=np.float64)),
        np.radians(np.asarray(lat2, dtype=np.float64)),
    )
    dp = p2 - p1
    dl = np.radians(np.asarray(lon2, dtype=np.float64) - np.asarray(lon1, dtype=np.float64))
    a = np.sin(dp / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(dl / 2) ** 2
    return 2 * EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(a, 0.0, 1.0)))

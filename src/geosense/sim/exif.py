"""EXIF for simulated photos: camera, focal length (real and 35 mm equivalent), GPS."""

from __future__ import annotations

import math
from fractions import Fraction

import piexif

SENSOR_WIDTH_MM = 6.17
"""Simulated sensor width (a 1/2.3" phone sensor); focal_mm = focal_px * width_mm / width_px."""


def _rat(x: float, den: int = 10000) -> tuple[int, int]:
    fr = Fraction(x).limit_denominator(den)
    return fr.numerator, fr.denominator


def _dms(deg: float) -> tuple[tuple[int, int], tuple[int, int], tuple[int, int]]:
    deg = abs(deg)
    d = int(deg)
    m = int((deg - d) * 60)
    s = (deg - d - m / 60) * 3600
    return (d, 1), (m, 1), (round(s * 10000), 10000)


def focal_mm(width_px: int, hfov_deg: float) -> tuple[float, float]:
    """``(focal length mm, 35 mm equivalent mm)`` of a pinhole with ``hfov_deg`` over ``width_px``.

    >>> [round(v, 2) for v in focal_mm(1024, 65.0)]
    [4.84, 28.25]
    """
    t = math.tan(math.radians(hfov_deg) / 2)
    return SENSOR_WIDTH_MM / 2 / t, 36.0 / 2 / t


def make_exif(
    width: int,
    height: int,
    hfov_deg: float,
    *,
    datetime: str,
    gps: tuple[float, float, float] | None = None,
) -> bytes:
    """EXIF bytes: Make/Model, size, FocalLength, FocalLengthIn35mmFilm, DateTimeOriginal and,
    when ``gps=(lat, lon, accuracy_m)`` is given, GPS latitude/longitude/altitude and
    ``GPSHPositioningError``."""
    fmm, f35 = focal_mm(width, hfov_deg)
    zeroth = {
        piexif.ImageIFD.Make: b"geosense",
        piexif.ImageIFD.Model: b"geosense-sim",
        piexif.ImageIFD.Software: b"geosense simulate",
    }
    ex = {
        piexif.ExifIFD.DateTimeOriginal: datetime.encode(),
        piexif.ExifIFD.FocalLength: _rat(fmm),
        piexif.ExifIFD.FocalLengthIn35mmFilm: round(f35),
        piexif.ExifIFD.PixelXDimension: int(width),
        piexif.ExifIFD.PixelYDimension: int(height),
        piexif.ExifIFD.FocalPlaneXResolution: _rat(width / (SENSOR_WIDTH_MM / 10.0)),
        piexif.ExifIFD.FocalPlaneYResolution: _rat(width / (SENSOR_WIDTH_MM / 10.0)),
        piexif.ExifIFD.FocalPlaneResolutionUnit: 3,  # centimetres
    }
    g: dict[int, object] = {}
    if gps is not None:
        lat, lon, acc = gps
        g = {
            piexif.GPSIFD.GPSVersionID: (2, 3, 0, 0),
            piexif.GPSIFD.GPSLatitudeRef: b"N" if lat >= 0 else b"S",
            piexif.GPSIFD.GPSLatitude: _dms(lat),
            piexif.GPSIFD.GPSLongitudeRef: b"E" if lon >= 0 else b"W",
            piexif.GPSIFD.GPSLongitude: _dms(lon),
            piexif.GPSIFD.GPSHPositioningError: _rat(max(acc, 0.0), 100),
        }
    return piexif.dump({"0th": zeroth, "Exif": ex, "GPS": g, "1st": {}, "thumbnail": None})


def read_gps(jpeg: bytes) -> tuple[float, float] | None:
    """``(lat, lon)`` from a JPEG's EXIF, or ``None`` (for tests and users checking datasets)."""
    d = piexif.load(jpeg).get("GPS", {})
    if piexif.GPSIFD.GPSLatitude not in d:
        return None

    def val(v: tuple[tuple[int, int], ...]) -> float:
        return sum(a / b / 60**i for i, (a, b) in enumerate(v))

    lat = val(d[piexif.GPSIFD.GPSLatitude]) * (-1 if d[piexif.GPSIFD.GPSLatitudeRef] == b"S" else 1)
    lon = val(d[piexif.GPSIFD.GPSLongitude]) * (
        -1 if d[piexif.GPSIFD.GPSLongitudeRef] == b"W" else 1
    )
    return lat, lon

"""EXIF for simulated photos, written and read with PIL only: camera, focal length (real and
35 mm equivalent), GPS position and, where the phone measured it, the compass direction.

Tags written (standard EXIF 2.3 numbers):

==========================  ======  =========================================================
IFD0                        0x010F  Make ``geosense``, 0x0110 Model ``geosense-sim``,
                                    0x0131 Software ``geosense simulate``
Exif IFD (0x8769)           0x9003  DateTimeOriginal; 0x920A FocalLength (mm, rational);
                                    0xA405 FocalLengthIn35mmFilm; 0xA002/0xA003 pixel size;
                                    0xA20E/0xA20F focal-plane resolution (px/cm), 0xA210 = 3
GPS IFD (0x8825)            0x0000  GPSVersionID 2.3.0.0; 0x0001-0x0004 latitude/longitude
                                    (ref + degrees/minutes/seconds); 0x001F
                                    GPSHPositioningError (m); 0x0010 GPSImgDirectionRef ``T``
                                    and 0x0011 GPSImgDirection (deg, true north) when a
                                    compass heading is given
==========================  ======  =========================================================
"""

from __future__ import annotations

import io
import math
from fractions import Fraction

from PIL import Image, TiffImagePlugin

from geosense.spotting.camera import read_exif_direction

SENSOR_WIDTH_MM = 6.17
"""Simulated sensor width (a 1/2.3" phone sensor); focal_mm = focal_px * width_mm / width_px."""

EXIF_IFD = 0x8769
GPS_IFD = 0x8825
_MAKE, _MODEL, _SOFTWARE = 0x010F, 0x0110, 0x0131
_DATETIME_ORIGINAL, _FOCAL_LENGTH, _FOCAL_35MM = 0x9003, 0x920A, 0xA405
_PIXEL_X, _PIXEL_Y = 0xA002, 0xA003
_FP_X_RES, _FP_Y_RES, _FP_RES_UNIT = 0xA20E, 0xA20F, 0xA210
_GPS_VERSION, _LAT_REF, _LAT, _LON_REF, _LON = 0x0000, 0x0001, 0x0002, 0x0003, 0x0004
_IMG_DIRECTION_REF, _IMG_DIRECTION, _H_POSITIONING_ERROR = 0x0010, 0x0011, 0x001F


def _rat(x: float, den: int = 10000) -> TiffImagePlugin.IFDRational:
    fr = Fraction(x).limit_denominator(den)
    return TiffImagePlugin.IFDRational(fr.numerator, fr.denominator)


def _dms(deg: float) -> tuple[TiffImagePlugin.IFDRational, ...]:
    deg = abs(deg)
    d = int(deg)
    m = int((deg - d) * 60)
    s = (deg - d - m / 60) * 3600
    return (
        TiffImagePlugin.IFDRational(d, 1),
        TiffImagePlugin.IFDRational(m, 1),
        TiffImagePlugin.IFDRational(round(s * 10000), 10000),
    )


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
    heading_deg: float | None = None,
) -> bytes:
    """EXIF bytes (``b"Exif\\0\\0"`` + TIFF) for PIL's ``Image.save(..., exif=...)``.

    Parameters
    ----------
    width, height : image size in pixels.
    hfov_deg : horizontal field of view in degrees (gives FocalLength and the 35 mm value).
    datetime : ``"YYYY:MM:DD HH:MM:SS"`` for DateTimeOriginal.
    gps : ``(lat_deg, lon_deg, accuracy_m)``: GPS latitude/longitude and
        ``GPSHPositioningError``; ``None`` writes no position.
    heading_deg : compass direction of the camera in degrees clockwise from true north, written
        as ``GPSImgDirection`` with ``GPSImgDirectionRef = "T"``; ``None`` writes none.

    >>> data = make_exif(640, 480, 65.0, datetime="2024:06:01 10:00:00",
    ...                  gps=(48.137, 11.575, 7.0), heading_deg=123.4)
    >>> buf = io.BytesIO()
    >>> Image.new("RGB", (640, 480)).save(buf, "JPEG", exif=data)
    >>> jpeg = buf.getvalue()
    >>> [round(v, 6) for v in read_gps(jpeg)], read_heading(jpeg)
    ([48.137, 11.575], 123.4)
    """
    fmm, f35 = focal_mm(width, hfov_deg)
    ex = Image.Exif()
    ex[_MAKE] = "geosense"
    ex[_MODEL] = "geosense-sim"
    ex[_SOFTWARE] = "geosense simulate"
    sub = ex.get_ifd(EXIF_IFD)
    sub[_DATETIME_ORIGINAL] = datetime
    sub[_FOCAL_LENGTH] = _rat(fmm)
    sub[_FOCAL_35MM] = round(f35)
    sub[_PIXEL_X] = int(width)
    sub[_PIXEL_Y] = int(height)
    sub[_FP_X_RES] = _rat(width / (SENSOR_WIDTH_MM / 10.0))
    sub[_FP_Y_RES] = _rat(width / (SENSOR_WIDTH_MM / 10.0))
    sub[_FP_RES_UNIT] = 3  # centimetres
    if gps is not None or heading_deg is not None:
        g = ex.get_ifd(GPS_IFD)
        g[_GPS_VERSION] = b"\x02\x03\x00\x00"
        if gps is not None:
            lat, lon, acc = gps
            g[_LAT_REF] = "N" if lat >= 0 else "S"
            g[_LAT] = _dms(lat)
            g[_LON_REF] = "E" if lon >= 0 else "W"
            g[_LON] = _dms(lon)
            g[_H_POSITIONING_ERROR] = _rat(max(acc, 0.0), 100)
        if heading_deg is not None:
            g[_IMG_DIRECTION_REF] = "T"
            g[_IMG_DIRECTION] = _rat(round(float(heading_deg) % 360.0, 2) % 360.0, 100)
    return ex.tobytes()


def _gps_ifd(jpeg: bytes) -> dict[int, object]:
    with Image.open(io.BytesIO(jpeg)) as im:
        return dict(im.getexif().get_ifd(GPS_IFD))


def read_gps(jpeg: bytes) -> tuple[float, float] | None:
    """``(lat, lon)`` in degrees from a JPEG's EXIF, or ``None`` (for tests and users checking
    datasets)."""
    g = _gps_ifd(jpeg)
    if _LAT not in g or _LON not in g:
        return None

    def val(v: object) -> float:
        return sum(float(x) / 60**i for i, x in enumerate(v))  # type: ignore[attr-defined]

    lat = val(g[_LAT]) * (-1 if str(g.get(_LAT_REF, "N")).startswith("S") else 1)
    lon = val(g[_LON]) * (-1 if str(g.get(_LON_REF, "E")).startswith("W") else 1)
    return lat, lon


def read_heading(jpeg: bytes) -> float | None:
    """``GPSImgDirection`` in degrees (true north) from a JPEG's EXIF, or ``None`` (the one
    reader, :func:`geosense.spotting.camera.read_exif_direction`)."""
    return read_exif_direction(jpeg)

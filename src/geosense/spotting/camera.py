"""Camera geometry for per-word bearings: field of view from EXIF, heading from EXIF, and the
compass bearing of an image column.

A pinhole camera with its principal point at the image centre and no roll: a pixel column ``u``
is seen at ``atan((u - W/2) / f_px)`` degrees right of the optical axis, with
``f_px = (W/2) / tan(hfov/2)``. The bearing of a word is the photo heading plus that angle
(the paper used the photo heading for every word; a bearing per word is our refinement).
:class:`CameraView` holds what one photo needs for that: its width, field of view and heading.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from geosense.errors import InputError
from geosense.geo import wrap_deg

DEFAULT_HFOV_DEG = 65.0
"""Horizontal field of view used when EXIF has no focal length: a typical phone main camera
(about 28 mm equivalent on a 4:3 sensor)."""

FULL_FRAME_DIAGONAL_MM = math.hypot(36.0, 24.0)
"""Diagonal of a 35 mm film frame; "35 mm equivalent" focal lengths refer to it."""


def _num(value: Any) -> float | None:
    """An EXIF number (int, float, IFDRational, (num, den) tuple) as a finite float, or None."""
    if value is None:
        return None
    try:
        if isinstance(value, tuple) and len(value) == 2:
            num, den = value
            f = float(Fraction(int(num), int(den))) if int(den) != 0 else math.nan
        else:
            f = float(value)
    except (TypeError, ValueError, ZeroDivisionError, OverflowError):
        return None
    return f if math.isfinite(f) else None


def hfov_from_exif(exif: Mapping[str, Any], width: int, height: int) -> float | None:
    """Horizontal field of view (degrees) from EXIF, or ``None`` when EXIF cannot tell.

    Uses ``FocalLength`` with ``FocalPlaneXResolution`` / ``FocalPlaneResolutionUnit`` (sensor
    width = written image width / resolution) when present, else ``FocalLengthIn35mmFilm``
    (equivalent on the 43.3 mm full-frame diagonal, spread over this image's aspect ratio;
    whole millimetres, so a degree or two coarser).

    >>> round(hfov_from_exif({"FocalLengthIn35mmFilm": 36}, 3000, 2000), 1)  # 36 mm wide frame
    53.1
    >>> ex = {"FocalLength": 4.8425, "FocalPlaneXResolution": 1659.64}
    >>> ex["FocalPlaneResolutionUnit"] = 3  # centimetres
    >>> round(hfov_from_exif(ex, 1024, 768), 2)
    65.0
    >>> hfov_from_exif({}, 640, 480) is None
    True
    """
    if width <= 0 or height <= 0:
        return None
    f_mm = _num(exif.get("FocalLength"))
    xres = _num(exif.get("FocalPlaneXResolution"))
    unit = _num(exif.get("FocalPlaneResolutionUnit", 2)) or 2
    mm_per_unit = {2: 25.4, 3: 10.0, 4: 1.0, 5: 0.001}.get(int(unit), 25.4)
    if f_mm is not None and f_mm > 0 and xres is not None and xres > 0:
        # FocalPlaneXResolution is pixels per unit of the sensor at the resolution the camera
        # wrote (ExifImageWidth); a resized copy keeps that tag, so use the written width.
        sensor_px = _num(exif.get("ExifImageWidth")) or width
        if _num(exif.get("ExifImageHeight")) and sensor_px < _num(exif.get("ExifImageHeight")):
            sensor_px = width  # tags disagree with orientation; trust the image
        sensor_w_mm = sensor_px / xres * mm_per_unit
        if 0.5 < sensor_w_mm < 100.0:
            return math.degrees(2.0 * math.atan(sensor_w_mm / (2.0 * f_mm)))
    f35 = _num(exif.get("FocalLengthIn35mmFilm"))
    if f35 is not None and f35 > 0:
        w_mm = FULL_FRAME_DIAGONAL_MM * width / math.hypot(width, height)
        return math.degrees(2.0 * math.atan(w_mm / (2.0 * f35)))
    return None


GPS_IFD_TAG = 0x8825
"""EXIF pointer to the GPS IFD (``ExifTags.IFD.GPSInfo``)."""

GPS_IMG_DIRECTION_TAG = 0x0011
"""``GPSImgDirection`` in the GPS IFD (degrees, rational; ``GPSImgDirectionRef`` 0x0010 says
``T`` true or ``M`` magnetic north)."""


def parse_direction(value: Any) -> float | None:
    """A ``GPSImgDirection`` value as a heading in ``[0, 360)``, or ``None`` when it is not a
    finite number in ``[0, 360]`` (the tolerant parse every reader shares).

    Magnetic readings (``GPSImgDirectionRef = M``) are taken as true: the declination, under
    5 deg in Europe, is well inside a phone compass's own 10-20 deg error.

    >>> parse_direction((2701, 10)), parse_direction(360.0), parse_direction(-1.0)
    (270.1, 0.0, None)
    >>> parse_direction("north") is None and parse_direction((1, 0)) is None
    True
    """
    h = _num(value)
    if h is None or not (0.0 <= h <= 360.0):
        return None
    return float(h % 360.0)


def read_exif_direction(source: str | os.PathLike[str] | bytes) -> float | None:
    """Compass heading (degrees clockwise from north, ``[0, 360)``) of a photo file or of
    encoded image bytes, from EXIF ``GPSImgDirection``; ``None`` when the image has no EXIF,
    no GPS block, no such tag, or one that :func:`parse_direction` rejects, and when the file
    cannot be read (never an error: a compass is optional). The one EXIF direction reader:
    :func:`heading_from_exif` layers the strict check on the same parse."""
    from PIL import Image

    try:
        src = io.BytesIO(source) if isinstance(source, bytes | bytearray) else source
        with Image.open(src) as im:
            gps = dict(im.getexif().get_ifd(GPS_IFD_TAG))
    except (OSError, ValueError, SyntaxError, TypeError, KeyError, Image.DecompressionBombError):
        return None
    return parse_direction(gps.get(GPS_IMG_DIRECTION_TAG))


def heading_from_exif(exif: Mapping[str, Any]) -> float | None:
    """Compass heading (degrees in ``[0, 360)``) from ``GPSImgDirection``, or ``None``: the
    strict form of :func:`read_exif_direction` for a user's sign photos.

    Raises :class:`InputError` when the tag is present but not a number in ``[0, 360]``.

    >>> heading_from_exif({"GPSImgDirection": (2701, 10), "GPSImgDirectionRef": "T"})
    270.1
    >>> heading_from_exif({}) is None
    True
    """
    if "GPSImgDirection" not in exif:
        return None
    h = parse_direction(exif["GPSImgDirection"])
    if h is None:
        raise InputError(
            f"EXIF GPSImgDirection is not a heading in [0, 360]: {exif['GPSImgDirection']!r}"
        )
    return h


def check_heading(heading_deg: float, *, what: str = "heading") -> float:
    """Validate a user-given compass heading: finite and in ``[0, 360]``; returns it in [0, 360).

    >>> check_heading(360.0)
    0.0
    >>> check_heading(-5)
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: heading must be in [0, 360] degrees: -5
    """
    try:
        h = float(heading_deg)
    except (TypeError, ValueError):
        raise InputError(f"{what} is not a number: {heading_deg!r}") from None
    if not math.isfinite(h) or not (0.0 <= h <= 360.0):
        raise InputError(f"{what} must be in [0, 360] degrees: {heading_deg}")
    return h % 360.0


def check_hfov(hfov_deg: float) -> float:
    """Validate a horizontal field of view: finite, in ``(0, 180)`` degrees."""
    try:
        f = float(hfov_deg)
    except (TypeError, ValueError):
        raise InputError(f"field of view is not a number: {hfov_deg!r}") from None
    if not math.isfinite(f) or not (0.0 < f < 180.0):
        raise InputError(f"field of view must be in (0, 180) degrees: {hfov_deg}")
    return f


def column_angle_deg(u_px: ArrayLike, width: int, hfov_deg: float) -> NDArray[np.float64]:
    """Angle (degrees, positive = right of the optical axis) at which image column ``u_px`` is seen.

    ``u_px`` are pixel x coordinates (0 = left edge, ``width`` = right edge); any shape.

    >>> column_angle_deg([0, 320, 640], 640, 90.0).round(6).tolist()
    [-45.0, 0.0, 45.0]
    """
    f_px = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    u = np.asarray(u_px, dtype=np.float64)
    return np.degrees(np.arctan((u - width / 2.0) / f_px))


def column_bearing_deg(
    u_px: ArrayLike, width: int, hfov_deg: float, heading_deg: float
) -> NDArray[np.float64]:
    """Compass bearing (degrees in ``[0, 360)``) of image column ``u_px`` for a camera facing
    ``heading_deg``.

    >>> column_bearing_deg([0, 640], 640, 90.0, 10.0).round(6).tolist()
    [325.0, 55.0]
    """
    return wrap_deg(heading_deg + column_angle_deg(u_px, width, hfov_deg))


@dataclass(frozen=True)
class CameraView:
    """How one photo was taken, as far as bearings go.

    Attributes
    ----------
    width_px:
        Image width, pixels.
    hfov_deg:
        Horizontal field of view, degrees in ``(0, 180)``.
    heading_deg:
        Compass heading of the optical axis, degrees in ``[0, 360)``; ``None`` when unknown
        (words then get no bearing).
    """

    width_px: int
    hfov_deg: float
    heading_deg: float | None = None

    def box_bearing_deg(self, box: Sequence[float]) -> float | None:
        """Compass bearing of the centre column of a pixel box ``(x0, y0, x1, y1)``, or
        ``None`` without a heading.

        >>> round(CameraView(640, 90.0, 10.0).box_bearing_deg((600.0, 0.0, 680.0, 50.0)), 6)
        55.0
        """
        if self.heading_deg is None:
            return None
        u = 0.5 * (box[0] + box[2])
        return float(column_bearing_deg(u, self.width_px, self.hfov_deg, self.heading_deg))


def camera_view(
    width: int,
    height: int,
    exif: Mapping[str, Any],
    *,
    heading_deg: float | None = None,
    hfov_deg: float | None = None,
) -> CameraView:
    """The :class:`CameraView` of a photo: the given heading and field of view (checked), else
    EXIF ``GPSImgDirection`` and the EXIF focal length, else no heading and
    :data:`DEFAULT_HFOV_DEG`.

    >>> camera_view(640, 480, {}, heading_deg=360.0)
    CameraView(width_px=640, hfov_deg=65.0, heading_deg=0.0)

    Raises
    ------
    InputError
        A heading or field of view out of range (given, or in EXIF).
    """
    heading = check_heading(heading_deg) if heading_deg is not None else heading_from_exif(exif)
    if hfov_deg is not None:
        hfov = check_hfov(hfov_deg)
    else:
        hfov = hfov_from_exif(exif, width, height) or DEFAULT_HFOV_DEG
    return CameraView(width_px=int(width), hfov_deg=float(hfov), heading_deg=heading)

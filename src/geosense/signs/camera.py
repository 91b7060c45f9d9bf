"""Deprecated: moved to :mod:`geosense.spotting.camera`."""

from geosense.signs._deprecated import moved

_NAMES = (
    "DEFAULT_HFOV_DEG",
    "FULL_FRAME_DIAGONAL_MM",
    "check_heading",
    "check_hfov",
    "column_angle_deg",
    "column_bearing_deg",
    "heading_from_exif",
    "hfov_from_exif",
)
__getattr__ = moved(__name__, {n: "geosense.spotting.camera" for n in _NAMES})

"""Deprecated: moved to :mod:`geosense.spotting.rims`."""

from geosense.signs._deprecated import moved

_NAMES = (
    "ARC_SPAN_RAD",
    "BAND",
    "HOUGH_PERFECTNESS",
    "HOUGH_SIDE_PX",
    "MIN_RADIUS_PX",
    "RimStrip",
    "find_round_signs",
    "rim_strips",
)
__getattr__ = moved(__name__, {n: "geosense.spotting.rims" for n in _NAMES})

"""Deprecated: the photos -> position bridge moved to :mod:`geosense.signs.from_photos`."""

from geosense.signs._deprecated import moved

_NAMES = ("BEARINGS", "UNITS", "ImagesEstimate", "locate_images", "readings_from_spots")
__getattr__ = moved(__name__, {n: "geosense.signs.from_photos" for n in _NAMES})

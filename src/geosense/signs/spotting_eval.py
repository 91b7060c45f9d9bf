"""Deprecated: moved to :mod:`geosense.spotting.evaluate`."""

from geosense.signs._deprecated import moved

_NAMES = ("LabelledImage", "count_read", "label_words", "load_scene_text")
__getattr__ = moved(__name__, {n: "geosense.spotting.evaluate" for n in _NAMES})

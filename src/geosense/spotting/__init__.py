"""Text spotting: reading the words in street photos. Needs no map.

``photo (+ compass heading)`` -> :func:`spot` -> :class:`SpotResult` (words and lines with
confidences, pixel boxes and compass bearings). The pieces, one module each:

* :mod:`~geosense.spotting.types` -- :class:`Word`, :class:`Line`, :class:`SpotResult`,
  :class:`RawLine`;
* :mod:`~geosense.spotting.config` -- :class:`SpottingConfig` (presets: default, ``"fast"``);
* :mod:`~geosense.spotting.engines` -- the OCR engines behind :class:`OcrEngine` (RapidOCR,
  Tesseract) and :func:`get_engine`;
* :mod:`~geosense.spotting.pipeline` -- :func:`spot`, :func:`spot_many`: detection passes;
* :mod:`~geosense.spotting.assembly` -- lines -> words, merging, Unicode clean-up;
* :mod:`~geosense.spotting.reread`, :mod:`~geosense.spotting.langs` -- second readings in
  scripts the default recognizer cannot read;
* :mod:`~geosense.spotting.rims` -- text along the rims of round signs;
* :mod:`~geosense.spotting.images`, :mod:`~geosense.spotting.camera` -- loading photos, EXIF
  field of view and heading, bearings of image columns;
* :mod:`~geosense.spotting.evaluate` -- word recall on labelled photos.

This package imports nothing from :mod:`geosense.signs`, :mod:`geosense.maps` or
:mod:`geosense.osm`; the names below load their module on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS: dict[str, str] = {
    "Box": "geosense.spotting.types",
    "Line": "geosense.spotting.types",
    "RawLine": "geosense.spotting.types",
    "SpotResult": "geosense.spotting.types",
    "Word": "geosense.spotting.types",
    "SpottingConfig": "geosense.spotting.config",
    "ENGINES": "geosense.spotting.config",
    "OcrEngine": "geosense.spotting.engines",
    "get_engine": "geosense.spotting.engines",
    "spot": "geosense.spotting.pipeline",
    "spot_many": "geosense.spotting.pipeline",
    "LoadedImage": "geosense.spotting.images",
    "load_image": "geosense.spotting.images",
    "from_array": "geosense.spotting.images",
    "clean_text": "geosense.spotting.assembly",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'geosense.spotting' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)

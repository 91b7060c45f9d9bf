"""Sign localization (paper 1): words read on signs + compass bearings -> where the reader is.

``observations`` (parse and bound an observation file) -> ``words`` (filters, map-dictionary
spell correction) -> ``association`` (candidate landmarks per word) -> ``particles`` (the
importance-sampling filter) -> ``results`` (:class:`~geosense.signs.results.Estimate`);
``locate.locate_signs`` runs them in order. ``from_photos`` is the bridge from text spotting
(:mod:`geosense.spotting`) to observations; ``tiled`` solves the tiles of a tile folder
(:mod:`geosense.tiles`). This package reads words, never pixels, and no map layer imports it.
"""

from __future__ import annotations

import importlib
from typing import Any

# public name -> module that defines it (imported on first use: no work at import time)
_EXPORTS: dict[str, str] = {
    "locate_signs": "geosense.signs.locate",
    "Estimate": "geosense.signs.results",
    "track_signs": "geosense.signs.track",
    "Track": "geosense.signs.track",
    "TrackedPose": "geosense.signs.track",
    "TrackConfig": "geosense.signs.track",
    "WalkInput": "geosense.signs.walk_file",
    "load_walk": "geosense.signs.walk_file",
    "parse_walk": "geosense.signs.walk_file",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'geosense.signs' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)

"""geosense: tell where a camera is from what it sees, using only public data.

Two pipelines:

* sign localization (``geosense.signs``): words read on shop signs + compass bearings, matched to
  an OpenStreetMap landmark map, fused by a particle filter;
* photo geotagging, AMIGO (``geosense.photos``): retrieve geotagged photos of the same scene,
  reconstruct it with structure-from-motion and map the query camera onto the globe.

The public API is re-exported here lazily: importing ``geosense`` does no work and loads no heavy
dependency until a name is used.
"""

from __future__ import annotations

import importlib
from typing import Any

from geosense._version import __version__

# public name -> module that defines it
_EXPORTS: dict[str, str] = {
    "LocalFrame": "geosense.geo",
    "LandmarkMap": "geosense.maps",
    "build_map": "geosense.osm.build",
    "locate_signs": "geosense.signs.locate",
    "Estimate": "geosense.signs.results",
    "track_signs": "geosense.signs.track",
    "Track": "geosense.signs.track",
    "TrackConfig": "geosense.signs.track",
    "geotag_photo": "geosense.photos.locate",
    "GeoContext": "geosense.photos.georegister",
    "GeosenseError": "geosense.errors",
    "InputError": "geosense.errors",
    "MapError": "geosense.errors",
}

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'geosense' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)

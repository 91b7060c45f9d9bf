"""Deprecated: moved to :mod:`geosense.spotting.images`."""

from geosense.signs._deprecated import moved

__getattr__ = moved(
    __name__,
    {
        n: "geosense.spotting.images"
        for n in ("LoadedImage", "MAX_PIXELS", "from_array", "load_image")
    },
)

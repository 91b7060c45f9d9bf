"""Deprecated: the script tables moved to :mod:`geosense.spotting.langs`, the re-reading to
:mod:`geosense.spotting.reread`, and choosing scripts from a map's names to
:mod:`geosense.signs.from_photos`."""

from geosense.signs._deprecated import moved

_L, _R = "geosense.spotting.langs", "geosense.spotting.reread"
__getattr__ = moved(
    __name__,
    {
        "SCRIPT_OF_LANG": _L,
        "LANG_OF_SCRIPT": _L,
        "UNSPACED_SCRIPTS": _L,
        "char_script": _L,
        "script_fraction": _L,
        "langs_for_texts": _L,
        "installed_tesseract_langs": _L,
        "check_known": _L,
        "check_langs": _L,
        "line_crop": _R,
        "best_script_reading": _R,
        "map_script_langs": "geosense.signs.from_photos",
    },
)

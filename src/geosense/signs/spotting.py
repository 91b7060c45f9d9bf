"""Deprecated: text spotting is its own package now, :mod:`geosense.spotting`."""

from geosense.signs._deprecated import moved

_T, _C, _E = "geosense.spotting.types", "geosense.spotting.config", "geosense.spotting.engines"
_P, _A = "geosense.spotting.pipeline", "geosense.spotting.assembly"
__getattr__ = moved(
    __name__,
    {
        "Box": _T,
        "Word": _T,
        "Line": _T,
        "SpotResult": _T,
        "RawLine": _T,
        "ENGINES": _C,
        "SpottingConfig": _C,
        "OcrEngine": _E,
        "get_engine": _E,
        "RapidOcrEngine": "geosense.spotting.engines.rapidocr_engine",
        "TesseractEngine": "geosense.spotting.engines.tesseract_engine",
        "spot": _P,
        "spot_many": _P,
        "detection_scale": _P,
        "is_crop_like": _P,
        "clean_text": _A,
        "merge_lines": _A,
        "add_lines": _A,
        "reread_scripts": "geosense.spotting.reread",
        "read_rims": "geosense.spotting.rims",
    },
)

"""OCR engines behind one protocol (:class:`OcrEngine`), and :func:`get_engine`.

* ``rapidocr`` (default, :mod:`~geosense.spotting.engines.rapidocr_engine`): PP-OCR detection +
  recognition through ONNX Runtime; the PyPI wheel ships the models.
* ``tesseract`` (:mod:`~geosense.spotting.engines.tesseract_engine`): the Debian
  ``tesseract-ocr`` engine through ``pytesseract``.

Loading an engine's models takes a second or more, so :func:`get_engine` keeps the last few
engines: two configs that agree on every setting an engine reads (its class's ``SETTINGS``)
get the same instance, whatever else differs (``min_confidence``, ``rim_text``, ...).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

from geosense.spotting.config import ENGINES, SpottingConfig
from geosense.spotting.engines.base import OcrEngine

__all__ = ["ENGINES", "OcrEngine", "engine_key", "get_engine"]

CACHE_SIZE = 8
"""Engines kept by :func:`get_engine` (least recently used dropped first)."""

_CACHE: OrderedDict[tuple[Any, ...], OcrEngine] = OrderedDict()


def _engine_class(name: str) -> Any:
    if name == "rapidocr":
        from geosense.spotting.engines.rapidocr_engine import RapidOcrEngine

        return RapidOcrEngine
    from geosense.spotting.engines.tesseract_engine import TesseractEngine

    return TesseractEngine


def engine_key(config: SpottingConfig) -> tuple[Any, ...]:
    """What identifies the engine ``config`` asks for: its name and the values of the settings
    that engine reads.

    >>> engine_key(SpottingConfig()) == engine_key(SpottingConfig(min_confidence=0.9))
    True
    >>> engine_key(SpottingConfig()) == engine_key(SpottingConfig(use_cls=False))
    False
    """
    cls = _engine_class(config.engine)
    return (config.engine, *(getattr(config, name) for name in cls.SETTINGS))


def get_engine(config: SpottingConfig | None = None) -> OcrEngine:
    """The engine ``config.engine`` with ``config``'s settings (models load once; see the
    module docstring).

    Raises
    ------
    InputError
        The engine is not installed (Tesseract), or a model file of yours cannot be loaded.
    """
    cfg = config if config is not None else SpottingConfig()
    key = engine_key(cfg)
    hit = _CACHE.get(key)
    if hit is not None:
        _CACHE.move_to_end(key)
        return hit
    engine: OcrEngine = _engine_class(cfg.engine)(cfg)
    _CACHE[key] = engine
    while len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    return engine

"""Every setting of text spotting, in one frozen dataclass with documented defaults.

``SpottingConfig()`` is the default profile, ``SpottingConfig.fast()`` (preset ``"fast"``) the
fast one. Mappings (JSON files, the CLI's options) are turned into a config by the project's one
loader, :func:`geosense.config.load`, which checks keys and types; the class checks ranges.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from geosense import config as _config
from geosense.errors import InputError
from geosense.spotting.langs import check_known

__all__ = ["ENGINES", "SpottingConfig"]

ENGINES = ("rapidocr", "tesseract")
"""Names accepted by :func:`~geosense.spotting.engines.get_engine` (and ``--engine``)."""

_FAST: dict[str, Any] = {"det_limit_side_px": 960, "max_upscale": 1.0, "use_cls": False}


@dataclass(frozen=True)
class SpottingConfig:
    """Text-spotting settings; defaults were chosen by measurement (docs/text-spotting.md).

    Attributes
    ----------
    engine:
        ``"rapidocr"`` (default) or ``"tesseract"``.
    min_confidence:
        Words below this confidence are dropped (0.5, the paper's word filter threshold).
    max_upscale:
        Detection never enlarges an image more than this many times.
    det_limit_side_px:
        Detector input size of the main pass: the longer side is resized to this (down for
        big images; up, at most ``max_upscale`` times, for small ones).
    det_extra_sides_px:
        Extra detection passes at these longer-side sizes (only those larger than the main
        pass's image); small text the main pass misses is found there. Lines found in several
        passes are merged, the most confident reading kept.
    use_cls:
        Run RapidOCR's text-direction classifier (turns upside-down lines). Default True;
        street photos are upright, so the fast profile skips it.
    det_box_thresh, det_unclip_ratio, det_thresh:
        RapidOCR DB-detector thresholds (box score, box growth, pixel probability).
    crop_max_side_px:
        An image whose shorter side is at most this is "crop-like" (a photo of one word or
        line): recognition-only also runs and wins when detection finds nothing or reads less
        confidently.
    rec_min_height_px:
        Recognition-only input is upscaled to at least this height.
    tesseract_langs:
        Tesseract languages, in priority order; those not installed are skipped (German first:
        with English first, umlauts come out as plain vowels).
    tesseract_psm:
        Tesseract page segmentation mode for whole photos (3 = automatic; 11, "sparse text",
        found nothing on clean synthetic signs).
    script_langs:
        Tesseract languages (``"kor"``, ``"tha"``, ``"hin"``, ``"rus"``, ...) of scripts the
        RapidOCR model cannot read; low-confidence lines get a second reading in each (see
        :mod:`geosense.spotting.reread`). Default none; the photos -> position pipeline
        (:mod:`geosense.signs.from_photos`) picks them from the map's place names.
    script_reread_below:
        Lines read less confidently than this get the script re-reading. Default 0.85.
    script_min_confidence:
        A script reading must be at least this confident (and beat the first). Default 0.75.
    script_min_height_px:
        Line crops are upscaled to at least this height for the re-reading. Default 96.
    rim_text:
        Also read text along the rim of round signs (plaques, roundels; see
        :mod:`geosense.spotting.rims`). Default True: a photo without a round sign costs one
        Hough transform (13 ms on a 640x480 frame).
    rim_min_confidence:
        A rim reading is kept only at this confidence or more (default 0.85); it replaces the
        straight lines it overlaps when it reads more (confidence x length).
    rim_max_circles:
        At most this many round signs per photo are unrolled (default 2).
    det_model, rec_model:
        Your own PP-OCR detection / recognition models (ONNX files) for the ``rapidocr``
        engine instead of the ones its wheel ships, for example a larger recognizer or one
        trained for a script (Hangul, Cyrillic, ...). Default ``None``: the shipped PP-OCRv6
        small models.
    rec_keys:
        The character dictionary of ``rec_model`` (one character per line, PaddleOCR's
        format), needed when the model does not carry its own.
    threads:
        ONNX Runtime / Tesseract threads (0 = all cores).
    """

    CONFIG_NAME: ClassVar[str] = "spotting config"

    engine: str = "rapidocr"
    min_confidence: float = 0.5
    max_upscale: float = 4.0
    det_limit_side_px: int = 1280
    det_extra_sides_px: tuple[int, ...] = ()
    use_cls: bool = True
    det_box_thresh: float = 0.5
    det_unclip_ratio: float = 1.6
    det_thresh: float = 0.3
    crop_max_side_px: int = 256
    rec_min_height_px: int = 48
    tesseract_langs: tuple[str, ...] = ("deu", "eng", "rus")
    tesseract_psm: int = 3
    script_langs: tuple[str, ...] = ()
    script_reread_below: float = 0.85
    script_min_confidence: float = 0.75
    script_min_height_px: int = 96
    rim_text: bool = True
    rim_min_confidence: float = 0.85
    rim_max_circles: int = 2
    det_model: str | None = None
    rec_model: str | None = None
    rec_keys: str | None = None
    threads: int = 0

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise InputError(
                f"unknown OCR engine {self.engine!r}; choose one of {', '.join(ENGINES)}"
            )
        for name in ("min_confidence", "rim_min_confidence"):
            if not (0.0 <= getattr(self, name) <= 1.0):
                raise InputError(f"{name} must be in [0, 1]: {getattr(self, name)}")
        for name in ("det_limit_side_px", "crop_max_side_px"):
            if int(getattr(self, name)) < 16:
                raise InputError(f"{name} must be at least 16 pixels: {getattr(self, name)}")
        if any(int(v) < 16 for v in self.det_extra_sides_px):
            raise InputError(f"det_extra_sides_px must be at least 16: {self.det_extra_sides_px}")
        if int(self.rim_max_circles) < 0:
            raise InputError(f"rim_max_circles must be >= 0: {self.rim_max_circles}")
        if self.max_upscale < 1.0:
            raise InputError(f"max_upscale must be >= 1: {self.max_upscale}")
        check_known(self.script_langs)
        for name in ("det_model", "rec_model", "rec_keys"):
            path = getattr(self, name)
            if path is not None:
                if self.engine != "rapidocr":
                    raise InputError(f"{name} applies to the rapidocr engine only")
                if not Path(path).is_file():
                    raise InputError(f"{name.replace('_', ' ')} file not found: {path}")
        if self.rec_keys is not None and self.rec_model is None:
            raise InputError("rec_keys needs rec_model (the shipped model has its own)")

    @classmethod
    def presets(cls) -> dict[str, SpottingConfig]:
        """Named profiles for ``{"preset": NAME}``: ``"fast"`` (see :meth:`fast`)."""
        return {"fast": cls(**_FAST)}

    @classmethod
    def fast(cls, **over: Any) -> SpottingConfig:
        """The fast profile (``--fast``): detection never upscales (a 640x480 frame is read
        at its own size, big photos at 960 px), no direction classifier. About 3x faster on
        640x480 frames than the default, for fewer words (docs/text-spotting.md). ``over``
        changes single settings (checked like any other)."""
        return _config.load(cls, over, base=cls(**_FAST))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SpottingConfig:
        """Build from a mapping (:func:`geosense.config.load`: unknown keys and wrongly typed
        values are :class:`~geosense.errors.InputError`; ``"preset": "fast"`` allowed)."""
        return _config.load(cls, d)

    def to_dict(self) -> dict[str, Any]:
        """The settings as a JSON-ready dict (tuples as lists)."""
        return _config.to_dict(self)

"""Re-reading lines in scripts the default recognizer cannot read.

RapidOCR's shipped recognizer reads Korean, Thai, Devanagari or Cyrillic signs as
low-confidence garbage, although its *detector* finds those lines well. :func:`reread_scripts`
gives each low-confidence line a second reading by Tesseract in the requested languages (Debian
``tesseract-ocr-kor`` etc., one ``--psm 7`` single-line call per language and upscale) and
keeps a reading only when it is more confident than the first *and* written mostly in that
language's script (:mod:`geosense.spotting.langs`), so a confident Latin sign is never
replaced and garbage in the wrong script is not let in.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from geosense.spotting.boxes import corners, quad_box
from geosense.spotting.config import SpottingConfig
from geosense.spotting.engines import get_engine
from geosense.spotting.langs import (
    SCRIPT_OF_LANG,
    UNSPACED_SCRIPTS,
    char_script,
    check_langs,
    script_fraction,
)
from geosense.spotting.types import RawLine

__all__ = ["best_script_reading", "line_crop", "reread_scripts"]

log = logging.getLogger(__name__)


def reread_scripts(
    rgb: NDArray[np.uint8], raw: Sequence[RawLine], config: SpottingConfig
) -> list[RawLine]:
    """Give every line read less confidently than ``config.script_reread_below`` a second
    reading in ``config.script_langs`` (:func:`best_script_reading`); the line keeps its
    detected quad, the reading brings its own word boxes. ``raw`` is in the pixels of ``rgb``.

    Raises
    ------
    InputError
        A language of ``config.script_langs`` that Tesseract has not installed.
    """
    langs = check_langs(config.script_langs)
    out = []
    for ln in raw:
        if ln.confidence >= config.script_reread_below:
            out.append(ln)
            continue
        crop, ox, oy, s = line_crop(rgb, quad_box(ln.quad), config.script_min_height_px)
        best = best_script_reading(
            crop, langs, min_confidence=max(config.script_min_confidence, ln.confidence)
        )
        if best is None:
            out.append(ln)
            continue
        text, conf, pieces = best
        quads = tuple((t, c, corners(b) / s + (ox, oy)) for t, c, b in pieces)
        log.debug("script re-reading %r (%.2f) -> %r (%.2f)", ln.text, ln.confidence, text, conf)
        out.append(RawLine(text, conf, ln.quad, quads))
    return out


def _tesseract_line(
    rgb: NDArray[np.uint8], lang: str
) -> tuple[str, float, list[tuple[str, float, tuple[float, float, float, float]]]]:
    """One single-line Tesseract reading (the ``tesseract`` engine's ``read_crop``, ``--psm
    7``) in ``lang``: text, mean word confidence in [0, 1], and the word pieces ``(text,
    confidence, (x0, y0, x1, y1))`` in ``rgb`` pixels. Pieces without a letter or digit (a
    stray quote or bar) are dropped."""
    eng = get_engine(SpottingConfig(engine="tesseract", tesseract_langs=(lang,)))
    line = eng.read_crop(rgb)
    pieces = []
    for text, conf, quad in line.pieces if line is not None else ():
        if any(char_script(c) or c.isdigit() for c in text):
            x0, y0 = quad.min(axis=0)
            x1, y1 = quad.max(axis=0)
            pieces.append((text, conf, (float(x0), float(y0), float(x1), float(y1))))
    if not pieces:
        return "", 0.0, []
    conf = float(np.mean([p[1] for p in pieces]))
    return " ".join(p[0] for p in pieces), conf, pieces


def line_crop(
    rgb: NDArray[np.uint8], box: tuple[float, float, float, float], min_height_px: int
) -> tuple[NDArray[np.uint8], float, float, float]:
    """Crop a line box (``(x0, y0, x1, y1)`` pixels) with a margin of a sixth of its height,
    upscaled so the crop is at least ``min_height_px`` tall.

    Returns ``(crop, x_offset, y_offset, scale)``: a crop pixel ``(u, v)`` is the image pixel
    ``(x_offset + u / scale, y_offset + v / scale)``.
    """
    import cv2

    h, w = rgb.shape[:2]
    x0, y0, x1, y1 = box
    pad = max(2.0, (y1 - y0) / 6.0)
    ix0, iy0 = int(max(0, np.floor(x0 - pad))), int(max(0, np.floor(y0 - pad)))
    ix1, iy1 = int(min(w, np.ceil(x1 + pad))), int(min(h, np.ceil(y1 + pad)))
    crop = rgb[iy0:iy1, ix0:ix1]
    scale = 1.0
    if crop.shape[0] and crop.shape[0] < min_height_px:
        scale = min_height_px / crop.shape[0]
        crop = cv2.resize(
            crop,
            (max(1, round(crop.shape[1] * scale)), min_height_px),
            interpolation=cv2.INTER_CUBIC,
        )
    return np.ascontiguousarray(crop), float(ix0), float(iy0), scale


def best_script_reading(
    crop: NDArray[np.uint8],
    langs: Sequence[str],
    *,
    min_confidence: float,
    min_script_fraction: float = 0.5,
    upscales: Sequence[float] = (1.0, 2.0),
) -> tuple[str, float, list[tuple[str, float, tuple[float, float, float, float]]]] | None:
    """The most confident Tesseract reading of a line crop among ``langs`` (each read at every
    ``upscales`` factor: Tesseract's accuracy depends on glyph size, and no single size
    suited Hangul, Thai and Devanagari signs alike) that is at least ``min_confidence``
    confident and written mostly (``min_script_fraction`` of its letters) in its language's
    script; ``None`` when none qualifies. Piece boxes are in ``crop`` pixels. Pieces of
    scripts written without spaces are joined into one word."""
    import cv2

    best = None
    for lang, up in ((la, u) for la in langs for u in upscales):
        img = crop
        if abs(up - 1.0) > 1e-6:
            img = cv2.resize(crop, None, fx=up, fy=up, interpolation=cv2.INTER_CUBIC)
        text, conf, pieces = _tesseract_line(img, lang)
        pieces = [(t, c, (b[0] / up, b[1] / up, b[2] / up, b[3] / up)) for t, c, b in pieces]
        script = SCRIPT_OF_LANG[lang]
        if not text or conf < min_confidence:
            continue
        if script_fraction(text, script) < min_script_fraction:
            continue
        if script in UNSPACED_SCRIPTS:
            xs = [p[2] for p in pieces]
            joined = (
                min(b[0] for b in xs), min(b[1] for b in xs),
                max(b[2] for b in xs), max(b[3] for b in xs),
            )  # fmt: skip
            text = "".join(p[0] for p in pieces)
            pieces = [(text, conf, joined)]
        if best is None or conf > best[1]:
            best = (text, conf, pieces)
    return best

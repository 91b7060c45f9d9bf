"""Text spotting: read the words in a street photo, with confidences, boxes and bearings.

:func:`spot` runs four steps on one photo:

1. **Input**: the photo (path, :class:`LoadedImage` or array) is loaded and checked before any
   engine sees it (:mod:`geosense.spotting.images`), and its :class:`CameraView` (heading and
   field of view, given or from EXIF) is fixed (:mod:`geosense.spotting.camera`).
2. **Detection passes** (:func:`detect_lines`): huge images are downscaled and tiny ones
   upscaled before detection; optional extra passes at larger sizes are merged in; a crop-like
   image (a photo of one word) also gets a recognition-only reading, which wins when detection
   finds nothing or reads worse (:func:`crop_reading`).
3. **Second readings**: lines in scripts the shipped recognizer cannot read
   (:mod:`geosense.spotting.reread`), and text along the rims of round signs
   (:mod:`geosense.spotting.rims`).
4. **Assembly** (:mod:`geosense.spotting.assembly`): whole lines split into words with their
   own boxes, Unicode normalized, a compass bearing per word and line.

:func:`spot_many` checks every photo first, then reads them with one engine.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geosense.errors import InputError
from geosense.spotting.assembly import add_lines, assemble, clean_text, merge_lines
from geosense.spotting.camera import camera_view
from geosense.spotting.config import SpottingConfig
from geosense.spotting.engines import OcrEngine, get_engine
from geosense.spotting.images import LoadedImage, from_array, load_image
from geosense.spotting.reread import reread_scripts
from geosense.spotting.rims import read_rims
from geosense.spotting.types import RawLine, SpotResult

__all__ = [
    "crop_reading",
    "detect_lines",
    "detection_scale",
    "is_crop_like",
    "spot",
    "spot_many",
]

log = logging.getLogger(__name__)

ImageInput = str | os.PathLike[str] | LoadedImage | NDArray[Any]


# ------------------------------------------------------------------------------ sizes
def detection_scale(width: int, height: int, side_px: int, max_upscale: float) -> float:
    """Scale that brings an image's longer side to ``side_px`` (down for huge images, up for
    small ones but at most ``max_upscale`` times).

    >>> detection_scale(4000, 3000, 960, 4.0)
    0.24
    >>> detection_scale(120, 60, 960, 4.0)
    4.0
    >>> detection_scale(640, 480, 960, 4.0)
    1.5
    """
    return float(min(max_upscale, side_px / max(width, height)))


def is_crop_like(width: int, height: int, config: SpottingConfig) -> bool:
    """A photo of one word or line rather than a scene: its shorter side is small."""
    return min(width, height) <= config.crop_max_side_px


def _resize(rgb: NDArray[np.uint8], scale: float) -> NDArray[np.uint8]:
    import cv2

    if abs(scale - 1.0) < 1e-6:
        return rgb
    h, w = rgb.shape[:2]
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_CUBIC
    return cv2.resize(rgb, size, interpolation=interp)


# ---------------------------------------------------------------------- detection passes
def _read_at(rgb: NDArray[np.uint8], engine: OcrEngine, scale: float) -> list[RawLine]:
    """One detection pass on ``rgb`` resized by ``scale``, lines in ``rgb``'s pixels."""
    return [ln.scaled(scale) for ln in engine.read_lines(_resize(rgb, scale))]


def detect_lines(
    rgb: NDArray[np.uint8], engine: OcrEngine, config: SpottingConfig
) -> list[RawLine]:
    """The lines the detection passes find in ``rgb`` (its pixels): the main pass at
    ``det_limit_side_px``, plus the ``det_extra_sides_px`` passes that enlarge the image more
    than 1.2 times the main one, merged (:func:`~geosense.spotting.assembly.merge_lines`).
    Lines whose text is empty after clean-up are dropped."""
    h, w = rgb.shape[:2]
    scale = detection_scale(w, h, config.det_limit_side_px, config.max_upscale)
    passes = [_read_at(rgb, engine, scale)]
    for side in config.det_extra_sides_px:
        s2 = detection_scale(w, h, side, config.max_upscale)
        if s2 > scale * 1.2:
            passes.append(_read_at(rgb, engine, s2))
    passes = [[ln for ln in p if clean_text(ln.text)] for p in passes]
    return merge_lines(passes) if len(passes) > 1 else passes[0]


def _mean_conf(lines: Sequence[RawLine]) -> float:
    return float(np.mean([ln.confidence for ln in lines])) if lines else 0.0


def crop_reading(
    rgb: NDArray[np.uint8], detected: Sequence[RawLine], engine: OcrEngine, config: SpottingConfig
) -> RawLine | None:
    """The recognition-only reading of a crop-like image, when it beats detection: confident
    enough (``min_confidence``) and more confident than the mean of the confident detected
    lines (or there are none). ``None`` otherwise, and for images that are not crop-like."""
    h, w = rgb.shape[:2]
    if not is_crop_like(w, h, config):
        return None
    rscale = max(1.0, config.rec_min_height_px / h)
    crop = engine.read_crop(_resize(rgb, rscale))
    kept = [ln for ln in detected if ln.confidence >= config.min_confidence]
    if (
        crop is not None
        and clean_text(crop.text)
        and crop.confidence >= config.min_confidence
        and (not kept or crop.confidence > _mean_conf(kept))
    ):
        return crop.scaled(rscale)
    return None


def read_raw_lines(
    rgb: NDArray[np.uint8], engine: OcrEngine, config: SpottingConfig
) -> tuple[list[RawLine], str]:
    """Every line read in ``rgb`` before assembly, and the mode that produced them
    (``"detect"``, ``"recognize"`` or ``"none"``; see :class:`SpotResult`): the detection
    passes or the crop reading, then the script re-reading and the rim text."""
    raw = detect_lines(rgb, engine, config)
    mode = "detect" if raw else "none"
    crop = crop_reading(rgb, raw, engine, config)
    if crop is not None:
        raw, mode = [crop], "recognize"
    if config.script_langs and raw:
        raw = reread_scripts(rgb, raw, config)
    if config.rim_text and config.rim_max_circles > 0:
        rims = read_rims(rgb, engine, config)
        if rims:
            raw, mode = add_lines(raw, rims), "detect"
    return raw, mode


# ---------------------------------------------------------------------------- the steps
def _loaded(image: ImageInput) -> LoadedImage:
    if isinstance(image, LoadedImage):
        return image
    if isinstance(image, np.ndarray):
        return from_array(image)
    return load_image(image)


def spot(
    image: ImageInput,
    *,
    heading_deg: float | None = None,
    hfov_deg: float | None = None,
    config: SpottingConfig | None = None,
    engine: OcrEngine | None = None,
) -> SpotResult:
    """Read the words in one photo.

    Parameters
    ----------
    image:
        A file path, a :class:`LoadedImage`, or an ``(H, W, 3)`` RGB array.
    heading_deg:
        Compass heading of the camera's optical axis (degrees). ``None``: taken from EXIF
        ``GPSImgDirection`` when present, else words get no bearing.
    hfov_deg:
        Horizontal field of view. ``None``: from EXIF focal length, else
        :data:`~geosense.spotting.camera.DEFAULT_HFOV_DEG`.
    config, engine:
        Settings (default :class:`SpottingConfig`), and optionally an engine instance
        (default: :func:`~geosense.spotting.engines.get_engine` of ``config``).

    Raises
    ------
    InputError
        Unreadable image or one no OCR engine can take, bad heading or field of view, missing
        OCR engine.
    """
    t0 = time.perf_counter()
    cfg = config if config is not None else SpottingConfig()
    img = _loaded(image)
    view = camera_view(img.width, img.height, img.exif, heading_deg=heading_deg, hfov_deg=hfov_deg)
    eng = engine if engine is not None else get_engine(cfg)
    raw, mode = read_raw_lines(img.rgb, eng, cfg)
    words, lines = assemble(
        raw, width=img.width, height=img.height, view=view, min_confidence=cfg.min_confidence
    )
    if not words:
        log.info("no text found in %s", img.path)
    return SpotResult(
        image=img.path,
        width=img.width,
        height=img.height,
        engine=eng.name,
        words=words,
        lines=lines,
        heading_deg=view.heading_deg,
        hfov_deg=view.hfov_deg,
        mode=mode if words else "none",
        elapsed_s=time.perf_counter() - t0,
    )


def spot_many(
    images: Sequence[str | os.PathLike[str] | LoadedImage],
    *,
    headings_deg: Sequence[float | None] | None = None,
    hfov_deg: float | None = None,
    config: SpottingConfig | None = None,
    progress: bool = True,
) -> list[SpotResult]:
    """:func:`spot` over several photos. Every photo, heading and the field of view are
    checked before the engine loads or reads anything, so a bad input fails fast (and no
    progress bar has been drawn).

    Raises
    ------
    InputError
        As :func:`spot`, or not one heading per photo.
    """
    from tqdm import tqdm

    cfg = config if config is not None else SpottingConfig()
    if headings_deg is not None and len(headings_deg) != len(images):
        raise InputError(
            f"{len(images)} image(s) but {len(headings_deg)} heading(s): give one heading per image"
        )
    loaded = [_loaded(p) for p in images]
    heads = list(headings_deg) if headings_deg is not None else [None] * len(loaded)
    for img, h in zip(loaded, heads, strict=True):  # headings, EXIF and field of view
        camera_view(img.width, img.height, img.exif, heading_deg=h, hfov_deg=hfov_deg)
    eng = get_engine(cfg)
    it = zip(loaded, heads, strict=True)
    bar = tqdm(
        it, total=len(loaded), desc="reading", unit="img", disable=not progress or len(loaded) < 3
    )
    return [spot(im, heading_deg=h, hfov_deg=hfov_deg, config=cfg, engine=eng) for im, h in bar]

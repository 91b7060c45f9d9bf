"""Loading and validating photos for text spotting.

Every way a user can hand us a bad image (missing path, folder, zero bytes, not an image, a
truncated or corrupt file, a size or aspect no OCR engine can take, a decompression bomb) raises
:class:`~geosense.errors.InputError` with one line that names the file, before any OCR engine
sees the pixels (:mod:`geosense.imagefile`). Images come back as ``(H, W, 3) uint8`` RGB
arrays, upright (EXIF orientation applied), with transparency composited on white.
"""

from __future__ import annotations

import logging
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageOps, UnidentifiedImageError

from geosense.errors import InputError
from geosense.imagefile import MAX_PIXELS, check_image_file, check_size

__all__ = ["MAX_PIXELS", "LoadedImage", "from_array", "load_image"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class LoadedImage:
    """A decoded, upright RGB photo and the EXIF tags that matter for bearings.

    Attributes
    ----------
    path:
        Where it came from (``"<array>"`` for in-memory images).
    rgb:
        ``(H, W, 3) uint8`` pixels, upright.
    exif:
        Flat dict of the EXIF tags :mod:`geosense.spotting.camera` reads (``FocalLength``,
        ``FocalLengthIn35mmFilm``, ``GPSImgDirection``, ...); empty when there is no EXIF.
    """

    path: str
    rgb: NDArray[np.uint8] = field(repr=False)
    exif: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def width(self) -> int:
        return int(self.rgb.shape[1])

    @property
    def height(self) -> int:
        return int(self.rgb.shape[0])


def _to_rgb(im: Image.Image) -> NDArray[np.uint8]:
    if im.mode in ("RGBA", "LA", "PA") or (im.mode == "P" and "transparency" in im.info):
        rgba = im.convert("RGBA")
        bg = Image.new("RGBA", rgba.size, (255, 255, 255, 255))
        im = Image.alpha_composite(bg, rgba)
    elif im.mode in ("I;16", "I;16B", "I;16L", "I", "F"):
        arr = np.asarray(im, dtype=np.float64)
        lo, hi = float(arr.min()), float(arr.max())
        arr = (arr - lo) / (hi - lo) * 255.0 if hi > lo else np.zeros_like(arr)
        im = Image.fromarray(arr.astype(np.uint8))
    return np.ascontiguousarray(np.asarray(im.convert("RGB"), dtype=np.uint8))


def _read_exif(im: Image.Image) -> dict[str, Any]:
    from PIL.ExifTags import GPSTAGS, TAGS

    out: dict[str, Any] = {}
    try:
        exif = im.getexif()
    except Exception:  # a broken EXIF block must not make the photo unreadable
        log.debug("unreadable EXIF block", exc_info=True)
        return out
    for tag, value in exif.items():
        out[TAGS.get(tag, str(tag))] = value
    for ifd_id, names in ((0x8769, TAGS), (0x8825, GPSTAGS)):  # Exif IFD, GPS IFD
        try:
            ifd = exif.get_ifd(ifd_id)
        except Exception:
            log.debug("unreadable EXIF IFD %#x", ifd_id, exc_info=True)
            continue
        for tag, value in ifd.items():
            out[names.get(tag, str(tag))] = value
    return out


def load_image(path: str | os.PathLike[str]) -> LoadedImage:
    """Decode a photo file into an upright RGB array plus its EXIF tags.

    Raises
    ------
    InputError
        Missing path, a folder, an empty file, not an image, a corrupt/truncated image, or a
        size :func:`geosense.imagefile.check_size` refuses (too small, too elongated, more
        than :data:`MAX_PIXELS` pixels).
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"image not found: {p}")
    if p.is_dir():
        raise InputError(f"image path is a folder, not a file: {p}")
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise InputError(f"cannot read image {p}: {exc.strerror or exc}") from None
    if size == 0:
        raise InputError(f"image file is empty (0 bytes): {p}")
    check_image_file(p)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(p) as im:
                exif = _read_exif(im)
                im.load()
                upright = ImageOps.exif_transpose(im) or im
                rgb = _to_rgb(upright)
    except InputError:
        raise
    except UnidentifiedImageError:
        raise InputError(f"not an image file (unknown format): {p}") from None
    except (Image.DecompressionBombWarning, Image.DecompressionBombError):
        raise InputError(f"image too large (decompression bomb guard): {p}") from None
    except PermissionError:
        raise InputError(f"permission denied reading image: {p}") from None
    except (OSError, SyntaxError, ValueError) as exc:
        raise InputError(f"corrupt or truncated image {p}: {exc}") from None
    return from_array(rgb, path=str(p), exif=exif)


def from_array(
    rgb: NDArray[Any], *, path: str = "<array>", exif: dict[str, Any] | None = None
) -> LoadedImage:
    """Wrap an in-memory ``(H, W)`` / ``(H, W, 3)`` / ``(H, W, 4)`` image (RGB order); its
    size is checked like a file's (:func:`geosense.imagefile.check_size`).

    >>> from_array(np.zeros((40, 60, 3), np.uint8)).width
    60
    >>> from_array(np.zeros((0, 6, 3), np.uint8))
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: image has zero size (0x6): <array>
    >>> from_array(np.zeros((1, 5000), np.uint8))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    geosense.imagefile.ImageSizeError: image too small: <array> is 5000x1 px (each side must be ...)
    """
    arr = np.asarray(rgb)
    if arr.ndim == 2:
        arr = np.repeat(arr[:, :, None], 3, axis=2)
    if arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise InputError(f"image array must be (H, W), (H, W, 3) or (H, W, 4): {arr.shape}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InputError(f"image has zero size ({arr.shape[0]}x{arr.shape[1]}): {path}")
    check_size(int(arr.shape[1]), int(arr.shape[0]), name=path)
    if arr.shape[2] == 4:
        a = arr[:, :, 3:4].astype(np.float64) / 255.0
        arr = arr[:, :, :3] * a + 255.0 * (1.0 - a)
    if arr.dtype != np.uint8:
        arr = np.clip(arr, 0, 255).astype(np.uint8)
    return LoadedImage(path=path, rgb=np.ascontiguousarray(arr), exif=dict(exif or {}))

"""Checking an image file before any native library sees it.

pycolmap and RapidOCR are C++ underneath: a 5000x1 strip crashes COLMAP's thumbnailer with a
segfault and makes RapidOCR's resizer raise, and a 20000x20000 PNG is a decompression bomb.
Every stage that takes a user's photo calls :func:`check_image_file` first; it reads only the
header (plus, with ``decode=True``, the pixels, to catch truncated files) and raises
:class:`~geosense.errors.InputError` with one line that names the file and what is wrong.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path

from PIL import Image, UnidentifiedImageError

from geosense.errors import InputError

MIN_SIDE_PX = 16
"""Smallest accepted width or height, pixels (no sign or scene is readable below this)."""
MAX_ASPECT = 20.0
"""Largest accepted ratio of the long side to the short side (a panorama is ~4-8)."""
MAX_PIXELS = 200_000_000
"""Largest accepted image, pixels (a 200-megapixel phone sensor); more is a decompression bomb."""


class ImageSizeError(InputError):
    """An image whose size is outside :func:`check_size`'s limits (decompression bombs
    included): a collection can skip such a photo where an unreadable one is an error."""


@dataclass(frozen=True)
class ImageInfo:
    """What the header of an accepted image says.

    width, height : pixels, as stored (before any EXIF rotation).
    format : PIL's format name (``"JPEG"``, ``"PNG"``, ...).
    """

    width: int
    height: int
    format: str


def check_size(width: int, height: int, *, name: str = "image") -> None:
    """Raise :class:`InputError` unless ``width x height`` pixels is a size we accept.

    >>> check_size(640, 480)
    >>> check_size(5000, 1, name="strip.png")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    geosense.imagefile.ImageSizeError: image too small: strip.png is 5000x1 px (each side must ...
    >>> check_size(4000, 100, name="a.png")
    Traceback (most recent call last):
    ...
    geosense.imagefile.ImageSizeError: image too elongated: a.png is 4000x100 px (aspect 40.0 > 20)
    """
    if min(width, height) < MIN_SIDE_PX:
        raise ImageSizeError(
            f"image too small: {name} is {width}x{height} px "
            f"(each side must be >= {MIN_SIDE_PX} px)"
        )
    aspect = max(width, height) / min(width, height)
    if aspect > MAX_ASPECT:
        raise ImageSizeError(
            f"image too elongated: {name} is {width}x{height} px "
            f"(aspect {aspect:.1f} > {MAX_ASPECT:g})"
        )
    if width * height > MAX_PIXELS:
        raise ImageSizeError(
            f"image too large: {name} is {width}x{height} px "
            f"(more than {MAX_PIXELS // 1_000_000} megapixels)"
        )


def check_image_file(path: str | os.PathLike[str], *, decode: bool = False) -> ImageInfo:
    """Check that ``path`` is an image file of an accepted size; return its header's size.

    Parameters
    ----------
    path : the file.
    decode : also decode every pixel, so a truncated or corrupt file is caught here rather
        than inside a native library (costs a full decode).

    Raises
    ------
    InputError
        Missing path, a folder, an empty file, not an image, a size outside
        :func:`check_size`'s limits (decompression bombs included), a truncated file
        (``decode=True``).
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"image not found: {p}")
    if not p.is_file():
        raise InputError(f"not an image file: {p}")
    try:
        if p.stat().st_size == 0:
            raise InputError(f"image is empty (0 bytes): {p}")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(p) as im:
                width, height, fmt = int(im.width), int(im.height), str(im.format or "")
                check_size(width, height, name=str(p))
                if decode:
                    im.load()
    except InputError:
        raise
    except Image.DecompressionBombError:
        limit_mp = 2 * (Image.MAX_IMAGE_PIXELS or 0) // 1_000_000
        raise ImageSizeError(f"image too large: {p} (over {limit_mp} megapixels)") from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        if isinstance(exc, UnidentifiedImageError):
            reason = "not a known image format"
        raise InputError(f"not a readable image: {p} ({reason})") from None
    return ImageInfo(width, height, fmt)

"""Photos made by code for the photo-geotagging tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def noise_photo(path: Path, seed: int, *, gps=None, size=(256, 192)) -> Path:
    """A textured JPEG (smoothed noise: plenty of SIFT features) with an optional GPS tag."""
    from PIL import Image, ImageFilter

    from geosense.photos.collection import write_gps_exif

    rng = np.random.default_rng(seed)
    pixels = rng.integers(0, 255, (size[1] // 4, size[0] // 4, 3), dtype=np.uint8)
    img = Image.fromarray(pixels).resize(size, Image.Resampling.BICUBIC)
    tmp = path.with_name(f".{path.stem}.png")
    img.filter(ImageFilter.GaussianBlur(1)).save(tmp)
    write_gps_exif(tmp, path, *(gps or (None, None)))
    tmp.unlink()
    return path

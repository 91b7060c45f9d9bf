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


def square_map(path: Path, lat: float, lon: float) -> Path:
    """A map folder with one 10 m building and one named landmark at ``lat, lon`` (written
    with the real map writer; enough for map coverage checks and a map digest)."""
    from geosense.geo import LocalFrame
    from geosense.maps import Buildings, LandmarkMap, object_array

    ring = np.array([[-5.0, -5.0], [5, -5], [5, 5], [-5, 5], [-5, -5]])
    m = LandmarkMap.from_arrays(
        frame=LocalFrame(lat, lon), ids=["node/1"], names=["Cafe"],
        xy=np.array([[0.0, 20.0]]), facing_deg=np.array([0.0]), range_m=np.array([30.0]),
        buildings=Buildings(object_array(["way/1"]), [ring], np.array([np.nan]),
                            np.array([np.nan])),
    )  # fmt: skip
    m.save(path)
    return path

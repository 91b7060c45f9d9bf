"""Camera effects and EXIF."""

from __future__ import annotations

import io

import numpy as np
import piexif
from PIL import Image

from geosense.sim import exif, photometric


def _img():
    rng = np.random.default_rng(0)
    base = np.zeros((120, 160, 3), np.uint8)
    base[:, ::8] = 255  # vertical stripes: blur must soften them
    return base + rng.integers(0, 30, base.shape, dtype=np.uint8)


def test_effects_deterministic_and_real():
    img = _img()
    a, pa = photometric.apply(img, np.random.default_rng(5))
    b, pb = photometric.apply(img, np.random.default_rng(5))
    assert np.array_equal(a, b) and pa == pb
    c, _ = photometric.apply(img, np.random.default_rng(6))
    assert not np.array_equal(a, c)
    assert a.shape == img.shape and a.dtype == np.uint8
    cfg = photometric.PhotometricConfig(
        p_motion_blur=1.0,
        noise_sigma=(0.0, 0.0),
        exposure_stops_sigma=0.0,
        vignette=0.0,
        temperature_k=(6500.0, 6500.0),
    )
    blurred, p = photometric.apply(img, np.random.default_rng(1), cfg)
    assert p["motion_blur_px"] >= 4
    sharp = np.abs(np.diff(img.astype(float), axis=1)).mean()
    soft = np.abs(np.diff(blurred.astype(float), axis=1)).mean()
    assert soft < 0.8 * sharp
    warm = photometric.white_balance(4000.0)
    assert warm[0] > 1.0 > warm[2]


def test_jpeg_and_exif_roundtrip():
    ex = exif.make_exif(1024, 768, 65.0, datetime="2024:06:01 10:00:00", gps=(48.137, 11.575, 12.5))
    data = photometric.encode_jpeg(_img(), 85, ex)
    assert Image.open(io.BytesIO(data)).size == (160, 120)
    lat, lon = exif.read_gps(data)
    assert abs(lat - 48.137) < 1e-7 and abs(lon - 11.575) < 1e-7
    d = piexif.load(data)
    assert d["Exif"][piexif.ExifIFD.FocalLengthIn35mmFilm] == 28
    num, den = d["Exif"][piexif.ExifIFD.FocalLength]
    assert abs(num / den - exif.focal_mm(1024, 65.0)[0]) < 1e-3
    south = exif.make_exif(640, 480, 60.0, datetime="2024:06:01 10:00:00", gps=(-33.9, -151.2, 5.0))
    lat, lon = exif.read_gps(photometric.encode_jpeg(_img(), 85, south))
    assert lat < 0 and lon < 0
    none = photometric.encode_jpeg(_img(), 85, exif.make_exif(640, 480, 60.0, datetime="x"))
    assert exif.read_gps(none) is None

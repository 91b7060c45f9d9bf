"""Camera effects and EXIF."""

from __future__ import annotations

import io

import numpy as np
import pytest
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
    tags = Image.open(io.BytesIO(data)).getexif()
    sub = tags.get_ifd(exif.EXIF_IFD)
    assert tags[0x010F] == "geosense" and tags[0x0110] == "geosense-sim"
    assert sub[0xA405] == 28  # FocalLengthIn35mmFilm
    assert abs(float(sub[0x920A]) - exif.focal_mm(1024, 65.0)[0]) < 1e-3  # FocalLength
    assert sub[0x9003] == "2024:06:01 10:00:00"
    gps = tags.get_ifd(exif.GPS_IFD)
    assert float(gps[0x001F]) == 12.5 and gps[0x0001] == "N" and gps[0x0003] == "E"
    assert exif.read_heading(data) is None
    south = exif.make_exif(640, 480, 60.0, datetime="2024:06:01 10:00:00", gps=(-33.9, -151.2, 5.0))
    lat, lon = exif.read_gps(photometric.encode_jpeg(_img(), 85, south))
    assert lat < 0 and lon < 0
    none = photometric.encode_jpeg(_img(), 85, exif.make_exif(640, 480, 60.0, datetime="x"))
    assert exif.read_gps(none) is None
    compass = exif.make_exif(640, 480, 60.0, datetime="x", heading_deg=359.996)
    data = photometric.encode_jpeg(_img(), 85, compass)
    assert exif.read_gps(data) is None and exif.read_heading(data) == 0.0
    gps = Image.open(io.BytesIO(data)).getexif().get_ifd(exif.GPS_IFD)
    assert gps[0x0010] == "T"  # true north


def test_colmap_reads_the_focal_length(tmp_path):
    """COLMAP's EXIF reader gets the focal length it got from the piexif-written EXIF of the
    earlier simulator (828.287... px for 1024 px at 65 deg) and the GPS position."""
    import pycolmap

    ex = exif.make_exif(
        1024, 768, 65.0, datetime="2024:06:03 01:02:03", gps=(48.1371234, 11.5754321, 7.3)
    )
    p = tmp_path / "a.jpg"
    p.write_bytes(photometric.encode_jpeg(np.zeros((768, 1024, 3), np.uint8), 85, ex))
    bm = pycolmap.Bitmap.read(str(p), False)
    assert bm.exif_focal_length() == pytest.approx(828.2874971111625, rel=1e-9)
    assert bm.exif_latitude() == pytest.approx(48.1371234, abs=1e-7)
    assert bm.exif_longitude() == pytest.approx(11.5754321, abs=1e-7)
    assert bm.exif_camera_model().startswith("geosense-geosense-sim-28")
    cam = pycolmap.infer_camera_from_image(str(p))
    assert cam.params[0] == pytest.approx(828.2874971111625, rel=1e-9)

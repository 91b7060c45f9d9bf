"""Image loading/validation and camera geometry (EXIF field of view and heading, bearings)."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
from PIL import Image
from spotting_exif import exif_bytes

from geosense.errors import InputError
from geosense.spotting.camera import (
    DEFAULT_HFOV_DEG,
    check_heading,
    column_bearing_deg,
    heading_from_exif,
    hfov_from_exif,
)
from geosense.spotting.images import from_array, load_image


def _jpeg(path, size=(64, 48), exif: bytes | None = None, color=(200, 30, 30)) -> None:
    im = Image.new("RGB", size, color)
    kw = {"exif": exif} if exif else {}
    im.save(path, "JPEG", **kw)


def test_load_rgb_jpeg(tmp_path):
    p = tmp_path / "a.jpg"
    _jpeg(p)
    img = load_image(p)
    assert (img.width, img.height) == (64, 48)
    assert img.rgb.dtype == np.uint8 and img.rgb.shape == (48, 64, 3)
    assert img.rgb[10, 10, 0] > 150 and img.rgb[10, 10, 1] < 80  # RGB order, not BGR


def test_rgba_is_composited_on_white(tmp_path):
    p = tmp_path / "t.png"
    a = np.zeros((20, 20, 4), np.uint8)
    a[:, :10] = (0, 0, 0, 255)  # left half opaque black, right half transparent
    Image.fromarray(a, "RGBA").save(p)
    rgb = load_image(p).rgb
    assert rgb[10, 4].tolist() == [0, 0, 0] and rgb[10, 16].tolist() == [255, 255, 255]


def test_exif_orientation_applied(tmp_path):
    p = tmp_path / "rot.jpg"
    _jpeg(p, size=(80, 40), exif=exif_bytes(orientation=6))
    img = load_image(p)
    assert (img.width, img.height) == (40, 80)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: None, "not found"),
        (lambda p: p.mkdir(), "folder"),
        (lambda p: p.write_bytes(b""), "empty"),
        (lambda p: p.write_text("hello, I am not a photo\n"), "not a readable image"),
    ],
)
def test_bad_files_raise_input_error(tmp_path, make, message):
    p = tmp_path / "x.jpg"
    make(p)
    with pytest.raises(InputError, match=message):
        load_image(p)


def test_truncated_jpeg_is_corrupt(tmp_path):
    buf = io.BytesIO()
    Image.fromarray(np.random.default_rng(0).integers(0, 255, (200, 200, 3), np.uint8)).save(
        buf, "JPEG"
    )
    p = tmp_path / "cut.jpg"
    p.write_bytes(buf.getvalue()[: len(buf.getvalue()) // 3])
    with pytest.raises(InputError, match="corrupt or truncated"):
        load_image(p)


def test_from_array_rejects_bad_shapes():
    with pytest.raises(InputError):
        from_array(np.zeros((4, 4, 2), np.uint8))
    with pytest.raises(InputError, match="zero size"):
        from_array(np.zeros((3, 0, 3), np.uint8))
    assert from_array(np.zeros((30, 50), np.uint8)).rgb.shape == (30, 50, 3)
    # sizes no OCR engine can take are refused before one sees them
    with pytest.raises(InputError, match="too small"):
        from_array(np.zeros((1, 5000, 3), np.uint8))
    with pytest.raises(InputError, match="too elongated"):
        from_array(np.zeros((20, 2000, 3), np.uint8))


def test_hfov_from_35mm_equivalent_uses_the_diagonal():
    # 3:2 image: the equivalent frame is exactly 36 mm wide
    assert hfov_from_exif({"FocalLengthIn35mmFilm": 18}, 600, 400) == pytest.approx(90.0)
    # 4:3 image: narrower than 36 mm (34.6 mm) for the same equivalent focal length
    h43 = hfov_from_exif({"FocalLengthIn35mmFilm": 18}, 800, 600)
    assert h43 == pytest.approx(math.degrees(2 * math.atan(43.2666 * 0.8 / 36)), abs=0.01)
    assert h43 < 90.0


def test_hfov_from_focal_plane_and_resized_copy():
    ex = {"FocalLength": 5.0, "FocalPlaneXResolution": 1000.0, "FocalPlaneResolutionUnit": 4}
    # 4000 px / 1000 px per mm = 4 mm sensor, f = 5 mm
    full = hfov_from_exif({**ex, "ExifImageWidth": 4000}, 4000, 3000)
    assert full == pytest.approx(math.degrees(2 * math.atan(2 / 5)))
    # a 1000-px resized copy keeps the tags: same field of view
    assert hfov_from_exif({**ex, "ExifImageWidth": 4000}, 1000, 750) == pytest.approx(full)
    assert hfov_from_exif({"FocalLength": 0}, 100, 100) is None


def test_exif_fov_and_heading_read_from_file(tmp_path):
    p = tmp_path / "cam.jpg"
    _jpeg(p, size=(300, 200), exif=exif_bytes(focal_35mm=24, direction=(12345, 100)))
    img = load_image(p)
    assert heading_from_exif(img.exif) == pytest.approx(123.45)
    assert hfov_from_exif(img.exif, img.width, img.height) == pytest.approx(
        math.degrees(2 * math.atan(36 / 48))
    )


@pytest.mark.parametrize("bad", [(4000, 10), (-5, 1), "north"])
def test_bad_exif_heading(bad):
    with pytest.raises(InputError, match="GPSImgDirection"):
        heading_from_exif({"GPSImgDirection": bad})


@pytest.mark.parametrize("bad", [-0.1, 360.5, float("nan"), float("inf"), "abc"])
def test_check_heading_rejects(bad):
    with pytest.raises(InputError):
        check_heading(bad)


def test_column_bearing_geometry():
    # 90 degree lens, 1000 px: the column at 3/4 of the width is atan(0.5) right of the axis
    b = column_bearing_deg([500, 750, 0], 1000, 90.0, 350.0)
    assert b[0] == pytest.approx(350.0)
    assert b[1] == pytest.approx((350.0 + math.degrees(math.atan(0.5))) % 360)
    assert b[2] == pytest.approx(305.0)
    assert 0 < DEFAULT_HFOV_DEG < 120

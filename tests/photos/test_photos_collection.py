"""Photo collections: EXIF GPS, CSV tags, bad folders and files."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from geosense.errors import InputError
from geosense.photos.collection import (
    read_exif_gps,
    read_gps_csv,
    scan_collection,
    write_gps_exif,
)


def _img(path, seed=0, size=(64, 48)):
    rng = np.random.default_rng(seed)
    Image.fromarray(rng.integers(0, 255, (*size[::-1], 3), dtype=np.uint8)).save(path)
    return path


@pytest.mark.parametrize("lat,lon", [(46.5191, 6.5668), (-33.8568, 151.2153), (40.7, -74.0)])
def test_photos_exif_gps_round_trip(tmp_path, lat, lon):
    src = _img(tmp_path / "a.png")
    dst = write_gps_exif(src, tmp_path / "a.jpg", lat, lon, accuracy_m=3.5)
    got = read_exif_gps(dst)
    assert got is not None
    assert got[0] == pytest.approx(lat, abs=1e-8) and got[1] == pytest.approx(lon, abs=1e-8)
    assert got[2] == pytest.approx(3.5)
    assert read_exif_gps(write_gps_exif(src, tmp_path / "b.jpg", None, None)) is None


def test_photos_scan_reads_exif_csv_overrides_and_reports_untagged(tmp_path):
    d = tmp_path / "photos"
    d.mkdir()
    write_gps_exif(_img(tmp_path / "s1.png", 1), d / "a.jpg", 10.0, 20.0)
    write_gps_exif(_img(tmp_path / "s2.png", 2), d / "b.jpg", 10.0, 20.0)
    write_gps_exif(_img(tmp_path / "s3.png", 3), d / "c.jpg", None, None)
    (d / "notes.txt").write_text("not a photo")
    csv = tmp_path / "gps.csv"
    csv.write_text("name,lat,lon,accuracy_m\nb.jpg,11.5,21.5,4\n")
    recs = {r.name: r for r in scan_collection(d, csv)}
    assert sorted(recs) == ["a.jpg", "b.jpg", "c.jpg"]
    assert recs["a.jpg"].gps_source == "exif" and recs["a.jpg"].lat == pytest.approx(10.0)
    assert recs["b.jpg"].gps_source == "csv" and recs["b.jpg"].lat == 11.5
    assert recs["b.jpg"].accuracy_m == 4.0
    assert not recs["c.jpg"].has_gps and recs["c.jpg"].gps_source is None
    assert recs["a.jpg"].sha256 != recs["b.jpg"].sha256


def test_photos_bad_collections_raise_input_error(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match="no photos"):
        scan_collection(empty)
    with pytest.raises(InputError, match="not found"):
        scan_collection(tmp_path / "missing")
    bad = tmp_path / "bad"
    bad.mkdir()
    good = write_gps_exif(_img(tmp_path / "g.png"), bad / "good.jpg", 1.0, 2.0)
    (bad / "broken.jpg").write_bytes(good.read_bytes()[:300])
    with pytest.raises(InputError, match=r"broken\.jpg"):
        scan_collection(bad)


@pytest.mark.parametrize(
    "text,match",
    [
        ("file,lat,lon\na.jpg,1,2\n", "header"),
        ("name,lat,lon\na.jpg,north,2\n", "bad number"),
        ("name,lat,lon\na.jpg,95,2\n", "out of range"),
        ("name,lat,lon,accuracy_m\na.jpg,1,2,-3\n", "positive"),
    ],
)
def test_photos_bad_gps_csv(tmp_path, text, match):
    p = tmp_path / "g.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=match):
        read_gps_csv(p)

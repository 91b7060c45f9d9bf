"""Photo collections: EXIF GPS, CSV tags, bad folders and files."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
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


@given(data=st.binary(max_size=2000))
@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
def test_photos_gps_csv_arbitrary_bytes_raise_only_input_error(tmp_path, data):
    p = tmp_path / "g.csv"
    p.write_bytes(data)
    try:
        tags = read_gps_csv(p)
    except InputError as exc:
        assert "\n" not in str(exc)
        return
    for lat, lon, acc in tags.values():
        assert abs(lat) <= 90 and abs(lon) <= 180 and (acc is None or acc > 0)


_row = st.tuples(
    st.text(max_size=8), st.floats(allow_nan=True), st.floats(allow_nan=True),
    st.one_of(st.none(), st.floats()),
)  # fmt: skip


@given(
    rows=st.lists(_row, max_size=6),
    header=st.sampled_from(["name,lat,lon,accuracy_m", "name,lat,lon", "lat,lon"]),
)
@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
def test_photos_gps_csv_arbitrary_rows_raise_only_input_error(tmp_path, rows, header):
    import csv as csvmod

    p = tmp_path / "g.csv"
    with open(p, "w", newline="", encoding="utf-8") as f:
        w = csvmod.writer(f)
        w.writerow(header.split(","))
        for name, lat, lon, acc in rows:
            w.writerow([name, lat, lon, "" if acc is None else acc][: len(header.split(","))])
    try:
        tags = read_gps_csv(p)
    except InputError:
        return
    assert len(tags) == len(rows)


def _exif_photo(path, lat_ref, lat=(46, 0, 0), lon_ref="E"):
    from PIL import ExifTags, TiffImagePlugin

    r = TiffImagePlugin.IFDRational
    exif = Image.Exif()
    gps = exif.get_ifd(ExifTags.IFD.GPSInfo)
    gps[ExifTags.GPS.GPSLatitudeRef] = lat_ref
    gps[ExifTags.GPS.GPSLatitude] = tuple(r(v, 1) if v is not None else r(0, 0) for v in lat)
    gps[ExifTags.GPS.GPSLongitudeRef] = lon_ref
    gps[ExifTags.GPS.GPSLongitude] = (r(6, 1), r(30, 1), r(0, 1))
    Image.fromarray(np.zeros((32, 32, 3), np.uint8)).save(path, "JPEG", exif=exif)
    return path


def test_photos_exif_gps_refs_and_no_fix(tmp_path):
    got = read_exif_gps(_exif_photo(tmp_path / "s.jpg", "S", lon_ref="W"))
    assert got[0] == pytest.approx(-46.0) and got[1] == pytest.approx(-6.5)
    with pytest.raises(InputError, match=r"GPSLatitudeRef of .*q\.jpg must be N or S, got 'Q'"):
        read_exif_gps(_exif_photo(tmp_path / "q.jpg", "Q"))
    with pytest.raises(InputError, match="GPSLongitudeRef"):
        read_exif_gps(_exif_photo(tmp_path / "x.jpg", "N", lon_ref="X"))
    with pytest.raises(InputError, match="out of range"):
        read_exif_gps(_exif_photo(tmp_path / "far.jpg", "N", lat=(95, 0, 0)))
    # a camera without a fix writes zero fractions: no tag, not an error
    assert read_exif_gps(_exif_photo(tmp_path / "nofix.jpg", "N", lat=(None, None, None))) is None


def test_photos_gps_csv_duplicates_bom_and_empty_names(tmp_path):
    p = tmp_path / "g.csv"
    p.write_bytes("\ufeffname,lat,lon\na.jpg,1,2\n".encode())
    assert read_gps_csv(p) == {"a.jpg": (1.0, 2.0, None)}
    p.write_text("name,lat,lon\na.jpg,1,2\nb.jpg,1,2\na.jpg,3,4\n")
    with pytest.raises(InputError, match=r"g\.csv:4: photo 'a\.jpg' is listed twice"):
        read_gps_csv(p)
    p.write_text("name,lat,lon\n ,1,2\n")
    with pytest.raises(InputError, match="empty photo name"):
        read_gps_csv(p)


def test_photos_read_collection_skips_sizes_colmap_cannot_take(tmp_path):
    from geosense.photos.collection import read_collection

    d = tmp_path / "photos"
    d.mkdir()
    write_gps_exif(_img(tmp_path / "s1.png", 1), d / "a.jpg", 10.0, 20.0)
    Image.new("RGB", (5000, 1)).save(d / "strip.png")
    Image.new("RGB", (400, 10)).save(d / "thin.png")
    scan = read_collection(d)
    assert [r.name for r in scan.records] == ["a.jpg"]
    assert {s.name: s.reason.split(":")[0] for s in scan.skipped} == {
        "strip.png": "image too small",
        "thin.png": "image too small",
    }
    assert len(scan.warnings()) == 1 and "skipped 2 of 3 photos" in scan.warnings()[0]
    (d / "a.jpg").unlink()
    with pytest.raises(InputError, match="no usable photos"):
        read_collection(d)

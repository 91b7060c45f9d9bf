"""Landmark maps from real OSM extracts (../shared/data/osm) and bad-input handling."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from geosense.cli import main
from geosense.errors import MapError
from geosense.maps import LandmarkMap
from geosense.osm.build import build_map
from geosense.text import normalize_text


def test_munich_counts_and_attributes(munich_map):
    m = munich_map
    places = ~m.is_street
    assert places.sum() >= 2000
    assert len({n for n in m.streets.names if n}) >= 200
    assert m.is_street.sum() > 0
    # every landmark has a finite facing direction in [0, 360) and a positive range
    assert np.all(np.isfinite(m.facing_deg)) and np.all((m.facing_deg >= 0) & (m.facing_deg < 360))
    assert np.all(np.isfinite(m.range_m)) and np.all(m.range_m > 0)
    assert all(i.split("/")[0] in ("node", "way", "relation") for i in m.ids)
    kinds = set(m.kinds[places])
    assert {"shop=bakery", "amenity=cafe", "amenity=restaurant"} <= kinds
    assert len(m.buildings) > 1000 and len(m.streets) > 1000
    # positions agree between lat/lon and the local frame
    x, y = m.frame.to_xy(m.lat, m.lon)
    assert np.allclose(np.stack([x, y], 1), m.xy, atol=0.01)


def test_munich_facing_points_at_a_street(munich_map):
    """A place's text faces the street: walking 5 m along its facing brings it nearer a street."""
    import shapely

    from geosense.osm.tags import FRONTAGE_CLASSES

    m = munich_map
    front = [
        ln
        for ln, hw in zip(m.streets.lines, m.streets.highway, strict=True)
        if hw in FRONTAGE_CLASSES
    ]
    lines = shapely.MultiLineString(front)
    idx = np.flatnonzero(~m.is_street)[:300]
    from geosense.geo import unit_vector

    p0 = shapely.points(m.xy[idx])
    p1 = shapely.points(m.xy[idx] + 3.0 * unit_vector(m.facing_deg[idx]))
    d0, d1 = shapely.distance(p0, lines), shapely.distance(p1, lines)
    far = (d0 > 4.0) & (d0 < 50.0)
    assert far.sum() > 100
    assert np.mean(d1[far] < d0[far]) > 0.95


def test_known_munich_places(munich_map):
    norm = {t for ts in munich_map.norm for t in ts}
    for name in ("marienplatz", "kaufingerstrasse", "sendlinger strasse"):
        assert name in norm


def test_save_load_round_trip(munich_map, tmp_path):
    out = munich_map.save(tmp_path / "m")
    m2 = LandmarkMap.load(out)
    assert len(m2) == len(munich_map)
    assert list(m2.ids[:50]) == list(munich_map.ids[:50])
    assert np.allclose(m2.xy, munich_map.xy)
    assert m2.texts[10] == munich_map.texts[10]
    assert len(m2.buildings) == len(munich_map.buildings)
    assert np.allclose(m2.streets.lines[3], munich_map.streets.lines[3], atol=1e-3)


@pytest.mark.parametrize("name", ["helsinki", "vancouver"])
def test_other_cities_build(osm_dir, name):
    m = build_map(osm_dir / f"{name}.osm.pbf")
    assert (~m.is_street).sum() > 500 and len(m.buildings) > 300


def test_moscow_cyrillic_intact(osm_dir):
    m = build_map(osm_dir / "moscow_kitaygorod.osm.pbf")
    names = set(m.names)
    cyr = [n for n in names if any("\u0400" <= c <= "\u04ff" for c in n)]
    assert len(cyr) > 100
    assert "Альфа-Банк" in names
    i = list(m.names).index("Альфа-Банк")
    assert normalize_text("Альфа-Банк") in m.norm[i]


def test_xml_gz_and_bz2_read_like_pbf(osm_dir, tmp_path):
    import osmium

    src = osm_dir / "moscow_kitaygorod.osm.pbf"
    ref = build_map(src)
    for suffix in (".osm", ".osm.gz", ".osm.bz2"):
        dst = tmp_path / f"kitaygorod{suffix}"
        with osmium.SimpleWriter(str(dst)) as w:
            for obj in osmium.FileProcessor(str(src)):
                w.add(obj)
        m = build_map(dst)
        assert len(m) == len(ref) and sorted(m.ids) == sorted(ref.ids)


def test_map_cli_build_and_info(osm_dir, tmp_path, capsys):
    out = tmp_path / "hel"
    assert main(["map", "build", str(osm_dir / "helsinki.osm.pbf"), "-o", str(out)]) == 0
    capsys.readouterr()
    assert main(["map", "info", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("landmarks", "streets", "buildings", "bbox"):
        assert key in doc
    assert doc["landmarks"] > 1000 and len(doc["bbox"]) == 4
    assert len(doc["source_sha256"]) == 64
    assert main(["map", "info", str(out)]) == 0
    assert "landmarks" in capsys.readouterr().out


# ------------------------------------------------------------------------------- bad input
def _bad_files(tmp: Path, osm_dir: Path) -> dict[str, Path]:
    pbf = (osm_dir / "munich_altstadt.osm.pbf").read_bytes()
    files = {
        "truncated": tmp / "trunc.osm.pbf",
        "empty": tmp / "empty.osm.pbf",
        "not_osm": tmp / "notes.osm",
        "garbage_pbf": tmp / "garbage.osm.pbf",
        "missing": tmp / "missing.osm.pbf",
        "wrong_suffix": tmp / "map.txt",
    }
    files["truncated"].write_bytes(pbf[: len(pbf) // 3])
    files["empty"].write_bytes(b"")
    files["not_osm"].write_text("this is not xml\n")
    files["garbage_pbf"].write_bytes(bytes(range(256)) * 4)
    files["wrong_suffix"].write_text("x")
    return files


@pytest.mark.parametrize(
    "case", ["truncated", "empty", "not_osm", "garbage_pbf", "missing", "wrong_suffix"]
)
def test_bad_osm_input_is_one_line_exit_2(case, osm_dir, tmp_path, capsys):
    f = _bad_files(tmp_path, osm_dir)[case]
    out = tmp_path / "out_map"
    assert main(["map", "build", str(f), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("geosense: error:") and "\n" not in err.split("\r")[-1]
    assert "Traceback" not in err
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out_map")]
    with pytest.raises(MapError):
        build_map(f)


def test_output_in_missing_folder(osm_dir, tmp_path, capsys):
    out = tmp_path / "no" / "such" / "map"
    assert main(["map", "build", str(osm_dir / "helsinki.osm.pbf"), "-o", str(out)]) == 2
    assert "output folder does not exist" in capsys.readouterr().err
    assert not (tmp_path / "no").exists()


def test_load_errors(tmp_path):
    with pytest.raises(MapError, match="not found"):
        LandmarkMap.load(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(MapError, match=r"meta\.json"):
        LandmarkMap.load(tmp_path / "empty")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "meta.json").write_text(
        '{"format": "geosense-map", "version": 1, "origin": {"lat": 0, "lon": 0}}'
    )
    (bad / "landmarks.parquet").write_bytes(b"not parquet")
    with pytest.raises(MapError, match=r"landmarks\.parquet is not a readable GeoParquet layer"):
        LandmarkMap.load(bad)

"""Geo-sharded photo index (:mod:`geosense.photos.shards`): cells with margins, the router,
sub-indexes built by the ordinary index builder, incremental adds and query routing."""

from __future__ import annotations

import json
import math
from hashlib import sha256

import pytest
from index_rows import db_rows
from photo_images import noise_photo

from geosense.errors import InputError, PhotoIndexError
from geosense.geo import haversine_m
from geosense.photos.index import IndexConfig, PhotoIndex
from geosense.photos.shards import (
    ShardedIndex,
    assign_cells,
    build_sharded_index,
    cell_bounds,
    cell_of,
    parse_near,
)

SHARD_M = 200.0


def test_cells_tile_the_globe_and_hold_their_points():
    for lat, lon in [(60.17, 24.94), (-33.9, 151.2), (0.0, 0.0), (89.9, -179.9), (-89.99, 179.9)]:
        row, col = cell_of(lat, lon, 1000.0)
        lat0, lon0, lat1, lon1 = cell_bounds(row, col, 1000.0)
        assert lat0 <= lat < lat1 and lon0 <= lon < lon1
        # 1 km of latitude, to the 0.2 % of M_PER_DEG_LAT vs the mean-radius sphere
        assert abs(haversine_m(lat0, lon0, lat1, lon0) - 1000.0) < 2.0


def test_a_photo_near_a_border_is_in_both_cells():
    row, col = cell_of(60.17, 24.94, SHARD_M)
    lat0, lon0, lat1, lon1 = cell_bounds(row, col, SHARD_M)
    mid_lat = 0.5 * (lat0 + lat1)
    dlon_10m = 10.0 / (111_320.0 * math.cos(math.radians(mid_lat)))
    near_east = (mid_lat, lon1 - dlon_10m)  # 10 m inside the east border
    centre = (mid_lat, 0.5 * (lon0 + lon1))
    cells = assign_cells([near_east[0], centre[0]], [near_east[1], centre[1]], SHARD_M, 50.0)
    assert cells == {f"r{row}_c{col}": [0, 1], f"r{row}_c{col + 1}": [0]}
    assert assign_cells([near_east[0]], [near_east[1]], SHARD_M, 5.0) == {f"r{row}_c{col}": [0]}


@pytest.mark.parametrize(("shard_m", "margin_m"), [(50.0, 0.0), (math.nan, 0.0), (500, 600)])
def test_bad_sizes(shard_m, margin_m):
    with pytest.raises(InputError, match="--shard"):
        assign_cells([], [], shard_m, margin_m)


@pytest.mark.parametrize("text", ["1,2", "a,b,c", "91,0,10", "0,0,0", "0,0,nan"])
def test_bad_near(text):
    with pytest.raises(InputError, match="--near"):
        parse_near(text)


def test_sharded_build_route_and_incremental_add(tmp_path):
    """Eight photos in a row across two 200 m cells (30 m apart), two without GPS later."""
    photos = tmp_path / "photos"
    photos.mkdir()
    row, col = cell_of(60.17, 24.94, SHARD_M)
    lat0, _, lat1, lon1 = cell_bounds(row, col, SHARD_M)
    lat = 0.5 * (lat0 + lat1)
    step = 30.0 / (111_320.0 * math.cos(math.radians(lat)))
    gps = [(lat, lon1 - (3.5 - k) * step) for k in range(8)]  # straddling the east border
    for k, g in enumerate(gps[:6]):
        noise_photo(photos / f"p{k}.jpg", k, gps=g)
    noise_photo(photos / "nogps.jpg", 99)
    cfg = IndexConfig(max_image_size=256, max_num_features=256, num_threads=1)
    idx = build_sharded_index(photos, tmp_path / "sh", shard_m=SHARD_M, margin_m=40.0, config=cfg)
    expect = assign_cells([g[0] for g in gps[:6]], [g[1] for g in gps[:6]], SHARD_M, 40.0)
    assert [s.key for s in idx.shards] == list(expect) and len(expect) == 2
    for s in idx.shards:
        sub = PhotoIndex.load(idx.root / s.folder)
        assert sorted(sub.image_ids) == [f"p{i}.jpg" for i in expect[s.key]]
        assert s.n_photos == len(expect[s.key])
    assert idx.no_gps == ("nogps.jpg",)
    # photos 3 and 4 (15 m from the border, either side) are in both shards
    both = set(expect[idx.shards[0].key]) & set(expect[idx.shards[1].key])
    assert both == {3, 4}
    # routing: a point deep in the west cell asks only that shard; a wide radius asks both
    west = idx.route(lat, lon1 - 150 * step / 30, 20.0)
    assert [s.key for s in west] == [f"r{row}_c{col}"]
    assert len(idx.route(lat, lon1, 500.0)) == 2
    # incremental: two more photos east of the border join the east shard only
    for k in (6, 7):
        noise_photo(photos / f"p{k}.jpg", k, gps=gps[k])
    idx2 = build_sharded_index(photos, tmp_path / "sh", shard_m=SHARD_M, margin_m=40.0)
    east = PhotoIndex.load(idx2.root / "shards" / f"r{row}_c{col + 1}")
    assert {"p6.jpg", "p7.jpg"} <= set(east.image_ids)
    west_idx = PhotoIndex.load(idx2.root / "shards" / f"r{row}_c{col}")
    assert not {"p6.jpg", "p7.jpg"} & set(west_idx.image_ids)
    doc = json.loads((tmp_path / "sh" / "shards.json").read_text())
    assert sum(s["n_photos"] for s in doc["shards"]) == 8 + 2  # photos 3 and 4 twice
    with pytest.raises(InputError, match="keeps --shard-m"):
        build_sharded_index(photos, tmp_path / "sh", shard_m=400.0, margin_m=40.0)
    assert ShardedIndex.load(tmp_path / "sh").shards == idx2.shards


def test_shards_share_one_extraction_and_equal_separate_indexes(tmp_path, caplog):
    """Each photo's SIFT runs once for all the shards it is in (photos near the border are in
    two); one vocabulary, the one a single index of the collection trains, is shared (stored
    beside the router, with its sha256); every shard is the index ``build_index`` makes of its
    photos on its own with that vocabulary; a shard added later takes it too."""
    import logging

    from geosense.photos.index import build_index

    photos = tmp_path / "photos"
    photos.mkdir()
    row, col = cell_of(60.17, 24.94, SHARD_M)
    lat0, _, lat1, lon1 = cell_bounds(row, col, SHARD_M)
    lat = 0.5 * (lat0 + lat1)
    step = 30.0 / (111_320.0 * math.cos(math.radians(lat)))
    for k in range(6):
        noise_photo(photos / f"p{k}.jpg", k, gps=(lat, lon1 - (2.5 - k) * step))
    cfg = IndexConfig(max_image_size=256, max_num_features=256, num_threads=1)
    with caplog.at_level(logging.INFO, logger="geosense.photos.shards"):
        idx = build_sharded_index(photos, tmp_path / "sh", shard_m=SHARD_M, margin_m=40.0,
                                  config=cfg)  # fmt: skip
    entries = sum(s.n_photos for s in idx.shards)
    assert entries > 6 and len(idx.shards) == 2
    assert f"SIFT of 6 new photos, once, for {entries} shard entries" in caplog.text
    vocab = (tmp_path / "sh" / "vocabulary.bin").read_bytes()
    doc = json.loads((tmp_path / "sh" / "shards.json").read_text())
    assert doc["vocabulary"] == {"file": "vocabulary.bin", "sha256": sha256(vocab).hexdigest()}
    single = build_index(photos, tmp_path / "single", config=cfg)
    words = {PhotoIndex.load(idx.root / s.folder).num_visual_words for s in idx.shards}
    assert words == {single.num_visual_words}

    def same_as_alone(sub: PhotoIndex, tag: str) -> None:
        alone = build_index(photos, tmp_path / f"alone-{tag}", config=cfg,
                            names=sorted(sub.image_ids), vocabulary=vocab)  # fmt: skip
        assert db_rows(sub.db_path) == db_rows(alone.db_path)
        assert sub.vocab_path.read_bytes() == alone.vocab_path.read_bytes()
        assert sub.image_ids == alone.image_ids

    for s in idx.shards:
        same_as_alone(PhotoIndex.load(idx.root / s.folder), s.key)
    assert not list((tmp_path / "sh").glob(".features-*"))
    # a photo 1 km east: a new cell, a new shard, the stored vocabulary
    noise_photo(photos / "far.jpg", 7, gps=(lat, lon1 + 1000.0 * step / 30))
    idx2 = build_sharded_index(photos, tmp_path / "sh", shard_m=SHARD_M, margin_m=40.0)
    new = [s for s in idx2.shards if s.key not in {t.key for t in idx.shards}]
    assert new  # (two when it falls within the margin of a cell border)
    for s in new:
        same_as_alone(PhotoIndex.load(idx2.root / s.folder), f"far-{s.key}")
    assert (tmp_path / "sh" / "vocabulary.bin").read_bytes() == vocab
    # a damaged shared vocabulary is named, not used for the next new shard
    (tmp_path / "sh" / "vocabulary.bin").write_bytes(vocab[:-10])
    noise_photo(photos / "farther.jpg", 8, gps=(lat, lon1 + 2000.0 * step / 30))
    with pytest.raises(PhotoIndexError, match=r"vocabulary\.bin does not match its sha256"):
        build_sharded_index(photos, tmp_path / "sh", shard_m=SHARD_M, margin_m=40.0)

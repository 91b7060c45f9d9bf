"""Tiled maps: every landmark lands in a tile, tiles are self-contained, routing finds the tile
that solves a pose, and tiled localization matches the whole map on the same poses."""

from __future__ import annotations

import numpy as np
import pytest

from geosense.cli import main
from geosense.errors import InputError, MapError
from geosense.geo import haversine_m
from geosense.maps import LandmarkMap
from geosense.signs.tiled import locate_tiled
from geosense.tiles import TileSet, default_margin_m, split_map, write_tiles


@pytest.fixture(scope="module")
def munich_tiles(munich_map, tmp_path_factory):
    out = tmp_path_factory.mktemp("tiles") / "munich"
    write_tiles(munich_map, out, tile_m=700.0)
    return TileSet.load(out)


def test_split_covers_every_landmark_with_margin(munich_map):
    tiles = split_map(munich_map, tile_m=700.0)
    assert len(tiles) >= 4
    seen = set()
    margin = default_margin_m(munich_map)
    for info, tile in tiles:
        assert len(tile) == info.n_landmarks > 0
        seen.update(tile.ids)
        # the tile's own frame is centred on its core and positions agree with lat/lon
        x, y = tile.frame.to_xy(tile.lat, tile.lon)
        assert np.allclose(np.stack([x, y], 1), tile.xy, atol=0.01)
        # everything within the margin of the core is in the tile
        x0, y0, x1, y1 = info.core_m
        src = munich_map.xy
        inside = (
            (src[:, 0] >= x0 - margin + 1)
            & (src[:, 0] < x1 + margin - 1)
            & (src[:, 1] >= y0 - margin + 1)
            & (src[:, 1] < y1 + margin - 1)
        )
        assert np.count_nonzero(inside) <= len(tile)
    assert seen == set(munich_map.ids)


def test_tile_folders_are_maps(munich_tiles):
    m = munich_tiles.tile_map(0)
    assert isinstance(m, LandmarkMap) and len(m) == munich_tiles.tiles[0].n_landmarks
    assert len(m.streets) > 0


def test_tiled_locate_matches_whole_map(munich_map, munich_tiles):
    from geosense.signs.locate import locate_signs
    from geosense.sim.sign_observations import generate_poses

    poses = generate_poses(munich_map, 12, np.random.default_rng(3))
    err_whole, err_tiled = [], []
    for k, p in enumerate(poses):
        a = locate_signs(munich_map, p.readings, rng=np.random.default_rng(k))
        b, tile = locate_tiled(munich_tiles, p.readings, rng=np.random.default_rng(k))
        assert b.ok and tile is not None
        err_whole.append(float(haversine_m(p.lat, p.lon, a.lat, a.lon)))
        err_tiled.append(float(haversine_m(p.lat, p.lon, b.lat, b.lon)))
    assert np.median(err_tiled) <= 10.0
    assert np.mean(np.asarray(err_tiled) <= 10.0) >= np.mean(np.asarray(err_whole) <= 10.0) - 0.1


def test_route_prefers_words_seen_together(munich_map, munich_tiles):
    # two names read together route to a tile holding both near each other
    texts = ["Marienplatz", "Fischbrunnen"]
    best = munich_tiles.route(texts)[0]
    assert best[1] == pytest.approx(2.0)
    names = set(munich_tiles.tile_map(best[0]).names)
    assert {"Marienplatz", "Fischbrunnen"} <= names
    assert munich_tiles.route(["qqqqxxzz"]) == []


def test_unknown_words_give_unknown(munich_tiles):
    est, tile = locate_tiled(
        munich_tiles,
        [{"text": "qqqqxxzz", "bearing_deg": 10.0}, {"text": "zzzyyq", "bearing_deg": 90.0}],
        rng=np.random.default_rng(0),
    )
    assert est.status == "unknown" and tile is None


def test_bad_tiles(tmp_path, munich_map):
    with pytest.raises(MapError):
        TileSet.load(tmp_path)
    with pytest.raises(InputError):
        split_map(munich_map, tile_m=10.0)


def test_cli_split(tmp_path, capsys):
    src = tmp_path / "m"
    from geosense.sim.sign_observations import three_sign_map

    three_sign_map().save(src)
    assert main(["map", "split", str(src), "-o", str(tmp_path / "t"), "--tile-m", "500"]) == 0
    assert "tiles" in capsys.readouterr().out
    assert TileSet.load(tmp_path / "t").tiles
    assert main(["map", "split", str(src), "-o", str(tmp_path / "no" / "t")]) == 2


def test_cli_locate_on_tiles(munich_map, munich_tiles, tmp_path, capsys):
    import json

    from geosense.sim.sign_observations import generate_poses

    pose = generate_poses(munich_map, 1, np.random.default_rng(11))[0]
    obs = tmp_path / "obs.json"
    obs.write_text(json.dumps(pose.to_dict()))
    rc = main(
        ["signs", "locate", "--map", str(munich_tiles.path), str(obs), "--json", "--seed", "1"]
    )
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["status"] == "ok"
    assert float(haversine_m(pose.lat, pose.lon, doc["lat"], doc["lon"])) < 15.0

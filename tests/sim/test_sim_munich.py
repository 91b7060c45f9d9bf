"""The simulator on the real Munich Altstadt map (needs ../shared/data)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from geosense.sim.scenarios import (
    PhotoCollectionConfig,
    SignWalkConfig,
    simulate_photos,
    simulate_signs,
)
from geosense.sim.world import build_world

pytestmark = [pytest.mark.slow, pytest.mark.shared_data]


@pytest.fixture(scope="module")
def munich_world(munich_map):
    return build_world(munich_map, seed=0)


def test_munich_world(munich_map, munich_world):
    info = munich_world.info()
    assert info["buildings"] >= len(munich_map.buildings)
    assert info["signs"] > 1000 and info["street_plates"] > 300
    frac = info["landmarks_without_sign"] / len(munich_map)
    assert 0.15 < frac < 0.35  # ~20% by design, plus places with no wall nearby


def test_munich_signs_walk(munich_map, munich_world, tmp_path):
    out = tmp_path / "walk"
    man = simulate_signs(
        munich_map,
        out,
        poses=4,
        seed=0,
        world=munich_world,
        progress=False,
        config=SignWalkConfig(width=512, height=384),
    )
    assert man["map_sha256"] == munich_map.meta["source_sha256"]
    poses = [json.loads(x) for x in (out / "poses.jsonl").read_text().splitlines()]
    ids = set(munich_map.ids)
    seen = [v for p in poses for ph in p["photos"] for v in ph["visible"] if v["landmark_id"]]
    assert len(seen) >= 4 and all(v["landmark_id"] in ids for v in seen)
    # positions are real Munich coordinates inside the map
    lat = np.array([p["lat"] for p in poses])
    assert np.all((lat > 48.12) & (lat < 48.15))


def test_munich_photo_scenes(munich_map, munich_world, tmp_path):
    cfg = PhotoCollectionConfig(width=320, height=240)
    man = simulate_photos(
        munich_map,
        tmp_path / "ph",
        photos=22,
        queries=2,
        seed=0,
        world=munich_world,
        config=cfg,
        progress=False,
    )
    assert man["n_scenes"] == 2 and min(man["scene_sizes"]) >= 9

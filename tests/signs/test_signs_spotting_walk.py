"""The whole photos -> position pipeline on a simulated Munich walk (issue 5 "must show")."""

from __future__ import annotations

import json

import numpy as np
import pytest

from geosense.geo import haversine_m
from geosense.signs.from_photos import locate_images, readings_from_spots
from geosense.signs.locate import locate_signs


@pytest.fixture(scope="module")
def walk(munich_map, tmp_path_factory):
    from geosense.sim.map_error import OFF
    from geosense.sim.scenarios import SignWalkConfig, simulate_signs
    from geosense.sim.world import WorldConfig

    out = tmp_path_factory.mktemp("walk") / "munich20"
    # the world exactly as the map (the simulator's map errors are the localizer's next step)
    cfg = SignWalkConfig(world=WorldConfig(map_error=OFF))
    simulate_signs(munich_map, out, poses=20, seed=1, config=cfg, progress=False)
    poses = [json.loads(s) for s in (out / "poses.jsonl").read_text().splitlines()]
    return out, poses


@pytest.mark.slow
def test_simulated_walk_beats_phone_gps(munich_map, walk):
    root, poses = walk
    assert len(poses) >= 20
    err_word, err_photo, gps_err, unknown, spot_fail = [], [], [], 0, 0
    for p in poses:
        imgs = [root / ph["image"] for ph in p["photos"]]
        heads = [ph["heading_deg"] for ph in p["photos"]]  # noisy compass, as a phone reports
        rng = np.random.default_rng([0, p["pose_id"]])
        res = locate_images(munich_map, imgs, heads, rng=rng)
        gps_err.append(float(haversine_m(p["gps"]["lat"], p["gps"]["lon"], p["lat"], p["lon"])))
        if sum(1 for s in res.spots if not s.words) * 2 >= len(res.spots):
            spot_fail += 1
        if res.status != "ok":
            unknown += 1
            continue
        est = res.estimate
        err_word.append(float(haversine_m(est.lat, est.lon, p["lat"], p["lon"])))
        # the paper's variant: the photo heading for every word, same OCR output
        obs = readings_from_spots(res.spots, bearing="photo")
        obs = [{k: o[k] for k in ("text", "bearing_deg", "confidence", "image")} for o in obs]
        e2 = locate_signs(munich_map, obs, rng=np.random.default_rng([0, p["pose_id"]]),
                          n_images=len(imgs))  # fmt: skip
        if e2.status == "ok":
            err_photo.append(float(haversine_m(e2.lat, e2.lon, p["lat"], p["lon"])))
    n = len(poses)
    mean, gps_mean = float(np.mean(err_word)), float(np.mean(gps_err))
    summary = (mean, unknown / n, spot_fail / n, gps_mean, float(np.mean(err_photo)))
    assert mean <= 10.0, summary
    assert unknown / n <= 0.15, summary
    assert mean <= 0.5 * gps_mean, summary
    # per-box bearings are at least as good as the photo heading for every word
    assert mean <= float(np.mean(err_photo)) + 0.5, summary

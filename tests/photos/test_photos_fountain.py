"""Strecha fountain-P11 on the globe: every photo located from the other ten.

Goal: median position error within 1.2x the floor (the ground-truth cameras fitted
to the same noisy tags), heading error <= 5 deg, every query located.

The heading error of a perfect reconstruction is the similarity's rotation error, set by the
tags' noise alone (1 m per axis over a ~12 m camera arc gives several degrees, up to 6 deg for
this seed's worst photo). So the test asserts the median heading error <= 5 deg and that every
photo's heading error stays within 1 deg of that floor.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from geosense.photos.groundtruth import floor_error, heading_error_deg
from geosense.photos.locate import PhotoConfig, geotag_photo

pytestmark = [pytest.mark.shared_data]


@pytest.mark.slow
def test_photos_fountain_leave_one_out_meets_floor(fountain):
    gt = fountain.gt
    errs, floors, head_errs = [], [], []
    for k, name in enumerate(gt.names):
        res = geotag_photo(fountain.index, fountain.photos / name, config=PhotoConfig())
        assert res.ok, f"{name}: {res.reason}"
        assert res.details["excluded"] == [name]
        assert res.cluster_photos == 10
        x, y = gt.frame.to_xy(res.lat, res.lon)
        errs.append(float(np.hypot(x - gt.enu[k, 0], y - gt.enu[k, 1])))
        thr = res.details["similarity"]["threshold_m"]
        f_pos, f_head = floor_error(
            gt, fountain.tags, k, threshold_m=thr, rng=np.random.default_rng(0)
        )
        floors.append(f_pos)
        head_errs.append(heading_error_deg(res.heading_deg, gt.heading_deg[k]))
        assert head_errs[-1] <= f_head + 1.0, (name, head_errs[-1], f_head)
        # the scene lies in front of the camera, a few metres away
        sx, sy = gt.frame.to_xy(res.scene_lat, res.scene_lon)
        to_scene = np.array([sx - x, sy - y])
        view = np.array([np.sin(np.radians(res.heading_deg)), np.cos(np.radians(res.heading_deg))])
        assert to_scene @ view > 0
        assert 2.0 < res.distance_m < 30.0
        assert len(res.refined) == 10
    med, med_floor = float(np.median(errs)), float(np.median(floors))
    print(f"median error {med:.3f} m, floor {med_floor:.3f} m, heading err median "
          f"{np.median(head_errs):.2f} max {max(head_errs):.2f} deg")  # fmt: skip
    assert med <= 1.2 * med_floor
    assert float(np.median(head_errs)) <= 5.0


@pytest.mark.slow
def test_photos_fountain_cached_scene_only_registers(fountain):
    """A second query of a scene is served by the cached model: it registers, no SfM runs.
    (How much faster that is, is measured side by side in benchmarks/bench_photos.py.)"""
    name = fountain.gt.names[3]
    first = geotag_photo(fountain.index, fountain.photos / name)
    again = geotag_photo(fountain.index, fountain.photos / name)
    assert first.ok and again.ok
    assert again.details["scene_cached"] is True
    assert again.details["scene_key"] == first.details["scene_key"]
    assert {"scene_s", "register_s"} <= set(again.details["timing"])
    assert "reconstruct_s" not in again.details["timing"]
    d = fountain.gt.frame.to_xy(first.lat, first.lon)
    e = fountain.gt.frame.to_xy(again.lat, again.lon)
    assert float(np.hypot(d[0] - e[0], d[1] - e[1])) < 0.5


@pytest.mark.slow
def test_photos_fountain_geojson_has_the_user_the_scene_and_the_photos(fountain):
    res = geotag_photo(fountain.index, fountain.photos / fountain.gt.names[0])
    g = res.to_geojson()
    kinds = [f["properties"]["kind"] for f in g["features"]]
    assert kinds[:3] == ["user", "view", "scene"]
    assert kinds.count("photo") == res.cluster_photos == 10
    assert kinds.count("refined") == len(res.refined)
    user = g["features"][0]
    assert user["geometry"]["coordinates"] == [res.lon, res.lat]
    assert user["properties"]["heading_deg"] == res.heading_deg
    assert g["properties"]["status"] == "ok"
    json.dumps(g, allow_nan=False)

"""Walk mode of `simulate signs`: consecutive stops along the street graph, the phone's
pedometer and compass odometry between them, the walk files a tracker reads."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from sim_synthetic import grid_map

from geosense.errors import InputError
from geosense.geo import angle_diff_deg, bearing_deg
from geosense.sim.scenarios import SignWalkConfig, simulate_signs
from geosense.sim.sensors import CompassErrorModel, PedometerModel, WalkHeadingModel
from geosense.sim.walks import SNAP_M, WalkConfig
from geosense.sim.world import build_world

STEPS = 10
CFG = SignWalkConfig(width=320, height=240, walk=WalkConfig(steps=STEPS))


@pytest.fixture(scope="module")
def gmap():
    return grid_map()


@pytest.fixture(scope="module")
def gworld(gmap):
    return build_world(gmap, seed=3)


@pytest.fixture(scope="module")
def walk_ds(gmap, gworld, tmp_path_factory):
    out = tmp_path_factory.mktemp("walks") / "ds"
    man = simulate_signs(
        gmap, out, poses=3 * STEPS, seed=3, config=CFG, world=gworld, progress=False
    )
    poses = [json.loads(x) for x in (out / "poses.jsonl").read_text().splitlines()]
    return out, man, poses


def test_walks_are_consecutive_stops_on_sidewalks(walk_ds, gworld):
    _out, man, poses = walk_ds
    assert man["n_walks"] == 3 and man["params"]["walk"]["steps"] == STEPS
    assert [(p["walk"]["walk_id"], p["walk"]["step"]) for p in poses] == [
        (k, s) for k in range(3) for s in range(STEPS)
    ]
    lo, hi = CFG.walk.spacing_m
    for k in range(3):
        xy = np.array([[p["x_m"], p["y_m"]] for p in poses if p["walk"]["walk_id"] == k])
        legs = np.hypot(*np.diff(xy, axis=0).T)
        assert np.all(legs >= 1.0) and np.all(legs <= hi + 2 * SNAP_M)
        assert np.median(legs) > lo - 2 * SNAP_M
        # every stop is one of the world's sidewalk points (outside every building)
        d = np.min(np.hypot(*(gworld.walk_xy[None] - xy[:, None]).transpose(2, 0, 1)), axis=1)
        assert np.all(d < 1e-3)


def test_odometry_is_the_true_leg_plus_phone_errors(walk_ds):
    _out, _man, poses = walk_ds
    assert all(p["walk"]["odometry"] is None for p in poses if p["walk"]["step"] == 0)
    for k in range(3):
        legs = [p["walk"] for p in poses if p["walk"]["walk_id"] == k and p["walk"]["step"] > 0]
        ratio = np.array(
            [w["odometry"]["distance_m"] / w["true_odometry"]["distance_m"] for w in legs]
        )
        assert 0.03 < abs(np.median(ratio) - 1.0) < 0.14  # a 5-10% scale error per walk
        assert len({w["odometry"]["step_length_m"] for w in legs}) == 1
        err = np.array([
            float(angle_diff_deg(w["odometry"]["heading_deg"], w["true_odometry"]["course_deg"]))
            for w in legs
        ])  # fmt: skip
        assert np.all(np.abs(err) < 45)
        turns = [w["odometry"]["turn_deg"] for w in legs]
        assert turns[0] is None and all(t is not None for t in turns[1:])
        headings = [w["odometry"]["heading_deg"] for w in legs]
        expect = [float(angle_diff_deg(b, a)) for a, b in itertools.pairwise(headings)]
        assert np.allclose(turns[1:], expect, atol=2e-3)


def test_true_odometry_matches_the_positions(walk_ds, gmap):
    _out, _man, poses = walk_ds
    for a, b in itertools.pairwise(poses):
        if b["walk"]["step"] == 0:
            continue
        t = b["walk"]["true_odometry"]
        pa, pb = np.array([a["x_m"], a["y_m"]]), np.array([b["x_m"], b["y_m"]])
        assert t["distance_m"] == pytest.approx(float(np.hypot(*(pb - pa))), abs=0.01)
        assert abs(float(angle_diff_deg(t["course_deg"], bearing_deg(pa, pb)))) < 0.1


def test_walk_files_are_observation_sets_a_tracker_reads(walk_ds):
    from geosense.eval.signs_eval import ground_truth_words
    from geosense.signs.locate import parse_observations

    out, _man, poses = walk_ds
    files = sorted((out / "walks").glob("walk_*.json"))
    assert [f.name for f in files] == [f"walk_{k:05d}.json" for k in range(3)]
    by_id = {p["pose_id"]: p for p in poses}
    for f in files:
        doc = json.loads(f.read_text())
        assert doc["format"] == "geosense-walk" and doc["version"] == 1
        assert len(doc["steps"]) == STEPS
        for step in doc["steps"]:
            pose = by_id[step["pose_id"]]
            assert step["odometry"] == pose["walk"]["odometry"]
            for im in step["images"]:
                assert (f.parent / im["image"]).is_file()
            words = ground_truth_words(pose)
            assert [o["text"] for o in step["observations"]] == [w["text"] for w in words]
            assert np.allclose([o["bearing_deg"] for o in step["observations"]],
                               [w["bearing_deg"] for w in words], atol=1e-3)  # fmt: skip
            if step["observations"]:
                obs = parse_observations(step)
                assert obs.n_images == len(pose["photos"]) and obs.gps is not None


def test_walk_mode_is_deterministic_and_needs_whole_walks(gmap, gworld, tmp_path, walk_ds):
    out, _man, _poses = walk_ds
    simulate_signs(gmap, tmp_path / "a", poses=3 * STEPS, seed=3, config=CFG, world=gworld,
                   progress=False)  # fmt: skip
    for name in ("poses.jsonl", "walks/walk_00002.json", "images/p00017_0.jpg"):
        assert (tmp_path / "a" / name).read_bytes() == (out / name).read_bytes()
    with pytest.raises(InputError, match="multiple"):
        simulate_signs(gmap, tmp_path / "b", poses=15, seed=3, config=CFG, world=gworld)
    with pytest.raises(InputError, match="steps"):
        WalkConfig(steps=1)


def test_compass_model_matches_its_stated_error():
    rng = np.random.default_rng(0)
    m = CompassErrorModel()
    err = m.sample(40000, rng)
    assert np.mean(np.abs(err)) == pytest.approx(m.mean_abs_error_deg(), abs=0.3)
    assert 10.0 < m.mean_abs_error_deg() < 20.0


def test_pedometer_and_walking_heading_models():
    rng = np.random.default_rng(1)
    ped = PedometerModel()
    scales = np.array([ped.draw_walker(rng)[1] for _ in range(2000)])
    assert np.all((np.abs(scales) >= 0.05) & (np.abs(scales) <= 0.10))
    assert 0.4 < np.mean(scales > 0) < 0.6
    count, dist = ped.measure(np.full(5000, 10.0), 0.7, 0.08, rng)
    assert np.mean(dist) == pytest.approx(10.0 * 1.08, rel=0.01)
    assert np.all(count == np.round(dist / (0.7 * 1.08)))
    hm = WalkHeadingModel()
    errs = np.concatenate(
        [np.vstack([hm.measure(np.zeros(20), rng)]) for _ in range(300)]
    )  # (300, 20): one walk per row
    e = (errs + 180) % 360 - 180
    # turns (differences of consecutive courses) cancel the bias; noise and drift remain
    d = np.diff(e, axis=1)
    assert np.std(d) == pytest.approx(np.sqrt(2 * 4.0**2 + 1.5**2), rel=0.1)
    assert np.std(e[:, 0]) == pytest.approx(np.sqrt(5.0**2 + 1.5**2 + 4.0**2), rel=0.1)

"""The independent protocol: raw OSM geometry only, line of sight through footprints, exact
names; its datasets evaluate with `eval signs --mode text` and its OBS files with `signs locate`."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import shapely
from osm_synthetic import BANK, BUILDINGS, FRAME, NODES, write_extract

from geosense.errors import InputError
from geosense.sim.independent import ProtocolConfig, read_extract, simulate_protocol

N_POSES = 60


@pytest.fixture(scope="module")
def extract(tmp_path_factory):
    return write_extract(tmp_path_factory.mktemp("osm") / "town.osm")


@pytest.fixture(scope="module")
def dataset(extract, tmp_path_factory):
    out = tmp_path_factory.mktemp("proto") / "ds"
    man = simulate_protocol(extract, out, poses=N_POSES, seed=4, progress=False)
    poses = [json.loads(x) for x in (out / "poses.jsonl").read_text().splitlines()]
    return out, man, poses


def _xy(p):
    return FRAME.xy(p["lat"], p["lon"])


def test_reads_raw_geometry(extract):
    ex = read_extract(extract)
    assert sorted(ex.place_names) == sorted(
        ["Cafe Java", "Bakery Sun", "Hidden Bar", "Far Away", "Optik Klar", "Bank Eck"]
    )  # the unnamed kiosk is no place
    assert len(ex.buildings) == len(BUILDINGS)
    assert sorted(n for n in ex.street_names if n) == ["Hauptstraße", "Nebenstraße"]


def test_walkers_stand_on_streets_outside_buildings(dataset):
    _out, man, poses = dataset
    assert man["protocol"] == "independent" and man["n_poses"] == N_POSES
    boxes = [shapely.box(*b) for b in BUILDINGS.values()]
    streets = shapely.MultiLineString([[(-100, 0), (100, 0)], [(60, -5), (60, -60)]])
    for p in poses:
        pt = shapely.Point(_xy(p))
        assert not any(b.intersects(pt) for b in boxes)
        assert streets.distance(pt) <= ProtocolConfig().street_offset_m + 1e-6


def test_only_places_in_range_and_in_sight_with_exact_names(dataset):
    _out, _man, poses = dataset
    seen = [ph["visible"][0] for p in poses for ph in p["photos"]]
    names = {v["text"] for v in seen}
    assert "Hidden Bar" not in names  # every sight line crosses the blocker building
    assert "Far Away" not in names  # 60 m from the street
    assert "Hauptstraße" in names or "Nebenstraße" in names
    assert {"Cafe Java", "Bakery Sun", "Optik Klar"} <= names  # nodes inside their own building
    for p in poses:
        assert 2 <= len(p["photos"]) <= 3
        xy = _xy(p)
        for ph in p["photos"]:
            v = ph["visible"][0]
            assert v["distance_m"] <= 40.0
            if v["text"] in NODES:
                d = float(np.hypot(*(np.array(NODES[v["text"]][0]) - xy)))
                assert d == pytest.approx(v["distance_m"], abs=0.05)
            if v["text"] == "Bank Eck":  # the nearest point of the area's outline
                d = shapely.box(*BANK).exterior.distance(shapely.Point(xy))
                assert d == pytest.approx(v["distance_m"], abs=0.05)
            # a walker does not name the street it stands on
            if v["text"] == "Hauptstraße":
                assert abs(xy[1]) >= 8.0 - 1e-6


def test_compass_noise_is_the_protocols(dataset):
    _out, _man, poses = dataset
    err = np.array(
        [
            (ph["heading_deg"] - ph["true_heading_deg"] + 180) % 360 - 180
            for p in poses
            for ph in p["photos"]
        ]
    )
    assert len(err) >= 2 * N_POSES
    assert 6.0 < err.std() < 10.0  # sigma 8 deg over >= 120 draws
    assert all(
        ph["true_heading_deg"] == ph["visible"][0]["true_bearing_deg"]
        for p in poses
        for ph in p["photos"]
    )


def test_obs_files_parse_and_match_the_eval_words(dataset):
    from geosense.eval.datasets import load_signs_dataset
    from geosense.eval.signs_eval import ground_truth_words
    from geosense.signs.locate import load_observations

    out, _man, poses = dataset
    ds = load_signs_dataset(out)
    assert len(ds.poses) == N_POSES
    for p in poses:
        obs = load_observations(out / "obs" / f"p{p['pose_id']:05d}.json")
        words = ground_truth_words(p)
        assert [r.text for r in obs.readings] == [w["text"] for w in words]
        assert np.allclose([r.bearing_deg for r in obs.readings], [w["bearing_deg"] for w in words])
        assert obs.gps is None and obs.n_images == len(p["photos"])


def test_eval_signs_text_mode_runs_on_it(dataset, extract, tmp_path):
    from geosense.cli import main
    from geosense.osm.build import build_map

    out, man, _poses = dataset
    map_dir = tmp_path / "map"
    lm = build_map(extract)
    lm.save(map_dir)
    assert man["map_sha256"] == lm.meta["source_sha256"]
    code = main(["eval", "signs", str(out), "--map", str(map_dir), "--mode", "text",
                 "-o", str(tmp_path / "rep")])  # fmt: skip
    assert code == 0
    res = json.loads((tmp_path / "rep" / "results.json").read_text())
    assert len(res["per_pose"]) == N_POSES


def test_same_seed_same_dataset(extract, dataset, tmp_path):
    out, _man, _poses = dataset
    simulate_protocol(extract, tmp_path / "again", poses=N_POSES, seed=4, progress=False)
    for name in ("poses.jsonl", "manifest.json", "obs/p00007.json"):
        assert (tmp_path / "again" / name).read_bytes() == (out / name).read_bytes()
    simulate_protocol(extract, tmp_path / "other", poses=N_POSES, seed=5, progress=False)
    assert (tmp_path / "other" / "poses.jsonl").read_bytes() != (out / "poses.jsonl").read_bytes()


def test_impossible_request_is_a_clear_error(extract, tmp_path):
    with pytest.raises(InputError, match="named places in sight"):
        simulate_protocol(
            extract, tmp_path / "x", poses=1, seed=0, progress=False,
            config=ProtocolConfig(min_places=5, max_places=5, max_tries=50),
        )  # fmt: skip
    assert not (tmp_path / "x").exists()


def test_independent_of_the_map_builder():
    code = (
        "import sys, geosense.sim.independent\n"
        "bad = [m for m in sys.modules if m.startswith(('geosense.maps', 'geosense.osm'))]\n"
        "print(bad); sys.exit(1 if bad else 0)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.slow
@pytest.mark.parametrize(
    ("city", "fixture"), [("munich_altstadt", "munich_map"), ("helsinki", "helsinki_map")]
)
def test_real_cities(city, fixture, osm_dir, request, tmp_path):
    """40 poses on each real extract: 2-3 places in range, every node in sight of the truth
    through the map's own footprints (an independent check of the line of sight), and the
    localizer's evaluation runs on the dataset."""
    from geosense.eval.datasets import load_signs_dataset
    from geosense.eval.signs_eval import SignsEvalConfig, evaluate_signs

    lmap = request.getfixturevalue(fixture)
    out = tmp_path / city
    man = simulate_protocol(osm_dir / f"{city}.osm.pbf", out, poses=40, seed=1, progress=False)
    assert man["map_sha256"] == lmap.meta["source_sha256"]
    poses = load_signs_dataset(out).poses
    kinds = [ph["visible"][0]["kind"] for p in poses for ph in p["photos"]]
    assert all(2 <= len(p["photos"]) <= 3 for p in poses)
    assert sum(k != "highway" for k in kinds) > len(kinds) / 2  # mostly named places
    tree = lmap.buildings.tree
    for p in poses:
        xy = lmap.frame.xy(p["lat"], p["lon"])
        assert not len(tree.query(shapely.Point(xy), predicate="intersects"))
    ev = evaluate_signs(lmap, load_signs_dataset(out), SignsEvalConfig(mode="text"), progress=False)
    assert len(ev.per_pose) == 40

"""Scenario datasets: file formats, statistics, determinism, GPS error models."""

from __future__ import annotations

import json

import numpy as np
import pytest
from sim_synthetic import street_map

from geosense.errors import InputError
from geosense.geo import haversine_m
from geosense.sim import exif
from geosense.sim.fonts import font_set
from geosense.sim.gps_error import CROWD, PHONE
from geosense.sim.map_error import OFF
from geosense.sim.scenarios import (
    PhotoCollectionConfig,
    SignWalkConfig,
    simulate_photos,
    simulate_signs,
)
from geosense.sim.world import WorldConfig, build_world

# the protocol statistics are checked in the exact world (map errors have their own tests)
EXACT = WorldConfig(map_error=OFF)
SMALL = SignWalkConfig(width=320, height=240, world=EXACT)


@pytest.fixture(scope="module")
def smap():
    return street_map()


@pytest.fixture(scope="module")
def sworld(smap):
    return build_world(smap, seed=7, config=EXACT)


@pytest.fixture(scope="module")
def signs_ds(smap, sworld, tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "signs"
    man = simulate_signs(smap, out, poses=40, seed=7, config=SMALL, world=sworld, progress=False)
    return out, man


def _poses(out):
    return [json.loads(x) for x in (out / "poses.jsonl").read_text().splitlines()]


def test_signs_dataset_format(signs_ds, smap):
    out, man = signs_ds
    disk = json.loads((out / "manifest.json").read_text())
    assert disk == man
    assert man["format"] == "geosense-signs-dataset" and man["version"] == 1
    assert man["map_sha256"] == smap.meta["source_sha256"] and man["seed"] == 7
    assert man["n_poses"] == 40 and man["params"]["compass_sigma_deg"] == 8.0
    assert man["fonts"] == font_set() and man["fonts"]["n_faces"] >= 1  # which faces drew it
    poses = _poses(out)
    assert [p["pose_id"] for p in poses] == list(range(40))
    p = poses[0]
    assert set(p) >= {"pose_id", "lat", "lon", "x_m", "y_m", "gps", "photos"}
    assert set(p["gps"]) == {"lat", "lon", "accuracy_m"}
    ph = p["photos"][0]
    assert set(ph) >= {
        "image",
        "heading_deg",
        "true_heading_deg",
        "hfov_deg",
        "width",
        "height",
        "visible",
    }
    assert (out / ph["image"]).is_file() and ph["image"].startswith("images/")
    jpeg = (out / ph["image"]).read_bytes()
    assert jpeg[:2] == b"\xff\xd8"
    lat, lon = exif.read_gps(jpeg)
    assert abs(lat - p["gps"]["lat"]) < 1e-6 and abs(lon - p["gps"]["lon"]) < 1e-6
    vis = [v for q in poses for ph in q["photos"] for v in ph["visible"]]
    assert vis and set(vis[0]) >= {"landmark_id", "text", "true_bearing_deg", "distance_m", "box"}
    assert any(v["landmark_id"] is None for v in vis)  # distractors are in the truth too
    assert any(v["landmark_id"] in set(smap.ids) for v in vis)


def test_signs_statistics(signs_ds, smap):
    out, _ = signs_ds
    poses = _poses(out)
    n = np.array([len(p["photos"]) for p in poses])
    assert n.min() >= 2 and n.max() <= 4
    assert 2.6 <= n.mean() <= 3.4
    err = np.array(
        [float(haversine_m(p["lat"], p["lon"], p["gps"]["lat"], p["gps"]["lon"])) for p in poses]
    )
    assert 15.0 < err.mean() < 45.0  # 40 draws of a ~26 m-mean mixture
    dh = np.array(
        [
            (ph["heading_deg"] - ph["true_heading_deg"] + 180) % 360 - 180
            for p in poses
            for ph in p["photos"]
        ]
    )
    assert 5.0 < dh.std() < 11.0  # compass sigma 8 deg
    # most photos show at least one mapped sign they were aimed at
    shown = [any(v["landmark_id"] for v in ph["visible"]) for p in poses for ph in p["photos"]]
    assert np.mean(shown) > 0.6


def test_gps_models_match_documented_means():
    rng = np.random.default_rng(0)
    for model, lo, hi in ((PHONE, 20.0, 40.0), (CROWD, 35.0, 60.0)):
        off, acc = model.sample(20000, rng)
        mean = np.hypot(*off.T).mean()
        assert lo < mean < hi
        assert abs(mean - model.mean_error_m()) < 1.5
        assert np.all(acc > 0)
    assert CROWD.mean_error_m() > PHONE.mean_error_m()


def test_same_seed_same_bytes_other_seed_differs(smap, sworld, tmp_path):
    a = simulate_signs(smap, tmp_path / "a", poses=2, seed=11, config=SMALL, progress=False)
    w2 = build_world(smap, seed=11, config=EXACT)
    from geosense.sim.render import Camera, render

    render(w2, Camera(0.0, 0.0, 45.0, width=160, height=120))  # warm caches must not matter
    b = simulate_signs(
        smap, tmp_path / "b", poses=2, seed=11, config=SMALL, world=w2, progress=False
    )
    assert a == b
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*.*"))
    assert len(files) >= 6
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    simulate_signs(
        smap, tmp_path / "c", poses=2, seed=12, config=SMALL, world=sworld, progress=False
    )
    assert (tmp_path / "c" / "poses.jsonl").read_bytes() != (
        tmp_path / "a" / "poses.jsonl"
    ).read_bytes()


def test_bad_arguments(smap, sworld, tmp_path):
    with pytest.raises(InputError, match="--poses"):
        simulate_signs(smap, tmp_path / "x", poses=0, seed=1, world=sworld)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("x")
    with pytest.raises(InputError, match="not empty"):
        simulate_signs(smap, tmp_path / "full", poses=1, seed=1, world=sworld)
    assert (tmp_path / "full" / "keep.txt").read_text() == "x"
    with pytest.raises(InputError, match="unknown"):
        SignWalkConfig.from_dict({"compass_sigma": 3})
    with pytest.raises(InputError, match="--queries"):
        simulate_photos(smap, tmp_path / "y", photos=3, queries=0, seed=1, world=sworld)


def test_photos_dataset(smap, sworld, tmp_path):
    cfg = PhotoCollectionConfig(
        width=320, height=240, photos_per_scene=8, min_scene_separation_m=30.0
    )
    out = tmp_path / "photos"
    man = simulate_photos(
        smap, out, photos=17, queries=3, seed=5, config=cfg, world=sworld, progress=False
    )
    assert man["format"] == "geosense-photos-dataset" and man["version"] == 1
    assert man["n_photos"] == 17 and man["n_queries"] == 3
    assert min(man["scene_sizes"]) >= 6
    rows = (out / "collection.csv").read_text().splitlines()
    assert rows[0] == "name,lat,lon,accuracy_m" and len(rows) == 18
    truth_c = {
        json.loads(x)["name"]: json.loads(x)
        for x in (out / "collection_truth.jsonl").read_text().splitlines()
    }
    for r in rows[1:]:
        name, lat, lon, _acc = r.split(",")
        img = (out / "collection" / name).read_bytes()
        glat, glon = exif.read_gps(img)
        assert abs(glat - float(lat)) < 1e-6 and abs(glon - float(lon)) < 1e-6
        assert name in truth_c
    qs = [json.loads(x) for x in (out / "queries.jsonl").read_text().splitlines()]
    truth = [json.loads(x) for x in (out / "truth.jsonl").read_text().splitlines()]
    assert [q["name"] for q in qs] == [t["name"] for t in truth]
    for q, t in zip(qs, truth, strict=True):
        img = (out / q["name"]).read_bytes()
        assert exif.read_gps(img) is None  # the query's phone fix is in queries.jsonl only
        assert set(q["gps"]) == {"lat", "lon", "accuracy_m"}
        assert set(t) >= {"lat", "lon", "heading_deg", "scene", "distance_m"}
        d = float(haversine_m(t["lat"], t["lon"], t["scene"]["lat"], t["scene"]["lon"]))
        assert d == pytest.approx(t["distance_m"], abs=0.05)
        # a new position: not where any collection photo of that scene was taken
        same = [c for c in truth_c.values() if c["scene_id"] == t["scene_id"]]
        near = min(float(haversine_m(t["lat"], t["lon"], c["lat"], c["lon"])) for c in same)
        assert near > 1.5


@pytest.mark.parametrize(
    "bad",
    [
        {"photos_per_pose": [0.5, 0.5, 0.5]},
        {"width": 2},
        {"target_range_m": [30, 5]},
        {"min_targets": 0},
    ],
)
def test_signs_config_validation(bad):
    with pytest.raises(InputError):
        SignWalkConfig.from_dict(bad)


def test_photos_config_validation():
    with pytest.raises(InputError):
        PhotoCollectionConfig.from_dict({"p_random": 1.5})
    with pytest.raises(InputError):
        PhotoCollectionConfig.from_dict({"hfov_deg": [70, 50]})


def test_photos_deterministic(smap, sworld, tmp_path):
    cfg = PhotoCollectionConfig(
        width=160, height=120, photos_per_scene=6, min_scene_separation_m=30.0
    )
    for name in ("a", "b"):
        simulate_photos(
            smap,
            tmp_path / name,
            photos=6,
            queries=1,
            seed=9,
            config=cfg,
            world=build_world(smap, seed=9),
            progress=False,
        )
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*.*"))
    assert len(files) >= 11
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f


def _pixels(jpeg: bytes) -> bytes:
    """A JPEG without its EXIF (APP1) segment: what the pixels are made of."""
    out, i = bytearray(jpeg[:2]), 2
    while i < len(jpeg):
        marker = jpeg[i + 1]
        if marker == 0xDA:  # start of scan: the rest is image data
            return bytes(out + jpeg[i:])
        n = int.from_bytes(jpeg[i + 2 : i + 4], "big")
        if marker != 0xE1:
            out += jpeg[i : i + 2 + n]
        i += 2 + n
    return bytes(out)


def test_photo_compass_on_a_share_of_the_photos(smap, sworld, tmp_path):
    from geosense.geo import angle_diff_deg

    base = PhotoCollectionConfig(width=160, height=120, photos_per_scene=8,
                                 min_scene_separation_m=30.0)  # fmt: skip
    runs = {}
    for name, share, qshare in (("none", 0.0, 0.0), ("coll", 1.0, 0.0), ("half", 0.5, 1.0)):
        cfg = PhotoCollectionConfig(**{**base.__dict__, "compass_share": share,
                                       "query_compass_share": qshare})  # fmt: skip
        out = tmp_path / name
        simulate_photos(smap, out, photos=40, queries=3, seed=5, config=cfg, world=sworld,
                        progress=False)  # fmt: skip
        runs[name] = out
    truth = {
        n: [json.loads(x) for x in (runs[n] / "collection_truth.jsonl").read_text().splitlines()]
        for n in runs
    }
    # every collection photo of "coll" has a compass, no query; the error is the phone's
    errs = []
    for row in truth["coll"]:
        h = exif.read_heading((runs["coll"] / "collection" / row["name"]).read_bytes())
        assert h is not None and h == pytest.approx(row["exif_heading_deg"], abs=0.006)
        errs.append(float(angle_diff_deg(h, row["heading_deg"])))
    assert 5.0 < np.mean(np.abs(errs)) < 30.0 and max(np.abs(errs)) <= 60.0 + 0.01
    for q in (runs["coll"] / "queries").glob("*.jpg"):
        assert exif.read_heading(q.read_bytes()) is None
    assert all("exif_heading_deg" not in r for r in truth["none"])
    n_half = sum("exif_heading_deg" in r for r in truth["half"])
    assert 8 <= n_half <= 32  # 40 draws at 0.5
    qtruth = [json.loads(x) for x in (runs["half"] / "truth.jsonl").read_text().splitlines()]
    assert all("exif_heading_deg" in t for t in qtruth)
    # the compass changes the EXIF only: same pixels, same truth otherwise
    for row in truth["none"]:
        a = (runs["none"] / "collection" / row["name"]).read_bytes()
        b = (runs["coll"] / "collection" / row["name"]).read_bytes()
        assert _pixels(a) == _pixels(b)
        assert exif.read_gps(a) == exif.read_gps(b)
    strip = [{k: v for k, v in r.items() if k != "exif_heading_deg"} for r in truth["coll"]]
    assert strip == truth["none"]


def test_nested_config_edits_the_fields_value_and_refuses_nan():
    from geosense.sim.settings import load_config, nest_dotted

    cfg = PhotoCollectionConfig.from_dict({"gps": {"p_outlier": 0.25, "p_multipath": 0.35}})
    assert cfg.gps.core_sigma_m == CROWD.core_sigma_m and cfg.query_gps == PHONE
    assert PhotoCollectionConfig.from_dict({"query_gps": {"preset": "crowd"}}).query_gps == CROWD
    with pytest.raises(InputError, match="finite"):
        SignWalkConfig.from_dict({"compass_sigma_deg": float("nan")})
    with pytest.raises(InputError, match="gps: core_sigma_m"):
        SignWalkConfig.from_dict({"gps": {"core_sigma_m": float("inf")}})
    with pytest.raises(InputError, match="integer"):
        SignWalkConfig.from_dict({"min_targets": "2"})
    nested = load_config(SignWalkConfig, nest_dotted(["world.map_error.enabled=false",
                                                      "walk.steps=12"]))  # fmt: skip
    assert not nested.world.map_error.enabled and nested.walk.steps == 12
    assert nested.world.p_no_sign == SignWalkConfig().world.p_no_sign


def test_old_config_names_are_deprecated_aliases():
    import geosense.sim.scenarios as sc

    with pytest.warns(DeprecationWarning, match="SignWalkConfig"):
        assert sc.SignsConfig is SignWalkConfig
    with pytest.warns(DeprecationWarning, match="PhotoCollectionConfig"):
        assert sc.PhotosConfig is PhotoCollectionConfig


def test_gps_means_are_what_the_model_computes():
    import math

    k = math.sqrt(math.pi / 2)
    assert PHONE.mean_error_m() == pytest.approx(0.45 * 5 * k + 0.45 * 22 * k + 0.1 * 105)
    assert round(PHONE.mean_error_m(), 2) == 25.73
    assert round(CROWD.mean_error_m(), 2) == 44.68

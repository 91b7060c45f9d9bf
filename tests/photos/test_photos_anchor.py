"""Anchoring on the map (geosense.photos.anchor): synthetic outlines and model points whose true
similarity is known, so each test can fail by a measurable margin."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from geosense.photos.anchor import (
    AnchorSettings,
    SceneGeometry,
    anchor_scene,
    outline_raster,
)
from geosense.photos.compass import compass_cost
from geosense.photos.georegister import Similarity2D, heading_from_vector, ransac_similarity


def rect(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]], dtype=np.float64)


def edge_points(ring: np.ndarray, step_m: float, rng: np.random.Generator) -> np.ndarray:
    pts = []
    for a, b in itertools.pairwise(ring):
        k = max(2, int(np.linalg.norm(b - a) / step_m))
        t = rng.uniform(0, 1, k)[:, None]
        pts.append(a + t * (b - a))
    return np.vstack(pts)


TRUE = Similarity2D(u=2.5 * math.cos(math.radians(120)), v=2.5 * math.sin(math.radians(120)),
                    tx=7.0, ty=-4.0)  # fmt: skip
"""world = TRUE(model): scale 2.5 m per model unit, rotation 120 deg."""


def to_model(world_xy: np.ndarray, sim: Similarity2D = TRUE) -> np.ndarray:
    return (np.asarray(world_xy) - [sim.tx, sim.ty]) @ np.linalg.inv(sim.linear).T


def scene(
    buildings: list[np.ndarray],
    cams_world: np.ndarray,
    rng: np.random.Generator,
    *,
    tag_sigma_m: float,
    map_offset_m: float = 1.5,
    compass: np.ndarray | None = None,
):
    """Model geometry of facades (the world's outlines, jittered 0.3 m) and cameras looking at
    the middle, tags = true cameras + Gaussian noise; the map the outlines shifted by
    ``map_offset_m`` (OSM is never exact)."""
    fac_w = np.vstack([edge_points(b, 0.5, rng) for b in buildings])
    fac_w += rng.normal(0, 0.3, fac_w.shape)
    views_w = cams_world.mean(axis=0) - cams_world
    views_w /= np.linalg.norm(views_w, axis=1, keepdims=True)
    lin_inv = np.linalg.inv(TRUE.linear)
    views_m = views_w @ lin_inv.T
    headings = np.array([heading_from_vector(v) for v in views_w])
    comp = np.full(len(cams_world), np.nan) if compass is None else compass
    has = np.isfinite(comp)
    geom = SceneGeometry(
        ref_xy=to_model(cams_world).mean(axis=0),
        facade_xy=to_model(fac_w),
        free_xy=to_model(cams_world),
        view_xy=views_m[has] / np.linalg.norm(views_m[has], axis=1, keepdims=True),
        compass_deg=comp[has],
    )
    tags = cams_world + rng.normal(0, tag_sigma_m, cams_world.shape)
    shift = np.array([map_offset_m, -0.5 * map_offset_m])
    rings = [b + shift for b in buildings]
    return geom, tags, rings, headings


def amigo(geom_cams_model: np.ndarray, tags: np.ndarray, sigma: float) -> Similarity2D:
    fit = ransac_similarity(geom_cams_model, tags, threshold_m=3 * sigma,
                            rng=np.random.default_rng(0))  # fmt: skip
    return fit.sim


def guess(dtheta_deg: float, fscale: float, shift: tuple[float, float]) -> Similarity2D:
    """An AMIGO fit as crowd tags leave it: ``TRUE`` turned, scaled and shifted."""
    t = math.radians(TRUE.rotation_deg + dtheta_deg)
    sc = TRUE.scale * fscale
    return Similarity2D(sc * math.cos(t), sc * math.sin(t), TRUE.tx + shift[0],
                        TRUE.ty + shift[1])  # fmt: skip


def street_corner():
    """An L-shaped corner of three blocks (no symmetry) with cameras in the street."""
    buildings = [rect(-30, 5, -2, 25), rect(5, 8, 30, 30), rect(5, -30, 22, -4)]
    cams = np.array([[-20, 0], [-12, 1], [-5, -1], [0, 2], [1, -8], [-1, -18], [-8, 0.5],
                     [2, 0], [-15, 2], [0, -12]], dtype=np.float64)  # fmt: skip
    return buildings, cams


def test_outline_raster_distance_and_inside():
    sq = rect(-5, -5, 5, 5)
    r = outline_raster([sq], np.zeros(2), 20.0, 0.5, 3.0)
    i = r.half
    # 2 m outside the east wall: cost (2/3)^2; 1 m inside: free-space cost 1/3
    assert r.facade[i, i + 14] == pytest.approx((2 / 3) ** 2, abs=0.02)
    assert r.inside[i, i + 8] == pytest.approx(1 / 3, abs=0.02)
    assert r.inside[i, i + 14] == 0.0


def test_alignment_recovers_a_known_similarity():
    rng = np.random.default_rng(3)
    buildings, cams = street_corner()
    geom, tags, rings, _ = scene(buildings, cams, rng, tag_sigma_m=20.0)
    cams_m = to_model(cams)
    a = amigo(cams_m, tags, 20.0)
    res = anchor_scene(geom, tag_model_xy=cams_m, tag_xy=tags, tag_sigma_m=np.full(10, 20.0),
                       amigo=a, rings=rings, settings=AnchorSettings(compass=False))  # fmt: skip
    assert res.status == "anchored", res.reason
    err = np.linalg.norm(res.sim.apply(cams_m) - cams, axis=1)
    amigo_err = np.linalg.norm(a.apply(cams_m) - cams, axis=1)
    # the map is offset 1.7 m from the world: the anchored cameras land within ~that
    assert np.median(err) < 3.0, (np.median(err), np.median(amigo_err))
    assert np.median(err) < 0.5 * np.median(amigo_err)
    dth = abs((res.sim.rotation_deg - TRUE.rotation_deg + 180) % 360 - 180)
    assert dth < 4.0
    assert res.sim.scale == pytest.approx(TRUE.scale, rel=0.08)
    kinds = [x["kind"] for x in res.anchors]
    assert kinds == ["facades", "tags"]
    assert res.anchors[0]["support"] > 0.5


def test_square_block_is_ambiguous_without_compass_and_resolved_with_it():
    """A square block seen from all four sides fits at 0, 90, 180, 270 deg: without another
    source that is reported, not guessed; a compass (15 deg error) picks the right one."""
    rng = np.random.default_rng(5)
    block = [rect(-8, -8, 8, 8)]
    ang = np.radians(np.arange(0, 360, 45) + 10)
    cams = np.column_stack([15 * np.cos(ang), 15 * np.sin(ang)])
    geom, tags, rings, headings = scene(block, cams, rng, tag_sigma_m=60.0, map_offset_m=0.5)
    cams_m = to_model(cams)
    a = guess(70.0, 1.3, (8.0, -6.0))
    sig = np.full(len(cams), 60.0)
    kw = dict(tag_model_xy=cams_m, tag_xy=tags, tag_sigma_m=sig, amigo=a, rings=rings)
    res = anchor_scene(geom, **kw, settings=AnchorSettings(compass=False))
    assert res.status == "ambiguous", res.to_dict()
    assert res.sim is None and res.second is not None

    noisy = (headings + rng.normal(0, 15.0, len(headings))) % 360
    geom_c, *_ = scene(block, cams, np.random.default_rng(5), tag_sigma_m=60.0,
                       map_offset_m=0.5, compass=noisy)  # fmt: skip
    res_c = anchor_scene(geom_c, **kw, settings=AnchorSettings())
    assert res_c.status == "anchored", res_c.reason
    dth = abs((res_c.sim.rotation_deg - TRUE.rotation_deg + 180) % 360 - 180)
    assert dth < 8.0
    comp = next(x for x in res_c.anchors if x["kind"] == "compass")
    assert comp["count"] == len(cams)
    assert abs((comp["rotation_deg"] - TRUE.rotation_deg + 180) % 360 - 180) < 10.0


def _pins(signs_world, cams_world, facing_deg, *, offset_m=3.0, decoy=None):
    """Sign pins as the stage builds them: each sign's model point (its true world position
    mapped back through ``TRUE``), the camera that read it (the nearest camera), and its
    candidate landmark ``offset_m`` from it (a map node is never where the sign hangs);
    ``decoy`` adds a second candidate of the same name at that position (a chain)."""
    from geosense.photos.sign_anchors import SignPins

    signs_world = np.asarray(signs_world, dtype=np.float64)
    near = [cams_world[np.argmin(np.linalg.norm(cams_world - p, axis=1))] for p in signs_world]
    cand, nll, fac, ids, names = [], [], [], [], []
    for k, p in enumerate(signs_world):
        c = [p + np.array([offset_m, 0.0])]
        f = [facing_deg[k]]
        if decoy is not None:
            c.append(np.asarray(decoy[k], dtype=np.float64))
            f.append(facing_deg[k])
        cand.append(np.array(c))
        nll.append(np.zeros(len(c)))
        fac.append(np.array(f, dtype=np.float64))
        ids.append(tuple(f"node/{k}{j}" for j in range(len(c))))
        names.append(tuple(f"Shop {k}" for _ in c))
    return SignPins(
        tuple(f"shop {k}" for k in range(len(signs_world))), to_model(signs_world),
        to_model(np.array(near)), np.ones(len(signs_world), dtype=np.intp), tuple(cand),
        tuple(nll), tuple(fac), tuple(ids), tuple(names), n_words=len(signs_world),
    )  # fmt: skip


def test_square_block_is_resolved_by_its_signs():
    """The square block of the test above (four rotations fit its facades): two shop signs
    on two of its walls, pinned to their landmarks (3 m off), pick the right rotation, and
    the report lists both pins; with signs alone (no outlines, no compass) three signs place
    the model."""
    from dataclasses import replace

    rng = np.random.default_rng(5)
    block = [rect(-8, -8, 8, 8)]
    ang = np.radians(np.arange(0, 360, 45) + 10)
    cams = np.column_stack([15 * np.cos(ang), 15 * np.sin(ang)])
    geom, tags, rings, _ = scene(block, cams, rng, tag_sigma_m=60.0, map_offset_m=0.5)
    # a sign on the east wall (facing east) and one on the north wall (facing north)
    pins = _pins([[8.0, 2.0], [-3.0, 8.0]], cams, [90.0, 0.0])
    cams_m = to_model(cams)
    a = guess(70.0, 1.3, (8.0, -6.0))
    kw = dict(tag_model_xy=cams_m, tag_xy=tags, tag_sigma_m=np.full(len(cams), 60.0), amigo=a)
    plain = anchor_scene(geom, **kw, rings=rings, settings=AnchorSettings(compass=False))
    assert plain.status == "ambiguous"
    res = anchor_scene(replace(geom, signs=pins), **kw, rings=rings,
                       settings=AnchorSettings(compass=False))  # fmt: skip
    assert res.status == "anchored", res.to_dict()
    assert abs((res.sim.rotation_deg - TRUE.rotation_deg + 180) % 360 - 180) < 6.0
    sg = next(x for x in res.anchors if x["kind"] == "signs")
    assert sg["count"] == 2 and sg["groups"] == 2
    assert all(r["residual_m"] < 5.0 for r in sg["pins"])
    assert abs((sg["rotation_deg"] - TRUE.rotation_deg + 180) % 360 - 180) < 15.0
    # signs on their own (no outlines, no compass): two pins fix a similarity but not whether
    # the model is mirrored; a third (south wall) does, and places it within a few metres
    two = anchor_scene(replace(geom, signs=pins), **kw, rings=None,
                       settings=AnchorSettings(facades=False, compass=False))  # fmt: skip
    assert two.status != "anchored" or abs(
        (two.sim.rotation_deg - TRUE.rotation_deg + 180) % 360 - 180) < 6.0  # fmt: skip
    three = _pins([[8.0, 2.0], [-3.0, 8.0], [2.0, -8.0]], cams, [90.0, 0.0, 180.0])
    only = anchor_scene(replace(geom, signs=three), **kw, rings=None,
                        settings=AnchorSettings(facades=False, compass=False))  # fmt: skip
    assert only.status == "anchored", only.to_dict()
    err = np.linalg.norm(only.sim.apply(cams_m) - cams, axis=1)
    assert np.median(err) < 6.0
    # signs off: the same geometry is the ambiguous answer again
    off = anchor_scene(replace(geom, signs=pins), **kw, rings=rings,
                       settings=AnchorSettings(compass=False, signs=False))  # fmt: skip
    assert off.status == "ambiguous"


def test_a_sign_facing_away_is_not_pinned():
    """Visibility, as the sign engine has it: the same two pins with their landmarks facing
    away from the cameras that read them cannot be pinned at the right rotation (the answer
    is not the pinned one), and the report pins nothing there."""
    from dataclasses import replace

    rng = np.random.default_rng(5)
    block = [rect(-8, -8, 8, 8)]
    ang = np.radians(np.arange(0, 360, 45) + 10)
    cams = np.column_stack([15 * np.cos(ang), 15 * np.sin(ang)])
    geom, tags, rings, _ = scene(block, cams, rng, tag_sigma_m=60.0, map_offset_m=0.5)
    away = _pins([[8.0, 2.0], [-3.0, 8.0]], cams, [270.0, 180.0])  # facing into the block
    cams_m = to_model(cams)
    kw = dict(tag_model_xy=cams_m, tag_xy=tags, tag_sigma_m=np.full(len(cams), 60.0),
              amigo=guess(70.0, 1.3, (8.0, -6.0)), rings=rings)  # fmt: skip
    res = anchor_scene(replace(geom, signs=away), **kw, settings=AnchorSettings(compass=False))
    sg = next(x for x in res.anchors if x["kind"] == "signs")
    if res.best is not None and abs(
        (res.best.theta_deg - TRUE.rotation_deg + 180) % 360 - 180) < 20:  # fmt: skip
        assert sg["count"] == 0
    assert res.status != "anchored" or abs(
        (res.sim.rotation_deg - TRUE.rotation_deg + 180) % 360 - 180) > 20  # fmt: skip


def test_two_identical_blocks_are_ambiguous():
    """The same L-shaped block twice, 40 m apart, tags (50 m) in between: two places."""
    rng = np.random.default_rng(11)
    block = np.array([[-6, -6], [9, -6], [9, -1], [2, -1], [2, 6], [-6, 6], [-6, -6.0]])  # an L
    cams = np.array([[-12, -3], [-12, 4], [-10, 10], [-3, 11], [-11, -9.0], [4, 4], [10, -10]])
    geom, _, _, _ = scene([block], cams, rng, tag_sigma_m=1.0, map_offset_m=0.0)
    rings = [block - np.array([20.0, 0.0]), block + np.array([20.0, 0.0])]
    tags = cams + rng.normal(0, 50.0, cams.shape)
    tags += cams.mean(axis=0) - tags.mean(axis=0)  # the tags' centroid exactly between
    cams_m = to_model(cams)
    kw = dict(tag_model_xy=cams_m, tag_xy=tags, tag_sigma_m=np.full(7, 50.0), amigo=TRUE,
              rings=rings)  # fmt: skip
    res = anchor_scene(geom, **kw, settings=AnchorSettings(compass=False, search_m=35.0,
                                                           rotation_only=False))  # fmt: skip
    assert res.status == "ambiguous", res.to_dict()
    assert res.sim is None
    assert np.linalg.norm(res.best.centre_xy - res.second.centre_xy) == pytest.approx(40, abs=3)
    dth = (res.best.theta_deg - res.second.theta_deg + 180) % 360 - 180
    assert abs(dth) < 5.0
    # both places agree on the rotation: by default that much is kept, the tags place it
    res = anchor_scene(geom, **kw, settings=AnchorSettings(compass=False, search_m=35.0))
    assert res.status == "rotation_only", res.to_dict()
    assert abs((res.sim.rotation_deg - TRUE.rotation_deg + 180) % 360 - 180) < 5.0
    placed = res.sim.apply(cams_m).mean(axis=0)
    assert np.linalg.norm(placed - tags.mean(axis=0)) < 2.0  # where the tags put it, no block


def test_compass_prior_alone_fixes_the_rotation_of_noisy_tags():
    """No map: tags (40 m) over a 20 m scene leave the rotation loose; 10 compass readings of
    15 deg error bring it within a few degrees."""
    rng = np.random.default_rng(2)
    buildings, cams = street_corner()
    headings_true = None
    errs_amigo, errs_comp = [], []
    for trial in range(5):
        r = np.random.default_rng(100 + trial)
        _, tags, _, headings_true = scene(buildings, cams, r, tag_sigma_m=40.0)
        noisy = (headings_true + rng.normal(0, 15.0, len(cams))) % 360
        geom, *_ = scene(buildings, cams, np.random.default_rng(100 + trial), tag_sigma_m=40.0,
                         compass=noisy)  # fmt: skip
        cams_m = to_model(cams)
        a = amigo(cams_m, tags, 40.0)
        res = anchor_scene(geom, tag_model_xy=cams_m, tag_xy=tags, tag_sigma_m=np.full(10, 40.0),
                           amigo=a, rings=None, settings=AnchorSettings(facades=False))  # fmt: skip
        assert res.status == "anchored", res.reason
        errs_amigo.append(abs((a.rotation_deg - TRUE.rotation_deg + 180) % 360 - 180))
        errs_comp.append(abs((res.sim.rotation_deg - TRUE.rotation_deg + 180) % 360 - 180))
    assert np.median(errs_comp) < 8.0
    assert np.median(errs_comp) < np.median(errs_amigo)


def test_no_outlines_and_no_compass_is_reported():
    rng = np.random.default_rng(0)
    buildings, cams = street_corner()
    geom, tags, _, _ = scene(buildings, cams, rng, tag_sigma_m=20.0)
    cams_m = to_model(cams)
    res = anchor_scene(geom, tag_model_xy=cams_m, tag_xy=tags, tag_sigma_m=np.full(10, 20.0),
                       amigo=amigo(cams_m, tags, 20.0), rings=[],
                       settings=AnchorSettings())  # fmt: skip
    assert res.status == "no_readings" and res.sim is None
    assert "no building outlines" in res.reason


def test_facades_that_miss_the_map_are_no_support():
    """Outlines 200 m away from where the tags say the scene is: nothing to anchor on."""
    rng = np.random.default_rng(0)
    buildings, cams = street_corner()
    geom, tags, rings, _ = scene(buildings, cams, rng, tag_sigma_m=10.0)
    far = [b + np.array([200.0, 0.0]) for b in rings]
    cams_m = to_model(cams)
    res = anchor_scene(geom, tag_model_xy=cams_m, tag_xy=tags, tag_sigma_m=np.full(10, 10.0),
                       amigo=amigo(cams_m, tags, 10.0), rings=far,
                       settings=AnchorSettings(compass=False))  # fmt: skip
    assert res.status == "no_support", res.to_dict()
    # with compass readings the stage solves without the facades instead of keeping AMIGO
    _, _, _, headings = scene(buildings, cams, np.random.default_rng(0), tag_sigma_m=10.0)
    noisy = (headings + np.random.default_rng(1).normal(0, 15.0, len(cams))) % 360
    geom_c, *_ = scene(buildings, cams, np.random.default_rng(0), tag_sigma_m=10.0,
                       compass=noisy)  # fmt: skip
    res_c = anchor_scene(geom_c, tag_model_xy=cams_m, tag_xy=tags, tag_sigma_m=np.full(10, 10.0),
                         amigo=amigo(cams_m, tags, 10.0), rings=far,
                         settings=AnchorSettings())  # fmt: skip
    assert res_c.status == "anchored", res_c.to_dict()
    assert "do not meet the map" in res_c.reason
    fac = next(x for x in res_c.anchors if x["kind"] == "facades")
    assert fac["used"] is False and fac["support"] < 0.25
    assert abs((res_c.sim.rotation_deg - TRUE.rotation_deg + 180) % 360 - 180) < 10.0


def test_compass_cost_is_von_mises():
    assert float(compass_cost([90.0], [90.0], sigma_deg=15.0)) == 0.0
    small = float(compass_cost([95.0], [90.0], sigma_deg=15.0))
    assert small == pytest.approx(0.5 * (5 / 15) ** 2, rel=0.01)


# ------------------------------------------------------------------------ end to end (CLI)
@pytest.mark.slow
def test_cli_locate_with_map_end_to_end(tmp_path):
    """A small simulated crowd collection (Helsinki, 40 photos): ``photos locate --map``
    reports its anchors and keeps AMIGO's own answer beside them, the same query without a
    map is AMIGO's answer exactly, and a map of another city is a one-line user error. The
    sign anchors are on by default (they read the scene's words once, cached in
    ``INDEX/words/``, and pin words to the map's landmarks); ``anchor_signs=false`` is the
    facades + compass anchoring of before, reading nothing."""
    import json

    import pyrosm
    from cli_harness import assert_user_error, run_cli

    from geosense.osm.build import build_map
    from geosense.photos.index import build_index
    from geosense.sim.scenarios import simulate_photos

    m = build_map(pyrosm.get_data("helsinki_pbf"))
    m.save(tmp_path / "map")
    simulate_photos(m, tmp_path / "ds", photos=40, queries=3, seed=1, progress=False)
    build_index(tmp_path / "ds" / "collection", tmp_path / "idx",
                gps_csv=tmp_path / "ds" / "collection.csv")  # fmt: skip
    located = pinned = 0
    for k in range(3):
        q = tmp_path / "ds" / "queries" / f"q{k:05d}.jpg"
        base = ["photos", "locate", "--index", tmp_path / "idx", q, "--json"]
        run_cli(base)  # builds the scene: both runs below use the cached one
        plain = run_cli(base)
        assert plain.code == 0, plain.stderr
        a = json.loads(plain.stdout)
        assert "anchor" not in a["details"] and "anchors" not in a["details"]
        # signs off: the anchoring of before (facades + compass), no words read or written
        words_before = sorted((tmp_path / "idx" / "words").glob("*.json"))
        off = run_cli([*base, "--map", tmp_path / "map", "--set", "anchor_signs=false"])
        assert off.code == 0, off.stderr
        c = json.loads(off.stdout)
        assert sorted((tmp_path / "idx" / "words").glob("*.json")) == words_before
        anch = run_cli([*base, "--map", tmp_path / "map"])
        assert anch.code == 0, anch.stderr
        b = json.loads(anch.stdout)
        assert b["status"] == a["status"] == c["status"]
        if a["status"] != "ok":
            continue
        located += 1
        assert "scene_words" not in c["details"]
        assert {x["kind"] for x in c["details"]["anchors"]} <= {"facades", "compass", "tags"}
        for r in (b, c):
            assert r["details"]["amigo"]["lat"] == pytest.approx(a["lat"], abs=1e-9)
            assert r["details"]["amigo"]["lon"] == pytest.approx(a["lon"], abs=1e-9)
        st = b["details"]["anchor"]["status"]
        assert st in ("anchored", "rotation_only", "ambiguous", "no_support", "no_readings")
        # the default reads the scene's words (once: cached under the scene's key)
        words = b["details"]["scene_words"]
        assert words["photos"] >= 2
        assert (tmp_path / "idx" / "words" / f"{b['details']['scene_key']}.json").is_file()
        sg = [x for x in b["details"]["anchors"] if x["kind"] == "signs"]
        assert set(x["kind"] for x in b["details"]["anchors"]) <= {
            "facades", "compass", "tags", "signs"}  # fmt: skip
        if sg and sg[0]["count"] >= 1:  # words lifted and matched: pins name map landmarks
            pinned += 1
            assert all(p["landmark_id"].startswith(("node/", "way/", "relation/"))
                       for p in sg[0]["pins"])  # fmt: skip
            assert len(sg[0]["pins"]) == sg[0]["count"]
        if st in ("anchored", "rotation_only"):
            assert "rotation_deg" in b["details"]["anchor"]["similarity"]
        else:  # not anchored: AMIGO's answer is the answer
            assert (b["lat"], b["lon"]) == (a["lat"], a["lon"])
        again = json.loads(run_cli([*base, "--map", tmp_path / "map"]).stdout)
        assert again["details"]["scene_words"]["read_now"] == 0
        again.pop("details"), b.pop("details")
        assert again == b  # reading the words again changes nothing
    assert located >= 1
    assert pinned >= 1  # the signs are used, not merely allowed (this seed's scenes show them)

    ok_qs = [tmp_path / "ds" / "queries" / f"q{k:05d}.jpg" for k in range(3)]
    # the index remembers its map: recorded once, then `locate` anchors without --map
    rec = run_cli(["photos", "index", tmp_path / "ds" / "collection", "-o", tmp_path / "idx",
                   "--gps", tmp_path / "ds" / "collection.csv", "--map", tmp_path / "map",
                   "--json"])  # fmt: skip
    assert rec.code == 0, rec.stderr
    assert json.loads(rec.stdout)["map"]["sha256"]
    for q in ok_qs:
        given = json.loads(run_cli(["photos", "locate", "--index", tmp_path / "idx", q,
                                    "--map", tmp_path / "map", "--json"]).stdout)  # fmt: skip
        remembered = json.loads(run_cli(["photos", "locate", "--index", tmp_path / "idx", q,
                                         "--json"]).stdout)  # fmt: skip
        if given["status"] == "ok":
            assert "anchor" in remembered["details"]
            assert (remembered["lat"], remembered["lon"]) == (given["lat"], given["lon"])
            break

    # the query's own phone fix as one more tag (anchor_query_gps; its EXIF has none here)
    from geosense.photos.locate import PhotoConfig, geotag_photo

    qfix = json.loads((tmp_path / "ds" / "queries.jsonl").read_text().splitlines()[0])["gps"]
    q0 = tmp_path / "ds" / "queries" / "q00000.jpg"
    fix = (qfix["lat"], qfix["lon"], 7.0)
    with_fix = geotag_photo(tmp_path / "idx", q0, config=PhotoConfig(anchor_query_gps=True),
                            lmap=tmp_path / "map", query_gps=fix)  # fmt: skip
    without = geotag_photo(tmp_path / "idx", q0, lmap=tmp_path / "map", query_gps=fix)
    no_exif = geotag_photo(tmp_path / "idx", q0, config=PhotoConfig(anchor_query_gps=True),
                           lmap=tmp_path / "map")  # fmt: skip
    if with_fix.ok:
        assert with_fix.details["query_gps"] == {"accuracy_m": 7.0}
        assert "query_gps" not in without.details and "query_gps" not in no_exif.details
        assert (no_exif.lat, no_exif.lon) == (without.lat, without.lon)

    from geosense.geo import LocalFrame
    from geosense.maps import Buildings, LandmarkMap, object_array

    ring = np.array([[0.0, 0.0], [10, 0], [10, 10], [0, 10], [0, 0]])
    far = LandmarkMap.from_arrays(
        frame=LocalFrame(48.137, 11.575), ids=["node/1"], names=["Cafe"],
        xy=np.array([[5.0, 20.0]]), facing_deg=np.array([0.0]), range_m=np.array([30.0]),
        buildings=Buildings(object_array(["way/1"]), [ring], np.array([np.nan]),
                            np.array([np.nan])),
    )  # fmt: skip
    far.save(tmp_path / "farmap")
    ok_q = next(
        tmp_path / "ds" / "queries" / f"q{k:05d}.jpg"
        for k in range(3)
        if json.loads(run_cli(["photos", "locate", "--index", tmp_path / "idx",
                               tmp_path / "ds" / "queries" / f"q{k:05d}.jpg", "--json"]).stdout)[
            "status"] == "ok"
    )  # fmt: skip
    res = run_cli(["photos", "locate", "--index", tmp_path / "idx", ok_q, "--map",
                   tmp_path / "farmap"])  # fmt: skip
    assert_user_error(res, contains="does not cover the scene")


def test_height_scale_prior_holds_the_scale_of_a_straight_street():
    """One straight frontage fits any scale along it: without a prior the tags (40 m) pick the
    scale; the camera height's prior (here exact) holds it within a few per cent, and the
    cost reports its own term."""
    from dataclasses import replace

    wall = [rect(-40, 6, 40, 20)]
    cams = np.array([[-15.0, 0], [-8, 1], [-2, -1], [4, 0.5], [10, -0.5], [16, 1]])
    off, on = [], []
    for trial in range(4):
        r = np.random.default_rng(40 + trial)
        geom, tags, rings, _ = scene(wall, cams, r, tag_sigma_m=40.0)
        geom = replace(geom, height_scale=TRUE.scale)
        cams_m = to_model(cams)
        a = guess(8.0, 1.6, (15.0, -10.0))
        kw = dict(tag_model_xy=cams_m, tag_xy=tags, tag_sigma_m=np.full(len(cams), 40.0),
                  amigo=a, rings=rings)  # fmt: skip
        base = anchor_scene(geom, settings=AnchorSettings(compass=False), **kw)
        prior = anchor_scene(
            geom, settings=AnchorSettings(compass=False, height_scale_sigma=0.03), **kw
        )
        assert prior.best is not None and "scale" in prior.best.terms
        assert base.best is not None and "scale" not in base.best.terms
        off.append(abs(base.best.scale / TRUE.scale - 1.0))
        on.append(abs(prior.best.scale / TRUE.scale - 1.0))
    assert np.median(on) < 0.05, on
    assert np.median(on) <= np.median(off), (on, off)


def _street_reconstruction():
    """A real pycolmap model: four cameras on a street (y = 0, looking north, +z) and points
    on a wall 8 units north of them, each seen by every camera (model frame: x east, y down,
    z north, so the levelled frame has the wall at +8 along one horizontal axis)."""
    import pycolmap

    rec = pycolmap.Reconstruction()
    cam = pycolmap.Camera.create_from_model_id(1, pycolmap.CameraModelId.SIMPLE_PINHOLE,
                                               500.0, 640, 480)  # fmt: skip
    rec.add_camera_with_trivial_rig(cam)
    wall = np.array([[x, -h, 8.0] for x in np.linspace(-4, 4, 9) for h in (0.5, 1.5, 2.5)])
    cams = [np.array([x, 0.0, 0.0]) for x in (-3.0, -1.0, 1.0, 3.0)]
    for i, c in enumerate(cams):
        im = pycolmap.Image(name=f"c{i}.jpg", camera_id=1, image_id=i + 1)
        im.points2D = pycolmap.Point2DList([pycolmap.Point2D(np.array([320.0, 240.0]))
                                            for _ in wall])  # fmt: skip
        rec.add_image_with_trivial_frame(im, pycolmap.Rigid3d(pycolmap.Rotation3d(np.eye(3)), -c))
    for k, p in enumerate(wall):
        track = pycolmap.Track()
        for i in range(len(cams)):
            track.add_element(i + 1, k)
        rec.add_point3D(p, track)
    return rec, wall, cams


def test_sight_samples_lie_between_each_camera_and_what_it_sees():
    """``sight_samples`` adds free-space points on every camera -> observed point segment of
    a real pycolmap model, strictly between the two, and nothing when off."""
    from geosense.photos.anchor import scene_geometry, sight_lines
    from geosense.photos.sfm import SceneModel

    rec, wall, cams = _street_reconstruction()
    sc = SceneModel.from_reconstruction(rec, [f"c{i}.jpg" for i in range(len(cams))])
    pts = list(rec.points3D.values())
    lines = sight_lines(sc, pts, sc.level(np.array([p.xyz for p in pts])))
    assert lines.shape == (len(wall) * len(cams), 2, 2)
    rng = np.random.default_rng(0)
    st = AnchorSettings(height_scale=False, max_points=10_000)
    off = scene_geometry(sc, scale=1.0, rng=rng, settings=st)
    from dataclasses import replace

    on = scene_geometry(sc, scale=1.0, rng=rng, settings=replace(st, sight_samples=3))
    assert len(on.free_xy) - len(off.free_xy) == 3 * len(lines)
    # levelled: the cameras on one line, the wall 8 units away along the other axis
    cam_xy = sc.level(np.array(cams))[:, :2]
    wall_xy = sc.level(wall)[:, :2]
    axis = (wall_xy.mean(0) - cam_xy.mean(0)) / np.linalg.norm(wall_xy.mean(0) - cam_xy.mean(0))
    depth = (on.free_xy[len(off.free_xy) :] - cam_xy.mean(0)) @ axis
    assert depth.min() > 0.5 and depth.max() < 7.5
    assert sorted(np.unique(depth.round(6)).tolist()) == [2.0, 4.0, 6.0]


def test_lines_of_sight_reject_a_zoomed_model_seen_through_a_building():
    """A small building (B1) in front of a long one (B2): the model sees B1's face. Zoomed
    2.5x, its points land on B2's face with the cameras still in the street, which facades
    and camera positions cannot tell apart; the lines of sight then cross B1."""
    from dataclasses import replace

    b1, b2 = rect(-10, 8, 10, 14), rect(-60, 20, 60, 40)
    rng = np.random.default_rng(7)
    cams = np.c_[np.linspace(-9, 9, 8), rng.uniform(-1, 1, 8)]
    fac = np.c_[rng.uniform(-9.5, 9.5, 300), np.full(300, 8.0) + rng.normal(0, 0.2, 300)]
    t = np.array([0.25, 0.5, 0.75])
    pick = rng.choice(len(fac), 150)
    a, b = cams[rng.integers(0, len(cams), 150)], fac[pick]
    sight = (a[:, None] + t[None, :, None] * (b - a)[:, None]).reshape(-1, 2)
    base = SceneGeometry(ref_xy=to_model(cams).mean(axis=0), facade_xy=to_model(fac),
                         free_xy=to_model(cams))  # fmt: skip
    tags = cams + rng.normal(0, 30.0, cams.shape)
    kw = dict(tag_model_xy=to_model(cams), tag_xy=tags, tag_sigma_m=np.full(len(cams), 30.0),
              amigo=guess(0.0, 1.6, (0.0, 0.0)), rings=[b1, b2],
              settings=AnchorSettings(compass=False, allow_reflection=False))  # fmt: skip
    with_sight = replace(base, free_xy=np.vstack([to_model(cams), to_model(sight)]))
    res = anchor_scene(with_sight, **kw)
    assert res.best is not None
    # B1's face alone leaves the scale free within its width, not up to B2's face (2.5x)
    assert res.best.scale < 1.5 * TRUE.scale, res.best
    # the zoomed placement: facades on B2, cameras in the street, costs more only with sight
    from geosense.photos.anchor import _Problem, outline_raster

    zoom = 2.5
    c = TRUE.apply(base.ref_xy)
    fine = outline_raster([b1, b2], c, 120.0, 0.5, 3.0)
    for geom, more in ((base, False), (with_sight, True)):
        pb = _Problem(geom, kw["tag_model_xy"], tags, kw["tag_sigma_m"], kw["settings"])
        h_true = pb.exact(TRUE.rotation_deg, TRUE.scale, False, c, fine)
        h_zoom = pb.exact(TRUE.rotation_deg, TRUE.scale * zoom, False, c, fine)
        assert h_true.terms["free"] < 0.05, h_true.terms
        # both fit a facade (the zoomed one B2's); only lines of sight see B1 in the way
        assert h_zoom.terms["facade"] < 0.1 * kw["settings"].w_facade, h_zoom.terms
        assert (h_zoom.terms["free"] > 1.0) == more, h_zoom.terms


def test_pruned_coarse_search_gives_the_full_search_answer(monkeypatch):
    """The coarse search skips the (mirror, rotation) pairs whose lower bound (compass + the
    tags' floor) exceeds the refinement's sixth seed: the answer must be the one of the
    search over every pair, bit for bit, while fewer pairs are searched."""
    import geosense.photos.anchor as anchor_mod

    real = anchor_mod._coarse_search
    counts: dict[str, int] = {}

    def run(keep_all: bool, geom, kw, settings):
        def spy(*a, **k):
            if keep_all:
                k = {**k, "keep": 0}
                a = a[:7]
            out = real(*a, **k)
            counts["all" if keep_all else "pruned"] = len(out)
            return out

        monkeypatch.setattr(anchor_mod, "_coarse_search", spy)
        return anchor_scene(geom, **kw, settings=settings)

    rng = np.random.default_rng(5)
    block = [rect(-8, -8, 8, 8)]
    ang = np.radians(np.arange(0, 360, 45) + 10)
    cams = np.column_stack([15 * np.cos(ang), 15 * np.sin(ang)])
    _, tags, rings, headings = scene(block, cams, rng, tag_sigma_m=60.0, map_offset_m=0.5)
    noisy = (headings + rng.normal(0, 15.0, len(headings))) % 360
    geom, *_ = scene(block, cams, np.random.default_rng(5), tag_sigma_m=60.0,
                     map_offset_m=0.5, compass=noisy)  # fmt: skip
    kw = dict(tag_model_xy=to_model(cams), tag_xy=tags, tag_sigma_m=np.full(len(cams), 60.0),
              amigo=guess(70.0, 1.3, (8.0, -6.0)), rings=rings)  # fmt: skip
    full = run(True, geom, kw, AnchorSettings())
    pruned = run(False, geom, kw, AnchorSettings())
    assert pruned.status == full.status == "anchored"
    assert pruned.to_dict() == full.to_dict()
    assert pruned.sim == full.sim
    assert pruned.anchors == full.anchors
    assert counts["pruned"] < 0.7 * counts["all"], counts


def test_tags_weight_scales_the_tags_term_and_their_pull():
    """``w_tags`` multiplies the tags' NLL (checked by hand at the answer), and a heavier
    weight pulls the anchored cameras towards their tags."""
    buildings, cams = street_corner()
    geom, tags, rings, _ = scene(buildings, cams, np.random.default_rng(5), tag_sigma_m=20.0)
    cams_m = to_model(cams)
    a = amigo(cams_m, tags, 20.0)
    sig = np.full(10, 20.0)
    pull = {}
    for w in (1.0, 20.0):
        st = AnchorSettings(compass=False, w_tags=w)
        res = anchor_scene(geom, tag_model_xy=cams_m, tag_xy=tags, tag_sigma_m=sig, amigo=a,
                           rings=rings, settings=st)  # fmt: skip
        assert res.best is not None
        A, c = res.best.linear(), res.best.centre_xy
        placed = (cams_m - geom.ref_xy) @ A.T + c
        by_hand = 0.5 * float((((placed - tags) / sig[:, None]) ** 2).sum())
        assert res.best.terms["tags"] == pytest.approx(w * by_hand, rel=1e-6)
        pull[w] = float(np.linalg.norm(placed.mean(axis=0) - tags.mean(axis=0)))
    assert pull[20.0] < pull[1.0]


@pytest.mark.parametrize(
    ("key", "value"),
    [("anchor_tags_weight", 0.0), ("anchor_tags_weight", 50.0), ("anchor_facade_trunc_m", 0.1)],
)
def test_anchor_weight_settings_out_of_range_are_input_errors(key, value):
    from geosense.config import load
    from geosense.errors import InputError
    from geosense.photos.config import PhotoConfig

    with pytest.raises(InputError, match=key):
        load(PhotoConfig, {key: value})


def test_signs_term_skips_only_candidates_that_cannot_lower_it():
    """The signs' term evaluates only the candidates that face the reading camera and whose
    text costs less than the cap (the others cost the cap at least): at single centres and
    on the coarse search's grid (:meth:`signs_grid`) it equals, bit for bit, the term over
    every candidate (invisible ones at infinity, each group capped), on random pins with
    unknown facings, groups with no visible candidate and texts costlier than the cap."""
    from geosense.photos.anchor import _Problem, sign_offset_nll
    from geosense.photos.sign_anchors import SignPins
    from geosense.signs.association import visible

    rng = np.random.default_rng(11)
    s = AnchorSettings()
    g = 7
    k = rng.integers(1, 6, size=g)
    cand = tuple(rng.uniform(-40, 40, size=(n, 2)) for n in k)
    nll = tuple(rng.uniform(0.0, 1.5 * s.sign_cap_nll, size=n) for n in k)
    fac = tuple(np.where(rng.random(n) < 0.3, np.nan, rng.uniform(0, 360, n)) for n in k)
    pins = SignPins(
        tuple(f"w{i}" for i in range(g)), rng.uniform(-5, 5, (g, 2)), rng.uniform(-5, 5, (g, 2)),
        np.ones(g, dtype=np.intp), cand, nll, fac, tuple(("",) * n for n in k),
        tuple(("",) * n for n in k), n_words=g,
    )  # fmt: skip
    geom = SceneGeometry(np.zeros(2), np.zeros((0, 2)), np.zeros((1, 2)), signs=pins)
    pb = _Problem(geom, np.zeros((1, 2)), np.zeros((1, 2)), np.ones(1), s)
    assert 0 < pb.cand_useful.sum() < len(pb.cand_useful)

    def every(A, c):  # every candidate, as the term was written before the skip
        d = pins.model_xy - pins.cam_xy
        d = d @ A.T
        bearing = np.degrees(np.arctan2(d[:, 0], d[:, 1])) % 360.0
        group = np.repeat(np.arange(g), k)
        vis = visible(np.concatenate(fac) - bearing[group], 0.0, s.sign_view_limit_deg)
        base = np.vstack(cand) - (pins.model_xy @ A.T)[group]
        d2 = ((c[..., None, :] - base) ** 2).sum(axis=-1)
        full = np.where(vis, sign_offset_nll(d2, s) + np.concatenate(nll), np.inf)
        per = np.minimum.reduceat(full, np.r_[0, np.cumsum(k)[:-1]], axis=-1)
        return s.w_sign * np.minimum(per, s.sign_cap_nll).sum(axis=-1)

    off = (np.arange(21) - 10) * 2.0
    c0 = np.array([3.0, -4.0])
    oy, ox = np.meshgrid(off, off, indexing="ij")
    centres = np.stack([ox + c0[0], oy + c0[1]], axis=-1)
    for th, sc, f in [(0.0, 1.0, False), (37.0, 2.3, True), (250.0, 0.7, False)]:
        A = _linear_of(th, sc, f)
        want = every(A, centres)
        assert np.array_equal(pb.signs_grid(A, off, c0), want)
        assert np.array_equal(pb.signs_nll(A, centres), want)
        c = rng.uniform(-20, 20, 2)
        assert pb.signs_nll(A, c) == every(A, c)
        assert (want < s.sign_cap_nll * g).any()  # some groups are pinned somewhere


def _linear_of(theta_deg, scale, reflect):
    from geosense.photos.anchor import _linear

    return _linear(math.radians(theta_deg), scale, reflect)

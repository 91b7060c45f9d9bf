"""Renderer geometry: signs appear where the pinhole model puts them; occluded signs vanish."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sim_synthetic import single_building_map, street_map

from geosense.errors import InputError
from geosense.geo import angle_diff_deg, bearing_deg
from geosense.sim.map_error import OFF
from geosense.sim.render import Camera, RenderConfig, render
from geosense.sim.world import WorldConfig, build_world

# the exact world (no map errors): these tests check the renderer's geometry against the map
CLEAN = WorldConfig(p_no_sign=0.0, p_distractor=0.0, p_house_number=0.0, map_error=OFF)


@pytest.fixture(scope="module")
def world():
    return build_world(single_building_map(), seed=3, config=CLEAN)


@pytest.mark.parametrize(
    ("x", "y", "heading"), [(0.0, 0.0, 0.0), (4.0, 2.0, 15.0), (-6.0, 5.0, 30.0)]
)
def test_sign_appears_at_predicted_column(world, x, y, heading):
    cam = Camera(x, y, heading % 360, width=480, height=360)
    fr = render(world, cam)
    signs = [v for v in fr.visible if v.kind == "sign"]
    assert len(signs) == 1
    v = signs[0]
    c = world.decals.centre_xy[v.decal]
    b = float(bearing_deg([x, y], c))
    col = cam.width / 2 + cam.focal_px * math.tan(math.radians(float(angle_diff_deg(b, heading))))
    assert v.box[0] < col < v.box[2]
    # the box is the projection of the board's corners (to a pixel)
    dc = world.decals
    wl = dc.wall[v.decal]
    e = (world.p1[wl] - world.p0[wl]) / world.length[wl]
    a = world.p0[wl] + e * (dc.u0[v.decal] - world.u0[wl])
    b2 = world.p0[wl] + e * (dc.u1[v.decal] - world.u0[wl])
    z0, z1 = dc.v0[v.decal], dc.v1[v.decal]
    uv, _ = cam.project(np.array([[*a, z0], [*b2, z0], [*a, z1], [*b2, z1]]))
    expect = [uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max()]
    assert np.allclose(v.box, expect, atol=1.5), (v.box, expect)
    if heading == 0.0 and x == 0.0:  # straight ahead: centred column
        assert abs((v.box[0] + v.box[2]) / 2 - col) < 1.0
    assert abs(v.true_bearing_deg - b) < 1e-6
    assert v.distance_m == pytest.approx(float(np.hypot(*(c - [x, y]))))
    # the sign's pixels really differ from the bare wall there
    bare = render(world, cam, RenderConfig(draw_decals=False))
    x0, y0, x1, y1 = v.box
    diff = np.abs(fr.image[y0:y1, x0:x1].astype(int) - bare.image[y0:y1, x0:x1]).mean()
    assert diff > 10


def test_pitch_and_roll_match_projection(world):
    cam = Camera(2.0, 1.0, 5.0, pitch_deg=4.0, roll_deg=3.0, width=480, height=360)
    fr = render(world, cam)
    (v,) = [v for v in fr.visible if v.kind == "sign"]
    dc = world.decals
    cxy = dc.centre_xy[v.decal]
    uv, z = cam.project(np.array([[cxy[0], cxy[1], dc.centre_z[v.decal]]]))
    assert z[0] > 0
    mid = np.array([(v.box[0] + v.box[2]) / 2, (v.box[1] + v.box[3]) / 2])
    assert np.all(np.abs(mid - uv[0]) < 2.5), (mid, uv[0])
    # pitching up moves the sign down in the image
    flat = render(world, Camera(2.0, 1.0, 5.0, width=480, height=360))
    (vf,) = [v for v in flat.visible if v.kind == "sign"]
    assert v.box[1] > vf.box[1] + 10


def test_occluded_sign_absent_from_truth_and_image():
    w_open = build_world(single_building_map(occluder=False), seed=3, config=CLEAN)
    w_occ = build_world(single_building_map(occluder=True), seed=3, config=CLEAN)
    cam = Camera(0.0, 0.0, 0.0, width=480, height=360)
    open_fr = render(w_open, cam)
    assert any(v.text == "Cafe Java" for v in open_fr.visible)
    occ = render(w_occ, cam)
    assert not any(v.text == "Cafe Java" for v in occ.visible)
    assert not np.any(occ.decal_ids >= 0)
    # where the sign was, the image now shows the occluder, identical with or without decals
    (v,) = [v for v in open_fr.visible if v.text == "Cafe Java"]
    x0, y0, x1, y1 = v.box
    bare = render(w_occ, cam, RenderConfig(draw_decals=False))
    assert np.array_equal(occ.image[y0:y1, x0:x1], bare.image[y0:y1, x0:x1])


def test_sign_seen_from_behind_the_building_is_not_visible(world):
    cam = Camera(0.0, 45.0, 180.0, width=320, height=240)  # north of the building, looking south
    fr = render(world, cam)
    assert fr.visible == []


def test_sky_above_ground_below_and_determinism():
    w = build_world(street_map(), seed=1)
    cam = Camera(0.0, 0.0, 90.0, width=320, height=240)
    a, b = render(w, cam).image, render(w, cam).image
    assert np.array_equal(a, b)
    # looking down the street: sky at the top centre (blue dominates), ground at the bottom
    top = a[2, 150:170].astype(int).mean(0)
    assert top[2] > top[0] + 20
    bottom = a[-3, 150:170].astype(int).mean(0)
    assert abs(bottom[2] - bottom[0]) < 30


def test_camera_validation():
    with pytest.raises(InputError):
        Camera(0, 0, 0, hfov_deg=0.0)
    with pytest.raises(InputError):
        Camera(0, 0, float("nan"))

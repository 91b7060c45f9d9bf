"""World construction: heights, frontage blocks, signs, distractors, fonts, textures."""

from __future__ import annotations

import numpy as np
import pytest
from sim_synthetic import FRAME, street_map

from geosense.errors import InputError
from geosense.maps import LandmarkMap
from geosense.sim import fonts, textures
from geosense.sim.map_error import OFF
from geosense.sim.world import WorldConfig, abbreviate, build_world

EXACT = WorldConfig(map_error=OFF)
"""The world built exactly from the map (the map-error model has its own tests)."""


def test_heights_from_tags_levels_or_random():
    m = street_map()
    w = build_world(m, seed=0, config=EXACT)
    assert w.height_m[0] == 15.0  # height tag
    assert w.height_m[1] == 12.0  # 4 levels x 3 m
    lo, hi = WorldConfig().random_height_m
    rest = w.height_m[2 : len(m.buildings)]
    assert np.all((rest >= lo) & (rest <= hi)) and len(np.unique(rest)) > 3


def test_frontage_blocks_where_no_building_is_mapped():
    w = build_world(street_map(with_south=False), seed=0)
    syn = np.flatnonzero(w.synthetic)
    assert len(syn) >= 6
    walls = np.isin(w.building, syn)
    mids = (w.p0[walls] + w.p1[walls]) / 2
    assert np.all(mids[:, 1] < 0)  # all on the empty south side
    # the street-facing walls of the blocks sit half the width plus the sidewalk from the centre
    front = walls & w.street_facing
    ys = ((w.p0[front] + w.p1[front]) / 2)[:, 1]
    assert np.allclose(ys, -(5.0 + WorldConfig().sidewalk_m))
    assert not build_world(street_map(), seed=0).synthetic.any()


def test_signs_face_the_street_and_fraction_without_sign():
    names = [f"Shop {i}" for i in range(400)]
    rings = [
        np.array([[x, 8], [x + 4.8, 8], [x + 4.8, 20], [x, 20], [x, 8]], float)
        for x in np.arange(-1000, 1000, 5.0)
    ]
    from geosense.maps import Buildings, Streets, _obj

    b = Buildings(
        _obj([f"way/{i}" for i in range(len(rings))]),
        rings,
        np.full(len(rings), 15.0),
        np.full(len(rings), np.nan),
    )
    st = Streets(
        _obj(["way/1"]),
        _obj(["Lange Straße"]),
        _obj(["residential"]),
        np.array([8.0]),
        [np.array([[-1010.0, 0.0], [1010.0, 0.0]])],
    )
    xy = np.stack([np.arange(-1000, 1000, 5.0) + 2.4, np.full(400, 9.0)], 1)
    m = LandmarkMap.from_arrays(
        frame=FRAME,
        ids=[f"node/{i}" for i in range(400)],
        names=names,
        xy=xy,
        facing_deg=np.full(400, 180.0),
        range_m=np.full(400, 40.0),
        streets=st,
        buildings=b,
    )
    w = build_world(m, seed=5, config=WorldConfig(p_upper=0, p_abbrev=0, map_error=OFF))
    dc = w.decals
    signs = np.flatnonzero(dc.kinds == "sign")
    frac_without = 1 - len(signs) / len(m)
    assert 0.12 < frac_without < 0.30
    assert np.allclose(w.normal[dc.wall[signs]], [0, -1])  # on the south wall, facing the street
    assert all(dc.texts[i] == m.names[dc.landmark_index[i]] for i in signs)
    lo, hi = WorldConfig().letter_m
    assert np.all((dc.letter_m[signs] >= lo - 1e-9) & (dc.letter_m[signs] <= hi + 1e-9))
    assert len(np.unique(dc.font[signs])) >= 10  # varied real fonts
    kinds = set(dc.kinds)
    assert {"distractor", "house_number"} <= kinds
    assert all(dc.landmark_ids[i] is None for i in np.flatnonzero(dc.kinds == "distractor"))


def test_sign_text_variants():
    assert abbreviate("Foto Kellner GmbH") == "Foto Kellner"
    m = street_map()
    w = build_world(m, seed=0, config=WorldConfig(p_no_sign=0, p_upper=1.0))
    shown = [t for t, k in zip(w.decals.texts, w.decals.kinds, strict=True) if k == "sign"]
    assert shown and all(t == t.upper() for t in shown)


def test_facade_textures_distinct_and_stable():
    a = textures.facade_texture(1, np.array([12.0]), 10.0)
    b = textures.facade_texture(1, np.array([12.0]), 10.0)
    c = textures.facade_texture(2, np.array([12.0]), 10.0)
    assert np.array_equal(a, b)
    assert np.abs(a.astype(int) - c).mean() > 10
    # high-frequency detail for local features: strong gradients in many places
    g = np.abs(np.diff(a.astype(float).mean(2), axis=1))
    assert (g > 8).mean() > 0.01


def test_no_fonts_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setenv("GEOSENSE_FONT_DIR", str(tmp_path))
    fonts.sign_fonts.cache_clear()
    try:
        with pytest.raises(InputError, match="fonts-dejavu-core"):
            build_world(street_map(), seed=0)
    finally:
        monkeypatch.delenv("GEOSENSE_FONT_DIR")
        fonts.sign_fonts.cache_clear()
    assert len(fonts.sign_fonts()) >= 4


def test_world_config_rejects_unknown_keys():
    with pytest.raises(InputError, match="bogus"):
        WorldConfig.from_dict({"bogus": 1})


def test_poles_are_thin_occluders_without_signs():
    from geosense.geo import bearing_deg
    from geosense.sim.render import Camera, render

    w = build_world(street_map(), seed=0)
    poles = np.flatnonzero(w.pole)
    assert len(poles) >= 2
    assert not np.any(w.pole[w.building[w.decals.wall]])  # nothing is mounted on a pole
    b = int(poles[0])
    ring = w.p0[w.building == b]
    c = ring.mean(0)
    assert np.ptp(ring[:, 0]) == pytest.approx(0.2) and np.ptp(ring[:, 1]) == pytest.approx(0.2)
    cam_xy = c + np.array([0.0, -4.0 * np.sign(c[1])])
    h = float(bearing_deg(cam_xy, c))
    dist, wall = w.cast(cam_xy, np.array([h]))
    assert w.building[wall[0]] == b and dist[0] == pytest.approx(3.9, abs=0.05)
    fr = render(w, Camera(float(cam_xy[0]), float(cam_xy[1]), h, width=160, height=120))
    px = fr.image[60, 78:82].astype(int).mean(0)  # at camera height, straight ahead
    assert px.max() < 110 and np.ptp(px) < 25  # the post's dark grey, not a facade

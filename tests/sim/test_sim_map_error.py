"""The world is not the map: outline offsets and jogs, buildings only in the world or only in
the map, signs on the owner's frontage, on corner facades and on blade boards."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from sim_synthetic import FRAME, box, street_map

from geosense.errors import InputError
from geosense.geo import angle_diff_deg, bearing_deg
from geosense.maps import Buildings, LandmarkMap, Streets, _obj
from geosense.sim.map_error import OFF, MapErrorConfig, offset_field, world_outlines
from geosense.sim.render import Camera, render
from geosense.sim.scenarios import world_signs
from geosense.sim.world import WorldConfig, build_world

QUIET = dict(p_no_sign=0.0, p_distractor=0.0, p_house_number=0.0, pole_spacing_m=0.0)
"""Only the landmarks' signs, no posts: nothing random in the way of the geometry."""


def _errors(**kw: float) -> MapErrorConfig:
    base = dict(p_map_only=0.0, p_world_only=0.0, p_jog=0.0, p_blade=0.0, p_corner_secondary=0.0)
    base.update(p_corner_both=0.0, sign_shift_sigma_m=0.0)
    base.update(kw)
    return MapErrorConfig(**base)  # type: ignore[arg-type]


def _map(rings, ids, names, xy, facing, streets) -> LandmarkMap:
    nb = len(rings)
    b = Buildings(
        _obj([f"way/{i}" for i in range(nb)]), rings, np.full(nb, 12.0), np.full(nb, np.nan)
    )
    st = Streets(
        _obj([f"way/{900 + k}" for k in range(len(streets))]),
        _obj([f"Street {k}" for k in range(len(streets))]),
        _obj(["residential"] * len(streets)),
        np.full(len(streets), 8.0),
        [np.asarray(s, float) for s in streets],
    )
    return LandmarkMap.from_arrays(
        frame=FRAME, ids=ids, names=names, xy=np.asarray(xy, float),
        facing_deg=np.asarray(facing, float), range_m=np.full(len(ids), 40.0),
        streets=st, buildings=b,
    )  # fmt: skip


def row_map(n: int = 120, width_m: float = 12.0) -> LandmarkMap:
    """``n`` buildings ``width_m`` wide along a long east-west street, one shop each."""
    xs = np.arange(n) * (width_m + 1.0) - n * (width_m + 1.0) / 2
    rings = [box(x, 8, x + width_m, 20) for x in xs]
    return _map(
        rings, [f"node/{i}" for i in range(n)], [f"Shop {i}" for i in range(n)],
        [[x + width_m / 2, 10.0] for x in xs], [180.0] * n,
        [[[xs[0] - 20, 0.0], [xs[-1] + 40, 0.0]]],
    )  # fmt: skip


def corner_map() -> LandmarkMap:
    """A corner building (5..30, 5..30) at the crossing of an east-west street (y = 0) and a
    north-south street (x = 0); its shop's node is near the south wall, 5 m from the west wall,
    facing south."""
    return _map(
        [box(5, 5, 30, 30)], ["node/1"], ["Eckladen"], [[10.0, 7.0]], [180.0],
        [[[-60.0, 0.0], [60.0, 0.0]], [[0.0, -60.0], [0.0, 60.0]]],
    )  # fmt: skip


def test_off_is_the_exact_world_and_on_differs():
    m = street_map()
    exact = build_world(m, seed=2, config=WorldConfig(map_error=OFF))
    preset = build_world(m, seed=2, config=WorldConfig.presets()["as_map"])
    assert np.array_equal(exact.p0, preset.p0) and exact.decals.texts == preset.decals.texts
    ring0 = np.asarray(m.buildings.rings[0])[:-1]
    assert np.allclose(np.sort(exact.p0[exact.building == 0], 0), np.sort(ring0, 0))
    moved = build_world(m, seed=2)
    assert moved.config.map_error.enabled and not np.array_equal(moved.p0, exact.p0)


def test_offset_field_is_smooth_and_bounded():
    xy = np.random.default_rng(3).uniform(-1500, 1500, (2000, 2))
    v = offset_field(xy, MapErrorConfig(), np.random.default_rng(9))
    mag = np.hypot(*v.T)
    assert mag.min() >= 1.0 - 1e-9 and mag.max() <= 3.0 + 1e-9
    assert mag.max() - mag.min() > 1.0  # the magnitude really varies over 3 km
    near = offset_field(xy + np.array([2.0, 0.0]), MapErrorConfig(), np.random.default_rng(9))
    assert np.percentile(np.hypot(*(near - v).T), 99) < 0.1  # 2 m apart: nearly the same


def test_outlines_offset_jogged_and_dropped():
    m = row_map(400)
    cfg = MapErrorConfig()
    wo = world_outlines(m.buildings.rings, m.streets.lines, cfg, np.random.default_rng(0))
    assert 2 <= len(wo.map_only) <= 25  # 3% of 400 (binomial)
    assert len(wo.rings) + len(wo.map_only) == 400
    assert sorted(set(wo.map_index) | set(wo.map_only)) == list(range(400))
    shift = np.hypot(*wo.shift_xy.T)
    assert np.mean((shift > 0.4) & (shift < 3.6)) > 0.95  # 1-3 m field + 0.3 m jitter
    assert 0.2 < wo.jogged.mean() < 0.4  # p_jog 0.3; every building has a 12 m street edge
    for ring, b, jog in zip(wo.rings, wo.map_index, wo.jogged, strict=True):
        world, mapped = shapely.Polygon(ring), shapely.Polygon(m.buildings.rings[b])
        assert world.is_valid
        far = world.hausdorff_distance(mapped)
        assert far < 3.6 + (3.2 if jog else 0.0) + 0.3  # offset + jog depth + rotation


def test_buildings_only_in_the_world_stand_clear():
    m = row_map(400)
    w = build_world(m, seed=1, config=WorldConfig(**QUIET))
    new = np.flatnonzero(w.unmapped)
    assert 1 <= len(new) <= round(0.03 * 400)  # up to 3%, where there is room
    assert len(w.map_only) >= 1 and not np.any(np.isin(w.map_only, w.map_index))
    ground = np.flatnonzero(~w.blade)
    polys = {int(b): shapely.Polygon(w.p0[w.building == b]) for b in ground}
    carriageway = shapely.buffer(shapely.LineString(m.streets.lines[0]), 4.0)
    for b in new.tolist():
        assert not polys[b].intersects(carriageway)
        assert all(polys[b].distance(q) >= 2.0 - 1e-6 for o, q in polys.items() if o != b)


def test_corner_sign_on_the_other_street():
    m = corner_map()
    for both, expect in ((0.0, {"corner"}), (1.0, {"facade", "corner"})):
        err = _errors(p_corner_secondary=1.0 - both, p_corner_both=both)
        w = build_world(m, seed=0, config=WorldConfig(**QUIET, map_error=err))
        dc = w.decals
        signs = np.flatnonzero(dc.kinds == "sign")
        assert set(dc.mount[signs]) == expect
        normals = bearing_deg([0, 0], w.normal[dc.wall[signs]])
        by_mount = dict(zip(dc.mount[signs], normals, strict=True))
        assert abs(float(angle_diff_deg(by_mount["corner"], 270.0))) < 5  # faces x = 0 street
        if both:
            assert abs(float(angle_diff_deg(by_mount["facade"], 180.0))) < 5
    exact = build_world(m, seed=0, config=WorldConfig(**QUIET, map_error=OFF))
    assert set(exact.decals.mount) == {"facade"}


def test_owner_frontage_far_from_the_node():
    """A node deep in a 52 m deep building: the sign hangs on its street wall, 40 m away
    (the exact world finds no street wall within 30 m and shows no sign)."""
    m = _map(
        [box(-20, 8, 20, 60)], ["node/7"], ["Hinterhof Laden"], [[0.0, 50.0]], [180.0],
        [[[-60.0, 0.0], [60.0, 0.0]]],
    )  # fmt: skip
    w = build_world(m, seed=0, config=WorldConfig(**QUIET, map_error=_errors()))
    (row,) = world_signs(w)
    assert row["landmark_id"] == "node/7" and row["mount"] == "facade"
    assert 38.0 < row["node_distance_m"] < 46.0
    exact = build_world(m, seed=0, config=WorldConfig(**QUIET, map_error=OFF))
    assert world_signs(exact) == []


@pytest.fixture(scope="module")
def blade_world():
    err = _errors(p_blade=1.0)
    return build_world(street_map(), seed=0, config=WorldConfig(**QUIET, map_error=err))


def test_blade_boards_stick_out_of_the_facade(blade_world):
    w = blade_world
    dc = w.decals
    blades = np.flatnonzero(w.blade)
    assert len(blades) == len(np.unique(dc.board[dc.kinds == "sign"])) == 10
    assert np.all(w.base_m[blades] >= 2.8) and np.all(w.height_m[blades] > w.base_m[blades])
    faces = np.flatnonzero(dc.mount == "blade")
    assert len(faces) == 2 * len(blades)  # the sign on both faces
    nb = bearing_deg([0, 0], w.normal[dc.wall[faces]])
    along = np.minimum(np.abs(angle_diff_deg(nb, 90.0)), np.abs(angle_diff_deg(nb, 270.0)))
    assert np.all(along < 5)  # faces look along the east-west street
    rows = world_signs(w)
    assert all(r["mount"] == "blade" and len(r["facing_deg"]) == 2 for r in rows)
    # a board hangs 0.15 m out of the facade plus half its length: off the wall line y=+-8
    ys = np.abs([r["y_m"] for r in rows])
    assert np.all((ys > 8.0 - 3.5 - 1.6) & (ys < 8.0 + 3.5))


def test_blade_reads_along_the_street_not_face_on(blade_world):
    w = blade_world
    dc = w.decals
    d = int(np.flatnonzero(dc.mount == "blade")[0])
    c = dc.centre_xy[d]
    side = np.sign(c[1])  # the blade's sidewalk side
    along = c + np.array([-9.0, 0.0]) + [0.0, -side * 1.0]
    cam = Camera(*map(float, along), float(bearing_deg(along, c)), width=640, height=480)
    seen = [v for v in render(w, cam).visible if v.text == dc.texts[d]]
    assert seen and seen[0].box[2] - seen[0].box[0] > 20
    front = c + np.array([0.0, -side * 8.0])
    cam = Camera(*map(float, front), float(bearing_deg(front, c)), width=640, height=480)
    edge_on = [v for v in render(w, cam).visible if v.text == dc.texts[d]]
    assert all(v.box[2] - v.box[0] <= 3 for v in edge_on)  # face-on: at most a sliver


def test_blade_hides_nothing_below_it(blade_world):
    w = blade_world
    dc = w.decals
    d = int(np.flatnonzero(dc.mount == "blade")[0])
    b = int(w.building[dc.wall[d]])
    c = dc.centre_xy[d]
    cam_xy = c + np.array([-9.0, -np.sign(c[1]) * 1.0])
    cam = Camera(*map(float, cam_xy), float(bearing_deg(cam_xy, c)), width=640, height=480)
    with_blade = render(w, cam).image
    top = w.height_m[b]
    w.height_m[b] = w.base_m[b]  # a board of no height: as if it were not there
    try:
        without = render(w, cam).image
    finally:
        w.height_m[b] = top
    uv, _ = cam.project(np.array([[c[0], c[1], w.base_m[b]], [c[0], c[1], top]]))
    col = round(float(uv[0, 0]))
    below = slice(int(uv[0, 1]) + 3, 470)
    assert np.array_equal(with_blade[below, col], without[below, col])  # the facade behind
    board = slice(int(uv[1, 1]) + 1, int(uv[0, 1]) - 1)
    assert not np.array_equal(with_blade[board, col], without[board, col])


def test_sign_shift_along_the_wall():
    m = row_map(200)
    node_x = {str(i): x for i, x in zip(m.ids, m.xy[:, 0], strict=True)}
    dx = {}
    for sigma in (0.0, 2.0):
        err = _errors(sign_shift_sigma_m=sigma, shift_m=(0.0, 0.0), shift_jitter_m=0.0)
        err = MapErrorConfig(**{**err.__dict__, "rotation_sigma_deg": 0.0})
        w = build_world(m, seed=4, config=WorldConfig(**QUIET, map_error=err))
        dx[sigma] = np.array([r["x_m"] - node_x[r["landmark_id"]] for r in world_signs(w)])
    assert len(dx[2.0]) > 150
    assert np.abs(dx[0.0]).max() < 0.01  # at the foot of the node
    assert 1.3 < dx[2.0].std() < 2.3  # sigma 2 m, a little less where the wall ends


@pytest.mark.parametrize(
    "bad",
    [{"p_blade": 1.5}, {"shift_m": [3, 1]}, {"p_corner_secondary": 0.7, "p_corner_both": 0.7},
     {"blade_width_m": [0.1, 0.5]}, {"shift_wavelength_m": 0}],
)  # fmt: skip
def test_map_error_config_validation(bad):
    with pytest.raises(InputError):
        WorldConfig.from_dict({"map_error": bad})


def test_a_far_facade_is_no_corner():
    """The other street's facade 15 m from the shop: the shop does not have the corner."""
    m = _map(
        [box(5, 5, 30, 30)], ["node/1"], ["Mitte"], [[20.0, 7.0]], [180.0],
        [[[-60.0, 0.0], [60.0, 0.0]], [[0.0, -60.0], [0.0, 60.0]]],
    )  # fmt: skip
    err = _errors(p_corner_secondary=1.0)
    w = build_world(m, seed=0, config=WorldConfig(**QUIET, map_error=err))
    assert set(w.decals.mount) == {"facade"}

"""The map's geometry as the anchor (issue 14, ``visibility="geometry"``): landmark outlines,
the bearing set they subtend, and the cases the facing veto gets wrong."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from geosense.errors import InputError
from geosense.geo import LocalFrame, bearing_deg
from geosense.maps import Buildings, LandmarkMap, Streets, object_array
from geosense.signs.association import MatchIndex, associate
from geosense.signs.config import SignConfig
from geosense.signs.locate import locate_signs
from geosense.signs.outlines import (
    HOST,
    NEAR,
    NONE,
    OWN,
    STREET,
    edge_feet,
    facade_bearing,
    frontage_for_map,
    frontage_model,
    nearest_bearing,
    outline_bearing,
    outlines_for_map,
    per_class,
)
from geosense.signs.standing import Walkways, log_standing_prior
from geosense.signs.words import clean_readings

FRAME = LocalFrame(48.137, 11.575)
GEOM = SignConfig(visibility="geometry")


def _box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]], float)


def _map(places, boxes, streets=(), areas=()) -> LandmarkMap:
    """``places``: (id, name, x, y, facing_deg); ``boxes``: (id, ring); ``streets``: (way id,
    name, polyline, plate xy, plate facing); ``areas``: (id, ring)."""
    ids = [p[0] for p in places] + [s[0] for s in streets]
    names = [p[1] for p in places] + [s[1] for s in streets]
    xy = [p[2:4] for p in places] + [s[3] for s in streets]
    facing = [p[4] for p in places] + [s[4] for s in streets]
    is_street = [False] * len(places) + [True] * len(streets)
    st = Streets(
        ids=object_array([s[0] for s in streets]),
        names=object_array([s[1] for s in streets]),
        highway=object_array(["residential"] * len(streets)),
        width_m=np.full(len(streets), 8.0),
        lines=[np.asarray(s[2], float) for s in streets],
    )
    nan = np.full(len(boxes), np.nan)
    bd = Buildings(object_array([b[0] for b in boxes]), [b[1] for b in boxes], nan, nan)
    anan = np.full(len(areas), np.nan)
    ar = Buildings(object_array([a[0] for a in areas]), [a[1] for a in areas], anan, anan)
    return LandmarkMap.from_arrays(
        frame=FRAME,
        ids=ids,
        names=names,
        xy=np.asarray(xy, float),
        facing_deg=np.asarray(facing, float),
        range_m=np.full(len(ids), 30.0),
        kinds=["shop=yes"] * len(places) + ["highway=residential"] * len(streets),
        is_street=np.asarray(is_street),
        streets=st,
        buildings=bd,
        areas=ar,
    )


def _readings(m: LandmarkMap, observer, targets):
    """Exact names read at the true bearing from ``observer`` to each target point."""
    return [
        {"text": name, "bearing_deg": float(bearing_deg(observer, np.asarray(xy, float)))}
        for name, xy in targets
    ]


# ------------------------------------------------------------------------- outline_bearing
def test_outline_bearing_is_zero_inside_the_subtended_set_and_the_angle_outside():
    sq = _box(-5.0, 20.0, 5.0, 30.0)[:-1]  # a 10 m building 20 m north, counter-clockwise
    x = np.zeros(2)
    half = math.degrees(math.atan2(5.0, 20.0))  # the nearer corners subtend +-14 deg
    beta = np.radians(np.array([0.0, half - 1.0, 40.0, -40.0 % 360.0, 180.0]))
    r, w, d = outline_bearing(x, sq, beta)
    r = np.degrees(r)
    assert r[0] == 0.0 and r[1] == 0.0
    assert r[2] == pytest.approx(40.0 - half, abs=1e-6)
    assert r[3] == pytest.approx(40.0 - half, abs=1e-6)
    assert r[4] == pytest.approx(180.0 - half, abs=1e-6)
    assert float(np.degrees(w)) == pytest.approx(2 * half, abs=1e-6)
    assert float(d) == pytest.approx(20.0)


def test_outline_bearing_of_a_segment_and_from_inside():
    seg = np.array([[-50.0, 0.0], [50.0, 0.0], [50.0, 0.0]])  # a padded two-point outline
    r, w, d = outline_bearing(np.array([0.0, 10.0]), seg, np.radians(np.array([180.0, 90.0])))
    assert float(r[0]) == 0.0 and float(d) == pytest.approx(10.0)
    assert math.degrees(float(r[1])) == pytest.approx(90.0 - math.degrees(math.atan2(50, 10)))
    sq = _box(0.0, 0.0, 10.0, 10.0)[:-1]
    r, w, d = outline_bearing(np.array([5.0, 5.0]), sq, np.radians(np.array([123.0])))
    assert float(r[0]) == 0.0 and float(w) == pytest.approx(2 * math.pi) and float(d) == 0.0


# ---------------------------------------------------------------------------- outlines
def test_outlines_come_from_own_areas_host_buildings_and_street_spans():
    m = _map(
        places=[
            ("node/1", "Corner Shop", 10.0, 2.0, 180.0),  # inside way/100
            ("way/100", "Big House", 10.0, 0.0, 180.0),  # the building itself
            ("way/200", "Green Park", 60.0, -20.0, 0.0),  # an area that is no building
            ("node/3", "Kiosk", 60.0, 60.0, 0.0),  # on no building
        ],
        boxes=[("way/100", _box(0, 0, 20, 20))],
        streets=[("way/10", "Long Street", [[-100, -6], [100, -6]], [-100, -10], 0.0)],
        areas=[("way/200", _box(40, -60, 80, -20))],
    )
    ol = outlines_for_map(m)
    assert ol is outlines_for_map(m)  # cached per map
    assert ol.source.tolist() == [HOST, OWN, OWN, NONE, STREET]
    assert ol.has_outline.tolist() == [True, True, True, False, True]
    assert ol.n_vertices.tolist() == [4, 4, 4, 1, 2]
    np.testing.assert_allclose(ol.vertices[0, :4], _box(0, 0, 20, 20)[:4])  # ccw from (0, 0)
    np.testing.assert_allclose(ol.vertices[2, :4].min(axis=0), [40, -60])
    assert ol.reach_m[3] == 0.0 and ol.reach_m[4] == pytest.approx(200.0, abs=1.0)


def test_an_old_map_without_the_areas_layer_loads_and_gives_areas_no_outline(tmp_path):
    m = _map(
        places=[("way/200", "Green Park", 60.0, -20.0, 0.0)],
        boxes=[],
        areas=[("way/200", _box(40, -60, 80, -20))],
    )
    m.save(tmp_path / "map")
    back = LandmarkMap.load(tmp_path / "map")
    assert list(back.areas.ids) == ["way/200"]
    assert outlines_for_map(back).source.tolist() == [OWN]
    (tmp_path / "map" / "areas.parquet").unlink()  # a map built before the layer existed
    old = LandmarkMap.load(tmp_path / "map")
    assert len(old.areas) == 0
    assert outlines_for_map(old).source.tolist() == [NONE]


# --------------------------------------------------------------- the cases the veto misses
def _corner_map() -> LandmarkMap:
    """A corner building (way/1) on Main Street (south, y = -6) and Side Street (east,
    x = 26); its shop's node faces Main Street. Two shops across Side Street face it."""
    return _map(
        places=[
            ("node/1", "Corner Bakery", 10.0, 2.0, 180.0),
            ("node/2", "Blue Tailor", 34.0, 20.0, 270.0),
            ("node/3", "Red Florist", 34.0, 44.0, 270.0),
        ],
        boxes=[
            ("way/1", _box(0, 0, 20, 20)),
            ("way/2", _box(32, 10, 52, 30)),
            ("way/3", _box(32, 36, 52, 56)),
        ],
    )


def test_a_corner_building_seen_from_its_side_street_is_no_veto_with_geometry():
    m = _corner_map()
    observer = np.array([26.0, 32.0])  # on Side Street, north-east of the corner building
    # the bakery's sign hangs on the building's east facade, seen from the side street
    reads = _readings(
        m, observer, [("Corner Bakery", (20.0, 14.0)), ("Blue Tailor", (34.0, 20.0)),
                      ("Red Florist", (34.0, 44.0))],
    )  # fmt: skip
    index = MatchIndex.for_map(m)
    from geosense.signs.words import Reading

    clean = clean_readings([Reading(reads[0]["text"], reads[0]["bearing_deg"])], index.vocab, GEOM)
    veto = associate(clean[0], m, SignConfig())
    geom = associate(clean[0], m, GEOM)
    assert len(veto) == 0  # the node faces Main Street: the paper's facing test drops it
    assert [str(m.ids[i]) for i in geom.candidates] == ["node/1"]

    errs = []
    for seed in range(4):
        g = locate_signs(m, reads, rng=seed, config=GEOM)
        v = locate_signs(m, reads, rng=seed, config=SignConfig())
        assert g.located and g.associations[0].landmark_id == "node/1"
        assert v.associations[0].status == "no candidate"
        errs.append(float(np.hypot(*(g.xy - observer))))
        # with the bakery and one more sign only, the veto has one observation left
        g2 = locate_signs(m, reads[:2], rng=seed, config=GEOM)
        v2 = locate_signs(m, reads[:2], rng=seed, config=SignConfig())
        assert v2.status == "unknown" and g2.located
        errs.append(float(np.hypot(*(g2.xy - observer))))
    assert max(errs) < 8.0, errs


def test_a_street_read_beside_a_long_straight_stretch_is_explained_by_its_span():
    m = _map(
        places=[
            ("node/4", "Green Grocer", 120.0, 26.0, 180.0),
            ("node/5", "Old Books", 80.0, 26.0, 180.0),
        ],
        boxes=[("way/4", _box(110, 22, 130, 42)), ("way/5", _box(70, 22, 90, 42))],
        # one plate, at the street's west end: 100 m from the observer, out of its range
        streets=[("way/10", "Long Street", [[0, 0], [200, 0]], [0.0, -5.0], 0.0)],
    )
    observer = np.array([100.0, 9.0])
    reads = _readings(
        m, observer, [("Long Street", (100.0, 0.0)), ("Green Grocer", (120.0, 22.0)),
                      ("Old Books", (80.0, 22.0))],
    )  # fmt: skip
    for seed in range(3):
        g = locate_signs(m, reads, rng=seed, config=GEOM)
        v = locate_signs(m, reads, rng=seed, config=SignConfig())
        assert g.associations[0].landmark_id == "way/10", g.associations[0]
        assert v.associations[0].landmark_id is None  # the plate is 100 m away: unexplained
        assert float(np.hypot(*(g.xy - observer))) < 5.0


# ------------------------------------------------------- legibility-weighted facades
def test_facade_bearing_is_a_normalized_density_and_power_zero_is_the_flat_term():
    rng = np.random.default_rng(3)
    b = np.linspace(-math.pi, math.pi, 40001)
    sigma = math.radians(10.0)
    shapes = [_box(0, 10, 30, 25), _box(-40, 5, 40, 12)]
    shapes.append(np.array([[0, 10], [30, 12], [30, 12], [30, 12]], float))  # a street span
    for verts in shapes:
        for _ in range(3):
            x = rng.normal(0.0, 4.0, 2)
            for power in (0, 1, 2):
                lp, _, _ = facade_bearing(x, verts, b, sigma, power)
                assert abs(float(np.trapezoid(np.exp(lp), b)) - 1.0) < 2e-3, (power, x)
            flat, r0, d0 = facade_bearing(x, verts, b, sigma, 0)
            r1, width, d1 = outline_bearing(x, verts, b)
            want = -np.log(width + math.sqrt(2 * math.pi) * sigma) - 0.5 * (r1 / sigma) ** 2
            assert np.allclose(flat, want) and np.allclose(r0, r1) and np.allclose(d0, d1)
    with pytest.raises(ValueError):
        facade_bearing(np.zeros(2), shapes[0], b[:3], sigma, 3)


def test_facade_bearing_peaks_where_the_near_facade_faces_the_observer():
    # a block 60 m long, 8 m north of the observer, who stands 20 m west of its middle
    verts = _box(-10, 8, 50, 30)
    x = np.array([0.0, 0.0])
    b = np.radians(np.linspace(-80.0, 80.0, 1601))
    for power in (1, 2):
        lp, _, _ = facade_bearing(x, verts, b, math.radians(5.0), power)
        peak = float(np.degrees(b[np.argmax(lp)]))
        assert abs(peak) < 1.0, peak  # straight ahead: the foot of the perpendicular
        # a sign far along the facade (60 deg off) is less likely than straight ahead, more
        # so with the higher power
        at60 = lp[np.argmin(np.abs(np.degrees(b) - 60.0))]
        assert float(lp.max() - at60) > {1: 1.0, 2: 2.5}[power]
    flat, _, _ = facade_bearing(x, verts, b, math.radians(5.0), 0)
    inner = np.abs(np.degrees(b)) < 40.0  # inside the subtended set the flat term is flat
    assert float(np.ptp(flat[inner])) < 1e-9


def test_facade_bearing_of_a_segment_reads_from_both_sides_and_from_inside_is_flat():
    seg = np.array([[-20.0, 0.0], [20.0, 0.0], [20.0, 0.0], [20.0, 0.0]])
    for y, toward in ((-10.0, 0.0), (10.0, 180.0)):
        b = np.radians(np.array([toward, toward + 90.0]))
        lp, r, d = facade_bearing(np.array([0.0, y]), seg, b, math.radians(8.0), 2)
        assert lp[0] > lp[1] + 5.0 and float(d[0]) == pytest.approx(10.0)
    sq = _box(0, 0, 10, 10)
    lp, r, d = facade_bearing(np.array([5.0, 5.0]), sq, np.radians(np.array([0.0, 200.0])), 0.1, 2)
    assert np.allclose(lp, -math.log(2 * math.pi)) and np.all(r == 0) and np.all(d == 0)


# ------------------------------------------------------------ where the observer stands
def test_walkways_measure_the_distance_beyond_the_carriageway():
    w = Walkways([np.array([[0.0, 0.0], [100.0, 0.0]]), np.array([[0.0, 50.0], [0.0, 90.0]])],
                 np.array([10.0, 4.0]))  # fmt: skip
    d = w.beyond_m(np.array([[50.0, 4.0], [50.0, -12.0], [3.0, 70.0], [-20.0, 130.0]]))
    # whole metres, rounded up; beyond the raster's reach (12 m) is infinitely far
    assert d[0] == 0.0 and 7.0 <= d[1] <= 8.0 and 1.0 <= d[2] <= 2.0 and d[3] == np.inf
    far = w.beyond_m(np.array([[50.0, 5.0 + k] for k in np.arange(0.0, 12.0, 0.5)]))
    assert np.all(np.diff(far) >= 0) and np.all(np.abs(far - np.arange(0.0, 12.0, 0.5)) <= 1.5)
    lp = log_standing_prior(np.array([0.0, 1.0, 3.0, 1e4]), 1.0, 2.0, 0.1)
    assert lp.tolist() == pytest.approx([0.0, 0.0, -0.5, math.log(0.1)])


def test_the_street_prior_pins_an_observer_whose_signs_line_up_to_the_street():
    """Two signs almost in one direction leave the distance along them loose; the observer
    stands on the one street there, and the prior puts the estimate on it (the error must
    shrink, seeded runs)."""
    m = _map(
        places=[("node/1", "Alpha Bakery", -3.0, 24.0, 180.0),
                ("node/2", "Beta Books", 3.0, 27.0, 180.0)],
        boxes=[],
        streets=[("way/9", "Cross Street", [[-200, 0], [200, 0]], [60.0, -5.0], 0.0)],
    )  # fmt: skip
    observer = np.array([0.0, 0.0])
    reads = _readings(m, observer, [("Alpha Bakery", (-3.0, 24.0)), ("Beta Books", (3.0, 27.0))])
    cfg = SignConfig(avoid_buildings=False, min_mode_support=0)
    errs: dict[bool, list[float]] = {}
    for prior in (False, True):
        c = cfg.replace(street_prior=prior)
        errs[prior] = [
            float(abs(locate_signs(m, reads, rng=s, config=c).xy[1] - observer[1]))
            for s in range(5)
        ]
    assert np.mean(errs[True]) < 0.5 * np.mean(errs[False]), errs
    assert max(errs[True]) < 6.0, errs


# ------------------------------------------------------------- the outline's nearest point
def _brute_nearest(x: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """The point of the closed outline ``verts`` nearest to ``x``, by dense sampling."""
    ring = np.concatenate([verts, verts[:1]])
    t = np.linspace(0.0, 1.0, 4001)[:, None]
    pts = np.concatenate([a + t * (b - a) for a, b in itertools.pairwise(ring)])
    return pts[np.argmin(np.hypot(*(pts - x).T))]


def test_nearest_bearing_points_at_the_outlines_nearest_point_and_keeps_the_rest():
    rng = np.random.default_rng(11)
    shapes = [_box(0, 10, 30, 25)[:-1], np.array([[-20.0, 10.0], [20.0, 10.0]])]
    for verts in shapes:
        for _ in range(20):
            x = rng.uniform(-60.0, 60.0, 2)
            if verts.shape[0] == 4 and 0 < x[0] < 30 and 10 < x[1] < 25:
                continue  # inside the block: tested below
            b = rng.uniform(0.0, 2.0 * math.pi, 3)
            r, w, d, near = nearest_bearing(x, verts, b)
            r0, w0, d0 = outline_bearing(x, verts, b)
            assert np.allclose(r, r0) and np.allclose(w, w0) and np.allclose(d, d0)
            p = _brute_nearest(x, verts)
            want = np.radians(bearing_deg(x, p))
            got = (b - near, b + near)  # near is the unsigned angle to that bearing
            err = np.minimum(*(np.abs((g - want + math.pi) % (2 * math.pi) - math.pi) for g in got))
            assert np.all(err < 0.02), (x, verts, err)
            assert abs(float(np.hypot(*(p - x))) - float(d)) < 0.05
    _, _, d, near = nearest_bearing(np.array([5.0, 15.0]), shapes[0], np.array([1.0, 4.0]))
    assert float(d) == 0.0 and np.all(near == 0.0)  # from inside: no nearest point to face


def test_the_nearest_point_term_pins_an_observer_beside_a_park_corner():
    """A park is read at its near corner and a shop along another bearing. The flat outline
    term lets the park's bearing fall anywhere on its (wide) subtended set, so the position
    along the shop's bearing stays loose; with the share at the nearest point the corner's
    bearing pins it (seeded runs)."""
    m = _map(
        places=[("way/1", "City Park", 0.0, 45.0, 180.0),
                ("node/2", "Gamma Shoes", 95.0, 25.0, 180.0)],
        boxes=[],
        areas=[("way/1", _box(-60, 10, 60, 80))],
    )  # fmt: skip
    observer = np.array([80.0, 0.0])
    reads = _readings(m, observer, [("City Park", (60.0, 10.0)), ("Gamma Shoes", (95.0, 25.0))])
    base = GEOM.replace(weighting="all", min_mode_support=0, avoid_buildings=False)
    errs: dict[float, list[float]] = {}
    for share in (0.0, 1.0):
        c = base.replace(outline_nearest_share=share)
        errs[share] = [
            float(np.hypot(*(locate_signs(m, reads, rng=s, config=c).xy - observer)))
            for s in range(5)
        ]
    assert np.mean(errs[1.0]) < 0.5 * np.mean(errs[0.0]), errs
    assert max(errs[1.0]) < 5.0, errs


# ------------------------------------------------- the per-landmark-class facing switch
def test_the_class_facing_weight_keeps_a_share_of_a_host_node_facing_away_and_1_is_the_veto():
    m = _corner_map()
    observer = np.array([26.0, 32.0])  # the bakery's node faces Main Street, away from here
    reads = _readings(m, observer, [("Corner Bakery", (20.0, 14.0))])
    index = MatchIndex.for_map(m)
    from geosense.signs.words import Reading

    clean = clean_readings([Reading(reads[0]["text"], reads[0]["bearing_deg"])], index.vocab, GEOM)
    assert outlines_for_map(m).source[0] == HOST
    p = {}
    for w in (0.0, 0.44, 1.0):
        o = associate(clean[0], m, GEOM.replace(host_facing_weight=w))
        p[w] = float(o.probs[0]) if len(o) else 0.0
        if len(o):  # the text match, not the facing factor, is what a mode's support counts
            assert o.match is None or float(o.match[0]) == p[0.0]
    limit = GEOM.view_limit_deg + GEOM.view_noise_sigmas * GEOM.compass_sigma_deg
    away = (0.56 / 180.0) / (0.44 / limit + 0.56 / 180.0)  # facing_factor's closed form
    assert p[0.0] == pytest.approx(1.0)
    assert p[0.44] == pytest.approx(away, rel=1e-6)
    assert p[1.0] == 0.0  # weight 1: the paper's veto for this class
    # a class the weight does not name keeps its candidates whatever it faces
    own = associate(clean[0], m, GEOM.replace(own_facing_weight=1.0, span_facing_weight=1.0))
    assert float(own.probs[0]) == pytest.approx(1.0)


# ---------------------------------------------------------- where a sign hangs: frontage
def test_frontage_feet_lie_on_the_building_face_outwards_and_prefer_the_near_facade():
    m = _map(
        places=[
            ("node/1", "Deep Shop", 10.0, 5.0, 180.0),  # inside way/1, 5 m from its south wall
            ("way/1", "Big House", 10.0, 10.0, 180.0),  # the building itself
            ("node/2", "Kerb Kiosk", 10.0, -4.0, 180.0),  # on no building, 4 m in front
            ("node/3", "Far Fountain", 200.0, 200.0, 0.0),  # no building within reach
        ],
        boxes=[("way/1", _box(0, 0, 20, 20))],
        streets=[("way/10", "Main Street", [[-100, -6], [100, -6]], [-50, -10], 0.0)],
    )
    fr = frontage_for_map(m, 4.0, 15.0)
    assert fr is frontage_for_map(m, 4.0, 15.0)  # cached per map and parameters
    assert fr.kind.tolist() == [HOST, OWN, NEAR, NONE, NONE]
    for i in (0, 1, 2):
        ok = np.isfinite(fr.log_prior[i])
        assert ok.sum() == 4  # the four walls; padding edges carry no sign
        assert float(np.exp(fr.log_prior[i][ok]).sum()) == pytest.approx(1.0)
        feet = fr.feet[i][ok]
        on_wall = np.isclose(feet, 0.0) | np.isclose(feet, 20.0)
        assert on_wall.any(axis=1).all()  # every foot lies on a wall of the box
        centre_to_foot = feet - np.array([10.0, 10.0])
        assert ((centre_to_foot * fr.normals[i][ok]).sum(axis=1) > 0).all()  # outward
    south = int(np.argmax(fr.log_prior[0]))
    np.testing.assert_allclose(fr.feet[0, south], [10.0, 0.0])  # straight in front of the node
    assert np.exp(fr.log_prior[0, south]) > 0.5
    assert not np.isfinite(fr.log_prior[3]).any()


def test_edge_feet_of_a_point_on_no_wall_clamp_to_the_corners():
    sq = _box(0, 0, 10, 10)[:-1]
    feet, normals, lp = edge_feet(np.array([15.0, 15.0]), sq, 5.0)
    np.testing.assert_allclose(feet[1], [10.0, 10.0])  # the east wall's foot is its corner
    np.testing.assert_allclose(np.hypot(*normals.T), 1.0)
    assert np.isfinite(lp).all() and float(np.exp(lp).sum()) == pytest.approx(1.0)


def _street_of_shops() -> tuple[LandmarkMap, list[tuple[str, tuple[float, float]]]]:
    """Three shops whose nodes lie 12 m behind the south facades of their buildings on Main
    Street (y = -6); their signs hang on those facades (y = 0), in front of the nodes."""
    places = [
        ("node/1", "Corner Bakery", -5.0, 12.0, 180.0),
        ("node/2", "Blue Tailor", 10.0, 12.0, 180.0),
        ("node/3", "Red Florist", 25.0, 12.0, 180.0),
    ]
    boxes = [
        ("way/1", _box(-12, 0, 2, 20)),
        ("way/2", _box(3, 0, 17, 20)),
        ("way/3", _box(18, 0, 32, 20)),
    ]
    m = _map(
        places, boxes, streets=[("way/10", "Main Street", [[-60, -6], [60, -6]], [-50, -10], 0.0)]
    )
    signs = [(p[1], (p[2], 0.0)) for p in places]
    return m, signs


def test_the_frontage_model_finds_an_observer_whose_signs_hang_on_the_facades():
    m, signs = _street_of_shops()
    observer = np.array([6.0, -10.0])
    reads = _readings(m, observer, signs)
    front = SignConfig(frontage_share=0.7)
    e_point, e_front = [], []
    for seed in range(4):
        p = locate_signs(m, reads, rng=seed, config=SignConfig())
        f = locate_signs(m, reads, rng=seed, config=front)
        assert p.located and f.located
        e_point.append(float(np.hypot(*(p.xy - observer))))
        e_front.append(float(np.hypot(*(f.xy - observer))))
    assert max(e_front) < 3.0, e_front
    assert np.mean(e_front) < 0.5 * np.mean(e_point), (e_front, e_point)


def test_the_frontage_model_still_finds_an_observer_whose_signs_hang_at_the_nodes():
    m, signs = _street_of_shops()
    observer = np.array([6.0, -10.0])
    nodes = [(name, (xy[0], 12.0)) for name, xy in signs]  # the signs where the map has them
    reads = _readings(m, observer, nodes)
    for seed in range(4):
        f = locate_signs(m, reads, rng=seed, config=SignConfig(frontage_share=0.3))
        assert f.located and float(np.hypot(*(f.xy - observer))) < 3.0


def test_feet_near_the_node_go_to_the_point_term_and_the_rest_keeps_its_weight():
    # node/1 lies 1 m inside the south wall of a 20 m box; node/2 at its centre, 10 m from all
    places = [
        ("node/1", "Wall Shop", 10.0, 1.0, 180.0),
        ("node/2", "Deep Shop", 10.0, 10.0, 180.0),
    ]
    m = _map(
        places,
        [("way/1", _box(0, 0, 20, 20))],
        streets=[("way/10", "Main Street", [[-100, -6], [100, -6]], [-50, -10], 0.0)],
    )
    cfg = SignConfig(frontage_share=0.5, frontage_street_m=0.0)
    base = frontage_model(m, cfg)
    near = frontage_model(m, cfg.replace(frontage_near_m=3.0))
    assert near.share[1] == base.share[1] == 0.5  # no foot within 3 m: unchanged
    np.testing.assert_array_equal(near.log_prior[1], base.log_prior[1])
    south = int(np.argmax(base.log_prior[0]))
    np.testing.assert_allclose(base.feet[0, south], [10.0, 0.0])
    p_south = float(np.exp(base.log_prior[0, south]))
    assert near.share[0] == pytest.approx(0.5 * (1.0 - p_south))
    assert np.isneginf(near.log_prior[0, south])
    ok = np.isfinite(near.log_prior[0])
    assert float(np.exp(near.log_prior[0][ok]).sum()) == pytest.approx(1.0)
    # every other edge keeps its absolute weight q * prior_k in the mixture
    for k in np.flatnonzero(ok):
        assert near.share[0] * np.exp(near.log_prior[0, k]) == pytest.approx(
            base.share[0] * np.exp(base.log_prior[0, k])
        )
    assert frontage_model(m, cfg.replace(frontage_near_m=30.0)).share[0] == 0.0  # all near


def test_frontage_settings_are_checked():
    bads = ({"frontage_share": 1.5}, {"near_frontage_share": -0.1}, {"frontage_near_m": -1.0})
    for bad in (*bads, {"frontage_scale_m": 0}):
        with pytest.raises(InputError):
            SignConfig().replace(**bad)


def test_per_class_is_the_select_it_replaces():
    kind = np.random.default_rng(0).integers(0, 5, 500).astype(np.int8)
    values = {HOST: 0.44, OWN: 0.35, STREET: 1.0}
    old = np.select([kind == HOST, kind == OWN, kind == STREET], [0.44, 0.35, 1.0], 0.0).astype(
        np.float64
    )
    new = per_class(kind, values)
    assert new.dtype == np.float64
    np.testing.assert_array_equal(new, old)
    assert (new[kind == NEAR] == 0.0).all() and (per_class(kind, {}, 2.0) == 2.0).all()


def test_the_misfit_weighs_the_frontage_by_the_pose_level_posterior():
    from geosense.signs.outlines import FrontageModel, frontage_residuals_deg

    sq = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)
    f, n, lp = edge_feet(np.array([5.0, 5.0]), sq, 4.0)
    pts = np.array([[8.0, 5.0]])
    x, i = np.array([5.0, -10.0]), np.array([0])

    def resid(bearing: float, q: float, pi0: float) -> float:
        fr = FrontageModel(np.array([q]), f[None], n[None], lp[None], 3.0, pi0)
        return float(frontage_residuals_deg(x, np.array([bearing]), i, pts, fr, 10.0)[0])

    # north meets the south foot (5, 0), not the point (8, 5): the frontage world explains
    # it better, so the pose-level residual lies between the per-sign mixture's and the point's
    assert resid(0.0, 0.5, 0.0) < resid(0.0, 0.5, 0.5) < resid(0.0, 0.0, 0.0)
    assert resid(0.0, 0.5, 0.9) > resid(0.0, 0.5, 0.5)  # a larger prior on the point world
    # a bearing straight at the point: the point world takes most of the weight
    at = float(bearing_deg(x, pts[0]))
    assert resid(at, 0.0, 0.0) == pytest.approx(0.0, abs=1e-9)
    assert resid(at, 0.5, 0.5) < 0.6 * resid(at, 0.5, 0.0)

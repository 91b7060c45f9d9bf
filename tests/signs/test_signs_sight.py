"""Building raster and line of sight (geosense.signs.sight), and the synthetic observation
generator (geosense.sim.sign_observations)."""

from __future__ import annotations

import numpy as np
import pytest
from rapidfuzz.distance import Levenshtein

from geosense.maps import Buildings
from geosense.signs.config import SignConfig
from geosense.signs.locate import locate_signs
from geosense.signs.sight import Sight
from geosense.sim.sign_observations import generate_poses, replicate_map, three_sign_map, typo


def _square(x0, y0, s):
    return np.array([[x0, y0], [x0 + s, y0], [x0 + s, y0 + s], [x0, y0 + s], [x0, y0]], float)


def test_raster_inside_and_isovist_against_a_block():
    b = Buildings(np.array(["way/1", "way/2"], object), [_square(0, 0, 10), _square(30, 0, 10)],
                  np.full(2, np.nan), np.full(2, np.nan))  # fmt: skip
    lm = np.array([[20.0, 5.0], [10.0, 5.0]])  # 0: in the open between; 1: on block 1's wall
    s = Sight(b, lm)
    assert s.inside(np.array([[5, 5], [35, 5], [20, 5], [15, 8]], float)).tolist() == [
        True, True, False, False
    ]  # fmt: skip
    # landmark 0 seen from the west is hidden by block 1, from the east by block 2
    obs = np.array([[-5.0, 5.0], [45.0, 5.0], [20.0, 30.0]])
    for fn in (s.blocked, s.blocked_exact):
        assert fn(obs, np.repeat(lm[:1], 3, axis=0), np.zeros(3, np.intp)).tolist() == [
            True, True, False
        ]  # fmt: skip
    # its own wall never blocks landmark 1
    assert s.blocked(np.array([[-5.0, 5.0]]), lm[1:], np.array([1])).tolist() == [False]
    assert s.own_labels(1) == frozenset({1})


def test_isovist_agrees_with_segment_sampling_on_munich(munich_map):
    s = Sight.for_map(munich_map)
    assert s is Sight.for_map(munich_map)  # cached
    rng = np.random.default_rng(0)
    lms = rng.integers(0, len(munich_map), 400)
    a = munich_map.xy[lms] + rng.normal(0, 25, (400, 2))
    fast = s.blocked(a, munich_map.xy[lms], lms)
    exact = s.blocked_exact(a, munich_map.xy[lms], lms)
    assert np.mean(fast == exact) > 0.95
    assert 0.1 < fast.mean() < 0.9


def test_line_of_sight_option_runs_end_to_end(munich_map):
    poses = generate_poses(munich_map, 5, np.random.default_rng(5))
    # these poses follow the map's own facing and range model, which is the "veto" visibility;
    # the default mixture is measured on the independent protocol (bench_signs_protocols.py)
    cfg = SignConfig(line_of_sight=True, visibility="veto")
    for i, p in enumerate(poses):
        est = locate_signs(munich_map, p.readings, rng=i, config=cfg)
        assert est.located and np.hypot(*(est.xy - p.xy)) < 15


def test_typo_is_one_edit():
    rng = np.random.default_rng(0)
    for _ in range(50):
        t = typo("Volksbank Freiburg", rng)
        assert 1 <= Levenshtein.distance(t, "Volksbank Freiburg") <= 2  # a swap is 2
    assert typo("ab", rng) == "ab"


def test_generator_without_buildings_and_its_json():
    m = three_sign_map()
    poses = generate_poses(m, 3, np.random.default_rng(0), max_dist_m=60, bearing_sigma_deg=0)
    for p in poses:
        assert len(p.readings) == 3
        assert np.allclose([r.bearing_deg for r in p.readings], p.true_bearings_deg)
        doc = p.to_dict()
        assert len(doc["observations"]) == 3 and doc["gps"] is None
    with pytest.raises(ValueError, match="found only"):
        generate_poses(m, 2, np.random.default_rng(0), n_visible=4, max_tries=2)


def test_replicated_map_has_copies_on_a_grid():
    m = three_sign_map()
    big = replicate_map(m, 5, spacing_m=1000.0)
    assert len(big) == 15 and list(big.names[:3]) == list(big.names[3:6])
    assert np.allclose(big.xy[3:6] - big.xy[:3], [1000.0, 0.0])
    assert len(set(big.ids)) == 15

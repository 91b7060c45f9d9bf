"""End-to-end accuracy on real OpenStreetMap maps (Munich Altstadt, Helsinki centre), with
ground-truth text: observers on the streets, 3 visible signs within 40 m (buildings block the
view), exact names, compass bearings with 8 deg Gaussian noise. Chains and duplicated street
names stay in; a second run misspells 30 % of the words.

Goal (issue 3): mean error <= 7 m and >= 80 % of poses within 10 m (paper 1's best
ground-truth-text result: 7.0 m mean, Freiburg).
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from geosense.signs.config import SignConfig
from geosense.signs.locate import locate_signs
from geosense.sim.sign_observations import generate_poses, visible_landmarks

pytestmark = pytest.mark.shared_data

N_POSES = 100


def _run(m, poses, cfg=None):
    errs = []
    for i, p in enumerate(poses):
        est = locate_signs(m, p.readings, rng=np.random.default_rng(1000 + i), config=cfg)
        errs.append(float(np.hypot(*(est.xy - p.xy))) if est.located else np.inf)
    return np.asarray(errs)


def _check(errs, label):
    """Mean over the located poses ("ok" or "ambiguous"; an "unknown" is a failure, as in the
    paper, and counts against the within-10 m share); at most 5 % unknown."""
    located = errs[np.isfinite(errs)]
    mean = float(np.mean(located))
    within = float(np.mean(errs <= 10.0))
    unknown = 1.0 - len(located) / len(errs)
    print(f"{label}: mean {mean:.2f} m, median {np.median(located):.2f} m, "
          f"<=10 m {within:.0%}, unknown {unknown:.0%}")  # fmt: skip
    assert mean <= 7.0, (label, mean)
    assert within >= 0.80, (label, within)
    assert unknown <= 0.05, (label, unknown)


@pytest.fixture(scope="module", params=["munich", "helsinki"])
def city(request):
    m = request.getfixturevalue(f"{request.param}_map")
    poses = generate_poses(m, N_POSES, np.random.default_rng(42))
    return request.param, m, poses


def test_ground_truth_text_accuracy(city):
    name, m, poses = city
    # the protocol keeps duplicated names: some poses read a chain or a street name that the
    # map has more than once
    counts = Counter(str(n) for n in m.names)
    dup = sum(any(counts[r.text] > 1 for r in p.readings) for p in poses)
    assert dup >= 10, dup
    _check(_run(m, poses), f"{name} ground truth")


def test_misspelled_words_accuracy(city):
    name, m, _ = city
    poses = generate_poses(m, N_POSES, np.random.default_rng(43), typo_rate=0.3)
    n_typos = sum(r.text != str(m.names[i]) for p in poses for r, i in
                  zip(p.readings, p.landmarks, strict=True))  # fmt: skip
    assert n_typos >= 50
    _check(_run(m, poses), f"{name} 30% misspelled")


def test_protocol_poses_are_valid(city):
    _, m, poses = city
    for p in poses[:20]:
        assert len(p.readings) == 3 and len(set(p.landmarks)) == 3
        vis = set(visible_landmarks(m, p.xy).tolist())
        assert set(p.landmarks) <= vis
        d = np.hypot(*(m.xy[list(p.landmarks)] - p.xy).T)
        assert np.all(d <= 40.0)
        if len(m.buildings):
            assert not m.buildings.tree.query(__import__("shapely").Point(p.xy),
                                              predicate="intersects").size  # fmt: skip
    noise = np.concatenate(
        [(np.asarray([r.bearing_deg for r in p.readings]) - p.true_bearings_deg + 180) % 360 - 180
         for p in poses]
    )  # fmt: skip
    assert 5.0 < noise.std() < 11.0


@pytest.mark.slow
def test_paper_preset_on_real_maps_for_the_record(city):
    """The paper's method as published (no co-occurrence, uniform mixture, ...): reported, and
    held to a looser bar (it loses chain branches to the global top n)."""
    name, m, poses = city
    errs = _run(m, poses, SignConfig.paper())
    located = errs[np.isfinite(errs)]
    print(f"{name} paper preset: mean {np.mean(located):.2f} m, <=10 m {np.mean(errs <= 10):.0%}")
    assert np.mean(errs <= 10.0) >= 0.8

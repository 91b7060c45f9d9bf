"""Issue 14, honest uncertainty: the checks that turn a confident far-off pin into an
"ambiguous" answer (:func:`~geosense.signs.locate.strong_support`,
:func:`~geosense.signs.locate.disagreement`) and the radius' factor floor."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from geosense.errors import InputError
from geosense.signs.association import MatchIndex, Observation, associate
from geosense.signs.config import SignConfig
from geosense.signs.locate import WORDS_DISAGREE, disagreement, doubt, strong_support
from geosense.signs.particles import FilterResult, Mode
from geosense.signs.words import CleanReading, Reading, clean_readings
from geosense.sim.sign_observations import three_sign_map


def _obs(text: str, cands: list[int], probs: list[float]) -> Observation:
    clean = CleanReading(Reading(text, 0.0), tuple(text.lower().split()))
    return Observation(clean, 0.0, np.asarray(cands, np.intp), np.asarray(probs, np.float64))


def _mode(landmarks: tuple[int, ...], xy: tuple[float, float], p: float, support: int) -> Mode:
    return Mode(landmarks, np.asarray(xy, np.float64), p, 1.0, 100, 5.0, support)


def _result(*modes: Mode) -> FilterResult:
    return FilterResult(
        xy=modes[0].xy,
        radius_m=5.0,
        modes=modes,
        assoc_prob=np.ones(len(modes[0].landmarks)),
        particles=np.zeros((1, 2)),
        weights=np.ones(1),
        labels=np.zeros(1, np.intp),
    )


NAMES = ["West 16th Avenue", "West 18th Avenue", "Blanca Street", "Blanca Street", "Shop"]
BEFORE = SignConfig(
    flag_unexplained=False,
    support_by_name=False,
    support_relative_match=0.0,
    weak_gps_fallback=False,
)
"""The default before the far-off pass."""


def test_a_misreading_the_mode_needs_is_no_support():
    # "West 16th Avenue" read exactly, explained by West 18th Avenue (0.5): with the relative
    # rule only Blanca Street counts
    obs = [_obs("West 16th Avenue", [0, 1], [1.0, 0.5]), _obs("Blanca Street", [2], [1.0])]
    assert strong_support((1, 2), obs, BEFORE) == 2  # the absolute rule: 0.5 >= 0.5
    assert strong_support((1, 2), obs, SignConfig()) == 1
    assert strong_support((0, 2), obs, SignConfig()) == 2
    # the reading's best match over the whole map counts, not only its candidates left
    cut = [replace(obs[0], candidates=obs[0].candidates[1:], probs=obs[0].probs[1:]), obs[1]]
    assert strong_support((1, 2), cut, SignConfig()) == 2
    cut[0] = replace(cut[0], best_match=1.0)
    assert strong_support((1, 2), cut, SignConfig()) == 1


def test_plates_of_one_street_count_once_by_name():
    obs = [_obs("Blanca Street", [2, 3], [1.0, 1.0]), _obs("Blanca St", [2, 3], [0.9, 0.9])]
    cfg = BEFORE.replace(support_relative_match=0.0)
    assert strong_support((2, 3), obs, cfg) == 2  # two plates, two texts
    assert strong_support((2, 3), obs, cfg, NAMES) == 1
    res = _result(_mode((2, 3), (0.0, 0.0), 1.0, 2))
    assert doubt(res, BEFORE, live=obs, names=NAMES) is None
    why = doubt(res, SignConfig(support_relative_match=0.0), live=obs, names=NAMES)
    assert why is not None and why.reason == "rests on one sign"


def test_a_word_explained_only_far_away_makes_the_answer_ambiguous():
    # two streets meet at the best mode; the shop read exactly is explained 100 m away
    obs = [
        _obs("Blanca Street", [2], [1.0]),
        _obs("West 16th Avenue", [0], [1.0]),
        _obs("Shop", [4], [1.0]),
    ]
    best = _mode((2, 0, -1), (0.0, 0.0), 0.6, 2)
    far = _mode((-1, -1, 4), (100.0, 0.0), 0.2, 1)
    cfg = SignConfig()
    res = _result(best, far)
    assert "'shop' is not explained" in disagreement(res, obs, cfg)
    why = doubt(res, cfg, live=obs)
    assert why is not None and why.reason == WORDS_DISAGREE and why.radius_m >= 5.0
    # off before the far-off pass; a hypothesis below the ratio, a near one, a weak match or a
    # chain's name read in many places do not count
    assert doubt(res, BEFORE, live=obs) is None
    chain = [*obs[:2], replace(obs[2], n_named=12)]
    assert disagreement(res, chain, cfg) is None
    assert disagreement(_result(best, _mode((-1, -1, 4), (100.0, 0.0), 0.05, 1)), obs, cfg) is None
    assert disagreement(_result(best, _mode((-1, -1, 4), (30.0, 0.0), 0.2, 1)), obs, cfg) is None
    weak = [*obs[:2], _obs("Shop", [4], [0.6])]
    assert disagreement(res, weak, cfg) is None
    # explained by the best mode: nothing to say
    assert disagreement(_result(_mode((2, 0, 4), (0.0, 0.0), 0.6, 3), far), obs, cfg) is None


def test_a_second_place_where_the_same_names_meet_is_found():
    from geosense.signs.locate import alternative_place

    # observer at the origin reads landmark 0 due north (20 m) and landmark 1 due east (20 m);
    # the same two names stand again, the same way round, 500 m east (landmarks 2 and 3)
    xy = np.array([[0.0, 20.0], [20.0, 0.0], [500.0, 20.0], [520.0, 0.0]])
    reach = np.full(4, 40.0)
    obs = [_obs("Alpha", [0, 2], [1.0, 1.0]), _obs("Beta", [1, 3], [1.0, 1.0])]
    obs = [
        Observation(obs[0].reading, 0.0, obs[0].candidates, obs[0].probs),
        Observation(obs[1].reading, 90.0, obs[1].candidates, obs[1].probs),
    ]
    res = _result(_mode((0, 1), (0.0, 0.0), 1.0, 2))
    cfg = SignConfig(flag_alternative=True)
    why = alternative_place(res, obs, xy, reach, cfg)
    assert why is not None and "500 m" in why
    # off by default, and nothing when the second pair is turned the other way round
    assert alternative_place(res, obs, xy, reach, SignConfig()) is None
    turned = xy.copy()
    turned[3] = [480.0, 0.0]  # Beta west of the second Alpha: no point sees Alpha N, Beta E
    assert alternative_place(res, obs, turned, reach, cfg) is None
    # a second pair beyond reading range of any common point is no second place
    far = xy.copy()
    far[3] = [600.0, 0.0]
    assert alternative_place(res, obs, far, reach, cfg) is None


def test_a_weak_answer_far_from_the_fix_moves_to_the_fix():
    from geosense.signs.locate import FAR_FROM_GPS, WEAK_SUPPORT, Doubt, weak_gps_answer

    res = _result(_mode((0, -1), (300.0, 0.0), 0.7, 1), _mode((-1, 1), (10.0, 0.0), 0.3, 1))
    weak = Doubt(WEAK_SUPPORT, "", 10.0)
    cfg = SignConfig()
    fix = np.zeros(2)
    xy, radius = weak_gps_answer(res, cfg, weak, fix, 10.0)
    # the hypothesis within the fix's limit (3 x 10 + 50 m) is the answer; the radius reaches
    # the fix and the signs' answer it sets aside
    assert np.allclose(xy, [10.0, 0.0]) and radius >= 290.0
    # no hypothesis near the fix: the fix itself, with at least its own 68 % circle
    lone = _result(_mode((0, -1), (300.0, 0.0), 1.0, 1))
    xy, radius = weak_gps_answer(lone, cfg, weak, fix, 10.0)
    assert np.allclose(xy, fix) and radius >= 15.0
    # off before the far-off pass, for other doubts, and when the fix agrees
    assert weak_gps_answer(res, BEFORE, weak, fix, 10.0) is None
    assert weak_gps_answer(res, cfg, Doubt(FAR_FROM_GPS, "", 10.0), fix, 10.0) is None
    assert weak_gps_answer(res, cfg, weak, np.array([290.0, 0.0]), 10.0) is None
    assert weak_gps_answer(res, cfg, None, fix, 10.0) is None


def test_the_best_match_is_kept_before_the_filters_cut_candidates():
    m = three_sign_map()
    index = MatchIndex.for_map(m)
    clean = clean_readings([Reading("Cafe Java", 0.0)], index.vocab, SignConfig())[0]
    o = associate(clean, m, SignConfig(), index=index)
    assert o.best_match == 1.0
    # a GPS fix far away gates every candidate; the map still has the name exactly
    gated = associate(
        clean, m, SignConfig(), index=index, gps_xy=np.array([5000.0, 0.0]), gps_accuracy_m=5.0
    )
    assert not len(gated) and gated.best_match == 1.0


def test_the_new_settings_are_checked():
    for bad in (
        {"unexplained_max_places": 0},
        {"support_relative_match": 1.5},
        {"unexplained_min_match": -0.1},
        {"unexplained_ratio": 2.0},
    ):
        with pytest.raises(InputError):
            SignConfig(**bad)
    # the paper preset has none of them
    paper = SignConfig.paper()
    assert not (paper.flag_unexplained or paper.support_by_name or paper.weak_gps_fallback)
    assert paper.support_relative_match == 0.0

"""Association (paper 1, eq. 6): Levenshtein Gaussian, partial reads, visibility, top n, the
co-occurrence check, and speed on a large dictionary."""

from __future__ import annotations

import time

import numpy as np
import pytest

from geosense.geo import LocalFrame
from geosense.maps import LandmarkMap
from geosense.signs.association import (
    MatchIndex,
    associate,
    facing_factor,
    match_text,
    prune_cooccurrence,
    visible,
)
from geosense.signs.config import SignConfig
from geosense.signs.words import Reading, clean_readings

FRAME = LocalFrame(48.0, 7.85)


def random_names(n: int, seed: int = 0, n_words: int = 60_000) -> list[str]:
    """``n`` random names of 1-3 words drawn from ``n_words`` random 4-10 letter words."""
    rng = np.random.default_rng(seed)
    letters = rng.integers(97, 123, size=(n_words, 10), dtype=np.uint8)
    lens = rng.integers(4, 11, size=n_words)
    words = [bytes(row[:k]).decode() for row, k in zip(letters, lens, strict=True)]
    picks = rng.integers(0, n_words, size=(n, 3))
    counts = rng.integers(1, 4, size=n)
    return [" ".join(words[j] for j in row[:c]) for row, c in zip(picks, counts, strict=True)]


def _map(names, xy=None, facing=None, rng_m=50.0):
    n = len(names)
    xy = np.zeros((n, 2)) if xy is None else np.asarray(xy, float)
    facing = np.full(n, np.nan) if facing is None else np.asarray(facing, float)
    return LandmarkMap.from_arrays(
        frame=FRAME,
        ids=[f"node/{i}" for i in range(n)],
        names=list(names),
        xy=xy,
        facing_deg=facing,
        range_m=np.full(n, rng_m),
    )


def _obs(m, text, bearing=0.0, cfg=None):
    cfg = cfg or SignConfig()
    idx = MatchIndex.for_map(m)
    (c,) = clean_readings([Reading(text, bearing)], idx.vocab, cfg)
    return associate(c, m, cfg, index=idx)


def _names(m, o):
    return [str(m.names[i]) for i in o.candidates]


def test_exact_name_scores_one_and_ranks_first():
    m = _map(["Cafe Java", "Cafe Jawa", "Java Bar"])
    o = _obs(m, "Cafe Java")
    assert _names(m, o)[0] == "Cafe Java"
    assert o.probs[0] == pytest.approx(1.0)
    assert np.all(np.diff(o.probs) <= 0)


def test_partial_read_of_a_multi_word_name():
    m = _map(["Volksbank Freiburg", "Sparkasse", "Volkshochschule"])
    o = _obs(m, "VOLKSBANK")
    assert _names(m, o)[0] == "Volksbank Freiburg"
    assert 0.5 < o.probs[0] < 1.0  # partial: good but below an exact match


def test_exact_name_beats_a_partial_match():
    m = _map(["Volksbank Freiburg", "Volksbank"])
    o = _obs(m, "Volksbank")
    assert _names(m, o) == ["Volksbank", "Volksbank Freiburg"]


def test_the_paper_score_does_not_match_partial_reads():
    m = _map(["Volksbank Freiburg", "Volksbank"])
    o = _obs(m, "Volksbank", cfg=SignConfig.paper())
    assert _names(m, o) == ["Volksbank"]
    # raw Levenshtein: one typo -> exp(-1/2)
    _, p = match_text(["volksbamk"], MatchIndex.for_map(m), SignConfig.paper(spell_correct=False))
    assert p.max() == pytest.approx(np.exp(-0.5))


def test_misspelled_words_and_spaces_still_match():
    m = _map(["Bäckerei Müller", "Metzgerei Maier", "Volks Bank"])
    assert _names(m, _obs(m, "Backerei Mueller"))[0] == "Bäckerei Müller"
    assert _names(m, _obs(m, "BAECKEREI"))[0] == "Bäckerei Müller"
    assert _names(m, _obs(m, "Volks Bamk"))[0] == "Volks Bank"


def test_a_word_from_elsewhere_has_no_candidate():
    m = _map(["Cafe Java", "Volksbank Freiburg"])
    assert len(_obs(m, "Quantenphysik")) == 0
    assert len(_obs(m, "zz")) == 0


def test_alternative_texts_brand_and_translations_match():
    m = LandmarkMap.from_arrays(
        frame=FRAME,
        ids=["node/1"],
        names=["Ratskeller"],
        texts=[("Ratskeller", "City Hall Cellar")],
        xy=np.zeros((1, 2)),
        facing_deg=np.array([np.nan]),
        range_m=np.array([40.0]),
    )
    assert _names(m, _obs(m, "City Hall Cellar")) == ["Ratskeller"]


def test_visibility_veto_follows_the_facing_of_the_sign():
    # sign 0 faces north: readable when looking south (bearing 180), not looking north
    m = _map(["Cafe Java", "Cafe Java"], xy=[[0, 0], [100, 0]], facing=[0.0, 180.0])
    veto = SignConfig(visibility="veto")
    looking_south = _obs(m, "Cafe Java", bearing=180.0, cfg=veto)
    looking_north = _obs(m, "Cafe Java", bearing=0.0, cfg=veto)
    assert looking_south.candidates.tolist() == [0]
    assert looking_north.candidates.tolist() == [1]
    assert _obs(m, "Cafe Java", bearing=180.0, cfg=SignConfig.paper()).candidates.tolist() == [0]


def test_visibility_mixture_keeps_signs_facing_away_with_less_probability():
    m = _map(["Cafe Java", "Cafe Java"], xy=[[0, 0], [100, 0]], facing=[0.0, 180.0])
    cfg = SignConfig(visibility="mixture")
    o = _obs(m, "Cafe Java", bearing=180.0, cfg=cfg)
    assert o.candidates.tolist() == [0, 1]  # the facing-consistent one first
    limit = cfg.view_limit_deg + cfg.view_noise_sigmas * cfg.compass_sigma_deg
    w = cfg.facing_weight
    expected = ((1 - w) / 180) / (w / limit + (1 - w) / 180)
    assert o.probs[1] / o.probs[0] == pytest.approx(expected)
    # weight 1 is the hard rule, weight 0 ignores the facing
    f = facing_factor(np.array([0.0, 0.0]), 180.0, 110.0, np.array([1.0, 0.0]))
    assert f.tolist() == [1.0, 1.0]
    f = facing_factor(np.array([0.0, 0.0]), 0.0, 110.0, np.array([1.0, 0.0]))
    assert f.tolist() == [0.0, 1.0]
    assert visible(np.array([0.0]), 180.0 + 89.0, 90.0).tolist() == [True]
    assert visible(np.array([0.0]), 180.0 + 91.0, 90.0).tolist() == [False]


def test_top_n_and_threshold():
    names = [f"Cafe Java {c}" for c in "abcdefghijklmnop"]
    m = _map(names, rng_m=50.0)
    o = _obs(m, "Cafe Java", cfg=SignConfig(top_n=5, cooccurrence=False))
    assert len(o) == 5
    strict = _obs(m, "Cafe Java", cfg=SignConfig(min_match_prob=0.95))
    assert len(strict) == 0  # all are partial matches (p ~ 0.88)


def test_cooccurrence_keeps_the_chain_branch_near_the_other_signs():
    # 60 branches of a chain spread over 6 km; the observer also reads a unique sign that
    # stands next to branch 37; top_n = 5 would otherwise keep an arbitrary 5 branches
    rng = np.random.default_rng(0)
    xy = rng.uniform(-3000, 3000, size=(60, 2))
    names = ["Starbucks"] * 60 + ["Cafe Java"]
    xy = np.vstack([xy, xy[37] + [20.0, 5.0]])
    m = _map(names, xy=xy, rng_m=40.0)
    cfg = SignConfig(top_n=5)
    obs = [_obs(m, "Starbucks", cfg=cfg), _obs(m, "Cafe Java", cfg=cfg)]
    assert len(obs[0]) == 60
    pruned = prune_cooccurrence(obs, m, cfg)
    assert pruned[0].candidates.tolist() == [37]
    assert pruned[0].support.tolist() == [1]
    # the paper's global top n: 5 arbitrary branches, probably not the right one
    paper = prune_cooccurrence(obs, m, cfg.replace(cooccurrence=False))
    assert len(paper[0]) == 5


def test_an_observation_far_from_all_others_is_emptied():
    m = _map(["Cafe Java", "Volksbank", "Apotheke"], xy=[[0, 0], [30, 0], [5000, 0]])
    cfg = SignConfig()
    obs = [_obs(m, t, cfg=cfg) for t in ("Cafe Java", "Volksbank", "Apotheke")]
    pruned = prune_cooccurrence(obs, m, cfg)
    assert [len(o) for o in pruned] == [1, 1, 0]


@pytest.mark.slow
def test_association_is_fast_on_a_large_dictionary():
    """10^5 distinct names: a few ms per word (generous bound for loaded CI machines)."""
    names = random_names(100_000, seed=1)
    rng = np.random.default_rng(1)
    m = _map(names, xy=rng.uniform(-5000, 5000, (100_000, 2)))
    idx = MatchIndex.for_map(m)
    cfg = SignConfig()
    queries = [names[i] for i in rng.integers(0, len(names), 30)]
    t0 = time.process_time()
    for q in queries:
        (c,) = clean_readings([Reading(q, 0.0)], idx.vocab, cfg)
        o = associate(c, m, cfg, index=idx)
        assert q in {str(m.names[i]) for i in o.candidates}
    per_query_ms = (time.process_time() - t0) / len(queries) * 1000
    assert per_query_ms < 100, per_query_ms


CO_OPTIONS = [
    {},
    {"cooccurrence_pairwise": True},
    {"cooccurrence_weighted": True},
    {"cooccurrence_pairwise": True, "cooccurrence_weighted": True},
]


@pytest.mark.parametrize("opts", CO_OPTIONS, ids=["count", "pairwise", "weighted", "both"])
@pytest.mark.parametrize("seed", range(6))
def test_dense_pair_pass_gives_the_grid_and_kdtree_answer(seed, opts, monkeypatch):
    """Few candidates are compared pair by pair (one array), many through the grid and the
    KD-tree: both must give the same candidates, order and support. Random chains of shops
    with mixed ranges, repeated texts, and a far cluster, so both passes have work."""
    import geosense.signs.association as assoc

    rng = np.random.default_rng(seed)
    chains = ["Starbucks", "Cafe Java", "Volksbank", "Apotheke", "Rossmann", "Kiosk"]
    names = [chains[i] for i in rng.integers(0, len(chains), 300)]
    xy = rng.uniform(-800, 800, size=(300, 2))
    xy[:40] += 5000.0  # a far cluster
    ranges = rng.uniform(20.0, 90.0, 300)
    m = LandmarkMap.from_arrays(
        frame=FRAME,
        ids=[f"node/{i}" for i in range(300)],
        names=names,
        xy=xy,
        facing_deg=np.full(300, np.nan),
        range_m=ranges,
    )
    cfg = SignConfig(top_n=8, **opts)
    texts = [chains[i] for i in rng.integers(0, len(chains), int(rng.integers(2, 6)))]
    obs = [_obs(m, t, float(rng.uniform(0, 360)), cfg) for t in texts]
    assert sum(len(o) for o in obs) <= assoc.DENSE_SUPPORT_MAX
    dense = prune_cooccurrence(obs, m, cfg)
    monkeypatch.setattr(assoc, "DENSE_SUPPORT_MAX", -1)
    grid = prune_cooccurrence(obs, m, cfg)
    assert any(len(o) for o in grid)
    for a, b in zip(dense, grid, strict=True):
        assert a.candidates.tolist() == b.candidates.tolist()
        assert a.support.tolist() == b.support.tolist()
        assert a.probs.tolist() == b.probs.tolist()


def _ordinal(n: int) -> str:
    return f"{n}{'th' if 10 <= n % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(n % 10, 'th')}"


def test_weighted_cooccurrence_keeps_the_corner_of_the_exact_cross_street():
    """A street grid: Ontario Street crosses East 1st ... 30th Avenue, a plate of each at
    every corner. Read "Ontario Street" and "East 21st Avenue": every Ontario plate has a
    (partial) match of the avenue at its corner, so counting partners supports all 30
    equally and ``top_n`` keeps the first by index; weighting by the partner's match keeps
    the corner of the exact one."""
    avenues = [f"East {_ordinal(k)} Avenue" for k in range(1, 31)]
    names = ["Ontario Street"] * 30 + avenues
    xy = [[0.0, 100.0 * k] for k in range(1, 31)] + [[10.0, 100.0 * k] for k in range(1, 31)]
    m = _map(names, xy=xy, rng_m=30.0)
    corner = 20  # the Ontario plate at East 21st Avenue
    for weighted in (False, True):
        cfg = SignConfig(top_n=3, cooccurrence_weighted=weighted)
        obs = [_obs(m, "Ontario Street", cfg=cfg), _obs(m, "East 21st Avenue", cfg=cfg)]
        assert len(obs[0]) == 30 and len(obs[1]) > 3  # the avenue's partial matches too
        pruned = prune_cooccurrence(obs, m, cfg)
        kept = pruned[0].candidates.tolist()
        if weighted:
            assert kept[0] == corner, kept
            assert pruned[1].candidates.tolist()[0] == 30 + corner
        else:
            assert corner not in kept, kept  # the failure the weighting removes


def test_pairwise_cooccurrence_ignores_the_reach_of_another_words_huge_candidate():
    """A word whose matches include one huge candidate (a park's outline, 3 km reach, 8 km
    away) must not make every candidate of the other words "supported" by its small ones:
    a pair counts within its own two reaches, not a candidate's plus the largest of the
    other word's."""
    names = ["Cafe Java"] * 5 + ["Park Kiosk", "Grand Park"]
    xy = [[1000.0 * k, 0.0] for k in range(5)] + [[0.0, 20.0], [8000.0, 0.0]]
    m = LandmarkMap.from_arrays(
        frame=FRAME,
        ids=[f"node/{i}" for i in range(7)],
        names=names,
        xy=np.asarray(xy, float),
        facing_deg=np.full(7, np.nan),
        range_m=np.asarray([30.0] * 6 + [3000.0]),
    )
    # the old rule: every cafe within 30 + 3000 m of the kiosk is "supported"
    for pairwise, want in ((False, [0, 1, 2, 3]), (True, [0])):
        cfg = SignConfig(cooccurrence_pairwise=pairwise)
        obs = [_obs(m, "Cafe Java", cfg=cfg), _obs(m, "Park", cfg=cfg)]
        assert 6 in obs[1].candidates and 5 in obs[1].candidates
        pruned = prune_cooccurrence(obs, m, cfg)
        assert sorted(pruned[0].candidates.tolist()) == want, pruned[0].candidates

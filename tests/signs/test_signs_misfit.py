"""The misfit radius (issue 14, calibration): the answer's radius grows with how badly its mode
explains its observations, and only then."""

from __future__ import annotations

import numpy as np
import pytest

from geosense.geo import bearing_deg
from geosense.signs.config import SignConfig
from geosense.signs.locate import locate_signs, radius_factor
from geosense.signs.misfit import bearing_residuals_deg, variance_factor
from geosense.signs.words import Reading
from geosense.sim.sign_observations import three_sign_map

TRUE_XY = np.array([2.0, -4.0])
MISFIT = SignConfig(radius_model="misfit", radius_floor_m=0.0)


def test_residuals_are_signed_and_wrap():
    r = bearing_residuals_deg([0.0, 0.0], [[0.0, 10.0], [0.0, 10.0]], [359.0, 2.0])
    assert r.tolist() == [-1.0, 2.0]


def test_variance_factor_matches_the_chi_square_per_degree_of_freedom():
    rng = np.random.default_rng(3)
    # many residuals at the compass noise: the factor is ~1 whatever the prior
    r = rng.normal(0.0, 10.0, 4000)
    assert variance_factor(r, 10.0, 2.0, 0.1) == pytest.approx(1.0, abs=0.05)
    assert variance_factor(3.0 * r, 10.0, 2.0, 0.1) == pytest.approx(3.0, abs=0.15)
    # no redundancy (two bearings for two unknowns): the prior factor, whatever the residuals
    assert variance_factor([30.0, -30.0], 10.0, 2.0, 0.1) == 2.0
    assert variance_factor([0.0], 10.0, 1.5, 0.0) == 1.5
    # the prior's weight: more prior dof pulls a small chi-square towards the prior factor
    assert variance_factor([0.0, 0.0, 0.0], 10.0, 2.0, 1.0) > variance_factor(
        [0.0, 0.0, 0.0], 10.0, 2.0, 0.1
    )


def _readings(m, xy, offsets_deg=(0.0, 0.0, 0.0)):
    b = bearing_deg(xy, m.xy)
    texts = ("Cafe Java", "VOLKSBANK", "Bäckerei Müller")
    return [Reading(t, float(bb + o) % 360) for t, bb, o in zip(texts, b, offsets_deg, strict=True)]


def test_consistent_signs_keep_a_tight_radius_and_inconsistent_ones_widen_it():
    m = three_sign_map()
    good = [locate_signs(m, _readings(m, TRUE_XY), rng=s, config=MISFIT) for s in range(3)]
    # one sign 25 deg off where the other two put the observer (a sign off its map point)
    bad = [
        locate_signs(m, _readings(m, TRUE_XY, (0.0, 0.0, 25.0)), rng=s, config=MISFIT)
        for s in range(3)
    ]
    for g, b in zip(good, bad, strict=True):
        assert g.status == "ok" and b.located
        fg = radius_factor(m, [o for o in g.observations if len(o)], g.result, MISFIT)
        fb = radius_factor(m, [o for o in b.observations if len(o)], b.result, MISFIT)
        assert fg < 1.0 < fb
        assert g.radius_m == pytest.approx(g.result.radius_m * fg)
        assert b.radius_m > 1.5 * g.radius_m
    # the floor model keeps the particles' radius in quadrature with its floor
    before = SignConfig(radius_model="floor", radius_floor_m=8.0)
    floor = locate_signs(m, _readings(m, TRUE_XY), rng=0, config=before)
    assert floor.radius_m == pytest.approx(np.hypot(floor.result.radius_m, 8.0))


def test_a_two_sign_fix_has_no_redundancy_and_takes_the_prior_factor():
    m = three_sign_map()
    obs = _readings(m, TRUE_XY)[:2]
    est = locate_signs(m, obs, rng=0, config=MISFIT)
    assert est.status == "ok"
    k, r = MISFIT.radius_prior_factor, est.result.radius_m
    assert est.radius_m == pytest.approx(
        np.sqrt((k * r) ** 2 + MISFIT.radius_misfit_m**2 * (k**2 - 1))
    )
    assert est.radius_m > MISFIT.radius_misfit_m * np.sqrt(k**2 - 1)  # the map-error term


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("radius_model", "wide"),
        ("radius_prior_factor", 0.0),
        ("radius_prior_dof", -1.0),
        ("radius_misfit_m", -1.0),
    ],
)
def test_bad_radius_settings_are_errors(key, value):
    from geosense.errors import InputError

    with pytest.raises(InputError, match=key):
        SignConfig().replace(**{key: value})


def _stray_word_map():
    """Two places whose names share one generic word each with what a German sign says
    ("NEU", "EINGANG" spell-correct to "new", "finland"), 30 m apart, readable from anywhere."""
    from geosense.maps import LandmarkMap

    return LandmarkMap.from_arrays(
        frame=three_sign_map().frame,
        ids=["node/1", "node/2"],
        names=["New Face", "Finland Amber Shop"],
        xy=np.array([[0.0, 20.0], [20.0, 0.0]]),
        facing_deg=np.full(2, np.nan),
        range_m=np.full(2, 50.0),
        kinds=["shop=beauty", "shop=gift"],
    )


def test_spell_corrected_words_do_not_vouch_for_the_names_they_were_corrected_to():
    # issue 14 (third target): "NEU" -> "new" matched "New Face" at 0.88 (a partial match of
    # an exact word) and counted as one of the two signs an "ok" answer needs
    from geosense.signs.association import MatchIndex, associate
    from geosense.signs.locate import WEAK_SUPPORT
    from geosense.signs.words import clean_readings

    m = _stray_word_map()
    cfg = SignConfig()
    vocab = MatchIndex.for_map(m).vocab
    c = clean_readings([Reading("NEU", 0.0)], vocab, cfg)[0]
    assert c.corrections == (("neu", "new"),)
    o = associate(c, m, cfg)
    assert len(o) == 1 and o.probs[0] > 0.8  # still a candidate ...
    assert o.match is not None and o.match[0] < cfg.support_min_match  # ... but no support
    old = associate(c, m, cfg.replace(support_as_read=False))
    assert old.match is None and old.probs[0] > cfg.support_min_match
    obs = [Reading("NEU", 0.0), Reading("EINGANG", 90.0)]
    for seed in range(3):
        est = locate_signs(m, obs, rng=seed)
        assert est.status == "ambiguous" and est.reason == WEAK_SUPPORT, est.detail
    prev = locate_signs(m, obs, rng=0, config=cfg.replace(support_as_read=False))
    assert prev.status == "ok"
    # words read exactly still vouch: the same two places from their names
    exact = [Reading("New Face", 0.0), Reading("Finland Amber Shop", 90.0)]
    assert locate_signs(m, exact, rng=0).status == "ok"


def _fix(m, xy, accuracy_m=10.0):
    lat, lon = m.frame.to_latlon(float(xy[0]), float(xy[1]))
    return {"lat": float(lat), "lon": float(lon), "accuracy_m": accuracy_m}


def test_a_gps_fix_counts_as_a_two_dimensional_observation():
    # issue 14, calibration with GPS: a two-sign fix with a GPS prior took the prior factor k
    # whatever the fix said (its residual and the signs' pulled residuals were not counted)
    from geosense.signs.misfit import misfit_radius_m

    m = three_sign_map()
    obs = _readings(m, TRUE_XY)[:2]
    k = MISFIT.radius_prior_factor
    near = locate_signs(m, obs, rng=0, config=MISFIT, gps=_fix(m, TRUE_XY))
    old = MISFIT.replace(radius_counts_gps=False)
    before = locate_signs(m, obs, rng=0, config=old, gps=_fix(m, TRUE_XY))
    assert near.status == before.status == "ok"
    assert before.radius_m == pytest.approx(
        misfit_radius_m(before.result.radius_m, k, MISFIT.radius_misfit_m)
    )
    gxy = np.asarray(TRUE_XY)
    live = [o for o in near.observations if len(o)]
    f = radius_factor(m, live, near.result, MISFIT, gxy, 10.0)
    assert f < 1.0 < k  # two bearings and a fix that agree: redundancy, no map error
    assert near.radius_m < before.radius_m
    # the fix's distance enters as its share of chi-square, capped at the filter's gate
    best = near.result.modes[0].landmarks
    resid = bearing_residuals_deg(
        near.result.xy, m.xy[[li for li in best if li >= 0]], [o.bearing_deg for o in live]
    )
    z = float(np.hypot(*(near.result.xy - gxy))) / 10.0
    assert f == pytest.approx(variance_factor(resid, 10.0, k, MISFIT.radius_prior_dof, z))
    far = radius_factor(m, live, near.result, MISFIT, gxy + np.array([500.0, 0.0]), 10.0)
    cap = variance_factor(resid, 10.0, k, MISFIT.radius_prior_dof, MISFIT.gps_gate_sigmas)
    assert far == pytest.approx(cap) and far > 1.0


def test_words_of_one_photo_share_its_compass_error():
    from geosense.signs.misfit import photo_design_factor

    m = three_sign_map()
    b = bearing_deg(TRUE_XY, m.xy)
    texts = ("Cafe Java", "VOLKSBANK", "Bäckerei Müller")
    # the three signs read in one photo, then each in a photo of its own
    one = [Reading(t, float(x) % 360, image=0) for t, x in zip(texts, b, strict=True)]
    own = [
        Reading(t, float(x) % 360, image=i) for i, (t, x) in enumerate(zip(texts, b, strict=True))
    ]
    base = SignConfig(radius_model="floor", radius_floor_m=0.0)
    per = base.replace(radius_per_photo=True)
    a, c = locate_signs(m, one, rng=0, config=base), locate_signs(m, one, rng=0, config=per)
    assert c.radius_m == pytest.approx(a.radius_m * np.sqrt(3.0))
    assert photo_design_factor([0, 0, 0]) == pytest.approx(np.sqrt(3.0))
    d, e = locate_signs(m, own, rng=0, config=base), locate_signs(m, own, rng=0, config=per)
    assert e.radius_m == pytest.approx(d.radius_m)  # one reading per photo: independent
    assert photo_design_factor([0, None, 1]) == 1.0  # a reading without its photo: unknown


def test_an_ambiguous_answer_can_cover_its_hypotheses():
    from geosense.maps import LandmarkMap

    # one name in two places 300 m apart: one sign read, two hypotheses of similar mass
    m = LandmarkMap.from_arrays(
        frame=three_sign_map().frame,
        ids=["node/1", "node/2"],
        names=["Cafe Java", "Cafe Java"],
        xy=np.array([[0.0, 20.0], [300.0, 20.0]]),
        facing_deg=np.full(2, np.nan),
        range_m=np.full(2, 50.0),
        kinds=["amenity=cafe", "amenity=cafe"],
    )
    obs = [Reading("Cafe Java", 0.0, image=0), Reading("Cafe Java", 2.0, image=1)]
    plain = locate_signs(m, obs, rng=0, config=SignConfig(ambiguous_cover_min=0.0))
    cover = locate_signs(m, obs, rng=0)  # the default reaches hypotheses of >= 5 %
    assert plain.status == cover.status == "ambiguous"
    far = [h for h in cover.hypotheses if h.probability >= 0.05]
    assert len(far) >= 2
    seps = [float(np.hypot(*(np.asarray(m.frame.xy(h.lat, h.lon)) - cover.xy))) for h in far]
    assert max(seps) > 200.0
    assert cover.radius_m >= max(seps) > plain.radius_m


def test_a_spell_correction_guess_does_not_empty_a_sign_read_as_it_is():
    # issue 14 (Helsinki image walk, pose 6): "Westerback 1897" read exactly in two photos,
    # and a distractor "EINGANG" corrected to "finland", whose only candidate is 600 m away:
    # the co-occurrence check found the two texts incompatible and emptied both
    from geosense.maps import LandmarkMap
    from geosense.signs.association import MatchIndex, associate, corrected_guess
    from geosense.signs.locate import NOT_ENOUGH, WEAK_SUPPORT
    from geosense.signs.words import clean_readings

    m = LandmarkMap.from_arrays(
        frame=three_sign_map().frame,
        ids=["node/1", "node/2"],
        names=["Westerback 1897", "Finland Amber Shop"],
        xy=np.array([[0.0, 11.0], [600.0, 0.0]]),
        facing_deg=np.full(2, np.nan),
        range_m=np.full(2, 50.0),
        kinds=["shop=jewelry", "shop=gift"],
    )
    obs = [
        Reading("Westerback 1897", 0.0, image=0),
        Reading("Westerback 1897", 1.0, image=1),
        Reading("EINGANG", 90.0, image=1),
    ]
    cfg = SignConfig()
    clean = clean_readings(obs, MatchIndex.for_map(m).vocab, cfg)
    assert clean[2].corrections == (("eingang", "finland"),)
    assert corrected_guess(associate(clean[2], m, cfg), cfg)
    assert not corrected_guess(associate(clean[0], m, cfg), cfg)
    before = locate_signs(m, obs, rng=0, config=cfg)  # the default: off
    assert before.status == "unknown" and before.reason == NOT_ENOUGH
    for seed in range(3):
        est = locate_signs(m, obs, rng=seed, config=cfg.replace(cooccurrence_as_read=True))
        # one sign read twice: located, but not a confident answer, and near the sign
        assert est.status == "ambiguous" and est.reason == WEAK_SUPPORT, est.detail
        assert np.hypot(*(est.xy - m.xy[0])) <= 50.0
        assert [a.status for a in est.associations][:2] == ["matched", "matched"]

"""The pipeline: observations -> Estimate, the "unknown" rules, GPS prior, input validation,
configuration."""

from __future__ import annotations

import json

import numpy as np
import pytest

from geosense import config
from geosense.errors import InputError
from geosense.geo import bearing_deg
from geosense.signs.config import SignConfig
from geosense.signs.locate import load_observations, locate_signs, parse_observations
from geosense.signs.words import Reading
from geosense.sim.sign_observations import replicate_map, three_sign_map

TRUE_XY = np.array([2.0, -4.0])


@pytest.fixture(scope="module")
def m3():
    return three_sign_map()


def _readings(m, xy=TRUE_XY, texts=("Cafe Java", "VOLKSBANK", "Bäckerei Müller")):
    b = bearing_deg(xy, m.xy)
    return [Reading(t, float(bb)) for t, bb in zip(texts, b, strict=True)]


def test_locate_three_signs_end_to_end(m3):
    est = locate_signs(m3, _readings(m3), rng=0)
    assert est.status == "ok" and est.reason is None
    assert np.hypot(*(est.xy - TRUE_XY)) < 2.0
    lat, lon = m3.frame.to_latlon(*TRUE_XY)
    assert abs(est.lat - lat) < 3e-5 and abs(est.lon - lon) < 3e-5
    assert [a.landmark_id for a in est.associations] == ["node/1", "node/2", "node/3"]
    assert all(a.status == "matched" and a.probability > 0.9 for a in est.associations)
    assert est.hypotheses[0].landmarks == ("node/1", "node/2", "node/3")
    assert est.radius_m is not None and 0 < est.radius_m < 10


def test_json_and_geojson_documents(m3):
    est = locate_signs(m3, _readings(m3), rng=0)
    doc = json.loads(json.dumps(est.to_dict()))
    assert set(doc) >= {"status", "reason", "lat", "lon", "radius_m", "hypotheses", "associations"}
    assert set(doc["hypotheses"][0]) >= {"lat", "lon", "probability", "landmarks"}
    assert set(doc["associations"][0]) >= {"text", "landmark_id", "name", "probability"}
    gj = json.loads(json.dumps(est.to_geojson()))
    assert gj["type"] == "FeatureCollection"
    roles = [f["properties"]["role"] for f in gj["features"]]
    assert roles[0] == "estimate" and "hypothesis" in roles and roles.count("landmark") == 3


def test_dicts_and_seeds(m3):
    obs = [{"text": r.text, "bearing_deg": r.bearing_deg} for r in _readings(m3)]
    a = locate_signs(m3, obs, rng=5)
    b = locate_signs(m3, obs, rng=np.random.default_rng(5))
    assert a.lat == b.lat and a.lon == b.lon


def test_one_surviving_observation_is_not_enough(m3):
    est = locate_signs(m3, _readings(m3)[:1], rng=0)
    assert est.status == "unknown" and est.reason == "not enough data"
    assert est.lat is None and est.hypotheses == ()


def test_words_that_match_nothing_are_unknown(m3):
    obs = [Reading("Quantenphysik", 10.0), Reading("Hyperraum", 200.0)]
    est = locate_signs(m3, obs, rng=0)
    assert est.status == "unknown" and est.reason == "not enough data"
    assert [a.status for a in est.associations] == ["no candidate", "no candidate"]


def test_filtered_words_are_reported(m3):
    obs = [*_readings(m3)[:2], Reading("gaummm", 10.0), Reading("Cafe Java", 10.0, 0.2)]
    est = locate_signs(m3, obs, rng=0)
    assert est.ok
    assert [a.status for a in est.associations][2:] == ["no usable word", "confidence below 0.5"]


def test_text_in_fewer_than_half_the_images_is_unknown(m3):
    r = _readings(m3)
    obs = [Reading(x.text, x.bearing_deg, image=0) for x in r]
    assert locate_signs(m3, obs, rng=0, n_images=2).ok  # 1 of 2: half is enough
    est = locate_signs(m3, obs, rng=0, n_images=3)  # 1 of 3
    assert est.status == "unknown" and est.reason == "not enough data"
    assert "1 of 3 images" in est.detail
    obs2 = [Reading(x.text, x.bearing_deg, image=i) for i, x in enumerate(r)]
    assert locate_signs(m3, obs2, rng=0, n_images=6).ok  # 3 of 6


def test_gps_prior_resolves_a_replicated_map(m3):
    big = replicate_map(m3, 9, spacing_m=1000.0)
    truth = TRUE_XY + big.xy[3 * 4] - m3.xy[0]  # copy 4
    obs = _readings(m3)
    lat, lon = big.frame.to_latlon(*(truth + np.array([20.0, -15.0])))
    est = locate_signs(big, obs, rng=0, gps={"lat": float(lat), "lon": float(lon),
                                             "accuracy_m": 30.0})  # fmt: skip
    assert est.ok and np.hypot(*(est.xy - truth)) < 3.0
    # a fix outside the map's frame
    far = locate_signs(big, obs, rng=0, gps={"lat": 10.0, "lon": 10.0, "accuracy_m": 5.0})
    assert far.status == "unknown" and far.reason == "gps outside the map"


@pytest.mark.parametrize(
    ("doc", "msg"),
    [
        ([], "JSON object"),
        ({}, 'missing field "observations"'),
        ({"observations": {}}, "must be a list"),
        ({"observations": []}, "empty"),
        ({"observations": [5]}, "must be an object"),
        ({"observations": [{"bearing_deg": 1}]}, "missing field 'text'"),
        ({"observations": [{"text": "a"}]}, "missing field 'bearing_deg'"),
        ({"observations": [{"text": 3, "bearing_deg": 1}]}, "text must be a string"),
        ({"observations": [{"text": "a", "bearing_deg": "north"}]}, "must be a number"),
        ({"observations": [{"text": "a", "bearing_deg": float("nan")}]}, "finite"),
        ({"observations": [{"text": "a", "bearing_deg": 360}]}, "[0, 360)"),
        ({"observations": [{"text": "a", "bearing_deg": -1}]}, "[0, 360)"),
        ({"observations": [{"text": "a", "bearing_deg": True}]}, "must be a number"),
        ({"observations": [{"text": "a", "bearing_deg": 1, "confidence": 2}]}, "[0, 1]"),
        ({"observations": [{"text": "a", "bearing_deg": 1, "image": -1}]}, "image"),
        ({"observations": [{"text": "a", "bearing_deg": 1}], "n_images": 2}, "image index"),
        ({"observations": [{"text": "a", "bearing_deg": 1, "image": 3}], "n_images": 2}, ">="),
        ({"observations": [{"text": "a", "bearing_deg": 1}], "gps": 5}, "gps"),
        ({"observations": [{"text": "a", "bearing_deg": 1}], "gps": {"lat": 1}}, "lon"),
        (
            {
                "observations": [{"text": "a", "bearing_deg": 1}],
                "gps": {"lat": 91, "lon": 0, "accuracy_m": 5},
            },
            "out of range",
        ),
        (
            {
                "observations": [{"text": "a", "bearing_deg": 1}],
                "gps": {"lat": 1, "lon": 0, "accuracy_m": 0},
            },
            "accuracy_m",
        ),
    ],
)
def test_bad_observation_documents(doc, msg):
    with pytest.raises(InputError) as e:
        parse_observations(doc)
    assert msg in str(e.value)
    assert "\n" not in str(e.value)


def test_observation_file_errors(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_observations(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"observations": [', encoding="utf-8")
    with pytest.raises(InputError, match="not valid JSON"):
        load_observations(bad)
    with pytest.raises(InputError, match="folder"):
        load_observations(tmp_path)
    ok = tmp_path / "ok.json"
    ok.write_text(
        json.dumps({"observations": [{"text": "a", "bearing_deg": 1.5, "confidence": None}],
                    "gps": None, "extra": 1}),
        encoding="utf-8",
    )  # fmt: skip
    s = load_observations(ok)
    assert s.readings[0].confidence == 1.0 and s.gps is None


def test_empty_reading_list_is_an_input_error(m3):
    with pytest.raises(InputError, match="empty"):
        locate_signs(m3, [], rng=0)


def test_config_defaults_presets_and_overrides(tmp_path):
    d = SignConfig()
    assert (d.min_confidence, d.spell_correct, d.trim_percentile) == (0.5, True, 1.0)
    p = SignConfig.paper()
    assert (p.match, p.mixture, p.cooccurrence, p.use_gps, p.mode_score) == (
        "paper", "uniform", False, False, "mean"
    )  # fmt: skip
    assert config.load(SignConfig, {"preset": "paper"}) == p
    assert SignConfig.paper(trim_percentile=0.0).trim_percentile == 0.0
    assert d.replace(n_particles=10).n_particles == 10
    over = config.settings(["match=paper", "range_m=null", "top_n=3"])
    c = config.load(SignConfig, over, base=d)
    assert (c.top_n, c.match, c.range_m) == (3, "paper", None)
    with pytest.raises(InputError, match="unknown settings"):
        d.replace(nparticles=3)
    with pytest.raises(InputError, match="integer"):
        d.replace(n_particles=2.5)
    with pytest.raises(InputError, match="match"):
        d.replace(match="fuzzy")
    with pytest.raises(InputError, match="finite"):
        d.replace(compass_sigma_deg=float("nan"))
    with pytest.raises(InputError, match="n_particles must be >= 1"):
        d.replace(n_particles=0)
    with pytest.raises(InputError, match="key=value"):
        config.settings(["oops"])
    f = tmp_path / "c.json"
    f.write_text(json.dumps({"preset": "paper", "n_particles": 300}), encoding="utf-8")
    c = config.load_file(SignConfig, f)
    assert c.match == "paper" and c.n_particles == 300
    f.write_text("[", encoding="utf-8")
    with pytest.raises(InputError, match="cannot read config"):
        config.load_file(SignConfig, f)


def test_deprecated_config_loaders_still_work(tmp_path):
    d = SignConfig()
    f = tmp_path / "c.json"
    f.write_text(json.dumps({"preset": "paper", "n_particles": 300}), encoding="utf-8")
    with pytest.deprecated_call():
        assert SignConfig.load(f).n_particles == 300
    with pytest.deprecated_call():
        assert d.with_settings(["top_n=3"]).top_n == 3
    with pytest.deprecated_call():
        assert SignConfig.from_dict({"preset": "paper"}).match == "paper"
    with pytest.deprecated_call():
        assert d.overlay({"n_particles": 7}).n_particles == 7


def test_paper_preset_runs_end_to_end(m3):
    est = locate_signs(m3, _readings(m3, texts=("Cafe Java", "Volksbank Freiburg",
                                                "Baeckerei Mueller")),
                       rng=0, config=SignConfig.paper())  # fmt: skip
    assert est.ok and np.hypot(*(est.xy - TRUE_XY)) < 3.0


def test_two_equally_good_places_are_ambiguous_and_a_gps_fix_settles_it(m3):
    # two copies of the three-sign map 300 m apart: without GPS both copies explain the words
    # equally well, so the answer says so instead of pinning one
    m2 = replicate_map(m3, 2, spacing_m=300.0)
    obs = _readings(m3)
    statuses = []
    flag = SignConfig()  # the default since issue 14
    for seed in range(4):
        est = locate_signs(m2, obs, rng=seed, config=flag)
        statuses.append(est.status)
        assert est.located and len(est.hypotheses) >= 2
        if est.status == "ambiguous":
            assert est.reason == "best hypothesis does not dominate" and est.detail
            # the radius covers both copies (they are 300 m apart)
            assert est.radius_m > 100.0
            assert est.to_dict()["status"] == "ambiguous"
            assert est.to_geojson()["features"][0]["geometry"] is not None
    assert statuses.count("ambiguous") >= 3, statuses
    # without the rule (before issue 14), and the paper preset, one copy was pinned "ok"
    assert locate_signs(m2, obs, rng=0, config=SignConfig(flag_ambiguous=False)).ok
    assert locate_signs(m2, obs, rng=0, config=SignConfig.paper()).status == "ok"
    # a phone fix 20 m from the truth (claiming 10 m) picks the right copy, confidently
    lat, lon = m2.frame.to_latlon(TRUE_XY[0] + 20.0, TRUE_XY[1])
    est = locate_signs(
        m2, obs, rng=0, config=flag, gps={"lat": float(lat), "lon": float(lon), "accuracy_m": 10}
    )
    assert est.status == "ok" and np.hypot(*(est.xy - TRUE_XY)) < 10.0  # the copies: 300 m


def test_robust_gps_prior_keeps_the_true_signs_of_an_outlier_fix(m3):
    # an outlier fix 120 m off that claims 10 m: the plain prior's gate (range + 3 accuracy)
    # drops every true landmark, the robust one keeps them and the signs decide
    obs = _readings(m3)
    lat, lon = m3.frame.to_latlon(TRUE_XY[0] + 120.0, TRUE_XY[1])
    gps = {"lat": float(lat), "lon": float(lon), "accuracy_m": 10}
    plain = locate_signs(m3, obs, rng=0, gps=gps, config=SignConfig(gps_outlier_prob=0.0))
    assert plain.status == "unknown"
    est = locate_signs(m3, obs, rng=0, gps=gps)
    assert est.located and np.hypot(*(est.xy - TRUE_XY)) < 5.0


def _two_place_map():
    """The same two shops at two places 400 m apart, "Apotheke Alpha" 40 m north of
    "Baeckerei Beta" (facing unknown: readable from any side, reading range 50 m)."""
    from geosense.maps import LandmarkMap

    return LandmarkMap.from_arrays(
        frame=three_sign_map().frame,
        ids=["node/1", "node/2", "node/3", "node/4"],
        names=["Apotheke Alpha", "Baeckerei Beta"] * 2,
        xy=np.array([[0.0, 20.0], [0.0, -20.0], [400.0, 20.0], [400.0, -20.0]]),
        facing_deg=np.full(4, np.nan),
        range_m=np.full(4, 50.0),
        kinds=["amenity=pharmacy", "shop=bakery"] * 2,
    )


def test_two_places_each_explaining_one_word_are_ambiguous_not_a_confident_pin():
    # issue 14: confident far-off answers were modes explained by one sign. Here Alpha is read
    # due south and Beta due north: no position explains both (it would have to be north of
    # Alpha and south of Beta, which stands south of Alpha), at either of the two places. The
    # answer must say it rests on one sign and cover the places, not pin one of them.
    from geosense.signs.locate import WEAK_SUPPORT

    m = _two_place_map()
    truth = np.array([0.0, 40.0])
    obs = [Reading("Apotheke Alpha", 180.0), Reading("Baeckerei Beta", 0.0)]
    for seed in range(3):
        est = locate_signs(m, obs, rng=seed)
        assert est.status == "ambiguous" and est.reason == WEAK_SUPPORT, est.detail
        assert est.located and len(est.hypotheses) >= 2
        assert all(sum(x is not None for x in h.landmarks) == 1 for h in est.hypotheses)
        assert est.radius_m > 150.0  # covers both places, 400 m apart
        assert est.result is not None and est.result.modes[0].support == 1
    # the previous default (no support rule) pinned one of them with a small radius
    before = SignConfig(min_mode_support=0, flag_ambiguous=False, flag_unexplained=False)
    prev = locate_signs(m, obs, rng=0, config=before)
    assert prev.status == "ok" and prev.radius_m < 60.0
    # a GPS fix that agrees with one of them is the second piece of evidence: "ok" there
    lat, lon = m.frame.to_latlon(truth[0], truth[1] + 5.0)
    est = locate_signs(m, obs, rng=0, gps={"lat": float(lat), "lon": float(lon), "accuracy_m": 5})
    assert est.status == "ok" and np.hypot(*(est.xy - truth)) < 30.0


def test_two_signs_of_one_place_are_ok_and_count_as_two(m3):
    est = locate_signs(m3, _readings(m3, texts=("Cafe Java", "VOLKSBANK", "zzzz")), rng=0)
    assert est.status == "ok" and est.result is not None
    assert est.result.modes[0].support == 2
    # one sign read in three photos is still one sign
    b = float(bearing_deg(TRUE_XY, m3.xy[0]))
    one = [Reading("Cafe Java", b, image=k) for k in range(3)]
    est = locate_signs(m3, one, rng=0)
    assert est.status == "ambiguous" and est.result.modes[0].support == 1


def test_a_gps_fix_far_outside_its_accuracy_never_lets_a_far_answer_be_ok(m3):
    # the robust prior lets three signs outvote a fix 200 m off that claims 10 m; the answer
    # follows the signs but is not a confident one: "ambiguous", the radius reaching the fix
    from geosense.signs.locate import FAR_FROM_GPS

    obs = _readings(m3)
    lat, lon = m3.frame.to_latlon(TRUE_XY[0] + 200.0, TRUE_XY[1])
    gps = {"lat": float(lat), "lon": float(lon), "accuracy_m": 10}
    for seed in range(3):
        est = locate_signs(m3, obs, rng=seed, gps=gps)
        assert est.status == "ambiguous" and est.reason == FAR_FROM_GPS, est.detail
        assert np.hypot(*(est.xy - TRUE_XY)) < 5.0 and est.radius_m >= 190.0
    # without the consistency check the far answer was "ok" with a radius of a few metres ...
    blind = SignConfig(gps_consistency_sigmas=0, radius_counts_gps=False)
    off = locate_signs(m3, obs, rng=0, gps=gps, config=blind)
    assert off.status == "ok" and off.radius_m < 10.0
    # ... and with the fix counted in the misfit its disagreement widens that radius
    counted = locate_signs(m3, obs, rng=0, gps=gps, config=SignConfig(gps_consistency_sigmas=0))
    assert counted.status == "ok" and counted.radius_m > 2.0 * off.radius_m
    # a fix that agrees (30 m off, claiming 20 m) keeps it "ok"
    lat, lon = m3.frame.to_latlon(TRUE_XY[0] + 30.0, TRUE_XY[1])
    ok = locate_signs(m3, obs, rng=0, gps={"lat": float(lat), "lon": float(lon), "accuracy_m": 20})
    assert ok.status == "ok" and np.hypot(*(ok.xy - TRUE_XY)) < 5.0


def test_veto_fallback_locates_a_pose_whose_signs_face_away_but_only_as_ambiguous(m3):
    # behind Cafe Java (it faces south, the observer stands north of it): the facing veto
    # drops it, one observation is left and the default answers "unknown"; with the fallback
    # the soft model locates the pose, "ambiguous" unless a GPS fix agrees
    from geosense.signs.locate import SOFT_ONLY

    truth = np.array([10.0, 45.0])
    obs = _readings(m3, xy=truth, texts=("Cafe Java", "VOLKSBANK", "zzzz"))[:2]
    assert locate_signs(m3, obs, rng=0).status == "unknown"
    cfg = SignConfig(veto_fallback=True)
    est = locate_signs(m3, obs, rng=0, config=cfg)
    assert est.status == "ambiguous" and est.reason == SOFT_ONLY, est.detail
    assert np.hypot(*(est.xy - truth)) < 10.0
    lat, lon = m3.frame.to_latlon(truth[0] + 10.0, truth[1])
    gps = {"lat": float(lat), "lon": float(lon), "accuracy_m": 10}
    est = locate_signs(m3, obs, rng=0, config=cfg, gps=gps)
    assert est.status == "ok" and np.hypot(*(est.xy - truth)) < 10.0
    # the paper's hard rule stays hard
    assert locate_signs(m3, obs, rng=0, config=SignConfig.paper()).status == "unknown"

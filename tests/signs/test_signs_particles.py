"""The importance-sampling filter (paper 1, section III-B, eq. 3-5): proposal geometry, the
sensor model, trimming, log-space robustness, modes, and a seeded convergence test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from geosense.geo import bearing_deg
from geosense.signs.association import Observation
from geosense.signs.config import SignConfig
from geosense.signs.particles import estimate_pose, weighted_quantile
from geosense.signs.words import CleanReading, Reading
from geosense.sim.sign_observations import three_sign_map

TRUE_XY = np.array([2.0, -4.0])


def _obs(cands, bearing, probs=None, conf=1.0) -> Observation:
    cands = np.asarray(cands, dtype=np.intp)
    probs = np.ones(len(cands)) if probs is None else np.asarray(probs, float)
    r = CleanReading(Reading("x", bearing, conf), ("x",))
    return Observation(r, float(bearing), cands, probs, confidence=conf)


def _square_feet(m):
    """Per landmark of ``m``: the feet, outward normals and log priors of its node on a 10 m
    square building whose south-west corner is 3 m west and 8 m south of it
    (:func:`~geosense.signs.outlines.edge_feet`, scale 6 m)."""
    from geosense.signs.outlines import edge_feet

    feet, normals, lps = [], [], []
    for p in m.xy:
        sq = np.array([[-3, -8], [7, -8], [7, 2], [-3, 2]], float) + p
        f, nr, lp = edge_feet(np.asarray(p, float), sq, 6.0)
        feet.append(f), normals.append(nr), lps.append(lp)
    return np.array(feet), np.array(normals), np.array(lps)


def _three_sign_obs(xy=TRUE_XY, noise=None):
    m = three_sign_map()
    b = bearing_deg(xy, m.xy)
    if noise is not None:
        b = b + noise
    return m, [_obs([i], float(b[i]) % 360) for i in range(3)]


def test_convergence_on_the_three_sign_map_is_seeded_and_accurate():
    m, obs = _three_sign_obs()
    errs = []
    for seed in range(5):
        r = estimate_pose(obs, m.xy, m.range_m, np.random.default_rng(seed), SignConfig())
        errs.append(float(np.hypot(*(r.xy - TRUE_XY))))
        assert r.modes[0].landmarks == (0, 1, 2)
    assert max(errs) < 2.0, errs
    # reproducible with a seed
    a = estimate_pose(obs, m.xy, m.range_m, np.random.default_rng(7), SignConfig())
    b = estimate_pose(obs, m.xy, m.range_m, np.random.default_rng(7), SignConfig())
    assert np.array_equal(a.xy, b.xy) and a.radius_m == b.radius_m


def test_error_shrinks_with_more_particles():
    m, obs = _three_sign_obs()

    def mean_err(n):
        cfg = SignConfig(n_particles=n)
        rs = [estimate_pose(obs, m.xy, m.range_m, np.random.default_rng(s), cfg) for s in range(8)]
        return float(np.mean([np.hypot(*(r.xy - TRUE_XY)) for r in rs]))

    assert mean_err(4000) < mean_err(100)
    assert mean_err(4000) < 1.0


def test_refinement_round_stays_in_the_mode():
    m, obs = _three_sign_obs()
    cfg = SignConfig(refine=True)
    r = estimate_pose(obs, m.xy, m.range_m, np.random.default_rng(0), cfg)
    assert r.modes[0].landmarks == (0, 1, 2)
    assert np.hypot(*(r.xy - TRUE_XY)) < 2.0 and r.radius_m > 0


def test_noisy_bearings_still_converge_near_the_truth():
    rng = np.random.default_rng(3)
    errs = []
    for k in range(10):
        m, obs = _three_sign_obs(noise=rng.normal(0, 8.0, 3))
        r = estimate_pose(obs, m.xy, m.range_m, np.random.default_rng(k), SignConfig())
        errs.append(float(np.hypot(*(r.xy - TRUE_XY))))
    assert np.mean(errs) < 5.0, errs


def test_proposal_puts_particles_on_the_observed_ray_within_range():
    # one observation, one landmark: the particles are the proposal itself (eq. 3)
    m = three_sign_map()
    cfg = SignConfig(compass_sigma_deg=1e-6, avoid_buildings=False)
    r = estimate_pose([_obs([0], 180.0)], m.xy, m.range_m, np.random.default_rng(0), cfg)
    rel = r.particles - m.xy[0]
    # looking south (180) at the sign: the observer stands straight north of it ...
    assert np.allclose(rel[:, 0], 0.0, atol=1e-4)
    d = rel[:, 1]
    assert d.min() >= 0 and d.max() <= m.range_m[0]  # ... U(0, range) away
    assert abs(d.mean() - m.range_m[0] / 2) < 2.5


def test_the_paper_likelihood_is_zero_beyond_range():
    m, obs = _three_sign_obs()
    cfg = SignConfig.paper(trim_percentile=0.0)
    r = estimate_pose(obs, m.xy, m.range_m, np.random.default_rng(0), cfg)
    far = np.hypot(*(r.particles[:, None, :] - m.xy[None]).transpose(2, 0, 1)).max(axis=1)
    # a particle farther than range from every other sign than its own has zero weight
    d = np.hypot(*(r.particles[:, None, :] - m.xy[None]).transpose(2, 0, 1))
    out_of_all = (d > m.range_m[None]).sum(axis=1) >= 2
    assert np.all(r.weights[out_of_all] == 0.0)
    assert far.shape == (cfg.n_particles,)


def test_a_false_observation_cannot_veto_the_right_place():
    # three right observations and a wrong one: sign 0 again, at a bearing 120 deg off
    m, obs = _three_sign_obs()
    wrong = _obs([0], (float(bearing_deg(TRUE_XY, m.xy[0])) + 120.0) % 360)
    r = estimate_pose([*obs, wrong], m.xy, m.range_m, np.random.default_rng(1), SignConfig())
    assert np.hypot(*(r.xy - TRUE_XY)) < 3.0
    assert r.modes[0].landmarks == (0, 1, 2, -1)  # the wrong one is left unexplained


def test_the_paper_trimmed_estimator_softens_a_veto():
    # a wrong observation of a sign 300 m away (out of range of the truth): untrimmed, every
    # particle near the truth gets weight 0; trimmed (the paper), the lowest likelihood values
    # are raised to the percentile floor, so those particles keep a positive weight
    m, obs = _three_sign_obs()
    xy = np.vstack([m.xy, [[0.0, 300.0]]])
    rng_m = np.append(m.range_m, 50.0)
    wrong = _obs([3], 10.0)
    cfg = SignConfig.paper()
    r = estimate_pose([*obs, wrong], xy, rng_m, np.random.default_rng(1), cfg)
    near = np.hypot(*(r.particles - TRUE_XY).T) < 3.0
    assert near.any() and np.all(r.weights[near] > 0)
    assert r.weights[near].sum() > 0.1
    assert np.hypot(*(r.xy - TRUE_XY)) < 3.0
    # untrimmed, every particle has a zero factor: nothing is left to estimate from
    untrimmed = estimate_pose(
        [*obs, wrong], xy, rng_m, np.random.default_rng(1), cfg.replace(trim_percentile=0.0)
    )
    assert np.allclose(untrimmed.weights, 1.0 / cfg.n_particles)


def test_many_observations_stay_finite_in_log_space():
    m, obs = _three_sign_obs()
    many = obs * 12  # 36 observations: the product of likelihoods underflows in linear space
    r = estimate_pose(many, m.xy, m.range_m, np.random.default_rng(0), SignConfig())
    assert np.all(np.isfinite(r.weights)) and r.weights.sum() == pytest.approx(1.0)
    assert np.hypot(*(r.xy - TRUE_XY)) < 2.0


def test_modes_follow_data_associations_and_the_best_is_ranked_first():
    # a second copy of the three signs 300 m east, seen from the same bearings: two equally
    # good modes; each hypothesis is one copy, probabilities add up
    m = three_sign_map()
    xy = np.vstack([m.xy, m.xy + np.array([300.0, 0.0])])
    rng_m = np.concatenate([m.range_m, m.range_m])
    b = bearing_deg(TRUE_XY, m.xy)
    obs = [_obs([i, i + 3], float(b[i])) for i in range(3)]
    r = estimate_pose(obs, xy, rng_m, np.random.default_rng(0), SignConfig(n_particles=3000))
    keys = {md.landmarks for md in r.modes[:2]}
    assert keys == {(0, 1, 2), (3, 4, 5)}
    p = [md.probability for md in r.modes[:2]]
    assert abs(p[0] - p[1]) < 0.3 and sum(p) > 0.9
    centers = sorted(float(md.xy[0]) for md in r.modes[:2])
    assert abs(centers[0] - TRUE_XY[0]) < 3 and abs(centers[1] - TRUE_XY[0] - 300) < 3


def test_gps_prior_picks_the_right_copy():
    m = three_sign_map()
    xy = np.vstack([m.xy, m.xy + np.array([300.0, 0.0])])
    rng_m = np.concatenate([m.range_m, m.range_m])
    b = bearing_deg(TRUE_XY, m.xy)
    obs = [_obs([i, i + 3], float(b[i])) for i in range(3)]
    gps = TRUE_XY + np.array([315.0, 10.0])
    for seed in range(3):
        r = estimate_pose(
            obs, xy, rng_m, np.random.default_rng(seed), SignConfig(),
            gps_xy=gps, gps_accuracy_m=30.0,
        )  # fmt: skip
        assert r.modes[0].landmarks == (3, 4, 5)
        assert np.hypot(*(r.xy - TRUE_XY - np.array([300.0, 0.0]))) < 3.0


def test_radius_reflects_the_spread():
    m, obs = _three_sign_obs()
    tight = estimate_pose(obs, m.xy, m.range_m, np.random.default_rng(0), SignConfig())
    loose = estimate_pose(
        obs, m.xy, m.range_m, np.random.default_rng(0), SignConfig(compass_sigma_deg=25.0)
    )
    assert 0 < tight.radius_m < loose.radius_m


def test_mixture_weights_uniform_or_by_probability():
    o = _obs([1, 2, 3], 0.0, probs=[1.0, 0.5, 0.5])
    assert o.weights("uniform").tolist() == pytest.approx([1 / 3] * 3)
    assert o.weights("probability").tolist() == pytest.approx([0.5, 0.25, 0.25])


def test_weighted_quantile():
    v = np.array([5.0, 1.0, 3.0])
    assert weighted_quantile(v, np.array([0.0, 1.0, 0.0]), 0.9) == 1.0
    assert weighted_quantile(v, np.ones(3), 1.0) == 5.0
    assert math.isnan(weighted_quantile(np.zeros(0), np.zeros(0), 0.5))


def test_needs_an_observation():
    m = three_sign_map()
    with pytest.raises(ValueError):
        estimate_pose([], m.xy, m.range_m, np.random.default_rng(0))


def _soft(m, q, s, tail):
    n = len(m)
    return {
        "position_sd": np.full(n, s),
        "range_tail": np.full(n, tail),
        "off_point": np.full(n, q),
    }


def test_soft_model_converges_on_the_three_sign_map_and_keeps_a_sign_off_its_point_associated():
    m, obs = _three_sign_obs()
    cfg = SignConfig()
    r = estimate_pose(
        obs, m.xy, m.range_m, np.random.default_rng(0), cfg, **_soft(m, 0.15, 160.0, 20.0)
    )
    assert r.modes[0].landmarks == (0, 1, 2)
    assert np.hypot(*(r.xy - TRUE_XY)) < 2.0
    # one sign hangs 12 m from its map point: all three stay associated
    moved = m.xy.copy()
    moved[2] = moved[2] + np.array([12.0, 0.0])
    b = bearing_deg(TRUE_XY, moved)
    obs2 = [_obs([i], float(b[i]) % 360) for i in range(3)]
    for k in range(3):
        soft = estimate_pose(
            obs2, m.xy, m.range_m, np.random.default_rng(k), cfg, **_soft(m, 0.15, 160.0, 20.0)
        )
        assert soft.modes[0].landmarks == (0, 1, 2)


def test_soft_terms_match_the_formula():
    from geosense.signs.particles import _problem, _soft_terms

    m, obs = _three_sign_obs()
    cfg = SignConfig()
    q, s, tail = 0.3, 20.0, 10.0
    pb = _problem(
        obs,
        m.xy,
        m.range_m,
        cfg,
        np.full(len(m), s),
        np.full(len(m), tail),
        np.full(len(m), q),
    )
    rng = np.random.default_rng(0)
    x = rng.normal(0.0, 40.0, (50, 2))
    t, _ = _soft_terms(x, pb, math.radians(10.0))
    sig = math.radians(10.0)
    for p in range(0, 50, 7):
        for j in range(3):
            lm = m.xy[obs[j].candidates[0]]
            d = float(np.hypot(*(lm - x[p])))
            pred = math.atan2(lm[0] - x[p, 0], lm[1] - x[p, 1])
            r = (math.radians(obs[j].bearing_deg) - pred + math.pi) % (2 * math.pi) - math.pi
            wide = math.sqrt(sig**2 + math.atan(s / max(d, 1.0)) ** 2)
            bear = (1 - q) * math.exp(-0.5 * (r / sig) ** 2) / sig + q * math.exp(
                -0.5 * (r / wide) ** 2
            ) / wide
            R = float(m.range_m[obs[j].candidates[0]])
            dist = math.exp(-0.5 * (max(d - R, 0.0) / tail) ** 2) / (
                R + tail * math.sqrt(math.pi / 2)
            )
            want = math.log(bear / math.sqrt(2 * math.pi) * dist)
            assert t[p, j, 0] == pytest.approx(want, rel=1e-9, abs=1e-9)


def test_spans_a_street_name_is_read_anywhere_along_its_stretch():
    from geosense.signs.spans import span_residual

    a, b = np.array([-50.0, 20.0]), np.array([50.0, 20.0])
    x = np.zeros(2)
    # any bearing that crosses the stretch has no residual, the distance is to the crossing
    for deg in (-60.0, -20.0, 0.0, 45.0, 68.0):
        r, d = span_residual(x, a, b, np.radians(np.array(deg)))
        assert abs(float(r)) < 1e-9
        assert float(d) == pytest.approx(20.0 / math.cos(math.radians(deg)))
    # beyond its end: the angle to the nearer end
    r, d = span_residual(x, a, b, np.radians(np.array(90.0)))
    assert math.degrees(float(r)) == pytest.approx(90.0 - math.degrees(math.atan2(50, 20)))
    assert float(d) == pytest.approx(math.hypot(50, 20))
    # a zero-length span is a point
    r, d = span_residual(x, a, a, np.radians(np.array(0.0)))
    assert math.degrees(float(r)) == pytest.approx(-math.degrees(math.atan2(-50, 20)))
    assert float(d) == pytest.approx(math.hypot(50, 20))


def test_spans_for_a_real_map_cover_street_plates_only(munich_map):
    from geosense.signs.spans import spans_for_map

    sp = spans_for_map(munich_map)
    assert sp is spans_for_map(munich_map)  # cached
    length = np.hypot(*(sp[:, 1] - sp[:, 0]).T)
    assert np.all(length[~munich_map.is_street] == 0)
    assert np.mean(length[munich_map.is_street] > 0) > 0.95
    # the plate stands by its span (set back half the street width plus a metre)
    a, b = sp[:, 0], sp[:, 1]
    seg = b - a
    t = np.clip(((munich_map.xy - a) * seg).sum(1) / np.maximum((seg**2).sum(1), 1e-9), 0, 1)
    off = np.hypot(*(munich_map.xy - (a + t[:, None] * seg)).T)
    assert np.percentile(off[munich_map.is_street], 90) < 15.0


def test_soft_terms_on_padded_problems_equal_the_unpadded_cells():
    from geosense.signs.particles import _problem, _soft_terms

    m, _ = _three_sign_obs()
    obs = [_obs([0, 1, 2], 30.0, probs=[0.5, 0.3, 0.2]), _obs([1], 200.0), _obs([2, 0], 100.0)]
    n = len(m)
    soft = (np.full(n, 20.0), np.full(n, 10.0), np.full(n, 0.3))
    cfg = SignConfig()
    padded = _problem(obs, m.xy, m.range_m, cfg, *soft)
    x = np.random.default_rng(3).normal(0.0, 30.0, (40, 2))
    t, db = _soft_terms(x, padded, 0.2)
    assert t.shape == (40, 3, 3)
    assert np.all(np.isneginf(t[:, 1, 1:])) and np.all(np.isneginf(t[:, 2, 2]))
    for j, o in enumerate(obs):  # each observation alone has no padding
        alone = _problem([o], m.xy, m.range_m, cfg, *soft)
        tj, dbj = _soft_terms(x, alone, 0.2)
        k = len(o)
        np.testing.assert_allclose(t[:, j, :k], tj[:, 0, :k], rtol=1e-12)
        np.testing.assert_allclose(db[:, j, :k], dbj[:, 0, :k], rtol=1e-12)


# ----------------------------------------------------- how the proposing observation weighs
@pytest.mark.parametrize("weighting", ["leave_out", "all", "balance"])
def test_every_weighting_converges_on_the_three_sign_map(weighting):
    m, obs = _three_sign_obs(noise=np.array([3.0, -4.0, 2.0]))
    cfg = SignConfig(weighting=weighting)
    errs = [
        float(np.hypot(*(estimate_pose(obs, m.xy, m.range_m, np.random.default_rng(s), cfg).xy
                         - TRUE_XY)))
        for s in range(4)
    ]  # fmt: skip
    assert max(errs) < 3.0, errs


def test_the_weightings_differ_by_the_proposing_observations_factor():
    """The same particles: "leave_out" (the paper) sums the other observations' log factors,
    "all" every observation's, "balance" every observation's minus the log of their
    proposal-share-weighted mean (multiple importance sampling, the balance heuristic)."""
    from geosense.signs import particles as pt

    m, obs = _three_sign_obs()
    rng = np.random.default_rng(1)
    cfg = SignConfig(outlier_prob=0.05)
    pb = pt._problem(obs, m.xy, m.range_m, cfg)
    sigma = math.radians(cfg.compass_sigma_deg)
    prop = pt._propose(pb, 300, sigma, rng)
    red = pt._reduce(prop.x, pb, sigma)
    floor = pt._floors(red.raw, prop.own, cfg.trim_percentile, pb.log_u0)
    fac, _ = pt._factors(red, pb, floor)
    out = {}
    for w in ("leave_out", "all", "balance"):
        lik = pt._Likelihood(pb, sigma, floor, None, None, weighting=w)
        out[w], _ = pt._log_weights(red, prop.x, prop.own, lik)
    rows = np.arange(len(prop.x))
    assert np.allclose(out["all"], fac.sum(axis=1))
    assert np.allclose(out["leave_out"], fac.sum(axis=1) - fac[rows, prop.own])
    mean = np.log(np.exp(fac).mean(axis=1))
    assert np.allclose(out["balance"], fac.sum(axis=1) - mean)
    assert not np.allclose(out["all"], out["leave_out"])


def test_an_unknown_weighting_is_a_config_error():
    from geosense.errors import InputError

    with pytest.raises(InputError, match="weighting"):
        SignConfig(weighting="others")
    with pytest.raises(InputError, match="outline_legibility"):
        SignConfig(outline_legibility=3)


def _gauss(x, target, beta, s):
    """Density of bearing ``beta`` (rad) from ``x`` to ``target`` under noise ``s`` (rad)."""
    pred = math.atan2(target[0] - x[0], target[1] - x[1])
    r = (beta - pred + math.pi) % (2 * math.pi) - math.pi
    return math.exp(-0.5 * (r / s) ** 2) / (s * math.sqrt(2 * math.pi))


def test_frontage_terms_match_the_formula_and_a_zero_share_is_the_point_model():
    from geosense.signs.particles import FrontageModel, _problem, _terms

    m, obs = _three_sign_obs()
    n = len(m)
    sig = math.radians(10.0)
    # each landmark on a 10 m square building whose south-west corner is 3 m west, 8 m south
    feet, normals, lps = _square_feet(m)
    q, sd = 0.4, 3.0
    fr = FrontageModel(np.full(n, q), feet, normals, lps, sd)
    cfg = SignConfig()
    x = np.random.default_rng(0).normal(0.0, 40.0, (60, 2))
    t0, _ = _terms(x, _problem(obs, m.xy, m.range_m, cfg), sig)
    t, db = _terms(x, _problem(obs, m.xy, m.range_m, cfg, frontage=fr), sig)
    off = FrontageModel(np.zeros(n), feet, normals, lps, sd)
    np.testing.assert_array_equal(
        _terms(x, _problem(obs, m.xy, m.range_m, cfg, frontage=off), sig)[0], t0
    )
    checked = 0
    for p in range(60):
        for j in range(3):
            li = obs[j].candidates[0]
            R = float(m.range_m[li])
            beta = math.radians(obs[j].bearing_deg)

            d_pt = float(np.hypot(*(m.xy[li] - x[p])))
            lik = (1 - q) * _gauss(x[p], m.xy[li], beta, sig) / R if d_pt <= R else 0.0
            for k in range(feet.shape[1]):
                v = feet[li, k] - x[p]
                d = float(np.hypot(*v))
                if not np.isfinite(lps[li, k]) or v @ normals[li, k] >= 0 or d > R:
                    continue  # padding, a facade seen from behind, out of range
                s = math.sqrt(sig**2 + math.atan(sd / max(d, 1.0)) ** 2)
                lik += q * math.exp(lps[li, k]) * _gauss(x[p], feet[li, k], beta, s) / R
            if lik > 1e-250:
                assert t[p, j, 0] == pytest.approx(math.log(lik), rel=1e-9, abs=1e-9)
                checked += 1
            else:
                assert t[p, j, 0] < -500
            assert abs(db[p, j, 0]) <= math.pi
    assert checked > 20


def test_the_pose_level_frontage_prior_mixes_two_worlds_of_whole_poses():
    """With ``point_prior`` pi0 a particle's weight is ``pi0 prod(point factors) + (1 - pi0)
    prod(frontage mixtures)`` (each factor floored and the proposer left out as before); pi0 =
    0 is the per-sign mixture, bit for bit."""
    from geosense.signs import particles as pt

    m, obs = _three_sign_obs()
    n = len(m)
    feet, normals, lps = _square_feet(m)
    cfg = SignConfig()
    sigma = math.radians(cfg.compass_sigma_deg)
    x = np.random.default_rng(2).normal(0.0, 40.0, (200, 2))
    own = np.random.default_rng(3).integers(0, 3, 200)

    def weights(pi0: float, q: float = 0.5) -> np.ndarray:
        fr = pt.FrontageModel(np.full(n, q), feet, normals, lps, 3.0, pi0)
        pb = pt._problem(obs, m.xy, m.range_m, cfg, frontage=fr)
        red = pt._reduce(x, pb, sigma)
        floor = np.full(3, -np.inf)
        return pt._log_weights(red, x, own, pt._Likelihood(pb, sigma, floor, None, None))[0]

    rows = np.arange(200)

    def leave_out_sum(t: np.ndarray) -> np.ndarray:  # the outlier mixture, proposer left out
        raw = pt._logsumexp(t, axis=2)
        red = pt._Reduced(raw, np.zeros(raw.shape, np.intp), raw)
        fac, _ = pt._factors(red, pb_off, np.full(3, -np.inf))
        fac[rows, own] = 0.0
        return fac.sum(axis=1)

    off = pt.FrontageModel(np.zeros(n), feet, normals, lps, 3.0)
    pb_off = pt._problem(obs, m.xy, m.range_m, cfg, frontage=off)
    on = pt.FrontageModel(np.full(n, 0.5), feet, normals, lps, 3.0)
    w_point = leave_out_sum(
        pt._terms(x, pt._problem(obs, m.xy, m.range_m, cfg, frontage=off), sigma)[0]
    )
    w_mix = leave_out_sum(
        pt._terms(x, pt._problem(obs, m.xy, m.range_m, cfg, frontage=on), sigma)[0]
    )
    np.testing.assert_array_equal(weights(0.0), w_mix)
    for pi0 in (0.3, 0.8):
        expect = np.logaddexp(math.log(pi0) + w_point, math.log1p(-pi0) + w_mix)
        fin = np.isfinite(expect)
        assert fin.sum() > 20
        np.testing.assert_allclose(weights(pi0)[fin], expect[fin], rtol=1e-9, atol=1e-9)
    assert not np.allclose(weights(0.8)[fin], w_mix[fin])


def test_plate_span_terms_match_the_formula():
    from geosense.signs.particles import _problem, _terms

    m, obs = _three_sign_obs()
    n = len(m)
    sig = math.radians(10.0)
    half = np.array([15.0, 0.0])  # a 30 m east-west span through each plate
    spans = np.stack([m.xy - half, m.xy + half], axis=1)
    q = 0.3
    cfg = SignConfig()
    x = np.random.default_rng(1).normal(0.0, 40.0, (60, 2))
    t0, _ = _terms(x, _problem(obs, m.xy, m.range_m, cfg), sig)
    t, _ = _terms(x, _problem(obs, m.xy, m.range_m, cfg, plate_spans=(spans, np.full(n, q))), sig)
    same, _ = _terms(x, _problem(obs, m.xy, m.range_m, cfg, plate_spans=(spans, np.zeros(n))), sig)
    np.testing.assert_array_equal(same, t0)
    checked = 0
    for p in range(60):
        for j in range(3):
            li = obs[j].candidates[0]
            R = float(m.range_m[li])
            beta = math.radians(obs[j].bearing_deg)
            a, b = spans[li]
            ang = [math.atan2(*(v - x[p])) for v in (a, b)]
            width = abs((ang[1] - ang[0] + math.pi) % (2 * math.pi) - math.pi)
            rel = [(beta - g + math.pi) % (2 * math.pi) - math.pi for g in ang]
            inside = rel[0] * rel[1] <= 0 and abs(rel[0]) + abs(rel[1]) <= width + 1e-9
            r = 0.0 if inside else min(abs(rel[0]), abs(rel[1]))
            # distance to where the sight line meets the span (or to the nearer end)
            u = np.array([math.sin(beta), math.cos(beta)])
            e = b - a
            den = u[0] * e[1] - u[1] * e[0]
            tt = ((a - x[p])[0] * e[1] - (a - x[p])[1] * e[0]) / den
            near = a if abs(rel[0]) <= abs(rel[1]) else b
            d = tt if inside and tt > 0 else float(np.hypot(*(near - x[p])))
            d_pt = float(np.hypot(*(m.xy[li] - x[p])))
            lik = (1 - q) * _gauss(x[p], m.xy[li], beta, sig) / R if d_pt <= R else 0.0
            if d <= R:
                lik += (
                    q * math.exp(-0.5 * (r / sig) ** 2) / (width + math.sqrt(2 * math.pi) * sig) / R
                )
            if lik > 1e-250:
                assert t[p, j, 0] == pytest.approx(math.log(lik), rel=1e-7, abs=1e-7)
                checked += 1
    assert checked > 20

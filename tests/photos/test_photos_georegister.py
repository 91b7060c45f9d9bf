"""2-D similarity (AMIGO eq. 1-3), RANSAC, reflection, degenerate cases."""

from __future__ import annotations

import numpy as np
import pytest

from geosense.errors import InputError
from geosense.photos.georegister import (
    GeoContext,
    Similarity2D,
    collinearity,
    fit_similarity,
    heading_from_vector,
    ransac_similarity,
)


def _random_sim(rng, reflect=False):
    s, th = rng.uniform(0.2, 5.0), rng.uniform(-np.pi, np.pi)
    return Similarity2D(s * np.cos(th), s * np.sin(th), *rng.uniform(-100, 100, 2), reflect)


@pytest.mark.parametrize("reflect", [False, True])
def test_photos_fit_similarity_recovers_exact_transform(reflect):
    rng = np.random.default_rng(1)
    for _ in range(20):
        true = _random_sim(rng, reflect)
        src = rng.uniform(-10, 10, (6, 2))
        fit = fit_similarity(src, true.apply(src), reflect=reflect)
        np.testing.assert_allclose([fit.u, fit.v, fit.tx, fit.ty],
                                   [true.u, true.v, true.tx, true.ty], atol=1e-9)  # fmt: skip


def test_photos_two_points_is_eq3_minimal_case():
    src = np.array([[0.0, 0.0], [2.0, 0.0]])
    dst = np.array([[5.0, 5.0], [5.0, 9.0]])
    fit = fit_similarity(src, dst)
    assert fit.scale == pytest.approx(2.0)
    assert fit.rotation_deg == pytest.approx(90.0)
    np.testing.assert_allclose(fit.apply(src), dst, atol=1e-12)


def test_photos_fit_similarity_degenerate_inputs_raise():
    with pytest.raises(InputError):
        fit_similarity(np.zeros((1, 2)), np.zeros((1, 2)))
    with pytest.raises(InputError):
        fit_similarity(np.zeros((3, 2)), np.ones((3, 2)))


def test_photos_ransac_rejects_bad_tags_and_detects_reflection():
    rng = np.random.default_rng(5)
    true = _random_sim(rng, reflect=True)
    src = rng.uniform(-20, 20, (15, 2))
    dst = true.apply(src) + rng.normal(0, 0.3, (15, 2))
    bad = [2, 7, 11]
    dst[bad] += rng.uniform(30, 60, (3, 2))
    fit = ransac_similarity(src, dst, threshold_m=2.0, rng=rng)
    assert fit.sim.reflect is True
    assert set(np.flatnonzero(~fit.inliers)) == set(bad)
    assert fit.rms_m < 1.0
    probe = rng.uniform(-20, 20, (5, 2))
    assert np.max(np.linalg.norm(fit.sim.apply(probe) - true.apply(probe), axis=1)) < 1.0
    no_refl = ransac_similarity(src, dst, threshold_m=2.0, rng=rng, allow_reflection=False)
    assert no_refl.sim.reflect is False and no_refl.inliers.sum() < fit.inliers.sum()


def test_photos_vectors_transform_without_translation_and_heading():
    sim = Similarity2D(0.0, 3.0, 100.0, -50.0)  # 90 deg counter-clockwise
    north = sim.apply_vector(np.array([0.0, 1.0]))
    assert heading_from_vector(north) == pytest.approx(270.0)
    assert heading_from_vector(np.array([0.0, 1.0])) == 0.0
    assert heading_from_vector(np.array([-1.0, -1e-12])) == pytest.approx(270.0)


def test_photos_collinearity():
    line = np.stack([np.linspace(0, 10, 8), 2 * np.linspace(0, 10, 8)], axis=1)
    assert collinearity(line) < 1e-9
    assert collinearity(np.array([[0.0, 0], [10, 0], [0, 10], [10, 10]])) == pytest.approx(1.0)


def test_photos_geocontext_json_shape():
    d = GeoContext(status="unknown", reason="too few photos").to_dict()
    assert set(d) >= {"status", "reason", "lat", "lon", "heading_deg", "scene", "distance_m",
                      "cluster", "candidates", "refined"}  # fmt: skip
    assert d["scene"] == {"lat": None, "lon": None}
    assert d["cluster"] == {"photos": 0, "inliers": 0}


def test_photos_geocontext_geojson_of_an_unknown_has_only_the_photos():
    cands = [
        {"name": "a.jpg", "rank": 1, "lat": 46.5, "lon": 6.5, "in_cluster": True},
        {"name": "b.jpg", "rank": 2, "lat": 47.5, "lon": 6.5, "in_cluster": False},
        {"name": "c.jpg", "rank": 3, "lat": None, "lon": None, "in_cluster": False},
    ]
    g = GeoContext(status="unknown", reason="too few photos", candidates=cands).to_geojson()
    assert g["type"] == "FeatureCollection"
    assert g["properties"] == {"status": "unknown", "reason": "too few photos",
                               "cluster_photos": 0, "inliers": 0}  # fmt: skip
    assert [f["properties"]["name"] for f in g["features"]] == ["a.jpg"]
    assert g["features"][0]["geometry"] == {"type": "Point", "coordinates": [6.5, 46.5]}


def test_photos_geocontext_to_dict_is_a_copy():
    ctx = GeoContext(status="unknown", reason="x", details={"timing": {"total_s": 1.0}})
    d = ctx.to_dict()
    d["details"].pop("timing")
    assert ctx.to_dict()["details"] == {"timing": {"total_s": 1.0}}

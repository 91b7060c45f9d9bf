"""A reconstruction that failed is remembered in the index (``INDEX/failed/``): the same query
on the same cluster answers "structure-from-motion failed" again without running SfM."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image, ImageDraw, ImageFilter

from geosense.photos.cache import failed_sfm_key, sfm_failed_before
from geosense.photos.config import IndexConfig, PhotoConfig
from geosense.photos.index import build_index
from geosense.photos.locate import geotag_photo


def _one_view(rng: np.random.Generator) -> Image.Image:
    """A textured 640x480 view; every photo below is this view, so the cameras share one
    centre and nothing can be triangulated: COLMAP's mapper finds no initial pair."""
    img = Image.fromarray(rng.integers(0, 255, (480, 640), dtype=np.uint8))
    img = img.filter(ImageFilter.GaussianBlur(2)).convert("RGB")
    d = ImageDraw.Draw(img)
    for _ in range(150):
        x, y = (int(v) for v in rng.integers(0, 600, 2))
        w, h = (int(v) for v in rng.integers(8, 50, 2))
        d.rectangle([x, y, x + w, y + h], fill=tuple(int(v) for v in rng.integers(0, 255, 3)))
    return img


def _one_centre_index(tmp_path, seed: int):
    """An index of seven copies of :func:`_one_view` (other JPEG qualities: other files, the
    query not one of them) tagged within a metre, and the query's path: SfM fails on it."""
    img = _one_view(np.random.default_rng(seed))
    photos = tmp_path / "photos"
    photos.mkdir()
    rows = ["name,lat,lon,accuracy_m"]
    for i in range(7):
        img.save(photos / f"p{i:02d}.jpg", quality=80 + 2 * i)
        rows.append(f"p{i:02d}.jpg,{60.17 + 1e-5 * i:.7f},{24.94 + 1e-5 * (i % 3):.7f},10")
    (tmp_path / "gps.csv").write_text("\n".join(rows) + "\n")
    query = tmp_path / "query.jpg"
    img.save(query, quality=79)
    idx = build_index(photos, tmp_path / "index", gps_csv=tmp_path / "gps.csv",
                      config=IndexConfig(max_image_size=640))  # fmt: skip
    return idx, query


@pytest.mark.slow
def test_a_failed_reconstruction_is_not_run_again(tmp_path):
    idx, query = _one_centre_index(tmp_path, 0)

    first = geotag_photo(idx, query)
    assert first.status == "unknown"
    assert first.reason == "structure-from-motion failed for the cluster"
    assert "reconstruct_s" in first.details["timing"]
    assert "sfm_failed_before" not in first.details
    records = sorted((tmp_path / "index" / "failed").glob("*.json"))
    assert len(records) == 1
    rec = json.loads(records[0].read_text())
    assert rec["format"] == "geosense-failed-sfm" and len(rec["names"]) == 7

    again = geotag_photo(idx, query)
    assert (again.status, again.reason) == (first.status, first.reason)
    assert again.details["sfm_failed_before"] is True
    assert "reconstruct_s" not in again.details["timing"]
    assert "failed_sfm_s" in again.details["timing"]  # the record answered, SfM did not run

    # the record is found by its key; without the cache nothing is read or written
    assert sfm_failed_before(idx, rec["key"])
    amigo = geotag_photo(idx, query, config=PhotoConfig(use_cache=False))
    assert "reconstruct_s" in amigo.details["timing"]
    assert amigo.reason == first.reason
    assert len(list((tmp_path / "index" / "failed").glob("*.json"))) == 1


def test_the_failed_sfm_key_names_every_input_of_the_attempt():
    from geosense.photos.index import Features

    rng = np.random.default_rng(0)
    feats = Features(rng.random((50, 6), dtype=np.float32),
                     rng.integers(0, 255, (50, 128), dtype=np.uint8), None)  # fmt: skip
    other = Features(feats.keypoints[:49], feats.descriptors[:49], None)
    base = dict(seed=0, mapper_threads=1, query_features=feats)
    key = failed_sfm_key(["a.jpg", "b.jpg"], "q" * 64, **base)
    assert key == failed_sfm_key(["b.jpg", "a.jpg"], "q" * 64, **base)  # order-free
    assert key != failed_sfm_key(["a.jpg"], "q" * 64, **base)
    assert key != failed_sfm_key(["a.jpg", "b.jpg"], "r" * 64, **base)
    assert key != failed_sfm_key(["a.jpg", "b.jpg"], "q" * 64, **{**base, "seed": 1})
    assert key != failed_sfm_key(["a.jpg", "b.jpg"], "q" * 64, **{**base, "mapper_threads": 2})
    # the same file extracted another way (query_first_octave) is another attempt
    assert key != failed_sfm_key(["a.jpg", "b.jpg"], "q" * 64, **{**base, "query_features": other})
    # the narrow-baseline attempt is another attempt; keys without it are as they were
    assert key != failed_sfm_key(["a.jpg", "b.jpg"], "q" * 64, **{**base, "narrow": True})
    assert key == failed_sfm_key(["a.jpg", "b.jpg"], "q" * 64, **{**base, "narrow": False})


def test_the_narrow_baseline_settings_are_colmap_mapper_options():
    import pycolmap

    from geosense.photos.sfm import NARROW_BASELINE

    opts = pycolmap.IncrementalPipelineOptions().mapper
    for key, value in NARROW_BASELINE.items():
        assert getattr(opts, key) != value  # not COLMAP's default already
        setattr(opts, key, value)
        assert getattr(opts, key) == pytest.approx(value)


@pytest.mark.slow
def test_the_narrow_retry_runs_once_and_its_failure_is_remembered_too(tmp_path):
    idx, query = _one_centre_index(tmp_path, 1)
    cfg = PhotoConfig(sfm_narrow_retry=True)

    first = geotag_photo(idx, query, config=cfg)  # one centre: no baseline is narrow enough
    assert first.reason == "structure-from-motion failed for the cluster"
    assert "reconstruct_s" in first.details["timing"]
    records = sorted((tmp_path / "index" / "failed").glob("*.json"))
    assert len(records) == 2  # the default mapping's and the narrow one's
    again = geotag_photo(idx, query, config=cfg)
    assert again.reason == first.reason and again.details["sfm_failed_before"] is True
    assert "reconstruct_s" not in again.details["timing"]
    # without the option only the default attempt's record is read
    plain = geotag_photo(idx, query)
    assert plain.details["sfm_failed_before"] is True
    # the expansion finds the same seven photos again: nothing new to try, the answer stands
    expanded = geotag_photo(idx, query, config=PhotoConfig(query_expansion=True))
    assert expanded.reason == first.reason
    qe = expanded.details["query_expansion"]
    assert qe["result"] == "the same cluster" and qe["cluster_photos"] == 7
    assert set(qe["neighbours"]) | set(qe["sources"]) == {f"p{i:02d}.jpg" for i in range(7)}

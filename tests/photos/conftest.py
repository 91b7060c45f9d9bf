"""Fixtures of the photo-geotagging tests: the Strecha fountain on the globe, indexed once."""

from __future__ import annotations

import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from photo_images import noise_photo

FOUNTAIN_SEED = 2026
FOUNTAIN_SIGMA_M = 1.0


@pytest.fixture(scope="session")
def fountain_dir(shared_data: Path) -> Path:
    d = shared_data / "multiview" / "strecha_fountain_P11"
    if not d.is_dir():
        pytest.skip(f"{d} is absent")
    return d


@pytest.fixture(scope="session")
def fountain(fountain_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    """All 11 fountain photos as 1024-px copies with 1 m Gaussian GPS noise in EXIF, indexed
    once per session. A query is located from the other ten (the index excludes a query's own
    photo), so every photo is a held-out query. ``fresh`` is a copy of the index as built (no
    pairs matched, no scene cached), for tests that need a fresh index: copy it, never use
    it in place."""
    from geosense.photos.groundtruth import load_ground_truth, noisy_tags, write_tagged_copies
    from geosense.photos.index import IndexConfig, build_index

    gt = load_ground_truth(fountain_dir)
    tags = noisy_tags(gt, FOUNTAIN_SIGMA_M, np.random.default_rng(FOUNTAIN_SEED))
    root = tmp_path_factory.mktemp("fountain")
    photos = write_tagged_copies(
        fountain_dir, gt, tags, root / "photos", accuracy_m=FOUNTAIN_SIGMA_M, max_size=1024
    )
    cfg = IndexConfig(max_image_size=1024, max_num_features=2048)
    index = build_index(photos, root / "index", config=cfg)
    shutil.copytree(index.root, root / "fresh")
    return SimpleNamespace(
        gt=gt, tags=tags, photos=photos, index=index, root=root, fresh=root / "fresh"
    )


@pytest.fixture(scope="session")
def berlin_dir(shared_data: Path) -> Path:
    d = shared_data / "multiview" / "opensfm_berlin" / "images"
    if not d.is_dir():
        pytest.skip(f"{d} is absent")
    return d


@pytest.fixture(scope="session")
def berlin_index(berlin_dir: Path, tmp_path_factory: pytest.TempPathFactory):
    """The three OpenSfM Berlin phone photos (real EXIF GPS), indexed at 1024 px."""
    from geosense.photos.index import IndexConfig, build_index

    out = tmp_path_factory.mktemp("berlin") / "index"
    return build_index(berlin_dir, out, config=IndexConfig(max_image_size=1024))


@pytest.fixture(scope="session")
def tiny_index(tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    """Four generated, GPS-tagged photos indexed at 256 px (no real data needed): the
    pre-existing index the bad-input tests prove untouched."""
    from geosense.photos.index import IndexConfig, build_index

    root = tmp_path_factory.mktemp("tiny")
    photos = root / "photos"
    photos.mkdir()
    for k in range(4):
        noise_photo(photos / f"p{k}.jpg", k, gps=(46.5 + 1e-4 * k, 6.5 + 1e-4 * k))
    cfg = IndexConfig(max_image_size=256, max_num_features=256)
    index = build_index(photos, root / "index", config=cfg)
    return SimpleNamespace(photos=photos, index=index, root=index.root)

"""The photo index: the same photos give the same index; any photo name works with COLMAP."""

from __future__ import annotations

import json
import shutil

from photo_images import noise_photo

from geosense.photos.index import IndexConfig, build_index, extract_query_features
from geosense.photos.retrieve import match_query

CFG = IndexConfig(max_image_size=320, max_num_features=512)


def _collection(d, names):
    for k, name in enumerate(names):
        (d / name).parent.mkdir(parents=True, exist_ok=True)
        noise_photo(d / name, k, gps=(46.5, 6.5 + 1e-4 * k), size=(320, 240))
    return d


def test_photos_same_photos_same_index(tmp_path):
    photos = _collection(tmp_path / "photos", ["b.jpg", "a.jpg", "sub/c.jpg"])
    one = build_index(photos, tmp_path / "one", config=CFG)
    two = build_index(photos, tmp_path / "two", config=CFG)
    # image ids follow the names, whatever order COLMAP's threads finished in
    assert one.image_ids == two.image_ids == {"a.jpg": 1, "b.jpg": 2, "sub/c.jpg": 3}
    assert (one.root / "visual_index.bin").read_bytes() == (
        two.root / "visual_index.bin"
    ).read_bytes()
    m1 = json.loads((one.root / "index.json").read_text())
    m2 = json.loads((two.root / "index.json").read_text())
    assert m1["photos"] == m2["photos"] and m1["visual_index_sha256"] == m2["visual_index_sha256"]


def test_photos_names_with_spaces_are_matched(tmp_path):
    photos = _collection(tmp_path / "photos", ["a b.jpg", "other.jpg"])
    shutil.copy(photos / "a b.jpg", photos / "copy of a.jpg")
    idx = build_index(photos, tmp_path / "index", config=CFG)
    q = extract_query_features(photos / "copy of a.jpg", idx.config)
    found = match_query(idx, q, ["a b.jpg", "other.jpg"])
    assert len(found[0]) > 100  # the same picture: many verified matches
    assert len(found[1]) < 30  # another picture's noise: none to speak of

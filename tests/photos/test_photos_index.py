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


def _with_compass(path, heading_deg, seed):
    """A noise photo whose EXIF holds GPS and a compass heading (the simulator's writer)."""
    from PIL import Image

    from geosense.sim.exif import make_exif

    noise_photo(path, seed, size=(320, 240))
    ex = make_exif(320, 240, 60.0, datetime="2024:06:01 10:00:00", gps=(46.5, 6.5 + 1e-4 * seed,
                   5.0), heading_deg=heading_deg)  # fmt: skip
    with Image.open(path) as im:
        im.load()
        im.save(path, exif=ex, quality=95)
    return path


def test_compass_is_read_at_index_time_and_old_indexes_read_it_lazily(tmp_path):
    from geosense.photos.index import PhotoIndex

    photos = tmp_path / "photos"
    photos.mkdir()
    _with_compass(photos / "a.jpg", 123.45, 0)
    _with_compass(photos / "b.jpg", None, 1)
    _with_compass(photos / "c.jpg", 359.999, 2)
    idx = build_index(photos, tmp_path / "index", config=CFG)
    man = json.loads((idx.root / "index.json").read_text())
    stored = {p["name"]: p["compass_deg"] for p in man["photos"]}
    assert stored == {"a.jpg": 123.45, "b.jpg": None, "c.jpg": 0.0}
    # stored: the reading comes from the index, not from the file (replace the file's EXIF)
    _with_compass(photos / "a.jpg", 10.0, 0)
    again = PhotoIndex.load(idx.root)
    assert again.record("a.jpg").compass(photos) == 123.45
    assert again.record("b.jpg").compass(photos) is None
    # an index written before the reading was stored: read from the EXIF when asked
    for p in man["photos"]:
        p.pop("compass_deg")
    (idx.root / "index.json").write_text(json.dumps(man))
    old = PhotoIndex.load(idx.root)
    assert not old.record("a.jpg").compass_read
    assert old.record("a.jpg").compass(photos) == 10.0
    assert old.record("c.jpg").compass(photos) == 0.0
    # and saving it again keeps the old form (absent = not read), not a false "no compass"
    old.save_manifest()
    assert all("compass_deg" not in p for p in json.loads(
        (idx.root / "index.json").read_text())["photos"])  # fmt: skip


def test_index_remembers_its_map_and_refuses_a_changed_one(tmp_path):
    import pytest
    from photo_images import square_map

    from geosense.errors import MapError
    from geosense.photos.index import PhotoIndex
    from geosense.photos.map_record import map_digest, recorded_map_path

    photos = _collection(tmp_path / "photos", ["a.jpg", "b.jpg"])
    mdir = square_map(tmp_path / "map", 46.5, 6.5)
    idx = build_index(photos, tmp_path / "index", config=CFG, map_dir=mdir)
    rec = PhotoIndex.load(idx.root).map
    assert rec is not None and rec["path"] == str(mdir.resolve())
    assert rec["sha256"] == map_digest(mdir) and len(rec["sha256"]) == 64
    assert recorded_map_path(rec, idx.root) == mdir.resolve()
    # a map without it: nothing recorded; re-indexing an existing index with --map records it
    plain = build_index(photos, tmp_path / "plain", config=CFG)
    assert plain.map is None and recorded_map_path(plain.map, plain.root) is None
    build_index(photos, tmp_path / "plain", config=CFG, map_dir=mdir)
    assert PhotoIndex.load(tmp_path / "plain").map == rec
    # changed content (same folder): refused; touched only: accepted
    (mdir / "meta.json").touch()
    assert recorded_map_path(rec, idx.root) == mdir.resolve()
    meta = json.loads((mdir / "meta.json").read_text())
    meta["built_at"] = "2030-01-01T00:00:00Z"
    (mdir / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(MapError, match="has changed since"):
        recorded_map_path(rec, idx.root)
    shutil.rmtree(mdir)
    with pytest.raises(MapError, match="which is missing"):
        recorded_map_path(rec, idx.root)

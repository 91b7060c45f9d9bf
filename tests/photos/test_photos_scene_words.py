"""Reading a collection's words at index time (``photos index --words``) and the sign anchors'
default (issue #15, eighth session): real RapidOCR on photos made by code."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from photo_images import noise_photo


def _sign_photo(path: Path, text: str, gps: tuple[float, float]) -> Path:
    """A textured photo with one large dark word on a light board (what OCR must read)."""
    from PIL import Image, ImageDraw, ImageFont

    from geosense.photos.collection import write_gps_exif

    tmp = path.with_name(f".{path.stem}.png")
    noise_photo(tmp.with_suffix(".jpg"), 99, size=(640, 480))
    img = Image.open(tmp.with_suffix(".jpg")).convert("RGB")
    draw = ImageDraw.Draw(img)
    draw.rectangle([60, 160, 580, 300], fill=(245, 245, 235))
    draw.text((90, 180), text, fill=(10, 10, 10), font=ImageFont.load_default(size=90))
    img.save(tmp)
    tmp.with_suffix(".jpg").unlink()
    write_gps_exif(tmp, path, *gps)
    tmp.unlink()
    return path


@pytest.fixture
def words_collection(tmp_path: Path) -> Path:
    photos = tmp_path / "photos"
    photos.mkdir()
    for k in range(3):
        noise_photo(photos / f"p{k}.jpg", k, gps=(46.5 + 1e-4 * k, 6.5 + 1e-4 * k),
                    size=(640, 480))  # fmt: skip
    _sign_photo(photos / "sign.jpg", "BAKERY", (46.5003, 6.5003))
    return photos


def test_index_words_are_read_once_and_serve_a_scene_without_ocr(tmp_path, words_collection):
    """``build_index(words=True)`` reads every photo into ``INDEX/words/photos.json``; a
    scene's lines then come from there (no photo read now, no scene file written), and
    indexing again reads nothing."""
    from geosense.photos.index import IndexConfig, build_index
    from geosense.photos.scene_words import read_index_words, scene_lines

    cfg = IndexConfig(max_image_size=640, max_num_features=256)
    idx = build_index(words_collection, tmp_path / "index", config=cfg, words=True)
    doc = json.loads((idx.root / "words" / "photos.json").read_text())
    assert doc["format"] == "geosense-photo-words"
    assert sorted(doc["photos"]) == ["p0.jpg", "p1.jpg", "p2.jpg", "sign.jpg"]
    assert all(e["sha256"] == idx.by_name[n].sha256 for n, e in doc["photos"].items())
    read = [ln["text"].upper() for ln in doc["photos"]["sign.jpg"]["lines"]]
    assert any("BAKERY" in t for t in read), read
    assert read_index_words(idx) == 0  # all read: nothing to do

    names = sorted(idx.by_name)
    lines, n_read = scene_lines(idx, "somekey", names)
    assert n_read == 0
    assert lines == {n: doc["photos"][n]["lines"] for n in names}
    assert not (idx.root / "words" / "somekey.json").exists()


def test_scene_lines_without_index_words_read_and_store_unless_told_not_to(
    tmp_path, words_collection
):
    """Without index-time words a scene's first call reads its photos and caches them in
    ``INDEX/words/<key>.json`` (the next call reads none); ``store=False`` (a query with
    ``use_cache=False``) reads them and writes nothing into the index."""
    from geosense.photos.index import IndexConfig, build_index
    from geosense.photos.scene_words import scene_lines

    cfg = IndexConfig(max_image_size=640, max_num_features=256)
    idx = build_index(words_collection, tmp_path / "index", config=cfg)
    names = ["p0.jpg", "sign.jpg"]
    lines, n_read = scene_lines(idx, "k1", names, store=False)
    assert n_read == 2 and not (idx.root / "words").exists()
    again, n_again = scene_lines(idx, "k1", names)
    assert n_again == 2 and again == lines
    assert (idx.root / "words" / "k1.json").is_file()
    third, n_third = scene_lines(idx, "k1", names)
    assert n_third == 0 and third == lines


def test_cli_index_words_flag(tmp_path, words_collection):
    """``photos index --words`` writes the readings; with ``--shard-m`` it is a one-line
    user error."""
    from cli_harness import assert_user_error, run_cli

    out = tmp_path / "index"
    base = ["photos", "index", words_collection, "-o", out, "--max-image-size", "640",
            "--max-features", "256"]  # fmt: skip
    res = run_cli([*base, "--words", "--json"])
    assert res.code == 0, res.stderr
    assert (out / "words" / "photos.json").is_file()
    bad = run_cli(["photos", "index", words_collection, "-o", tmp_path / "sharded", "--words",
                   "--shard-m", "500"])  # fmt: skip
    assert_user_error(bad, contains="--words")


def test_sign_anchors_are_on_by_default_and_the_amigo_preset_keeps_them_off():
    from geosense.config import load
    from geosense.photos.config import PhotoConfig

    assert PhotoConfig().anchor_signs is True
    amigo = load(PhotoConfig, {"preset": "amigo"})
    assert amigo.anchor_signs is False and amigo.use_cache is False
    assert load(PhotoConfig, {"anchor_signs": False}).anchor_signs is False

"""Text spotting on real photos (shared/data/scene_text): geosense vs RapidOCR's defaults,
measured in the same run, plus per-image expectations (accents, CJK, crops)."""

from __future__ import annotations

import numpy as np
import pytest

from geosense.spotting import SpottingConfig, get_engine, spot
from geosense.spotting.evaluate import count_read, label_words, load_scene_text
from geosense.spotting.images import load_image

# words that must be read in these images (display form; compared normalized)
EXPECT = {
    "french.jpg": ["Musée", "LOUVRE", "Théâtre", "DÉCORATIFS", "PALAIS-ROYAL"],
    "chinese.jpg": ["愚园路", "Yuyuan"],
    "japanese.jpg": ["港区", "MINATO", "LITTER"],
    "korean.png": ["Seoul", "Pyeongyang"],
    "demo_text_det.jpg": ["Octavia", "Hill", "Reformer", "Cadets", "1887-90"],
    # along the plaque's rim (signs/rims.py)
    "demo_text_det.jpg#rim": ["London", "Southwark", "People"],
    "demo_7.png": ["underground"],  # crops RapidOCR's defaults read nothing in
    "demo_3.png": ["London"],
    "demo_8.jpg": ["RONALDO"],
    "1058892.jpg": ["america"],
    "1240078.jpg": ["ATTACK"],
    "demo_text_recog.jpg": ["STAR"],
}


@pytest.fixture(scope="module")
def scene_text(shared_data):
    items = load_scene_text(shared_data / "scene_text")
    from rapidocr import RapidOCR

    base = RapidOCR(params={"Global.log_level": "error"})
    eng = get_engine(SpottingConfig())
    rows = []
    for it in items:
        rgb = load_image(it.path).rgb
        out = base(np.ascontiguousarray(rgb[:, :, ::-1]))
        base_words = [w for t in (getattr(out, "txts", None) or ()) for w in str(t).split()]
        ours = [w.text for w in spot(rgb, engine=eng).words]
        rows.append((it, base_words, ours))
    return rows


@pytest.mark.slow
def test_never_fewer_words_than_rapidocr_defaults(scene_text):
    worse = []
    for it, base, ours in scene_text:
        if count_read(it.words, ours) < count_read(it.words, base):
            worse.append((it.path.name, base, ours))
    assert not worse


@pytest.mark.slow
def test_recall_well_above_rapidocr_defaults(scene_text):
    n = sum(len(label_words(it.words)) for it, _, _ in scene_text)
    base = sum(count_read(it.words, b) for it, b, _ in scene_text)
    ours = sum(count_read(it.words, o) for it, _, o in scene_text)
    assert n >= 100  # the whole labelled set is used
    # measured: 91/110 (0.83; 86 before rim text) vs 68/110 (0.62) for the defaults; the
    # issue's goal is 0.90
    assert ours / n >= 0.80 and ours >= base + 18, (ours, base, n)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(EXPECT))
def test_per_image_expectations(scene_text, name):
    ours = next(o for it, _, o in scene_text if it.path.name == name.split("#")[0])
    for word in EXPECT[name]:
        assert count_read([word], ours) == 1, (word, ours)


@pytest.mark.slow
def test_script_rereading_reads_more_and_never_fewer(scene_text):
    from geosense.spotting.langs import installed_tesseract_langs

    langs = ("kor", "tha", "hin")
    missing = [x for x in langs if x not in installed_tesseract_langs()]
    if missing:
        pytest.skip(f"Tesseract data {', '.join(missing)} not installed (.ci/sysdeps.sh does)")
    cfg = SpottingConfig(script_langs=langs)  # one fixed list for every image, no hints
    eng = get_engine(cfg)
    n = got = plain_got = 0
    for it, base, plain in scene_text:
        ours = [w.text for w in spot(it.path, config=cfg, engine=eng).words]
        k = count_read(it.words, ours)
        assert k >= count_read(it.words, base), (it.path.name, base, ours)
        assert k >= count_read(it.words, plain), (it.path.name, plain, ours)
        n, got, plain_got = (
            n + len(label_words(it.words)),
            got + k,
            plain_got + count_read(it.words, plain),
        )
    # measured: 92/110 (0.836) against 86/110 without the re-reading
    assert got / n >= 0.82 and got >= plain_got + 5, (got, plain_got, n)

"""Text spotting on synthetic images: words, boxes, bearings, Unicode, engines, fallbacks."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image, ImageDraw, ImageFont
from spotting_exif import exif_bytes

from geosense.errors import InputError
from geosense.spotting import RawLine, SpottingConfig, get_engine, spot
from geosense.spotting.assembly import clean_text, merge_lines, split_words
from geosense.spotting.camera import column_bearing_deg

FONT = "/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf"


def _font(size: int) -> ImageFont.FreeTypeFont:
    try:
        return ImageFont.truetype(FONT, size)
    except OSError:
        pytest.skip(f"font not installed: {FONT} (apt install fonts-dejavu-core)")


def scene(texts, size=(640, 480), font_px=40, bg=(90, 90, 95)):
    """An image with signs: ``texts`` = [(text, (x, y))]; returns (rgb, {text: bbox})."""
    im = Image.new("RGB", size, bg)
    d = ImageDraw.Draw(im)
    f = _font(font_px)
    boxes = {}
    for text, (x, y) in texts:
        b = d.textbbox((x, y), text, font=f)
        d.rectangle((b[0] - 12, b[1] - 12, b[2] + 12, b[3] + 12), fill=(250, 250, 245))
        d.text((x, y), text, font=f, fill=(20, 30, 120))
        boxes[text] = b
    return np.asarray(im), boxes


def _centre(b):
    return (0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3]))


def test_reads_words_with_boxes_and_per_word_bearings():
    rgb, boxes = scene([("Café Müller", (30, 100)), ("Bäckerei", (420, 300))])
    r = spot(rgb, heading_deg=100.0, hfov_deg=60.0)
    by_text = {w.text: w for w in r.words}
    assert {"Café", "Müller", "Bäckerei"} <= set(by_text), [w.text for w in r.words]
    # word boxes lie inside the painted line and in the right order
    cafe, muller, back = by_text["Café"], by_text["Müller"], by_text["Bäckerei"]
    lb = boxes["Café Müller"]
    for w in (cafe, muller):
        cx, cy = _centre(w.box)
        assert lb[0] - 5 <= cx <= lb[2] + 5 and lb[1] - 5 <= cy <= lb[3] + 5
    assert cafe.box[2] <= muller.box[0] + 6
    bx, _ = _centre(back.box)
    assert abs(bx - _centre(boxes["Bäckerei"])[0]) < 15
    # bearing = heading + angle of the box centre from the optical axis
    for w in (cafe, muller, back):
        want = float(column_bearing_deg(_centre(w.box)[0], 640, 60.0, 100.0))
        assert w.bearing_deg == pytest.approx(want, abs=1e-6)
    assert cafe.bearing_deg < muller.bearing_deg < 100.0 < back.bearing_deg
    # the line is kept and points at its words
    line = r.lines[cafe.line]
    assert line.text == "Café Müller" and [r.words[i].text for i in line.words] == [
        "Café",
        "Müller",
    ]
    d = r.to_dict()
    assert d["status"] == "ok" and {"text", "confidence", "box", "bearing_deg"} <= set(
        d["words"][0]
    )


def test_no_heading_no_bearing_and_no_text_is_not_fatal():
    rgb, _ = scene([("Apotheke", (150, 200))])
    assert all(w.bearing_deg is None for w in spot(rgb).words)
    ramp = np.tile(np.linspace(40, 200, 640, dtype=np.uint8)[None, :, None], (480, 1, 3))
    r = spot(ramp, heading_deg=10.0)
    assert r.words == () and r.mode == "none" and r.to_dict()["status"] == "no text"


def test_heading_from_exif_and_huge_image_boxes_in_original_pixels(tmp_path):
    rgb, boxes = scene([("BUCHHANDLUNG", (600, 1300))], size=(4000, 3000), font_px=160)
    p = tmp_path / "big.jpg"
    exif = exif_bytes(focal_35mm=26, direction=(2700, 10))
    Image.fromarray(rgb).save(p, "JPEG", quality=90, exif=exif)
    r = spot(p)
    assert r.heading_deg == pytest.approx(270.0) and 60 < r.hfov_deg < 75
    w = next(w for w in r.words if w.text == "BUCHHANDLUNG")
    b = boxes["BUCHHANDLUNG"]
    assert (
        abs(_centre(w.box)[0] - _centre(b)[0]) < 40 and abs(_centre(w.box)[1] - _centre(b)[1]) < 40
    )
    assert w.bearing_deg is not None and w.bearing_deg < 270.0  # left of centre


def test_tiny_crop_is_read():
    rgb, _ = scene([("Pizzeria", (8, 4))], size=(150, 36), font_px=22, bg=(250, 250, 245))
    r = spot(rgb)
    assert [w.text for w in r.words] == ["Pizzeria"]


class FakeEngine:
    """Detection finds nothing; recognition-only reads the crop."""

    name = "fake"

    def __init__(self):
        self.calls = []

    def read_lines(self, rgb):
        self.calls.append(("lines", rgb.shape))
        return []

    def read_crop(self, rgb):
        self.calls.append(("crop", rgb.shape))
        h, w = rgb.shape[:2]
        q = np.array([[0, 0], [w, 0], [w, h], [0, h]], float)
        return RawLine("Kiosk", 0.9, q)


def test_recognition_only_fallback_for_crop_like_images():
    eng = FakeEngine()
    r = spot(np.full((30, 90, 3), 200, np.uint8), engine=eng, heading_deg=0.0, hfov_deg=90.0)
    assert r.mode == "recognize" and [w.text for w in r.words] == ["Kiosk"]
    assert r.words[0].box == (0.0, 0.0, 90.0, 30.0)  # back in original pixels
    assert ("crop", (48, 144, 3)) in eng.calls  # upscaled to the recognizer's height
    # a scene-sized image never takes the crop path
    eng2 = FakeEngine()
    r2 = spot(np.full((480, 640, 3), 200, np.uint8), engine=eng2)
    assert r2.words == () and all(c[0] == "lines" for c in eng2.calls)


def test_rapidocr_options_do_not_stick_between_calls():
    # RapidOCR 3.x keeps call kwargs (use_det=False ...) for later calls; ours must not leak
    eng = get_engine(SpottingConfig())
    rgb, _ = scene([("Metzgerei", (40, 60)), ("Friseur", (380, 330))])
    before = eng.read_lines(rgb)
    eng.read_crop(rgb[40:130, 20:330])
    after = eng.read_lines(rgb)
    assert len(before) >= 2 and [ln.text for ln in after] == [ln.text for ln in before]
    assert all(ln.quad[:, 0].max() - ln.quad[:, 0].min() < 400 for ln in after)


def test_tesseract_reads_umlauts():
    pytest.importorskip("pytesseract")
    rgb, _ = scene([("Bäckerei Müller", (60, 200))], font_px=48)
    r = spot(rgb, config=SpottingConfig(engine="tesseract"), heading_deg=5.0)
    assert r.engine == "tesseract"
    assert {"Bäckerei", "Müller"} <= {w.text for w in r.words}, [w.text for w in r.words]
    assert all(w.bearing_deg is not None for w in r.words)


def test_tesseract_reads_cyrillic_when_installed():
    import pytesseract

    try:
        if "rus" not in pytesseract.get_languages(config=""):
            pytest.skip("tesseract-ocr-rus not installed (.ci/sysdeps.sh installs it)")
    except pytesseract.TesseractNotFoundError:
        pytest.skip("tesseract not installed")
    rgb, _ = scene([("Кофе Хаус", (60, 200))], font_px=48)
    # mixed-script language sets read Cyrillic as Latin look-alikes: pick the language
    r = spot(rgb, config=SpottingConfig(engine="tesseract", tesseract_langs=("rus", "eng")))
    assert {"Кофе", "Хаус"} <= {w.text for w in r.words}, [w.text for w in r.words]


def test_bad_settings_and_inputs():
    with pytest.raises(InputError, match="unknown OCR engine"):
        SpottingConfig(engine="easyocr")
    with pytest.raises(InputError, match="unknown settings"):
        SpottingConfig.from_dict({"min_confidance": 0.3})
    with pytest.raises(InputError, match="heading"):
        spot(np.zeros((20, 20, 3), np.uint8), heading_deg=400.0, engine=FakeEngine())
    with pytest.raises(InputError, match="field of view"):
        spot(np.zeros((20, 20, 3), np.uint8), hfov_deg=0.0, engine=FakeEngine())


def test_clean_text_and_word_split():
    assert clean_text("Cafe\u0301\u200b  Kiosk\tNr.\u00a01") == "Café Kiosk Nr. 1"
    q = np.array([[0, 0], [110, 0], [110, 20], [0, 20]], float)
    words = split_words(RawLine("Hotel  Post", 0.8, q))  # no pieces: proportional split
    assert [w[0] for w in words] == ["Hotel", "Post"]
    assert words[0][2][2] == pytest.approx(55.0) and words[1][2][0] == pytest.approx(66.0)
    # engine pieces that line up with the text give the word boxes; CJK characters merge
    cq = [
        np.array([[10 * i, 0], [10 * i + 10, 0], [10 * i + 10, 10], [10 * i, 10]], float)
        for i in range(4)
    ]
    pieces = tuple((c, 0.9, cq[i]) for i, c in enumerate("港区東京"))
    words = split_words(RawLine("港区 東京", 0.9, q, pieces))
    assert [(w[0], w[2][0], w[2][2]) for w in words] == [("港区", 0, 20), ("東京", 20, 40)]


def test_merge_lines_prefers_long_confident_readings():
    def line(text, conf, x0, x1):
        return RawLine(text, conf, np.array([[x0, 0], [x1, 0], [x1, 10], [x0, 10]], float))

    a = [line("Hotel Post", 0.95, 0, 100)]
    b = [line("Ho", 0.99, 0, 20), line("Bar", 0.9, 200, 240)]
    assert [ln.text for ln in merge_lines([a, b])] == ["Hotel Post", "Bar"]


def test_fast_profile_reads_a_frame_at_its_own_size():
    from geosense.spotting.pipeline import detection_scale

    fast = SpottingConfig.fast()
    assert not fast.use_cls and fast.max_upscale == 1.0
    assert detection_scale(640, 480, fast.det_limit_side_px, fast.max_upscale) == 1.0
    assert detection_scale(4000, 3000, fast.det_limit_side_px, fast.max_upscale) == 0.24
    assert SpottingConfig.fast(det_limit_side_px=640).det_limit_side_px == 640
    rgb, _ = scene([("Café Müller", (30, 100)), ("Bäckerei", (420, 300))])
    words = {w.text for w in spot(rgb, config=fast).words}
    assert {"Café", "Müller", "Bäckerei"} <= words, words


def test_rapidocr_sessions_do_not_spin():
    # idle ONNX Runtime threads of one session spinning slow the next on 2 cores
    eng = get_engine(SpottingConfig())
    parts = [
        getattr(e, name)
        for e in (eng._det, eng._rec)
        for name in ("text_det", "text_cls", "text_rec")
    ]
    sessions = [p.session.session for p in parts if p is not None]
    assert len(sessions) == 4  # det, cls, rec of the detecting engine + the crop recognizer
    key = "session.intra_op.allow_spinning"
    assert [s.get_session_options().get_session_config_entry(key) for s in sessions] == ["0"] * 4


# ---- your own PP-OCR models (det_model / rec_model / rec_keys)


def _shipped(name: str) -> str:
    from pathlib import Path

    import rapidocr

    p = Path(rapidocr.__file__).parent / "models" / name
    if not p.is_file():
        pytest.skip(f"RapidOCR's wheel has no {name} (another RapidOCR version?)")
    return str(p)


def test_own_models_are_loaded_and_read():
    """The shipped files given as 'own' models: a separate engine, the same words."""
    rgb, _ = scene([("Stadtbibliothek", (60, 200))], font_px=44)
    own = SpottingConfig(
        det_model=_shipped("PP-OCRv6_det_small.onnx"),
        rec_model=_shipped("PP-OCRv6_rec_small.onnx"),
    )
    assert get_engine(own) is not get_engine(SpottingConfig())
    assert [w.text for w in spot(rgb, config=own).words] == ["Stadtbibliothek"]


def test_own_model_errors_are_one_line(tmp_path):
    text = tmp_path / "model.onnx"
    text.write_text("not a model")
    keys = tmp_path / "keys.txt"
    keys.write_text("a\nb\n")
    cases = [
        ({"rec_model": str(tmp_path / "none.onnx")}, "rec model file not found"),
        ({"rec_keys": str(keys)}, "rec_keys needs rec_model"),
        ({"engine": "tesseract", "det_model": str(text)}, "rapidocr engine only"),
    ]
    for over, message in cases:
        with pytest.raises(InputError, match=message):
            SpottingConfig(**over)
    cases = [
        ({"rec_model": str(text)}, "cannot load the recognition model"),
        ({"rec_model": str(text), "rec_keys": str(keys)}, "cannot load the OCR model"),
        ({"det_model": str(text)}, "cannot load the OCR model"),
        # the direction classifier is an ONNX model without a character list
        ({"rec_model": _shipped("ch_ppocr_mobile_v2.0_cls_mobile.onnx")}, "no character dict"),
    ]
    for over, message in cases:
        with pytest.raises(InputError, match=message) as exc:
            get_engine(SpottingConfig(**over))
        assert "\n" not in str(exc.value)

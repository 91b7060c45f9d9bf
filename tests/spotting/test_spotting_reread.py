"""Script re-reading (geosense.spotting.langs and .reread): script detection, language choice
from a map, clear errors, and real Korean / Thai / Devanagari signs read with Tesseract's second
opinion."""

from __future__ import annotations

import pytest

from geosense.errors import InputError
from geosense.spotting import SpottingConfig, get_engine, spot
from geosense.spotting import langs as spotting_langs
from geosense.spotting.evaluate import count_read
from geosense.spotting.langs import (
    char_script,
    check_langs,
    langs_for_texts,
    script_fraction,
)


def test_char_script_and_fraction():
    assert [char_script(c) for c in "서ก्A7 "] == [
        "HANGUL",
        "THAI",
        "DEVANAGARI",
        "LATIN",
        None,
        None,
    ]
    assert char_script("港") == "HAN"
    assert script_fraction("เพชรบุรี", "THAI") == 1.0
    assert script_fraction("Seoul 56Km", "HANGUL") == 0.0
    assert script_fraction("", "THAI") == 0.0


def test_langs_for_texts_follow_the_names_scripts():
    munich = ["Café Luitpold", "Hofbräuhaus", "Bäckerei Müller", "Dallmayr"]
    assert langs_for_texts(munich) == ()
    moscow = ["Альфа-Банк", "Кофе Хаус", "Starbucks", "Шоколадница"]
    assert langs_for_texts(moscow) == ("rus",)
    mixed = ["서울역", "명동교자", "เซเว่น", "Olive Young"]
    assert langs_for_texts(mixed) == ("kor", "tha")
    assert langs_for_texts(mixed, installed=["tha"]) == ("tha",)
    # a script on too few of the names is not worth a second reading of every weak line
    assert langs_for_texts(["Москва"] + ["Cafe"] * 99, min_fraction=0.05) == ()


def test_check_langs_errors(monkeypatch):
    with pytest.raises(InputError, match="unknown script language"):
        check_langs(["klingon"])
    monkeypatch.setattr(spotting_langs, "installed_tesseract_langs", lambda: frozenset({"eng"}))
    with pytest.raises(InputError, match="apt install tesseract-ocr-kor"):
        check_langs(["kor"])
    with pytest.raises(InputError, match="unknown script language"):
        SpottingConfig(script_langs=("xx",))


def test_spotting_config_from_map_names(monkeypatch):
    from geosense.cli.signs_read import spotting_config

    monkeypatch.setattr(
        spotting_langs, "installed_tesseract_langs", lambda: frozenset({"eng", "rus", "kor"})
    )
    moscow = ["Альфа-Банк", "Кофе Хаус", "Шоколадница"]
    assert spotting_config("rapidocr", None, map_names=moscow).script_langs == ("rus",)
    assert spotting_config("rapidocr", None, "none", map_names=moscow).script_langs == ()
    assert spotting_config("rapidocr", None, "kor,rus").script_langs == ("kor", "rus")
    assert spotting_config("rapidocr", None).script_langs == ()


def _need_langs(*langs: str) -> None:
    have = spotting_langs.installed_tesseract_langs()
    missing = [x for x in langs if x not in have]
    if missing:
        pytest.skip(f"Tesseract data {', '.join(missing)} not installed (.ci/sysdeps.sh does)")


SIGNS = {
    # image: (languages, words that need them, words that must survive)
    "korean.png": (("kor",), ["서울", "평양"], ["Seoul", "Pyeongyang", "56Km", "205Km"]),
    "thai.jpg": (("tha",), ["เส้นทางลัด", "เพชรบุรี"], []),
    "example3.png": (("hin",), ["बसरुरकर", "मार्किट"], ["BASRURKAR", "MARKET", "SPEED", "LIMIT"]),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SIGNS))
def test_real_signs_in_other_scripts(shared_data, name):
    langs, need, keep = SIGNS[name]
    _need_langs(*langs)
    path = shared_data / "scene_text" / "easyocr_street_signs" / name
    plain = [w.text for w in spot(path).words]
    cfg = SpottingConfig(script_langs=("kor", "tha", "hin"))
    ours = [w.text for w in spot(path, config=cfg, engine=get_engine(cfg)).words]
    # RapidOCR's shipped model cannot read these scripts; the second reading can
    assert count_read(need, plain) == 0, plain
    assert count_read(need, ours) == len(need), ours
    # and the confident Latin readings stay as they were
    assert count_read(keep, ours) == len(keep) == count_read(keep, plain), (plain, ours)


@pytest.mark.slow
def test_confident_latin_lines_are_never_reread(shared_data):
    _need_langs("kor", "tha", "hin")
    path = shared_data / "scene_text" / "easyocr_street_signs" / "french.jpg"
    cfg = SpottingConfig(script_langs=("kor", "tha", "hin"))
    plain = spot(path)
    ours = spot(path, config=cfg, engine=get_engine(cfg))
    strong = [ln.text for ln in plain.lines if ln.confidence >= cfg.script_reread_below]
    assert strong and all(t in [ln.text for ln in ours.lines] for t in strong)

"""Word clean-up (paper 1, section IV): filters and map-dictionary spell correction."""

from __future__ import annotations

from geosense.signs.config import SignConfig
from geosense.signs.words import (
    Reading,
    Vocabulary,
    clean_readings,
    correct_word,
    has_char_run,
    max_correction_edits,
)

VOCAB = Vocabulary.from_texts(
    ["Volksbank Freiburg", "Oska", "Cafe Java", "Schifffahrt", "Bäckerei Müller", "Apotheke"]
)


def _clean(*readings: Reading, cfg: SignConfig | None = None):
    return clean_readings(list(readings), VOCAB, cfg)


def test_low_confidence_reading_is_dropped_at_half():
    out = _clean(Reading("Cafe Java", 10, 0.49), Reading("Cafe Java", 10, 0.5))
    assert out[0].dropped and "confidence" in out[0].dropped
    assert out[1].dropped is None and out[1].text == "cafe java"


def test_single_letters_are_dropped_but_the_rest_of_the_reading_stays():
    (c,) = _clean(Reading("A Cafe Java x", 10))
    assert c.tokens == ("cafe", "java")
    (d,) = _clean(Reading("x", 10))
    assert d.dropped == "no usable word" and d.tokens == ()


def test_repeated_character_runs_are_dropped_unless_the_map_has_the_word():
    assert has_char_run("gaummm") and not has_char_run("kaffee")
    (c,) = _clean(Reading("gaummm java", 10))
    assert c.tokens == ("java",)
    (d,) = _clean(Reading("Schifffahrt", 10))  # German spelling with "fff" is a map word
    assert d.tokens == ("schifffahrt",)


def test_digits_are_words_too():
    assert not has_char_run("1000")
    (c,) = _clean(Reading("Cafe 1000", 10))
    assert "1000" in c.tokens


def test_correction_only_below_half_the_length():
    # the paper's example: "volksl" is 3 edits from "oska" and 4 from "volksbank": both >= 6/2
    assert max_correction_edits("volksl") == 2
    assert correct_word("volksl", VOCAB) == "volksl"
    # OCR substitution l -> 1 is fixed; two edits in a 9-letter word too
    assert correct_word("vo1ksbank", VOCAB) == "volksbank"
    assert correct_word("volksbamc", VOCAB) == "volksbank"
    # a dictionary word is never replaced
    assert correct_word("oska", VOCAB) == "oska"
    # short words: one edit in 3 letters is allowed (< 1.5), none in 2
    assert correct_word("jav", VOCAB) == "java"
    assert correct_word("ja", VOCAB) == "ja"


def test_corrections_are_recorded_and_accents_fold():
    (c,) = _clean(Reading("BÄCKEREI MÜLER", 10))
    assert c.tokens == ("backerei", "muller")
    assert ("muler", "muller") in c.corrections


def test_spell_correction_can_be_switched_off():
    (c,) = _clean(Reading("vo1ksbank", 10), cfg=SignConfig(spell_correct=False))
    assert c.tokens == ("vo1ksbank",)


def test_vocabulary_ties_prefer_frequent_words():
    v = Vocabulary.from_texts(["bar", "bar", "bat"])
    assert correct_word("bax", v) == "bar"


def test_empty_vocabulary_keeps_words():
    v = Vocabulary.from_texts([])
    assert correct_word("hello", v) == "hello"
    (c,) = clean_readings([Reading("hello", 1.0)], v)
    assert c.tokens == ("hello",)


BRANDS = Vocabulary.from_texts(["C&A", "H&M", "dm-drogerie markt", "O2", "1&1", "Cafe Java"])


def test_brands_with_symbols_and_short_forms_survive_when_the_map_has_them():
    out = clean_readings(
        [Reading(t, 10) for t in ("C&A", "H&M", "dm", "O2", "1&1", "C&A Kids")], BRANDS
    )
    assert [c.dropped for c in out] == [None] * 6
    assert [c.text for c in out] == ["c a", "h m", "dm", "o2", "1 1", "c a kids"]


def test_symbol_joined_letters_the_map_lacks_and_loose_letters_are_still_dropped():
    out = clean_readings([Reading("X&Y", 10), Reading("C & A", 10), Reading("a", 10)], BRANDS)
    assert [c.dropped for c in out] == ["no usable word"] * 3
    # no map dictionary: nothing to vouch for the short parts
    (c,) = clean_readings([Reading("C&A", 10)], None)
    assert c.dropped == "no usable word"


def test_brand_readings_locate_end_to_end():
    import numpy as np

    from geosense.geo import LocalFrame, bearing_deg
    from geosense.maps import LandmarkMap
    from geosense.signs.locate import locate_signs

    names = ["C&A", "H&M", "dm-drogerie markt", "O2", "1&1", "Cafe Java", "Volksbank"]
    xy = np.array([[0, 0], [20, 0], [0, 20], [20, 20], [10, 30], [-10, 10], [-5, -15]], float)
    m = LandmarkMap.from_arrays(
        frame=LocalFrame(48.1, 11.5),
        ids=[f"node/{i}" for i in range(len(names))],
        names=names,
        xy=xy,
        facing_deg=np.full(len(names), np.nan),
        range_m=np.full(len(names), 40.0),
    )
    me = np.array([10.0, 10.0])
    for read, name in (("C&A", "C&A"), ("H&M", "H&M"), ("dm", "dm-drogerie markt"), ("1&1", "1&1")):
        obs = [
            {"text": read, "bearing_deg": float(bearing_deg(me, xy[names.index(name)])) % 360},
            {"text": "O2", "bearing_deg": float(bearing_deg(me, xy[3])) % 360},
            {"text": "Cafe Java", "bearing_deg": float(bearing_deg(me, xy[5])) % 360},
        ]
        est = locate_signs(m, obs, rng=0)
        assert est.ok
        assert [a.name for a in est.associations] == [name, "O2", "Cafe Java"]
        assert np.hypot(*(est.xy - me)) < 8.0

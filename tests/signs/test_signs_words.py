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

"""Cyrillic signs read as Latin look-alike letters (``SignConfig.lookalike_cyrillic``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from geosense.signs.config import SignConfig
from geosense.signs.lookalikes import has_cyrillic, to_cyrillic
from geosense.signs.words import Reading, Vocabulary, clean_readings

CYR = Vocabulary.from_texts(["КРОШКА КАРТОШКА", "Му-Му", "Мечта", "Surf Coffee", "Odesign"])
LATIN = Vocabulary.from_texts(["Volksbank Freiburg", "Cafe Java"])

_TO_LATIN = dict(zip("АВСЕНКМОРТХУ", "ABCEHKMOPTXY", strict=True))


def test_letters_map_onto_their_cyrillic_look_alikes():
    assert to_cyrillic("KAPTOIIIKA") == "КАРТОШКА"
    assert to_cyrillic("KJIALLITEP") == "КЛАШТЕР"
    assert to_cyrillic("PECO-Ta") == "РЕСО-Та"
    # a letter with no look-alike, or no Latin letter at all: not a Cyrillic reading
    assert to_cyrillic("Sale") is None and to_cyrillic("Visi") is None
    assert to_cyrillic("110") is None and to_cyrillic("") is None
    assert has_cyrillic("Кафе") and not has_cyrillic("Cafe")


def test_a_look_alike_reading_becomes_the_map_word_it_shows():
    (c,) = clean_readings([Reading("KAPTOIIIKA", 10.0)], CYR)
    assert c.tokens == ("картошка",) and c.raw_tokens == ("картошка",) and not c.corrections
    # "КРОШКА" read with "II" for "Ш": the look-alike form, then one spelling edit
    (d,) = clean_readings([Reading("KPOIIKA", 10.0)], CYR)
    assert d.tokens == ("крошка",) and d.corrections == (("кропка", "крошка"),)


def test_latin_words_stay_latin_when_they_are_map_words_or_read_better_as_latin():
    out = clean_readings([Reading("Surf Coffee", 10.0), Reading("Odesig", 20.0)], CYR)
    assert out[0].tokens == ("surf", "coffee")
    assert out[1].tokens == ("odesign",)  # Latin spelling fix, the look-alike has no form


def test_no_change_on_a_latin_map_or_with_the_option_off():
    (a,) = clean_readings([Reading("KPOIIKA", 10.0)], LATIN)
    assert a.tokens == ("kpoiika",)
    off = SignConfig(lookalike_cyrillic=False)
    b, c = clean_readings([Reading("KPOIIKA", 10.0), Reading("KAPTOIIIKA", 10.0)], CYR, off)
    assert b.tokens == ("kpoiika",)
    assert c.dropped == "no usable word"  # the run filter, as before
    assert SignConfig.paper().lookalike_cyrillic is False


@pytest.fixture(scope="module")
def moscow_vocab(osm_dir: Path) -> tuple[Vocabulary, list[str]]:
    from geosense.osm.build import build_map

    m = build_map(osm_dir / "moscow_kitaygorod.osm.pbf")
    return Vocabulary.from_texts(m.names), [str(n) for n in m.names]


def test_on_the_moscow_map_look_alike_names_read_back_and_latin_names_stay(moscow_vocab):
    vocab, names = moscow_vocab
    assert vocab.cyrillic
    # every map word written only in letters with a Latin look-alike, read as those Latin
    # capitals, cleans back to itself
    words = sorted({w for w in vocab.words if all(ch.upper() in _TO_LATIN for ch in w)})
    words = [w for w in words if len(w) >= 3]
    assert len(words) >= 10
    latin = [Reading("".join(_TO_LATIN[ch.upper()] for ch in w), 0.0) for w in words]
    back = [c.tokens for c in clean_readings(latin, vocab)]
    assert back == [(w,) for w in words]
    # the map's Latin names, read as written, clean up as they did without the rule
    latin_names = [n for n in names if n and not has_cyrillic(n)][:300]
    assert len(latin_names) >= 20
    reads = [Reading(n, 0.0) for n in latin_names]
    off = clean_readings(reads, vocab, SignConfig(lookalike_cyrillic=False))
    assert [c.tokens for c in clean_readings(reads, vocab)] == [c.tokens for c in off]

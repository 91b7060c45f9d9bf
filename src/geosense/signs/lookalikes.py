"""Cyrillic signs read as Latin look-alike letters, turned back into Cyrillic.

The shipped recognizer has no Cyrillic; it reads most Cyrillic signs *confidently* as the Latin
letters they look like (``"КРОШКА"`` as ``"KPOIIKA"``, ``"МЕЧТА"`` as ``"MEYTA"``, ``"Му-Му"``
as ``"My-My"``), too confident for the Tesseract re-reading of weak lines
(:mod:`geosense.spotting.reread`). On the held-out Moscow walks these readings are the largest
loss of the reading (``benchmarks/bench_signs_reading.py``). :func:`to_cyrillic` maps a Latin
word glyph by glyph onto its Cyrillic look-alike; :func:`geosense.signs.words.clean_readings`
uses it (``SignConfig.lookalike_cyrillic``) only when the map's dictionary has Cyrillic words
and the Cyrillic form is in the dictionary, or closer to a dictionary word than the Latin form.
"""

from __future__ import annotations

import unicodedata

__all__ = ["has_cyrillic", "to_cyrillic"]

_MULTI: tuple[tuple[str, str], ...] = (
    ("LLI", "Ш"),
    ("III", "Ш"),
    ("bI", "ы"),
    ("bl", "ы"),
    ("JI", "Л"),
    ("II", "П"),
)
"""Glyph groups read for one Cyrillic letter, tried before single letters (longest first)."""

_SINGLE: dict[str, str] = {
    **dict(zip("ABCEHKMOPTXY", "АВСЕНКМОРТХУ", strict=True)),
    **dict(zip("aceopxyk", "асеорхук", strict=True)),
    **dict(zip("NRW3460", "ИЯШЗЧбО", strict=True)),
    **dict(zip("nurmb", "пигть", strict=True)),
    "ə": "э",
    "Ə": "Э",
}
"""Latin letter (or digit) -> the Cyrillic letter it is read for. Letters with a breve, caron
or double acute above ``u`` are ``й`` (``"Baǔ"`` for ``"Вай"``)."""

_SHORT_I = {"ŭ", "ǔ", "ű", "ü", "ú", "ù"}


def has_cyrillic(text: str) -> bool:
    """Whether ``text`` has a Cyrillic letter.

    >>> has_cyrillic("улица"), has_cyrillic("Straße")
    (True, False)
    """
    return any("\u0400" <= ch <= "\u04ff" for ch in text)


def to_cyrillic(word: str) -> str | None:
    """The Cyrillic word whose glyphs ``word`` (as read, case kept, no spaces) looks like, or
    ``None`` when some letter has no Cyrillic look-alike or the word has no Latin letter.
    Digits without a look-alike and punctuation are kept.

    >>> to_cyrillic("KPOIIKA"), to_cyrillic("MEYTA"), to_cyrillic("My-My"), to_cyrillic("Baǔ")
    ('КРОПКА', 'МЕУТА', 'Му-Му', 'Вай')
    >>> to_cyrillic("KJIALLITEP"), to_cyrillic("Sale"), to_cyrillic("110")
    ('КЛАШТЕР', None, None)
    """
    word = unicodedata.normalize("NFC", word)
    out: list[str] = []
    i, latin = 0, False
    while i < len(word):
        for src, dst in _MULTI:
            if word.startswith(src, i):
                out.append(dst)
                i += len(src)
                latin = True
                break
        else:
            ch = word[i]
            if ch in _SINGLE:
                out.append(_SINGLE[ch])
                latin = latin or ch.isalpha()
            elif ch in _SHORT_I:
                out.append("й")
                latin = True
            elif ch.isalpha():
                if has_cyrillic(ch):
                    out.append(ch)
                else:
                    return None
            else:
                out.append(ch)
            i += 1
    return "".join(out) if latin else None

"""Writing scripts and the Tesseract languages that read them.

RapidOCR's shipped PP-OCR recognizer reads Latin, digits, Chinese and Japanese. Signs in
Korean, Thai, Devanagari or Cyrillic come out of it as low-confidence garbage ("서울" read as
"川鲁" at 0.26); :mod:`geosense.spotting.reread` gives such lines a second reading by Tesseract.
This module holds the tables that step needs: which script a letter is in
(:func:`char_script`), which Tesseract language reads a script (:data:`SCRIPT_OF_LANG`), which
languages a set of place names calls for (:func:`langs_for_texts`), and which are installed.

Which languages to try comes from the user (``signs read --scripts kor,tha``) or, in the
photos -> position pipeline, from the map's names (:mod:`geosense.signs.from_photos`).
"""

from __future__ import annotations

import functools
import unicodedata
from collections.abc import Iterable, Sequence

from geosense.errors import InputError

__all__ = [
    "LANG_OF_SCRIPT",
    "SCRIPT_OF_LANG",
    "UNSPACED_SCRIPTS",
    "char_script",
    "check_known",
    "check_langs",
    "installed_tesseract_langs",
    "langs_for_texts",
    "script_fraction",
]

SCRIPT_OF_LANG: dict[str, str] = {
    "kor": "HANGUL",
    "tha": "THAI",
    "hin": "DEVANAGARI",
    "mar": "DEVANAGARI",
    "nep": "DEVANAGARI",
    "rus": "CYRILLIC",
    "ukr": "CYRILLIC",
    "bul": "CYRILLIC",
    "srp": "CYRILLIC",
    "ell": "GREEK",
    "heb": "HEBREW",
    "ara": "ARABIC",
    "fas": "ARABIC",
    "ben": "BENGALI",
    "tam": "TAMIL",
    "tel": "TELUGU",
    "kan": "KANNADA",
    "mal": "MALAYALAM",
    "guj": "GUJARATI",
    "pan": "GURMUKHI",
    "khm": "KHMER",
    "lao": "LAO",
    "mya": "MYANMAR",
    "kat": "GEORGIAN",
    "hye": "ARMENIAN",
    "amh": "ETHIOPIC",
    "sin": "SINHALA",
}
"""Tesseract language code -> the Unicode script (character-name prefix) it is written in."""

LANG_OF_SCRIPT: dict[str, str] = {}
for _lang, _script in SCRIPT_OF_LANG.items():
    LANG_OF_SCRIPT.setdefault(_script, _lang)

UNSPACED_SCRIPTS = frozenset({"THAI", "LAO", "KHMER", "MYANMAR"})
"""Scripts written without spaces between words: Tesseract's pieces are joined into one word."""


def char_script(ch: str) -> str | None:
    """The script of a letter (first word of its Unicode name, e.g. ``"HANGUL"``), or ``None``
    for digits, punctuation and marks without a script of their own.

    >>> char_script("서"), char_script("ก"), char_script("A"), char_script("7")
    ('HANGUL', 'THAI', 'LATIN', None)
    """
    cat = unicodedata.category(ch)
    if cat[0] not in "LM":
        return None
    name = unicodedata.name(ch, "")
    if not name:
        return None
    first = name.split()[0]
    if first == "CJK":
        return "HAN"
    return first


def script_fraction(text: str, script: str) -> float:
    """Fraction of the letters of ``text`` that belong to ``script`` (0 when it has none).

    >>> script_fraction("서울 Seoul", "HANGUL")
    0.2857142857142857
    >>> script_fraction("1887-90", "LATIN")
    0.0
    """
    scripts = [char_script(c) for c in text]
    letters = [s for s in scripts if s is not None]
    if not letters:
        return 0.0
    return sum(s == script for s in letters) / len(letters)


def langs_for_texts(
    texts: Iterable[str], *, min_fraction: float = 0.01, installed: Iterable[str] | None = None
) -> tuple[str, ...]:
    """Tesseract languages worth trying for a city whose place names are ``texts``: one per
    script the default recognizer cannot read that writes at least ``min_fraction`` of the
    names, restricted to ``installed`` languages when given. Ordered by frequency.

    >>> langs_for_texts(["Café Müller", "서울역", "명동", "Hotel"], min_fraction=0.2)
    ('kor',)
    """
    counts: dict[str, int] = {}
    n = 0
    for t in texts:
        n += 1
        seen = {char_script(c) for c in t} - {None}
        for s in seen:
            if s in LANG_OF_SCRIPT:
                counts[s] = counts.get(s, 0) + 1
    inst = None if installed is None else set(installed)
    out = []
    for s, k in sorted(counts.items(), key=lambda kv: -kv[1]):
        lang = LANG_OF_SCRIPT[s]
        if n and k / n >= min_fraction and (inst is None or lang in inst):
            out.append(lang)
    return tuple(out)


@functools.lru_cache(maxsize=1)
def installed_tesseract_langs() -> frozenset[str]:
    """Tesseract languages installed on this machine (empty when Tesseract is missing)."""
    import pytesseract

    try:
        return frozenset(pytesseract.get_languages(config=""))
    except (pytesseract.TesseractNotFoundError, OSError, RuntimeError):
        return frozenset()


def check_known(langs: Sequence[str]) -> tuple[str, ...]:
    """The requested re-reading languages (stripped, duplicates dropped); :class:`InputError`
    for a code not in :data:`SCRIPT_OF_LANG`."""
    langs = tuple(dict.fromkeys(str(x).strip() for x in langs if str(x).strip()))
    unknown = [x for x in langs if x not in SCRIPT_OF_LANG]
    if unknown:
        raise InputError(
            f"unknown script language(s) {', '.join(unknown)}; use Tesseract codes of scripts "
            f"RapidOCR cannot read: {', '.join(sorted(SCRIPT_OF_LANG))}"
        )
    return langs


def check_langs(langs: Sequence[str]) -> tuple[str, ...]:
    """Validate requested re-reading languages: known scripts (:func:`check_known`),
    installed in Tesseract.

    Raises :class:`InputError` naming the Debian package to install.
    """
    langs = check_known(langs)
    have = installed_tesseract_langs()
    missing = [x for x in langs if x not in have]
    if missing:
        pkgs = " ".join(f"tesseract-ocr-{x}" for x in missing)
        raise InputError(
            f"Tesseract language data not installed: {', '.join(missing)} (apt install {pkgs})"
        )
    return langs

"""Writing scripts the default recognizer cannot read: find them, and re-read those lines.

RapidOCR's shipped PP-OCR recognizer reads Latin, digits, Chinese and Japanese. Signs in
Korean, Thai, Devanagari or Cyrillic come out of it as low-confidence garbage ("서울" read as
"川鲁" at 0.26), although its *detector* finds those lines well. :func:`reread_lines` gives each
low-confidence line a second reading by Tesseract in the requested languages (Debian
``tesseract-ocr-kor`` etc., one ``--psm 7`` single-line call per language) and keeps a reading
only when it is more confident than the first *and* written mostly in that language's script,
so a confident Latin sign is never replaced and garbage in the wrong script is not let in.

Which languages to try comes from the user (``signs read --scripts kor,tha``) or, in the
photos -> position pipeline, from the map: :func:`langs_for_texts` lists the scripts its place
names are written in.
"""

from __future__ import annotations

import functools
import unicodedata
from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import NDArray

from geosense.errors import InputError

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


def map_script_langs(names: Iterable[str], *, min_fraction: float = 0.05) -> tuple[str, ...]:
    """The re-reading languages a map calls for: scripts (of :data:`SCRIPT_OF_LANG`) that
    write at least ``min_fraction`` of its place ``names``, among those Tesseract has
    installed. A Munich map gives ``()``, a Moscow one ``("rus",)``."""
    return langs_for_texts(names, min_fraction=min_fraction, installed=installed_tesseract_langs())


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


def _tesseract_line(
    rgb: NDArray[np.uint8], lang: str
) -> tuple[str, float, list[tuple[str, float, tuple[float, float, float, float]]]]:
    """One single-line Tesseract reading (the ``tesseract`` engine's ``read_crop``, ``--psm
    7``) in ``lang``: text, mean word confidence in [0, 1], and the word pieces ``(text,
    confidence, (x0, y0, x1, y1))`` in ``rgb`` pixels. Pieces without a letter or digit (a
    stray quote or bar) are dropped."""
    from geosense.signs.spotting import SpottingConfig, get_engine

    eng = get_engine(SpottingConfig(engine="tesseract", tesseract_langs=(lang,)))
    line = eng.read_crop(rgb)
    pieces = []
    for text, conf, quad in line.pieces if line is not None else ():
        if any(char_script(c) or c.isdigit() for c in text):
            x0, y0 = quad.min(axis=0)
            x1, y1 = quad.max(axis=0)
            pieces.append((text, conf, (float(x0), float(y0), float(x1), float(y1))))
    if not pieces:
        return "", 0.0, []
    conf = float(np.mean([p[1] for p in pieces]))
    return " ".join(p[0] for p in pieces), conf, pieces


def line_crop(
    rgb: NDArray[np.uint8], box: tuple[float, float, float, float], min_height_px: int
) -> tuple[NDArray[np.uint8], float, float, float]:
    """Crop a line box (``(x0, y0, x1, y1)`` pixels) with a margin of a sixth of its height,
    upscaled so the crop is at least ``min_height_px`` tall.

    Returns ``(crop, x_offset, y_offset, scale)``: a crop pixel ``(u, v)`` is the image pixel
    ``(x_offset + u / scale, y_offset + v / scale)``.
    """
    import cv2

    h, w = rgb.shape[:2]
    x0, y0, x1, y1 = box
    pad = max(2.0, (y1 - y0) / 6.0)
    ix0, iy0 = int(max(0, np.floor(x0 - pad))), int(max(0, np.floor(y0 - pad)))
    ix1, iy1 = int(min(w, np.ceil(x1 + pad))), int(min(h, np.ceil(y1 + pad)))
    crop = rgb[iy0:iy1, ix0:ix1]
    scale = 1.0
    if crop.shape[0] and crop.shape[0] < min_height_px:
        scale = min_height_px / crop.shape[0]
        crop = cv2.resize(
            crop,
            (max(1, round(crop.shape[1] * scale)), min_height_px),
            interpolation=cv2.INTER_CUBIC,
        )
    return np.ascontiguousarray(crop), float(ix0), float(iy0), scale


def best_script_reading(
    crop: NDArray[np.uint8],
    langs: Sequence[str],
    *,
    min_confidence: float,
    min_script_fraction: float = 0.5,
    upscales: Sequence[float] = (1.0, 2.0),
) -> tuple[str, float, list[tuple[str, float, tuple[float, float, float, float]]]] | None:
    """The most confident Tesseract reading of a line crop among ``langs`` (each read at every
    ``upscales`` factor: Tesseract's accuracy depends on glyph size, and no single size
    suited Hangul, Thai and Devanagari signs alike) that is at least ``min_confidence``
    confident and written mostly (``min_script_fraction`` of its letters) in its language's
    script; ``None`` when none qualifies. Piece boxes are in ``crop`` pixels. Pieces of
    scripts written without spaces are joined into one word."""
    import cv2

    best = None
    for lang, up in ((la, u) for la in langs for u in upscales):
        img = crop
        if abs(up - 1.0) > 1e-6:
            img = cv2.resize(crop, None, fx=up, fy=up, interpolation=cv2.INTER_CUBIC)
        text, conf, pieces = _tesseract_line(img, lang)
        pieces = [(t, c, (b[0] / up, b[1] / up, b[2] / up, b[3] / up)) for t, c, b in pieces]
        script = SCRIPT_OF_LANG[lang]
        if not text or conf < min_confidence:
            continue
        if script_fraction(text, script) < min_script_fraction:
            continue
        if script in UNSPACED_SCRIPTS:
            xs = [p[2] for p in pieces]
            joined = (
                min(b[0] for b in xs), min(b[1] for b in xs),
                max(b[2] for b in xs), max(b[3] for b in xs),
            )  # fmt: skip
            text = "".join(p[0] for p in pieces)
            pieces = [(text, conf, joined)]
        if best is None or conf > best[1]:
            best = (text, conf, pieces)
    return best

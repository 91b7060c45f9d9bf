"""Text normalization shared by the map builder, OCR post-processing and association.

The original text is always kept for display; the normalized form is what is compared.
"""

from __future__ import annotations

import unicodedata


def normalize_text(text: str) -> str:
    """Fold a sign or map text for matching: Unicode NFKC, case-folded, accents removed from
    Latin letters, punctuation to spaces, whitespace collapsed.

    Non-Latin scripts keep their letters and combining marks (Cyrillic ``й`` stays ``й``;
    Thai and Devanagari vowel signs stay attached to their words).

    >>> normalize_text("  Café-Bäckerei  MÜLLER!! ")
    'cafe backerei muller'
    >>> normalize_text("Straße")
    'strasse'
    >>> normalize_text("Кофе Хаус")
    'кофе хаус'
    >>> normalize_text("เส้นทางลัด")
    'เส้นทางลัด'
    >>> normalize_text("")
    ''
    """
    text = unicodedata.normalize("NFKC", text).casefold()
    out = []
    for ch in text:
        if ord(ch) < 0x250:  # Latin: strip diacritics
            base = unicodedata.normalize("NFD", ch)
            ch = "".join(c for c in base if not unicodedata.combining(c))
        # keep letters, digits and combining marks; everything else separates words
        out.append(ch if ch and unicodedata.category(ch[0])[0] in "LNM" else " ")
    return " ".join("".join(out).split())

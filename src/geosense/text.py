"""Text normalization shared by the map builder, OCR post-processing and association.

The original text is always kept for display; the normalized form is what is compared.
"""

from __future__ import annotations

import re
import unicodedata

_PUNCT = re.compile(r"[\W_]+", re.UNICODE)


def normalize_text(text: str) -> str:
    """Fold a sign or map text for matching: Unicode NFKC, case-folded, accents removed from
    Latin letters, punctuation to spaces, whitespace collapsed.

    Non-Latin scripts keep their letters (Cyrillic ``й`` stays ``й``).

    >>> normalize_text("  Café-Bäckerei  MÜLLER!! ")
    'cafe backerei muller'
    >>> normalize_text("Straße")
    'strasse'
    >>> normalize_text("Кофе Хаус")
    'кофе хаус'
    >>> normalize_text("")
    ''
    """
    text = unicodedata.normalize("NFKC", text).casefold()
    out = []
    for ch in text:
        if ord(ch) < 0x250:  # Latin: strip diacritics
            base = unicodedata.normalize("NFD", ch)
            out.append("".join(c for c in base if not unicodedata.combining(c)))
        else:
            out.append(ch)
    return " ".join(_PUNCT.sub(" ", "".join(out)).split())

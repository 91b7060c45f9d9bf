"""Word clean-up before association (paper 1, section IV).

Two stages, exactly as the paper describes them:

1. **Filters**: drop a reading whose confidence is below 50 %, and inside it every single-letter
   word and every word with a run of repeated characters (``"gaummm"``). Brands written with a
   symbol survive when the map has their parts: the single letters of ``"C&A"``, ``"H&M"`` or
   ``"1&1"`` (tied by a symbol, no space) are kept when they are words of the map's dictionary;
   two-character forms (``"dm"``, ``"O2"``) pass the filter anyway.
2. **Spell correction** against a dictionary of the map's own words (the paper used GNU Aspell
   with a custom dictionary): a word in the dictionary stays; otherwise it is replaced by the
   closest dictionary word, but only when the number of edits is *below half its length*
   (``"volksl"`` stays: its best correction needs 3 edits out of 6 letters).

A :class:`Reading` is what a client sends (one text read on a sign + the compass bearing it was
seen at); :func:`clean_readings` turns readings into :class:`CleanReading` objects whose
``tokens`` are normalized (:func:`geosense.text.normalize_text`) and corrected.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geosense.signs.config import SignConfig
from geosense.text import normalize_text

__all__ = [
    "CleanReading",
    "Reading",
    "Vocabulary",
    "clean_readings",
    "correct_word",
    "has_char_run",
    "max_correction_edits",
]


@dataclass(frozen=True)
class Reading:
    """One text read on a sign.

    Attributes
    ----------
    text:
        The text as read (any case, accents, punctuation).
    bearing_deg:
        Compass bearing the sign was seen at, degrees clockwise from north in ``[0, 360)``.
    confidence:
        OCR confidence in ``[0, 1]`` (1 for text typed by a person).
    image:
        Index of the image it was read in, when known (for the "text in half the images" rule).
    count:
        How many identical readings (same text, bearing and image) this one stands for
        (:func:`geosense.signs.observations.merge_identical`); 1 for a single reading.
    """

    text: str
    bearing_deg: float
    confidence: float = 1.0
    image: int | None = None
    count: int = 1

    def to_dict(self) -> dict[str, Any]:
        """One entry of an ``OBS.json`` ``"observations"`` list."""
        return {
            "text": self.text,
            "bearing_deg": self.bearing_deg,
            "confidence": self.confidence,
            "image": self.image,
            "count": self.count,
        }


@dataclass(frozen=True)
class CleanReading:
    """A reading after clean-up.

    ``tokens`` are the normalized, corrected words that survived (empty when the reading was
    dropped, and ``dropped`` then says why); ``corrections`` lists ``(read, replaced_by)``;
    ``raw_tokens`` are the surviving words as read, before correction.
    """

    reading: Reading
    tokens: tuple[str, ...]
    corrections: tuple[tuple[str, str], ...] = ()
    dropped: str | None = None
    raw_tokens: tuple[str, ...] = ()
    """The surviving words before spell correction."""

    @property
    def text(self) -> str:
        """The cleaned text: surviving tokens joined by single spaces."""
        return " ".join(self.tokens)

    def to_dict(self) -> dict[str, Any]:
        return {
            "reading": self.reading.to_dict(),
            "tokens": list(self.tokens),
            "corrections": [list(c) for c in self.corrections],
            "dropped": self.dropped,
            "raw_tokens": list(self.raw_tokens),
        }


def has_char_run(word: str, max_run: int = 2) -> bool:
    """True when ``word`` has more than ``max_run`` identical letters in a row.

    Digits are not counted (``"1000"`` is a fine house number).

    >>> has_char_run("gaummm"), has_char_run("kaffee"), has_char_run("1000")
    (True, False, False)
    """
    run, prev = 0, ""
    for ch in word:
        if ch.isalpha() and ch == prev:
            run += 1
            if run > max_run:
                return True
        else:
            run, prev = 1, ch
    return False


def max_correction_edits(word: str) -> int:
    """Largest edit count a correction of ``word`` may need: strictly below half its length.

    >>> [max_correction_edits(w) for w in ("ab", "abc", "volksl", "volksbank")]
    [0, 1, 2, 4]
    """
    return max(0, math.ceil(len(word) / 2) - 1)


BIGRAM_INDEX_MIN_WORDS = 20_000
"""Vocabularies at least this large get a bigram index to prefilter Levenshtein searches."""


def _bigrams(word: str) -> set[str]:
    w = f"^{word}$"
    return {w[i : i + 2] for i in range(len(w) - 1)}


@dataclass
class Vocabulary:
    """The map's dictionary: unique normalized words, sorted by length (then frequency), with a
    fast Levenshtein search.

    :meth:`within` compares a word only with dictionary words of compatible length (``k`` edits
    change the length by at most ``k``) and, in large vocabularies, only with words sharing
    enough letter pairs (the q-gram lemma: one edit destroys at most two of a word's bigrams,
    so a word ``k`` edits away shares at least ``|bigrams| - 2k`` of them).

    >>> v = Vocabulary.from_texts(["Volksbank Freiburg", "Oska", "Volksbank"])
    >>> v.words.tolist()
    ['oska', 'freiburg', 'volksbank']
    >>> ids, d = v.within("volksbnak", 2)
    >>> [v.words[i] for i in ids], d.tolist()
    (['volksbank'], [2])
    """

    words: NDArray[np.object_]
    counts: NDArray[np.int64]
    index: dict[str, int] = field(repr=False)
    _len_start: NDArray[np.intp] = field(repr=False)
    _lens: NDArray[np.intp] = field(repr=False)
    _gram_id: dict[str, int] | None = field(default=None, repr=False)
    _gram_ptr: NDArray[np.int64] | None = field(default=None, repr=False)
    _gram_words: NDArray[np.int32] | None = field(default=None, repr=False)
    _cyrillic: bool | None = field(default=None, repr=False)

    @property
    def cyrillic(self) -> bool:
        """Whether some dictionary word has a Cyrillic letter (found once)."""
        if getattr(self, "_cyrillic", None) is None:  # also a vocabulary unpickled from before
            from geosense.signs.lookalikes import has_cyrillic

            self._cyrillic = any(has_cyrillic(w) for w in self.words)
        return bool(self._cyrillic)

    @classmethod
    def from_texts(cls, texts: Iterable[str], *, normalized: bool = False) -> Vocabulary:
        c: Counter[str] = Counter()
        for t in texts:
            c.update((t if normalized else normalize_text(t)).split())
        items = sorted(c.items(), key=lambda kv: (len(kv[0]), -kv[1], kv[0]))
        words = np.empty(len(items), dtype=object)
        words[:] = [w for w, _ in items]
        counts = np.asarray([n for _, n in items], dtype=np.int64)
        lens = np.asarray([len(w) for w in words], dtype=np.intp)
        max_len = int(lens.max()) if len(lens) else 0
        # _len_start[L] = first index of a word of length >= L
        starts = np.searchsorted(lens, np.arange(max_len + 2), side="left")
        v = cls(words, counts, {w: i for i, w in enumerate(words)}, starts, lens)
        if len(words) >= BIGRAM_INDEX_MIN_WORDS:
            v._build_bigrams()
        return v

    def _build_bigrams(self) -> None:
        gram_id: dict[str, int] = {}
        rows: list[int] = []
        cols: list[int] = []
        for i, w in enumerate(self.words):
            for g in _bigrams(w):
                rows.append(gram_id.setdefault(g, len(gram_id)))
                cols.append(i)
        r = np.asarray(rows, dtype=np.int64)
        order = np.argsort(r, kind="stable")
        ptr = np.zeros(len(gram_id) + 1, dtype=np.int64)
        np.add.at(ptr, r + 1, 1)
        self._gram_id = gram_id
        self._gram_ptr = np.cumsum(ptr)
        self._gram_words = np.asarray(cols, dtype=np.int32)[order]

    def __len__(self) -> int:
        return len(self.words)

    def __contains__(self, word: object) -> bool:
        return word in self.index

    def within(self, word: str, max_edits: int) -> tuple[NDArray[np.intp], NDArray[np.int32]]:
        """Indices of the words at most ``max_edits`` edits from ``word``, and their distances."""
        from rapidfuzz import process
        from rapidfuzz.distance import Levenshtein

        empty = np.zeros(0, np.intp), np.zeros(0, np.int32)
        if not len(self.words):
            return empty
        top = len(self._len_start) - 1
        lo = int(self._len_start[min(max(len(word) - max_edits, 0), top)])
        hi = int(self._len_start[min(len(word) + max_edits + 1, top)])
        if hi <= lo:
            return empty
        cand: NDArray[np.intp] | None = None
        if self._gram_id is not None:
            grams = _bigrams(word)
            need = len(grams) - 2 * max_edits
            if need > 0:
                assert self._gram_ptr is not None and self._gram_words is not None
                lists = [
                    self._gram_words[self._gram_ptr[g] : self._gram_ptr[g + 1]]
                    for g in (self._gram_id.get(x) for x in grams)
                    if g is not None
                ]
                if len(lists) < need:
                    return empty
                hits = np.concatenate(lists)
                hits = hits[(hits >= lo) & (hits < hi)]
                cnt = np.bincount(hits - lo, minlength=hi - lo)
                cand = (np.flatnonzero(cnt >= need) + lo).astype(np.intp)
                if not len(cand):
                    return empty
        choices = self.words[lo:hi] if cand is None else self.words[cand]
        d = process.cdist(
            [word], choices, scorer=Levenshtein.distance, score_cutoff=max_edits, dtype=np.int32
        )[0]
        hit = np.flatnonzero(d <= max_edits)
        ids = (hit + lo).astype(np.intp) if cand is None else cand[hit]
        return ids, d[hit]


def correct_word(word: str, vocab: Vocabulary) -> str:
    """The paper's spell correction of one normalized word against the map dictionary.

    >>> v = Vocabulary.from_texts(["Volksbank", "Oska", "Cafe Java", "Bäckerei"])
    >>> correct_word("volksl", v), correct_word("volksbamk", v), correct_word("java", v)
    ('volksl', 'volksbank', 'java')
    >>> correct_word("backeri", v)
    'backerei'
    """
    if word in vocab:
        return word
    k = max_correction_edits(word)
    if k == 0:
        return word
    ids, d = vocab.within(word, k)
    if not len(ids):
        return word
    best = d.min()
    cand = ids[d == best]
    # ties: the most frequent map word, then the shortest (vocabulary order within a length)
    pick = cand[np.argmax(vocab.counts[cand])]
    return str(vocab.words[pick])


def _words(text: str) -> list[tuple[str, bool]]:
    """The normalized words of ``text`` ``(word, joined)``: ``joined`` when the word is tied to
    a neighbour by a symbol with no space (``"C&A"``, ``"1&1"``, ``"H&M"``): a brand written
    with a symbol, whose short parts are kept when the map has them.

    >>> _words("C&A am Markt x")
    [('c', True), ('a', True), ('am', False), ('markt', False), ('x', False)]
    """
    out: list[tuple[str, bool]] = []
    for chunk in text.split():
        parts = normalize_text(chunk).split()
        out += [(p, len(parts) > 1) for p in parts]
    return out


def _latin(text: str) -> bool:
    """Whether ``text`` has a Latin letter (a reading the look-alike rule may apply to)."""
    return any(ch.isalpha() and ord(ch) < 0x250 for ch in text)


def _lookalikes(text: str) -> list[str | None]:
    """Per word of :func:`_words` (same order): its Cyrillic look-alike form, normalized
    (:func:`geosense.signs.lookalikes.to_cyrillic`), or ``None``.

    >>> _lookalikes("KPOIIKA Sale My-My")
    ['кропка', None, 'му', 'му']
    """
    from geosense.signs.lookalikes import to_cyrillic

    out: list[str | None] = []
    for chunk in text.split():
        parts = normalize_text(chunk).split()
        cyr = to_cyrillic(chunk)
        alt = normalize_text(cyr).split() if cyr is not None else []
        out += alt if len(alt) == len(parts) else [None] * len(parts)
    return out


def _edits(a: str, b: str) -> int:
    from rapidfuzz.distance import Levenshtein

    return int(Levenshtein.distance(a, b))


def _as_cyrillic(w: str, alt: str | None, vocab: Vocabulary, spell: bool) -> tuple[str, str]:
    """``(as read, corrected)`` for a word not in the dictionary that may be Cyrillic read as
    Latin look-alikes: the Cyrillic form ``alt`` when it is in the dictionary, or when its
    spelling correction needs fewer edits than the Latin word's; else ``(w, w)``."""
    if alt is None or alt == w:
        return w, w
    if alt in vocab:
        return alt, alt
    if not spell:
        return w, w
    alt_fix = correct_word(alt, vocab)
    if alt_fix == alt:
        return w, w
    lat_fix = correct_word(w, vocab)
    if lat_fix != w and _edits(w, lat_fix) <= _edits(alt, alt_fix):
        return w, w
    return alt, alt_fix


def clean_readings(
    readings: Sequence[Reading], vocab: Vocabulary | None, config: SignConfig | None = None
) -> list[CleanReading]:
    """Filter and spell-correct readings (paper section IV); one result per reading, in order.

    >>> v = Vocabulary.from_texts(["Volksbank Freiburg", "Cafe Java"])
    >>> out = clean_readings([Reading("VOLKSBAMK", 10.0), Reading("gaummm x", 20.0),
    ...                       Reading("Cafe Java", 30.0, confidence=0.3)], v)
    >>> [(c.text, c.dropped) for c in out]
    [('volksbank', None), ('', 'no usable word'), ('', 'confidence below 0.5')]
    """
    cfg = config or SignConfig()
    out: list[CleanReading] = []
    for r in readings:
        if r.confidence < cfg.min_confidence:
            out.append(CleanReading(r, (), dropped=f"confidence below {cfg.min_confidence:g}"))
            continue
        tokens: list[str] = []
        raw: list[str] = []
        fixes: list[tuple[str, str]] = []
        words = _words(r.text)
        look = cfg.lookalike_cyrillic and vocab is not None and vocab.cyrillic and _latin(r.text)
        alts = _lookalikes(r.text) if look else [None] * len(words)
        for (w, joined), alt in zip(words, alts, strict=True):
            n_chars = sum(ch.isalnum() for ch in w)
            if n_chars < cfg.min_word_chars and not (joined and vocab is not None and w in vocab):
                continue
            in_dict = vocab is not None and w in vocab
            if alt is not None and vocab is not None and not in_dict:
                # before the run filter: "III" is how "Ш" reads
                read, fixed = _as_cyrillic(w, alt, vocab, cfg.spell_correct)
                if read != w:
                    raw.append(read)
                    if fixed != read:
                        fixes.append((read, fixed))
                    tokens.append(fixed)
                    continue
            if not in_dict and has_char_run(w, cfg.max_char_run):
                continue
            raw.append(w)
            if cfg.spell_correct and vocab is not None and not in_dict:
                fixed = correct_word(w, vocab)
                if fixed != w:
                    fixes.append((w, fixed))
                    w = fixed
            tokens.append(w)
        if not tokens:
            out.append(CleanReading(r, (), dropped="no usable word"))
        else:
            out.append(CleanReading(r, tuple(tokens), tuple(fixes), raw_tokens=tuple(raw)))
    return out

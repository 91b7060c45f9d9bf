"""Word -> candidate landmarks with probabilities (paper 1, section IV, eq. 6).

The probability of landmark ``l`` given text ``t`` is a Gaussian on a Levenshtein distance
score ``s``, zero when the sign cannot be read from the observation's bearing:

    p(t | l) = N(s; 0, sigma)   if visible(l, beta)   else 0

Two scores (``SignConfig.match``):

``"paper"``
    ``s`` = raw Levenshtein distance between the text and the landmark's full (normalized) text.
``"tokens"`` (default)
    ``s`` = the smallest of
      * the full-string distance and the distance with spaces removed (``"volks bank"``), and
      * the token-wise distance: each word read is matched to its closest word of the name, the
        edits summed, plus ``partial_penalty`` when the name has words that were not read
        (a sign reading ``"VOLKSBANK"`` for ``"Volksbank Freiburg"``),
    with edits scaled by ``edit_scale_chars / length``: one typo in ``"volksbank"`` (9 letters)
    costs less than one in ``"bar"``.

Then the top ``n`` landmarks whose relative probability ``exp(-s^2 / 2 sigma^2)`` is above
``min_match_prob`` are kept; an observation with no candidate is discarded.

Speed: everything is computed on the map's unique words and unique texts, never per landmark
in Python. A word is compared (rapidfuzz ``process.cdist``, C++) only with dictionary words of
compatible length, and only texts sharing a close word are scored; this stays at a few
milliseconds per observation on maps of 10^5 - 10^6 names (``benchmarks/bench_signs.py``).

Co-occurrence (``SignConfig.cooccurrence``, our addition): before cutting to ``top_n``, a
candidate is kept only if some candidate of another observation lies within the sum of their
reading ranges, because the observer stands within range of every sign it read. Chains with
hundreds of branches then keep the branch that is near the other signs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from geosense.geo import angle_diff_deg
from geosense.signs.config import SignConfig
from geosense.signs.mapcache import PerMap
from geosense.signs.words import CleanReading, Vocabulary, max_correction_edits

if TYPE_CHECKING:
    from geosense.maps import LandmarkMap

__all__ = [
    "MatchIndex",
    "Observation",
    "associate",
    "class_facing_weight",
    "corrected_guess",
    "facing_factor",
    "match_text",
    "prune_cooccurrence",
    "reading_reach_m",
    "visible",
]


# ----------------------------------------------------------------------------------- data
@dataclass(frozen=True)
class Observation:
    """An observation ready for the particle filter: candidates and their probabilities.

    Attributes
    ----------
    reading:
        The cleaned reading it came from.
    bearing_deg:
        Compass bearing of the observation, degrees.
    candidates:
        ``(K,)`` landmark indices into the map, best first.
    probs:
        ``(K,)`` relative probabilities ``p(t | l)`` in ``(0, 1]`` (1 = exact match).
    support:
        ``(K,)`` number of other observations with a candidate within reading range (0 when
        the co-occurrence check did not run).
    confidence:
        Word confidence in ``[0, 1]``.
    """

    reading: CleanReading
    bearing_deg: float
    candidates: NDArray[np.intp]
    probs: NDArray[np.float64]
    support: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, np.intp))
    confidence: float = 1.0
    match: NDArray[np.float64] | None = None
    """``(K,)`` the text match ``p(t | l)`` alone, before the ``"mixture"`` model's facing
    factor, and for a spell-corrected reading (``SignConfig.support_as_read``) of the words
    as read; what counts towards a mode's support (None: ``probs`` is that match)."""
    best_match: float = 0.0
    """The best text match of the reading over the whole map, before the facing rule, the GPS
    gate and the co-occurrence check cut candidates (0: not known): whether the map has a
    landmark named as read, wherever it stands (``SignConfig.support_relative_match``)."""
    n_named: int = 0
    """How many of the map's landmarks match the reading with ``best_match`` (0: not known):
    a chain's name ("Starbucks", "Магнолия") stands in many places
    (``SignConfig.unexplained_max_places``)."""

    def __len__(self) -> int:
        return len(self.candidates)

    @property
    def text(self) -> str:
        return self.reading.text

    @property
    def pairs(self) -> list[tuple[int, float]]:
        """``[(landmark_index, p), ...]``: each candidate with its relative probability."""
        return [(int(i), float(p)) for i, p in zip(self.candidates, self.probs, strict=True)]

    def to_dict(self) -> dict[str, Any]:
        """Text, bearing, confidence and the ``candidates`` / ``probs`` / ``support`` lists."""
        return {
            "text": self.text,
            "bearing_deg": self.bearing_deg,
            "confidence": self.confidence,
            "candidates": [int(i) for i in self.candidates],
            "probs": [float(p) for p in self.probs],
            "support": [int(v) for v in self.support],
        }

    def weights(self, mixture: str = "probability") -> NDArray[np.float64]:
        """Mixture weights over candidates summing to 1 (eq. 5): uniform ``1/|a_i|`` (paper)
        or proportional to ``probs``."""
        if not len(self.candidates):
            return np.zeros(0)
        if mixture == "uniform":
            return np.full(len(self.candidates), 1.0 / len(self.candidates))
        return self.probs / self.probs.sum()


# ------------------------------------------------------------------------------ the index
def _csr(groups: Sequence[Sequence[int]]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    ptr = np.zeros(len(groups) + 1, dtype=np.intp)
    ptr[1:] = np.cumsum([len(g) for g in groups])
    flat = np.fromiter((x for g in groups for x in g), dtype=np.intp, count=int(ptr[-1]))
    return ptr, flat


def _invert(ptr: NDArray[np.intp], flat: NDArray[np.intp], n_targets: int):
    """Transpose a CSR relation rows -> targets into targets -> rows."""
    rows = np.repeat(np.arange(len(ptr) - 1, dtype=np.intp), np.diff(ptr))
    order = np.lexsort((rows, flat))
    t_ptr = np.zeros(n_targets + 1, dtype=np.intp)
    np.add.at(t_ptr, flat + 1, 1)
    return np.cumsum(t_ptr), rows[order]


def _gather(ptr: NDArray[np.intp], flat: NDArray[np.intp], rows: NDArray[np.intp]):
    """CSR rows ``rows`` -> (concatenated members, segment start offsets, segment lengths)."""
    lens = ptr[rows + 1] - ptr[rows]
    starts = np.zeros(len(rows), dtype=np.intp)
    if len(rows) > 1:
        starts[1:] = np.cumsum(lens)[:-1]
    total = int(lens.sum())
    idx = np.repeat(ptr[rows] - starts, lens) + np.arange(total, dtype=np.intp)
    return flat[idx], starts, lens


@dataclass
class MatchIndex:
    """Matching structures of one map, built once (:meth:`for_map` caches them per map).

    ``texts`` are the map's unique normalized texts; CSR relations link texts to their words
    (``vocab`` indices) and to the landmarks carrying them.
    """

    vocab: Vocabulary
    texts: NDArray[np.object_]
    texts_nospace: NDArray[np.object_]
    text_spaced: NDArray[np.bool_]
    text_chars: NDArray[np.intp]
    text_ntok: NDArray[np.intp]
    text_tok_ptr: NDArray[np.intp]
    text_tok: NDArray[np.intp]
    tok_text_ptr: NDArray[np.intp]
    tok_text: NDArray[np.intp]
    text_lm_ptr: NDArray[np.intp]
    text_lm: NDArray[np.intp]
    by_len: NDArray[np.intp]
    by_len_start: NDArray[np.intp]

    @classmethod
    def build(cls, texts_per_landmark: Sequence[Sequence[str]], *, normalized: bool = True):
        """From ``(N,)`` tuples of texts per landmark: normalized (``LandmarkMap.norm``) or
        raw (``LandmarkMap.texts``, ``normalized=False``; each distinct text is normalized
        once, which matters on maps of a million landmarks)."""
        from geosense.text import normalize_text

        text_id: dict[str, int] = {}
        norm_cache: dict[str, str] = {}
        tuple_cache: dict[tuple[str, ...], list[int]] = {}
        lm_texts: list[list[int]] = []
        for ts in texts_per_landmark:
            key = tuple(ts)
            ids = tuple_cache.get(key)
            if ids is None:
                found = []
                for t in key:
                    if not normalized:
                        n = norm_cache.get(t)
                        if n is None:
                            n = norm_cache[t] = normalize_text(t) if t else ""
                        t = n
                    if t:
                        found.append(text_id.setdefault(t, len(text_id)))
                ids = tuple_cache[key] = sorted(set(found))
            lm_texts.append(ids)
        texts = np.empty(len(text_id), dtype=object)
        texts[:] = list(text_id)
        vocab = Vocabulary.from_texts(texts.tolist(), normalized=True)
        tok_groups = [[vocab.index[w] for w in dict.fromkeys(t.split())] for t in texts]
        text_tok_ptr, text_tok = _csr(tok_groups)
        tok_text_ptr, tok_text = _invert(text_tok_ptr, text_tok, len(vocab))
        lm_ptr, lm_flat = _csr(lm_texts)
        text_lm_ptr, text_lm = _invert(lm_ptr, lm_flat, len(texts))
        nospace = np.empty(len(texts), dtype=object)
        nospace[:] = [t.replace(" ", "") for t in texts]
        chars = np.asarray([len(t) for t in texts], dtype=np.intp)
        by_len = np.argsort(chars, kind="stable").astype(np.intp)
        max_len = int(chars.max()) if len(chars) else 0
        by_len_start = np.searchsorted(chars[by_len], np.arange(max_len + 2)).astype(np.intp)
        return cls(
            vocab=vocab,
            texts=texts,
            texts_nospace=nospace,
            text_spaced=np.asarray([" " in t for t in texts], dtype=bool),
            text_chars=chars,
            text_ntok=np.diff(text_tok_ptr),
            text_tok_ptr=text_tok_ptr,
            text_tok=text_tok,
            tok_text_ptr=tok_text_ptr,
            tok_text=tok_text,
            text_lm_ptr=text_lm_ptr,
            text_lm=text_lm,
            by_len=by_len,
            by_len_start=by_len_start,
        )

    @classmethod
    def for_map(cls, m: LandmarkMap) -> MatchIndex:
        """The index of ``m``, built on first use and cached for the map's lifetime."""
        return _INDEX_CACHE.get(m, None, lambda: cls.build(m.texts, normalized=False))

    def landmarks_of(self, text_ids: NDArray[np.intp], scores: NDArray[np.float64]):
        """Spread text scores to landmarks: ``(landmark indices, best score per landmark)``."""
        lms, _, lens = _gather(self.text_lm_ptr, self.text_lm, text_ids)
        sc = np.repeat(scores, lens)
        if not len(lms):
            return lms, sc
        order = np.lexsort((-sc, lms))
        lms, sc = lms[order], sc[order]
        first = np.ones(len(lms), dtype=bool)
        first[1:] = lms[1:] != lms[:-1]
        return lms[first], sc[first]


_INDEX_CACHE: PerMap[MatchIndex] = PerMap()


# ---------------------------------------------------------------------------- text scores
def _max_score(cfg: SignConfig) -> float:
    """Largest distance score ``s`` whose relative probability passes ``min_match_prob``."""
    p = max(cfg.min_match_prob, 1e-300)
    return cfg.match_sigma * math.sqrt(-2.0 * math.log(p)) if p < 1 else 0.0


def match_text(
    tokens: Sequence[str], index: MatchIndex, config: SignConfig | None = None
) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    """Unique texts of the map that match ``tokens``: ``(text ids, relative probabilities)``.

    Relative probability is ``exp(-s^2 / 2 sigma^2)``; only texts at or above
    ``min_match_prob`` are returned.

    >>> idx = MatchIndex.build([("volksbank freiburg",), ("volksbank",), ("cafe java",)])
    >>> ids, p = match_text(["volksbank"], idx)
    >>> sorted(zip(idx.texts[ids].tolist(), p.round(3).tolist()), key=lambda t: -t[1])
    [('volksbank', 1.0), ('volksbank freiburg', 0.882)]
    >>> ids, p = match_text(["volksbank"], idx, SignConfig(match="paper"))
    >>> idx.texts[ids].tolist()
    ['volksbank']
    """
    from rapidfuzz import process
    from rapidfuzz.distance import Levenshtein

    cfg = config or SignConfig()
    tokens = [t for t in tokens if t]
    if not tokens or not len(index.texts):
        return np.zeros(0, np.intp), np.zeros(0)
    query = " ".join(tokens)
    s_max = _max_score(cfg)
    if cfg.match == "paper":
        k = math.floor(s_max)
        n = len(query)
        top = len(index.by_len_start) - 1
        lo = index.by_len_start[min(max(n - k, 0), top)]
        hi = index.by_len_start[min(n + k + 1, top)]
        cand = index.by_len[lo:hi]
        if not len(cand):
            return np.zeros(0, np.intp), np.zeros(0)
        d = process.cdist(
            [query], index.texts[cand], scorer=Levenshtein.distance, score_cutoff=k, dtype=np.int32
        )[0]
        ok = d <= k
        s = d[ok].astype(np.float64)
        return cand[ok], np.exp(-0.5 * (s / cfg.match_sigma) ** 2)

    scale = cfg.edit_scale_chars
    q_chars = np.asarray([len(t) for t in tokens], dtype=np.float64)
    total = float(q_chars.sum())
    # per-word edit allowance: what the whole score budget allows, fewer than half the word's
    # letters (a word further away than that counts as not read, like in the spell correction)
    # and at most max_word_edits (which keeps the dictionary search fast)
    budget = math.floor(s_max * total / scale)
    allow = [min(max_correction_edits(t), budget, cfg.max_word_edits) for t in tokens]
    per_word: list[tuple[NDArray[np.intp], NDArray[np.int32]]] = []
    hits = []
    for t, k in zip(tokens, allow, strict=True):
        ids, d = index.vocab.within(t, max(k, 0))
        per_word.append((ids, d))
        if len(ids):
            hits.append(ids)
    if not hits:
        return np.zeros(0, np.intp), np.zeros(0)
    # a read word with no close word in a text costs its whole length (it is not explained)
    caps = [len(t) for t in tokens]
    if len(tokens) == 1:
        cand = np.unique(_gather(index.tok_text_ptr, index.tok_text, per_word[0][0])[0])
        tok_ok = np.ones(len(cand), dtype=bool)
    else:
        # a text that shares close words with only some of the read words pays at least the cap
        # of each missing one in the token-wise score: skip texts that cannot pass that way
        found, gain = [], []
        for (ids, _), cap in zip(per_word, caps, strict=True):
            if len(ids):
                tj = np.unique(_gather(index.tok_text_ptr, index.tok_text, ids)[0])
                found.append(tj)
                gain.append(np.full(len(tj), float(cap)))
        allt = np.concatenate(found)
        cand, inv = np.unique(allt, return_inverse=True)
        got = np.bincount(inv.reshape(-1), weights=np.concatenate(gain), minlength=len(cand))
        lower = scale * (float(sum(caps)) - got) / total
        tok_ok = lower <= s_max
    # full strings, with and without spaces (every candidate: one C++ call each)
    qn = query.replace(" ", "")
    longer = np.maximum(index.text_chars[cand], len(query)).astype(np.float64)
    # no text needs more edits than this to pass (rapidfuzz stops early above the cutoff)
    cut = math.ceil(s_max * float(longer.max()) / scale) if len(cand) else 0
    kw = {"scorer": Levenshtein.distance, "score_cutoff": cut, "dtype": np.int32}
    d = process.cdist([query], index.texts[cand], **kw)[0]
    # without spaces: a query of one word against a text of one word is the same pair again
    spaced = slice(None) if qn != query else np.flatnonzero(index.text_spaced[cand])
    if qn != query or len(spaced):
        d_ns = process.cdist([qn], index.texts_nospace[cand[spaced]], **kw)[0]
        d[spaced] = np.minimum(d[spaced], d_ns)
    s = scale * d / longer
    # token-wise, for the texts that can pass that way: each read word to the closest word of
    # the text, unread words of the text cost partial_penalty
    sub = np.flatnonzero(tok_ok)
    if len(sub):
        members, starts, _ = _gather(index.text_tok_ptr, index.text_tok, cand[sub])
        dist_sum = np.zeros(len(sub))
        matched_words = np.zeros(len(sub), dtype=np.intp)
        for j, (ids, d) in enumerate(per_word):
            cap = caps[j]
            dm = np.full(len(members), float(cap))
            if len(ids):  # ids are sorted: look the text's words up among this word's hits
                pos = np.minimum(np.searchsorted(ids, members), len(ids) - 1)
                found = ids[pos] == members
                dm[found] = np.minimum(d[pos[found]], cap)
            best = np.minimum.reduceat(dm, starts) if len(members) else np.zeros(0)
            dist_sum += best
            matched_words += best < cap
        s_tok = scale * dist_sum / total
        s_tok += cfg.partial_penalty * (index.text_ntok[cand[sub]] > matched_words)
        s[sub] = np.minimum(s[sub], s_tok)
    p = np.exp(-0.5 * (s / cfg.match_sigma) ** 2)
    ok = p >= cfg.min_match_prob
    return cand[ok], p[ok]


# ---------------------------------------------------------------------------- visibility
def visible(
    facing_deg: NDArray[np.float64], bearing: float, view_limit_deg: float = 90.0
) -> NDArray[np.bool_]:
    """Can a sign facing ``facing_deg`` be read when seen at compass bearing ``bearing``?

    The observer looks along ``bearing``, so the sign must face back towards it, within
    ``view_limit_deg``. A NaN facing (unknown) is readable from everywhere.

    >>> visible(np.array([180.0, 0.0, 100.0, np.nan]), 0.0).tolist()
    [True, False, True, True]
    """
    facing = np.asarray(facing_deg, dtype=np.float64)
    diff = np.abs(angle_diff_deg(facing, bearing + 180.0))
    return np.isnan(facing) | (diff <= view_limit_deg)


def facing_factor(
    facing_deg: NDArray[np.float64],
    bearing: float,
    limit_deg: float,
    weight: NDArray[np.float64] | float,
) -> NDArray[np.float64]:
    """Relative likelihood ``(N,)`` in ``(0, 1]`` of reading signs facing ``facing_deg``
    ``(N,)`` (degrees, NaN: unknown) at compass bearing ``bearing`` (degrees).

    The view angle ``a = |facing - (bearing + 180)|`` of a true sign is a mixture of a
    facing-consistent ``U(0, limit_deg)`` with ``weight`` and an any-direction ``U(0, 180)``;
    the factor is that density divided by its maximum, so a sign facing the observer keeps 1,
    one facing away keeps ``(1 - w) / 180 / (w / limit + (1 - w) / 180)``, and a NaN facing
    is 1. ``weight`` 1 is the hard rule of :func:`visible` (factor 0 outside the limit).

    >>> facing_factor(np.array([180.0, 0.0, np.nan]), 0.0, 110.0, 0.31).round(3).tolist()
    [1.0, 0.576, 1.0]
    """
    facing = np.asarray(facing_deg, dtype=np.float64)
    w = np.broadcast_to(np.asarray(weight, dtype=np.float64), facing.shape)
    limit = min(max(limit_deg, 1e-9), 180.0)
    inside = w / limit + (1.0 - w) / 180.0
    out = np.where(visible(facing, bearing, limit), 1.0, ((1.0 - w) / 180.0) / inside)
    return np.where(np.isnan(facing), 1.0, out)


# ---------------------------------------------------------------------------- association
def associate(
    reading: CleanReading,
    m: LandmarkMap,
    config: SignConfig | None = None,
    *,
    index: MatchIndex | None = None,
    gps_xy: NDArray[np.float64] | None = None,
    gps_accuracy_m: float | None = None,
) -> Observation:
    """Candidates of one cleaned reading, best first, before the co-occurrence check.

    Keeps at most ``max_candidates`` (``top_n`` when the co-occurrence check is off); the
    caller applies :func:`prune_cooccurrence` and the final ``top_n`` cut.
    """
    cfg = config or SignConfig()
    index = index or MatchIndex.for_map(m)
    r = reading.reading
    empty = Observation(
        reading, float(r.bearing_deg), np.zeros(0, np.intp), np.zeros(0), confidence=r.confidence
    )
    if reading.dropped or not reading.tokens:
        return empty
    text_ids, p_text = match_text(reading.tokens, index, cfg)
    raw_ids = p_raw = None
    if reading.corrections and reading.raw_tokens:
        # the correction may have picked the wrong dictionary word (a tie, or the right word one
        # edit further): the words as read are matched too, each text keeps its better score
        raw_ids, p_raw = match_text(reading.raw_tokens, index, cfg)
        if len(raw_ids):
            both = np.concatenate([text_ids, raw_ids])
            pb = np.concatenate([p_text, p_raw])
            order = np.lexsort((-pb, both))
            both, pb = both[order], pb[order]
            first = np.ones(len(both), dtype=bool)
            first[1:] = both[1:] != both[:-1]
            text_ids, p_text = both[first], pb[first]
    if not len(text_ids):
        return empty
    lms, p = index.landmarks_of(text_ids, p_text)
    limit = min(180.0, cfg.view_limit_deg + cfg.view_noise_sigmas * cfg.compass_sigma_deg)
    p_match = p
    if cfg.visibility == "veto":
        keep = visible(m.facing_deg[lms], float(r.bearing_deg), limit)
    elif cfg.visibility == "geometry":  # an outline is judged per particle by the filter
        from geosense.signs.outlines import outlines_for_map

        ol = outlines_for_map(m)
        has = ol.has_outline[lms]
        if cfg.outline_free_points:  # a point on no building has no facade to face away
            keep = np.ones(len(lms), dtype=bool)
        else:
            keep = has | visible(m.facing_deg[lms], float(r.bearing_deg), limit)
        w = class_facing_weight(ol.source[lms], cfg)
        if np.any(w > 0):  # per landmark class: the facing rule as a likelihood factor
            p = p * facing_factor(m.facing_deg[lms], float(r.bearing_deg), limit, w)
            keep &= p > 0
    else:  # a likelihood: signs facing away keep a share of their probability
        w = np.where(m.is_street[lms], cfg.street_facing_weight, cfg.facing_weight)
        p = p * facing_factor(m.facing_deg[lms], float(r.bearing_deg), limit, w)
        keep = p > 0
    if cfg.use_gps and gps_xy is not None and gps_accuracy_m is not None:
        sd = max(gps_accuracy_m, cfg.gps_outlier_sigma_m) if cfg.gps_outlier_prob > 0 else None
        reach = _ranges(m, cfg)[lms] + cfg.gps_gate_sigmas * (sd or gps_accuracy_m)
        keep &= np.hypot(*(m.xy[lms] - gps_xy).T) <= reach
    if raw_ids is not None and cfg.support_as_read:
        p_match = _as_read(lms, index, raw_ids, p_raw)
    best_match = float(p_match.max()) if len(p_match) else 0.0
    n_named = int(np.sum(p_match >= best_match)) if len(p_match) else 0
    lms, p, p_match = lms[keep], p[keep], p_match[keep]
    order = np.lexsort((lms, -p))
    limit = cfg.max_candidates if cfg.cooccurrence else cfg.top_n
    order = order[:limit]
    as_read = raw_ids is not None and cfg.support_as_read
    soft_facing = cfg.visibility == "mixture" or (
        cfg.visibility == "geometry" and _any_class_facing(cfg)
    )
    match = p_match[order] if soft_facing or as_read else None
    return replace(
        empty,
        candidates=lms[order],
        probs=p[order],
        match=match,
        best_match=best_match,
        n_named=n_named,
    )


def class_facing_weight(source: NDArray[np.int8], cfg: SignConfig) -> NDArray[np.float64]:
    """``(K,)`` weight of the facing-consistent term (:func:`facing_factor`) per landmark of
    outline class ``source`` (:mod:`geosense.signs.outlines`): ``host_facing_weight`` for a
    node in or on a building, ``own_facing_weight`` for a place's own outline,
    ``span_facing_weight`` for a street span, 0 for a free point (the ``"geometry"``
    model's per-class switch; 1 is the paper's veto for that class, 0 no facing rule).

    >>> from geosense.signs.outlines import HOST, NONE, OWN, STREET
    >>> cfg = SignConfig(visibility="geometry", host_facing_weight=1.0, own_facing_weight=0.3)
    >>> class_facing_weight(np.array([HOST, OWN, STREET, NONE], np.int8), cfg).tolist()
    [1.0, 0.3, 0.0, 0.0]
    """
    from geosense.signs.outlines import HOST, OWN, STREET, per_class

    return per_class(
        source,
        {HOST: cfg.host_facing_weight, OWN: cfg.own_facing_weight, STREET: cfg.span_facing_weight},
    )


def _any_class_facing(cfg: SignConfig) -> bool:
    return max(cfg.host_facing_weight, cfg.own_facing_weight, cfg.span_facing_weight) > 0


def _as_read(
    lms: NDArray[np.intp],
    index: MatchIndex,
    raw_ids: NDArray[np.intp],
    p_raw: NDArray[np.float64],
) -> NDArray[np.float64]:
    """``(K,)`` the text match of landmarks ``lms`` on the words as read (before spell
    correction; 0 where those match nothing): what a spell-corrected reading counts as towards
    a mode's support (``SignConfig.support_as_read``)."""
    out = np.zeros(len(lms))
    if not len(raw_ids) or not len(lms):
        return out
    lr, sr = index.landmarks_of(raw_ids, p_raw)  # sorted by landmark
    pos = np.minimum(np.searchsorted(lr, lms), max(len(lr) - 1, 0))
    hit = (lr[pos] == lms) if len(lr) else np.zeros(len(lms), dtype=bool)
    out[hit] = sr[pos[hit]]
    return out


def reading_reach_m(m: LandmarkMap, cfg: SignConfig) -> NDArray[np.float64]:
    """``(N,)`` farthest plausible reading distance per landmark of ``m`` under ``cfg``,
    metres (what the co-occurrence check uses)."""
    return _ranges(m, cfg)


def _ranges(m: LandmarkMap, cfg: SignConfig) -> NDArray[np.float64]:
    """``(N,)`` farthest plausible reading distance per landmark, metres: the reading range,
    plus two tail scales with the ``"mixture"`` visibility model (its soft range), plus the
    distance to the far end of a street's span with ``street_spans``."""
    base = (
        np.full(len(m), float(cfg.range_m))
        if cfg.range_m is not None
        else np.asarray(m.range_m, dtype=np.float64)
    )
    if cfg.visibility == "veto":
        return base
    if cfg.visibility == "geometry":  # the far side of the outline, plus the soft range
        from geosense.signs.outlines import outlines_for_map

        base = np.maximum(base, cfg.outline_min_range_m)
        return base + outlines_for_map(m).reach_m + 2.0 * cfg.outline_range_tail_m
    if not cfg.street_spans:
        return base + 2.0 * np.where(m.is_street, cfg.street_range_tail_m, cfg.range_tail_m)
    from geosense.signs.spans import spans_for_map

    sp = spans_for_map(m)  # a street name is read anywhere along its span: reach its far end
    half = np.maximum(*(np.hypot(*(sp[:, k] - m.xy).T) for k in (0, 1)))
    return base + half + 2.0 * np.where(m.is_street, cfg.span_range_tail_m, cfg.range_tail_m)


def prune_cooccurrence(
    observations: Sequence[Observation], m: LandmarkMap, config: SignConfig | None = None
) -> list[Observation]:
    """Keep candidates within reading range of some candidate of another observation, rank them
    by (support, probability) and cut to ``top_n``.

    ``support`` counts the other observations with such a candidate; observations of the same
    text (one sign read twice) do not count for each other. When no candidate of
    an observation has support, the observation is emptied (it cannot be seen from any place the
    others can). With fewer than two non-empty observations nothing is pruned.

    Cost: one grid lookup per candidate and neighbouring cell, then one KD-tree query per
    observation over the candidates of all the others (not one per pair of observations);
    up to :data:`DENSE_SUPPORT_MAX` candidates, every pair at once.
    """
    cfg = config or SignConfig()
    rng = _ranges(m, cfg)
    live = [i for i, o in enumerate(observations) if len(o)]
    out = list(observations)
    if len(live) < 2 or not cfg.cooccurrence:
        return [_cut(o, cfg.top_n) for o in out]
    # observations of the same text (one sign read twice, or two signs of one street) are no
    # evidence for each other: support comes from the other texts only
    text_id: dict[tuple[str, ...], int] = {}
    group = {i: text_id.setdefault(observations[i].reading.tokens, len(text_id)) for i in live}
    # coarse pass on a grid of cells as large as any two reading ranges: a candidate can only
    # have a partner in its own or a neighbouring cell (and the relation is symmetric, so the
    # exact pass only needs the candidates that survive the coarse one)
    total = sum(len(observations[i]) for i in live)
    pairwise, weighted = cfg.cooccurrence_pairwise, cfg.cooccurrence_weighted
    if total <= DENSE_SUPPORT_MAX:
        coarse, support_of, score_of = _dense_support(
            observations, live, group, m, rng, pairwise, weighted
        )
    else:
        coarse = _coarse_support(observations, live, group, m, rng)
        support_of, score_of = _exact_support(
            observations, live, group, m, rng, coarse, pairwise, weighted
        )
    n_groups_live = np.bincount(np.asarray(list(group.values())), minlength=len(text_id))
    guess = {i for i in live if cfg.cooccurrence_as_read and corrected_guess(observations[i], cfg)}
    for i in live:
        o = observations[i]
        if n_groups_live[group[i]] == len(live):  # no observation of another text
            out[i] = _cut(o, cfg.top_n)
            continue
        if i not in guess and all(j in guess for j in live if group[j] != group[i]):
            # the other texts are spell-correction guesses: they cannot vouch for a place, so
            # their disagreement cannot empty a reading that matches as read either
            out[i] = _cut(o, cfg.top_n)
            continue
        support = np.zeros(len(o), dtype=np.intp)
        score = np.zeros(len(o))
        if i in support_of:
            support[coarse[i]] = support_of[i]
            score[coarse[i]] = score_of[i]
        keep = support > 0
        order = np.lexsort((o.candidates[keep], -o.probs[keep], -score[keep]))[: cfg.top_n]
        out[i] = replace(
            o,
            candidates=o.candidates[keep][order],
            probs=o.probs[keep][order],
            support=support[keep][order],
            match=None if o.match is None else o.match[keep][order],
        )
    return out


def corrected_guess(o: Observation, cfg: SignConfig) -> bool:
    """Whether ``o``'s candidates exist only through its spell correction: the reading was
    corrected and, with ``support_as_read``, its words as read match none of them with at
    least ``support_min_match`` (``"EINGANG"`` corrected to ``"finland"``: a guess)."""
    if not (cfg.support_as_read and o.reading.corrections) or o.match is None:
        return False
    return not len(o.match) or float(np.max(o.match)) < cfg.support_min_match


DENSE_SUPPORT_MAX = 1024
"""Up to this many candidates in all, :func:`prune_cooccurrence` compares every pair at once
(:func:`_dense_support`, one ``(N, N)`` array) instead of the grid and KD-tree passes: the
same answer with a tenth of the calls for the tens of candidates a phone's few words have."""


def _exact_support(
    observations: Sequence[Observation],
    live: list[int],
    group: dict[int, int],
    m: LandmarkMap,
    rng: NDArray[np.float64],
    coarse: dict[int, NDArray[np.intp]],
    pairwise: bool = False,
    weighted: bool = False,
) -> tuple[dict[int, NDArray[np.intp]], dict[int, NDArray[np.float64]]]:
    """Support of the candidates that passed the coarse pass (``coarse``), per live
    observation: how many observations of another text have a surviving candidate within the
    two reading ranges (the candidate's own plus the largest of theirs; with ``pairwise``, plus
    that partner's own, :func:`reach_class`); and the rank score: that count, or with
    ``weighted`` the sum over those observations of their best such partner's match
    probability (rounded up to a hundredth). Returns ``(support, score)`` per observation."""
    from scipy.spatial import cKDTree

    # exact pass: per observation j, one KD-tree of its surviving candidates, queried with the
    # surviving candidates of every observation of another text
    askers = [i for i in live if len(coarse[i])]
    owner = np.concatenate(
        [np.full(len(coarse[i]), k, np.intp) for k, i in enumerate(askers)]
        or [np.zeros(0, np.intp)]
    )
    cand = np.concatenate(
        [observations[i].candidates[coarse[i]] for i in askers] or [np.zeros(0, np.intp)]
    )
    pts, reach_c = m.xy[cand], rng[cand]
    asker_group = np.asarray([group[i] for i in askers], dtype=np.intp)[owner]
    hits = np.zeros(len(cand), dtype=np.intp)
    score = np.zeros(len(cand))
    for j in live:
        sub = observations[j].candidates[coarse[j]]
        if not len(sub):
            continue
        sel = np.flatnonzero(asker_group != group[j])
        if not len(sel):
            continue
        # one KD-tree per partner class (reach, match), the best class within reach; without
        # ``pairwise`` / ``weighted`` one class: the largest reach, match 1 (a partner count)
        r_cls = reach_class(rng[sub]) if pairwise else np.full(len(sub), rng[sub].max())
        p_cls = (
            np.ceil(observations[j].probs[coarse[j]] * 100.0 - 1e-9) / 100.0
            if weighted
            else np.ones(len(sub))
        )
        best = np.zeros(len(sel))  # best partner class, 0: none
        for r_b, p_b in sorted(set(zip(r_cls.tolist(), p_cls.tolist(), strict=True))):
            reach = reach_c[sel] + r_b
            d, _ = cKDTree(m.xy[sub[(r_cls == r_b) & (p_cls == p_b)]]).query(
                pts[sel], k=1, distance_upper_bound=float(reach.max()) + 1e-6
            )
            best = np.where(d <= reach, np.maximum(best, p_b), best)
        hits[sel] += best > 0
        score[sel] += best
    starts = np.concatenate([[0], np.cumsum([len(coarse[i]) for i in askers])])
    span = {i: slice(starts[k], starts[k + 1]) for k, i in enumerate(askers)}
    return {i: hits[s] for i, s in span.items()}, {i: score[s] for i, s in span.items()}


def _dense_support(
    observations: Sequence[Observation],
    live: list[int],
    group: dict[int, int],
    m: LandmarkMap,
    rng: NDArray[np.float64],
    pairwise: bool = False,
    weighted: bool = False,
) -> tuple[
    dict[int, NDArray[np.intp]], dict[int, NDArray[np.intp]], dict[int, NDArray[np.float64]]
]:
    """:func:`_coarse_support` and :func:`_exact_support` in one pass over every pair of the
    ``N`` candidates (``(N, N)`` arrays; for small ``N``): the same grid cells and the same
    distance rule (``pairwise`` and ``weighted`` as there), so the same support. Returns
    ``(coarse survivors, their support, their rank score)``."""
    cand = np.concatenate([observations[i].candidates for i in live])
    owner = np.concatenate([np.full(len(observations[i]), i, np.intp) for i in live])
    grp = np.asarray([group[i] for i in owner.tolist()], dtype=np.intp)
    pts, reach = m.xy[cand], rng[cand]
    other = grp[:, None] != grp[None, :]
    cell = 2.0 * float(reach.max())
    lo = pts.min(0) - cell
    shape = np.ceil((pts.max(0) + cell - lo) / cell).astype(np.int64) + 1
    if int(shape[0]) * int(shape[1]) > 16_000_000:  # as the grid pass: everything passes
        surv = np.ones(len(cand), dtype=bool)
    else:
        c = np.floor((pts - lo) / cell).astype(np.int64)
        near = (np.abs(c[:, None, :] - c[None, :, :]) <= 1).all(axis=2)
        surv = (near & other).any(axis=1)
    d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    probs = np.concatenate([observations[i].probs for i in live])
    hits = np.zeros(len(cand), dtype=np.intp)
    score = np.zeros(len(cand))
    for j in live:
        mine = surv & (owner == j)
        if not mine.any():
            continue
        ask = surv & (grp != group[j])
        r_b = reach_class(reach[mine]) if pairwise else np.full(int(mine.sum()), reach[mine].max())
        near = d[:, mine] <= reach[:, None] + r_b[None, :]
        if weighted:
            p_b = np.ceil(probs[mine] * 100.0 - 1e-9) / 100.0
            best = np.where(near, p_b[None, :], 0.0).max(axis=1)
        else:
            best = near.any(axis=1).astype(np.float64)
        hits += ask & (best > 0)
        score += np.where(ask, best, 0.0)
    coarse, support_of, score_of = {}, {}, {}
    for i in live:
        rows = np.flatnonzero(owner == i)
        keep = surv[rows]
        coarse[i] = np.flatnonzero(keep)
        if keep.any():
            support_of[i] = hits[rows[keep]]
            score_of[i] = score[rows[keep]]
    return coarse, support_of, score_of


def _lookup(keys: NDArray[np.int64], counts: NDArray[np.intp], q: NDArray[np.int64]):
    """``counts`` of the sorted unique ``keys`` at the queries ``q`` (0 where absent)."""
    pos = np.minimum(np.searchsorted(keys, q), len(keys) - 1)
    return np.where(keys[pos] == q, counts[pos], 0)


def _coarse_support(
    observations: Sequence[Observation],
    live: list[int],
    group: dict[int, int],
    m: LandmarkMap,
    rng: NDArray[np.float64],
) -> dict[int, NDArray[np.intp]]:
    """Per live observation: indices of its candidates that have some candidate of an
    observation of another text (``group``) in the same or a neighbouring grid cell (cells of
    twice the largest range).

    The cells each observation occupies are counted per cell, over all observations and over
    each text's own: a candidate's 3 x 3 block holds another text's candidate exactly when the
    two counts differ there."""
    cell = 2.0 * float(max(rng[observations[i].candidates].max() for i in live))
    pts = {i: m.xy[observations[i].candidates] for i in live}
    lo = np.min([p.min(0) for p in pts.values()], axis=0) - cell
    hi = np.max([p.max(0) for p in pts.values()], axis=0) + cell
    shape = np.ceil((hi - lo) / cell).astype(np.int64) + 1
    cells = {i: np.floor((p - lo) / cell).astype(np.int64) for i, p in pts.items()}
    if int(shape[0]) * int(shape[1]) > 16_000_000:  # candidates spread over a continent
        return {i: np.arange(len(observations[i]), dtype=np.intp) for i in live}
    n_cells = int(shape[0]) * int(shape[1])
    key = {i: np.unique(c[:, 0] * shape[1] + c[:, 1]) for i, c in cells.items()}
    all_keys, all_n = np.unique(np.concatenate([key[j] for j in live]), return_counts=True)
    text_keys, text_n = np.unique(
        np.concatenate([group[j] * n_cells + key[j] for j in live]), return_counts=True
    )
    out = {}
    for i in live:
        c = cells[i]
        others = np.zeros(len(c), dtype=np.intp)
        for dx, dy in _NEIGHBOURS:
            k = (c[:, 0] + dx) * shape[1] + (c[:, 1] + dy)
            others += _lookup(all_keys, all_n, k) - _lookup(
                text_keys, text_n, group[i] * n_cells + k
            )
        out[i] = np.flatnonzero(others > 0)
    return out


REACH_CLASS_RATIO = 1.25
"""With ``cooccurrence_pairwise``: a partner's reach is rounded up to a power of this ratio
(metres), so the tree pass needs one KD-tree per class and is at most 25 % lenient."""


def reach_class(reach_m: NDArray[np.float64]) -> NDArray[np.float64]:
    """``reach_m`` ``(K,)`` (metres, > 0) rounded up to the next power of
    :data:`REACH_CLASS_RATIO` (the partner's reach of the pairwise co-occurrence rule).

    >>> reach_class(np.array([1.0, 30.0, 31.0])).round(2).tolist()
    [1.0, 35.53, 35.53]
    """
    k = np.ceil(np.log(np.maximum(reach_m, 1e-9)) / math.log(REACH_CLASS_RATIO) - 1e-9)
    return REACH_CLASS_RATIO**k


_NEIGHBOURS = np.asarray([(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)], dtype=np.int64)


def _cut(o: Observation, n: int) -> Observation:
    return replace(
        o,
        candidates=o.candidates[:n],
        probs=o.probs[:n],
        support=np.zeros(min(n, len(o)), np.intp),
        match=None if o.match is None else o.match[:n],
    )

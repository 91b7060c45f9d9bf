"""From an engine's raw lines to the words and lines of a :class:`SpotResult`.

The detection passes (:mod:`geosense.spotting.pipeline`) hand over :class:`RawLine` objects in
the original image's pixels. This module merges the passes (:func:`merge_lines`), lets rim
text replace the straight lines it covers (:func:`add_lines`), normalizes Unicode
(:func:`clean_text`), splits lines into words with their own boxes (:func:`split_words`) and
gives each word and line a compass bearing (:func:`assemble`).
"""

from __future__ import annotations

import re
import unicodedata
from collections.abc import Sequence
from typing import Any

import numpy as np

from geosense.spotting.boxes import box_overlap, clip_box, quad_box
from geosense.spotting.camera import CameraView
from geosense.spotting.types import Box, Line, RawLine, Word

__all__ = ["add_lines", "assemble", "clean_text", "line_score", "merge_lines", "split_words"]

_INVISIBLE = re.compile("[\u200b-\u200f\u202a-\u202e\u2060-\u2064\ufeff\u00ad]")


def clean_text(text: str) -> str:
    """Unicode clean-up of OCR output for display: NFC, no control/zero-width characters,
    whitespace collapsed. Letters of every script are kept as read.

    >>> clean_text("Cafe\u0301  Mu\u0308ller\u200b\\n")
    'Café Müller'
    >>> clean_text("Кофе  Хаус")
    'Кофе Хаус'
    """
    text = unicodedata.normalize("NFC", _INVISIBLE.sub("", text))
    text = "".join(" " if unicodedata.category(c)[0] in "CZ" else c for c in text)
    return " ".join(text.split())


def split_words(line: RawLine) -> list[tuple[str, float, Box]]:
    """Split a line into words ``(text, confidence, box)`` (the line's pixel coordinates).

    Uses the engine's word pieces when their characters line up with the line text (CJK pieces
    are single characters: consecutive ones of one word are merged); otherwise splits the line
    box along its length in proportion to character counts.
    """
    text = clean_text(line.text)
    tokens = text.split()
    if not tokens:
        return []
    if len(tokens) == 1 and not line.pieces:
        return [(tokens[0], line.confidence, quad_box(line.quad))]
    pieces = [(clean_text(t), c, q) for t, c, q in line.pieces if clean_text(t)]
    if pieces and "".join(p[0] for p in pieces).replace(" ", "") == "".join(tokens):
        out = []
        k = 0
        for tok in tokens:
            need, got, confs, quads = len(tok), 0, [], []
            while got < need and k < len(pieces):
                t, c, q = pieces[k]
                got += len(t.replace(" ", ""))
                confs.append(c)
                quads.append(q)
                k += 1
            if got != need:
                break
            out.append((tok, float(min(confs)), quad_box(np.concatenate(quads))))
        else:
            return out
    # proportional split along the quad's top edge (handles tilted lines)
    q = line.quad
    p0, p1, p3 = q[0], q[1], q[3]
    total = sum(len(t) for t in tokens) + (len(tokens) - 1)
    out, pos = [], 0
    for tok in tokens:
        a, b = pos / total, (pos + len(tok)) / total
        edge = np.array([p0 + a * (p1 - p0), p0 + b * (p1 - p0)])
        edge = np.concatenate([edge, edge + (p3 - p0)])
        out.append((tok, line.confidence, quad_box(edge)))
        pos += len(tok) + 1
    return out


def line_score(ln: RawLine) -> float:
    """Expected number of correctly read characters: confidence x length."""
    return ln.confidence * len(clean_text(ln.text).replace(" ", ""))


def merge_lines(passes: Sequence[Sequence[RawLine]], *, overlap: float = 0.3) -> list[RawLine]:
    """Merge lines from several detection passes (already in one coordinate frame).

    Where lines of different passes overlap (more than ``overlap`` of the smaller box), the
    readings with the larger confidence x length win (a long confident line beats its
    fragments, a confident reading beats garbage). Output is in reading order.
    """
    cand = sorted((ln for p in passes for ln in p), key=lambda ln: -line_score(ln))
    kept: list[RawLine] = []
    boxes: list[Box] = []
    for ln in cand:
        b = quad_box(ln.quad)
        if all(box_overlap(b, k) <= overlap for k in boxes):
            kept.append(ln)
            boxes.append(b)
    order = sorted(range(len(kept)), key=lambda i: (round(boxes[i][1] / 8.0), boxes[i][0]))
    return [kept[i] for i in order]


def _polygon(ln: RawLine) -> Any:
    import shapely

    poly = shapely.Polygon(ln.outline if ln.outline is not None else ln.quad)
    return poly if poly.is_valid else poly.buffer(0)


def add_lines(
    raw: Sequence[RawLine], extra: Sequence[RawLine], *, overlap: float = 0.3
) -> list[RawLine]:
    """``raw`` plus the ``extra`` lines (rim text) that no better line covers.

    An extra line that overlaps a line of ``raw`` (more than ``overlap`` of the smaller
    outline's area; curved outlines are compared as polygons) replaces it when it reads more
    (confidence x length) and is dropped otherwise. Extra lines that overlap each other keep
    the better one.
    """
    kept = list(raw)
    polys = [_polygon(ln) for ln in kept]
    for ln in sorted(extra, key=lambda x: -line_score(x)):
        p = _polygon(ln)
        hits = []
        for i, q in enumerate(polys):
            small = min(p.area, q.area)
            if small > 0 and p.intersection(q).area / small > overlap:
                hits.append(i)
        if any(line_score(kept[i]) >= line_score(ln) for i in hits):
            continue
        kept = [k for i, k in enumerate(kept) if i not in hits] + [ln]
        polys = [q for i, q in enumerate(polys) if i not in hits] + [p]
    return kept


def assemble(
    raw: Sequence[RawLine],
    *,
    width: int,
    height: int,
    view: CameraView,
    min_confidence: float,
) -> tuple[tuple[Word, ...], tuple[Line, ...]]:
    """The words and lines of the raw lines at least ``min_confidence`` confident: boxes
    clipped to the ``width x height`` image, bearings from ``view``, each word pointing at its
    line and each line listing its words."""
    words: list[Word] = []
    lines: list[Line] = []
    for ln in raw:
        if ln.confidence < min_confidence:
            continue
        split = split_words(ln)
        if not split:
            continue
        li = len(lines)
        idx = []
        for text, conf, box in split:
            ob = clip_box(box, width, height)
            idx.append(len(words))
            words.append(Word(text, float(conf), ob, view.box_bearing_deg(ob), li))
        lb = clip_box(quad_box(ln.quad), width, height)
        lines.append(
            Line(
                clean_text(ln.text),
                float(ln.confidence),
                lb,
                view.box_bearing_deg(lb),
                tuple(idx),
            )
        )
    return tuple(words), tuple(lines)

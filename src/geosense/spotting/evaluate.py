"""Measuring text spotting: labelled real photos (``shared/data/scene_text``) and word recall.

A labelled word counts as *read* when, after :func:`geosense.text.normalize_text`, it is one of
the words the spotter returned (each returned word can be used once), or, for scripts written
without spaces (CJK, kana, Thai), when it occurs inside the concatenated reading of the image.
Normalization folds case and accents, so "Musee" reads "Musée"; that is the form association
compares, so it is the form that matters for localization.
"""

from __future__ import annotations

import csv
import json
import re
import unicodedata
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from geosense.errors import DatasetError
from geosense.text import normalize_text

# Lines of the mmocr demo README are given as quoted strings after "name.jpg :".
_QUOTED = re.compile(r'"([^"]+)"')


@dataclass(frozen=True)
class LabelledImage:
    """One labelled photo: its path, the set it came from, and the label words (display form)."""

    path: Path
    subset: str
    words: tuple[str, ...]


def _unspaced(token: str) -> bool:
    """Script written without spaces between words (Han, kana, Thai, Lao, Khmer, Myanmar)."""
    for ch in token:
        name = unicodedata.name(ch, "")
        if name.startswith(("CJK", "HIRAGANA", "KATAKANA", "THAI", "LAO", "KHMER", "MYANMAR")):
            return True
    return False


def label_words(texts: Iterable[str]) -> list[str]:
    """The label words (display form) of some label lines: split on whitespace, words that
    normalize to nothing (a lone "!") dropped.

    >>> label_words(["Théâtre du PALAIS-ROYAL", "港区 MINATO CITY", "!"])
    ['Théâtre', 'du', 'PALAIS-ROYAL', '港区', 'MINATO', 'CITY']
    """
    return [w for s in texts for w in s.split() if normalize_text(w)]


def count_read(labels: Sequence[str], read: Sequence[str]) -> int:
    """How many label words (of the label lines ``labels``) are among the ``read`` words.

    A label word is read when all its normalized tokens are among the read tokens (each read
    token is used once), or, for scripts written without spaces, when its normalized form
    occurs in the concatenation of everything read.

    >>> count_read(["HOTEL", "du", "du"], ["Hotel", "du"])
    2
    >>> count_read(["PALAIS-ROYAL", "OVER", "STORES"], ["Palais", "royal", "BRANDS,OVER"])
    2
    >>> count_read(["愚园路"], ["西愚园路"])
    1
    """
    got = Counter(t for r in read for t in normalize_text(r).split())
    joined = "".join(normalize_text(r).replace(" ", "") for r in read)
    n = 0
    for word in label_words(labels):
        toks = Counter(normalize_text(word).split())
        if all(got[t] >= k for t, k in toks.items()):
            got.subtract(toks)
            n += 1
        elif _unspaced(word) and normalize_text(word).replace(" ", "") in joined:
            n += 1
    return n


def load_scene_text(root: str | Path) -> list[LabelledImage]:
    """All labelled photos under ``scene_text/`` (the four labelled subsets of shared/data).

    Raises :class:`DatasetError` when the folder or a label file is missing or malformed.
    """
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"scene_text folder not found: {root}")
    out: list[LabelledImage] = []
    try:
        d = root / "word_crops_clova"
        with open(d / "labels.tsv", encoding="utf-8") as f:
            for row in csv.reader(f, delimiter="\t"):
                if row and not row[0].startswith("#") and len(row) >= 2:
                    out.append(LabelledImage(d / row[0], "word_crops_clova", (row[1],)))
        d = root / "mmocr_rec_toy"
        meta = json.loads((d / "labels.json").read_text(encoding="utf-8"))
        for item in meta["data_list"]:
            words = tuple(inst["text"] for inst in item["instances"])
            out.append(LabelledImage(d / "imgs" / item["img_path"], "mmocr_rec_toy", words))
        d = root / "mmocr_demo"
        for line in (d / "README.txt").read_text(encoding="utf-8").splitlines():
            name, sep, rest = line.partition(":")
            name = name.strip()
            if sep and name.endswith((".jpg", ".png")) and _QUOTED.search(rest):
                out.append(LabelledImage(d / name, "mmocr_demo", tuple(_QUOTED.findall(rest))))
        d = root / "easyocr_street_signs"
        meta = json.loads((d / "transcriptions.json").read_text(encoding="utf-8"))
        for name, item in meta.items():
            if not name.startswith("_"):
                out.append(LabelledImage(d / name, "easyocr_street_signs", tuple(item["lines"])))
    except (OSError, KeyError, TypeError, ValueError) as exc:
        raise DatasetError(f"bad scene_text labels under {root}: {exc}") from None
    missing = [str(x.path) for x in out if not x.path.is_file()]
    if missing:
        raise DatasetError(f"labelled image(s) missing: {', '.join(missing)}")
    return out

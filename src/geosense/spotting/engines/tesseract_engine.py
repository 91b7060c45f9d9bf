"""The Tesseract engine: the Debian ``tesseract-ocr`` program through ``pytesseract``.

Words come with block / paragraph / line ids and are grouped into lines. Languages are taken
in ``SpottingConfig.tesseract_langs`` order, those not installed skipped.
"""

from __future__ import annotations

import os
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from geosense.errors import InputError
from geosense.spotting.boxes import corners, quad_box
from geosense.spotting.config import SpottingConfig
from geosense.spotting.engines.base import thread_count
from geosense.spotting.types import RawLine

__all__ = ["TesseractEngine"]


class TesseractEngine:
    """Tesseract through ``pytesseract``: words with block/paragraph/line ids, grouped to lines."""

    name = "tesseract"
    SETTINGS: ClassVar[tuple[str, ...]] = ("tesseract_langs", "tesseract_psm", "threads")

    def __init__(self, config: SpottingConfig | None = None) -> None:
        config = config if config is not None else SpottingConfig()
        try:
            import pytesseract
        except ImportError as exc:  # pragma: no cover - it is a dependency
            raise InputError(f"pytesseract is not installed: {exc}") from None
        try:
            installed = set(pytesseract.get_languages(config=""))
        except (pytesseract.TesseractNotFoundError, OSError):
            raise InputError(
                "the tesseract program is not installed (Debian: apt install tesseract-ocr "
                "tesseract-ocr-eng tesseract-ocr-deu)"
            ) from None
        langs = [lang for lang in config.tesseract_langs if lang in installed]
        if not langs:
            raise InputError(
                f"none of the Tesseract languages {'+'.join(config.tesseract_langs)} is installed "
                f"(installed: {', '.join(sorted(installed)) or 'none'})"
            )
        self._tess = pytesseract
        self.langs = "+".join(langs)
        self._psm = int(config.tesseract_psm)
        os.environ.setdefault("OMP_THREAD_LIMIT", str(thread_count(config.threads)))

    def _data(self, rgb: NDArray[np.uint8], psm: int) -> dict[str, list[Any]]:
        from PIL import Image

        return self._tess.image_to_data(
            Image.fromarray(rgb),
            lang=self.langs,
            config=f"--psm {psm}",
            output_type=self._tess.Output.DICT,
        )

    def _lines(self, d: dict[str, list[Any]]) -> list[RawLine]:
        groups: dict[tuple[int, int, int], list[int]] = {}
        for i, text in enumerate(d["text"]):
            conf = float(d["conf"][i])
            if not str(text).strip() or conf < 0:
                continue
            key = (int(d["block_num"][i]), int(d["par_num"][i]), int(d["line_num"][i]))
            groups.setdefault(key, []).append(i)
        lines = []
        for idx in groups.values():
            pieces = []
            for i in idx:
                x, y, w, h = (float(d[k][i]) for k in ("left", "top", "width", "height"))
                quad = corners((x, y, x + w, y + h))
                pieces.append((str(d["text"][i]).strip(), float(d["conf"][i]) / 100.0, quad))
            quad = corners(quad_box(np.concatenate([p[2] for p in pieces])))
            conf = float(np.mean([p[1] for p in pieces]))
            lines.append(RawLine(" ".join(p[0] for p in pieces), conf, quad, tuple(pieces)))
        return lines

    def read_lines(self, rgb: NDArray[np.uint8]) -> list[RawLine]:
        return self._lines(self._data(rgb, self._psm))

    def read_crop(self, rgb: NDArray[np.uint8]) -> RawLine | None:
        lines = self._lines(self._data(rgb, 7))  # 7 = a single text line
        if not lines:
            return None
        h, w = rgb.shape[:2]
        quad = corners((0.0, 0.0, float(w), float(h)))
        pieces = tuple(p for ln in lines for p in ln.pieces)
        conf = float(np.mean([p[1] for p in pieces]))
        return RawLine(" ".join(ln.text for ln in lines), conf, quad, pieces)

"""What text spotting returns: words and lines read in a photo, and an engine's raw lines.

Pixel boxes are ``(x0, y0, x1, y1)`` in the *original* (upright) image, ``x`` right, ``y``
down. Quads are ``(4, 2)`` arrays of corner pixels, clockwise from the top left.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Box", "Line", "RawLine", "SpotResult", "Word"]

Box = tuple[float, float, float, float]
"""``(x0, y0, x1, y1)`` pixels."""


def _rounded_box(box: Box) -> list[float]:
    return [round(float(v), 1) for v in box]


def _rounded_bearing(bearing_deg: float | None) -> float | None:
    return None if bearing_deg is None else round(bearing_deg, 2)


@dataclass(frozen=True)
class Word:
    """One word read in a photo.

    ``box`` is ``(x0, y0, x1, y1)`` pixels in the original image; ``bearing_deg`` the compass
    bearing of the box centre (``None`` when the photo has no heading); ``line`` the index of
    the :class:`Line` it belongs to in :attr:`SpotResult.lines`.
    """

    text: str
    confidence: float
    box: Box
    bearing_deg: float | None = None
    line: int | None = None

    def to_dict(self) -> dict[str, Any]:
        """``{"text", "confidence", "box", "bearing_deg"}`` (confidence to 4 decimals, box to
        0.1 px, bearing to 0.01 deg)."""
        return {
            "text": self.text,
            "confidence": round(float(self.confidence), 4),
            "box": _rounded_box(self.box),
            "bearing_deg": _rounded_bearing(self.bearing_deg),
        }


@dataclass(frozen=True)
class Line:
    """One text line as the engine read it (a sign's name is often several words)."""

    text: str
    confidence: float
    box: Box
    bearing_deg: float | None = None
    words: tuple[int, ...] = ()
    """Indices of this line's words in :attr:`SpotResult.words`."""

    def to_dict(self) -> dict[str, Any]:
        """:meth:`Word.to_dict` plus ``"words"`` (the indices of its words)."""
        return {
            "text": self.text,
            "confidence": round(float(self.confidence), 4),
            "box": _rounded_box(self.box),
            "bearing_deg": _rounded_bearing(self.bearing_deg),
            "words": list(self.words),
        }


@dataclass(frozen=True)
class SpotResult:
    """Everything read in one photo.

    ``mode`` says which path produced the text: ``"detect"`` (detection + recognition),
    ``"recognize"`` (recognition-only on the whole image, for crop-like photos) or ``"none"``.
    ``elapsed_s`` is the wall-clock time :func:`~geosense.spotting.pipeline.spot` took.
    """

    image: str
    width: int
    height: int
    engine: str
    words: tuple[Word, ...]
    lines: tuple[Line, ...]
    heading_deg: float | None
    hfov_deg: float
    mode: str
    elapsed_s: float

    @property
    def has_text(self) -> bool:
        return bool(self.words)

    def to_dict(self) -> dict[str, Any]:
        """The ``signs read --json`` object: ``{"image", "status", "words": [...], ...}``."""
        return {
            "image": self.image,
            "status": "ok" if self.words else "no text",
            "engine": self.engine,
            "width": self.width,
            "height": self.height,
            "heading_deg": self.heading_deg,
            "hfov_deg": round(self.hfov_deg, 3),
            "mode": self.mode,
            "words": [w.to_dict() for w in self.words],
            "lines": [ln.to_dict() for ln in self.lines],
        }


@dataclass(frozen=True)
class RawLine:
    """An engine's line: text, confidence, ``(4, 2)`` quad (pixels of the image given to the
    engine) and, where the engine knows them, word pieces ``(text, confidence, (4, 2) quad)``."""

    text: str
    confidence: float
    quad: NDArray[np.float64] = field(repr=False)
    pieces: tuple[tuple[str, float, NDArray[np.float64]], ...] = field(default=(), repr=False)
    outline: NDArray[np.float64] | None = field(default=None, repr=False)
    """``(N, 2)`` polygon of a curved line (rim text, :mod:`geosense.spotting.rims`); ``quad``
    is then its bounding box. ``None`` for straight lines."""

    def scaled(self, scale: float) -> RawLine:
        """The line with its coordinates divided by ``scale`` (engine pixels -> original
        pixels); the outline of a curved line is dropped (only straight detections are
        rescaled)."""
        return RawLine(
            self.text,
            self.confidence,
            self.quad / scale,
            tuple((t, c, q / scale) for t, c, q in self.pieces),
        )

    def to_dict(self) -> dict[str, Any]:
        """``{"text", "confidence", "quad", "pieces"}`` with pixel coordinates as lists."""
        return {
            "text": self.text,
            "confidence": float(self.confidence),
            "quad": np.asarray(self.quad, dtype=np.float64).tolist(),
            "pieces": [
                {"text": t, "confidence": float(c), "quad": np.asarray(q).tolist()}
                for t, c, q in self.pieces
            ],
        }

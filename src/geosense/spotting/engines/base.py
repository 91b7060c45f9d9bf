"""What every OCR engine provides (:class:`OcrEngine`), and what the engines share."""

from __future__ import annotations

from typing import ClassVar, Protocol

import numpy as np
from numpy.typing import NDArray

from geosense.spotting.types import RawLine

__all__ = ["OcrEngine", "thread_count"]


class OcrEngine(Protocol):
    """What :func:`~geosense.spotting.pipeline.spot` needs from an OCR engine. Images are
    ``(H, W, 3) uint8`` RGB; the lines come back in the pixels of the image given."""

    name: str

    def read_lines(self, rgb: NDArray[np.uint8]) -> list[RawLine]:
        """Detect and recognize all text lines."""
        ...

    def read_crop(self, rgb: NDArray[np.uint8]) -> RawLine | None:
        """Recognize the whole image as one line (no detection); ``None`` if nothing."""
        ...


class EngineClass(Protocol):
    """An engine class as :func:`~geosense.spotting.engines.get_engine` builds it: ``SETTINGS``
    names every :class:`~geosense.spotting.config.SpottingConfig` field the engine reads, so
    two configs that agree on them share one engine instance (its models load once)."""

    SETTINGS: ClassVar[tuple[str, ...]]


def thread_count(n: int) -> int:
    """``n`` threads, or all cores for ``n <= 0`` (inside a Ray worker: its task's CPUs,
    :func:`geosense.parallel.default_threads`)."""
    from geosense.parallel import default_threads

    return n if n > 0 else default_threads()

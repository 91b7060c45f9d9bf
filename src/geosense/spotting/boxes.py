"""Pixel-box arithmetic shared by the engines, the re-reading, the rims and the assembly.

A box is ``(x0, y0, x1, y1)`` pixels; a quad is a ``(4, 2)`` array of corners, clockwise from
the top left.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from geosense.spotting.types import Box

__all__ = ["box_overlap", "clip_box", "corners", "quad_box"]


def corners(b: Sequence[float]) -> NDArray[np.float64]:
    """A box ``(x0, y0, x1, y1)`` as a ``(4, 2)`` quad (clockwise from top left).

    >>> corners((0, 0, 4, 2)).tolist()
    [[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [0.0, 2.0]]
    """
    return np.array([[b[0], b[1]], [b[2], b[1]], [b[2], b[3]], [b[0], b[3]]], np.float64)


def quad_box(q: NDArray[np.float64]) -> Box:
    """The bounding box ``(x0, y0, x1, y1)`` of ``(N, 2)`` points.

    >>> quad_box(np.array([[3.0, 1.0], [5.0, 2.0], [4.0, 6.0]]))
    (3.0, 1.0, 5.0, 6.0)
    """
    x0, y0 = q.min(axis=0)
    x1, y1 = q.max(axis=0)
    return (float(x0), float(y0), float(x1), float(y1))


def box_overlap(a: Box, b: Box) -> float:
    """Intersection area over the smaller box's area (0 when they do not meet).

    >>> box_overlap((0, 0, 10, 10), (5, 0, 7, 10)), box_overlap((0, 0, 1, 1), (2, 2, 3, 3))
    (1.0, 0.0)
    """
    iw = min(a[2], b[2]) - max(a[0], b[0])
    ih = min(a[3], b[3]) - max(a[1], b[1])
    if iw <= 0 or ih <= 0:
        return 0.0
    small = min((a[2] - a[0]) * (a[3] - a[1]), (b[2] - b[0]) * (b[3] - b[1]))
    return float(iw * ih / small) if small > 0 else 0.0


def clip_box(b: Sequence[float], width: int, height: int) -> Box:
    """A box clipped to the image ``[0, width] x [0, height]``.

    >>> clip_box((-3.0, 5.0, 700.0, 20.0), 640, 480)
    (0.0, 5.0, 640.0, 20.0)
    """
    x0 = min(max(b[0], 0.0), width)
    x1 = min(max(b[2], 0.0), width)
    y0 = min(max(b[1], 0.0), height)
    y1 = min(max(b[3], 0.0), height)
    return (float(x0), float(y0), float(x1), float(y1))

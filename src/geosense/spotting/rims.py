"""Text along the rim of round signs: plaques, roundels, badges, clock faces.

A line detector finds straight lines of text; words written along a circle ("London Borough
of Southwark" over the top of a blue plaque, "Voted by the People" under it) are curved and
are missed or misread. This module finds round signs (:func:`find_round_signs`, a Hough
circle transform) and unrolls the band along each rim into two straight strips
(:func:`rim_strips`): the upper arc, read left to right with the letters' tops outward, and
the lower arc, read left to right with the tops inward. The OCR engine reads the strips like
any photo (:func:`read_rims`); :meth:`RimStrip.to_image` maps strip pixels back onto the
photo, so words keep true boxes and bearings.

Angles are in radians, measured in the image from ``+x`` (right) towards ``+y`` (down): east
is 0, south pi/2, west pi, north 3 pi/2. Pixels are ``(x, y)`` of the original image.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from geosense.spotting.assembly import clean_text
from geosense.spotting.boxes import corners, quad_box
from geosense.spotting.config import SpottingConfig
from geosense.spotting.engines.base import OcrEngine
from geosense.spotting.types import RawLine

__all__ = ["BAND", "RimStrip", "find_round_signs", "read_rims", "rim_strips"]

log = logging.getLogger(__name__)

HOUGH_SIDE_PX = 480
"""Circles are searched on a copy whose longer side is at most this (pixels): 13 ms on a
640x480 frame (22 ms at full size), and a 100 px plaque is still found."""
MIN_RADIUS_PX = 40.0
"""Smaller circles (in photo pixels) are not searched: their rim text is too small to read,
and letters such as "O" in a photo of a word would pass."""
HOUGH_PERFECTNESS = 0.85
"""OpenCV ``HOUGH_GRADIENT_ALT`` circle-perfectness threshold (``param2``, 0-1): high, so
brick walls and wheels rarely pass."""
BAND = (0.62, 1.05)
"""The rim band unrolled into a strip, as fractions of the circle radius (inner, outer)."""
ARC_SPAN_RAD = np.deg2rad(240.0)
"""Each strip covers this much of the circle, centred on north (upper) or south (lower), so
text that runs past the horizontal diameter is read whole by one of them."""


@dataclass(frozen=True)
class RimStrip:
    """One unrolled arc: ``image`` ``(H, W, 3) uint8`` and how its pixels map to the photo.

    Strip column ``u`` is at angle ``theta0 + u * dtheta`` (``dtheta`` radians per pixel,
    negative for the lower arc, which runs west -> south -> east). Strip row ``v`` is at
    radius ``r_top + v * dr`` pixels (``dr < 0`` for the upper arc: its top row is the outer
    edge).
    """

    image: NDArray[np.uint8] = field(repr=False)
    cx: float
    cy: float
    theta0: float
    dtheta: float
    r_top: float
    dr: float
    which: str
    """``"upper"`` or ``"lower"``."""

    def to_image(self, uv: NDArray[np.float64]) -> NDArray[np.float64]:
        """Strip pixels ``(N, 2)`` ``(u, v)`` -> photo pixels ``(N, 2)`` ``(x, y)``."""
        return _arc_points(uv, self.cx, self.cy, self.theta0, self.dtheta, self.r_top, self.dr)

    def outline(self, quad: NDArray[np.float64], n: int = 8) -> NDArray[np.float64]:
        """The photo outline ``(2 n, 2)`` of a strip quad ``(4, 2)`` (its bounding box in the
        strip, which follows the arc in the photo): top edge left to right, bottom edge back."""
        q = np.asarray(quad, dtype=np.float64).reshape(4, 2)
        u0, v0 = q.min(axis=0)
        u1, v1 = q.max(axis=0)
        us = np.linspace(u0, u1, n)
        top = np.column_stack([us, np.full(n, v0)])
        bottom = np.column_stack([us[::-1], np.full(n, v1)])
        return self.to_image(np.concatenate([top, bottom]))


def _arc_points(
    uv: NDArray[np.float64],
    cx: float,
    cy: float,
    theta0: float,
    dtheta: float,
    r_top: float,
    dr: float,
) -> NDArray[np.float64]:
    """Strip pixels ``(N, 2)`` -> photo pixels ``(N, 2)`` for the arc described in
    :class:`RimStrip`."""
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    theta = theta0 + uv[:, 0] * dtheta
    rho = r_top + uv[:, 1] * dr
    return np.column_stack([cx + rho * np.cos(theta), cy + rho * np.sin(theta)])


def find_round_signs(
    rgb: NDArray[np.uint8], *, max_circles: int = 2, min_radius_frac: float = 0.08
) -> NDArray[np.float64]:
    """Round signs in a photo: ``(K, 3)`` circles ``(cx, cy, r)`` in pixels, K <= max_circles,
    strongest first; ``(0, 3)`` when there are none.

    ``min_radius_frac``: the smallest radius searched, as a fraction of the photo's shorter
    side, and never below :data:`MIN_RADIUS_PX`. The largest is 0.6 of the shorter side.
    """
    import cv2

    h, w = rgb.shape[:2]
    gray = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
    s = min(1.0, HOUGH_SIDE_PX / max(h, w))
    if s < 1.0:
        gray = cv2.resize(gray, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
    gray = cv2.medianBlur(gray, 5)
    m = min(gray.shape)
    lo = max(int(np.ceil(MIN_RADIUS_PX * s)), int(m * min_radius_frac))
    hi = int(m * 0.6)
    if hi <= lo:
        return np.zeros((0, 3))
    found = cv2.HoughCircles(
        gray,
        cv2.HOUGH_GRADIENT_ALT,
        dp=1.5,
        minDist=m / 4,
        param1=300,
        param2=HOUGH_PERFECTNESS,
        minRadius=lo,
        maxRadius=hi,
    )
    if found is None:
        return np.zeros((0, 3))
    return np.asarray(found[0][:max_circles], dtype=np.float64) / s


def rim_strips(
    rgb: NDArray[np.uint8],
    circle: NDArray[np.float64],
    *,
    min_height_px: int = 48,
    max_height_px: int = 160,
) -> list[RimStrip]:
    """The upper and lower rim strips of one circle ``(cx, cy, r)`` (pixels).

    Sampling is one strip pixel per photo pixel along the middle of the band, finer when the
    band is thinner than ``min_height_px`` and coarser when it is thicker than
    ``max_height_px`` (the strip is then that tall).
    """
    import cv2

    cx, cy, r = (float(v) for v in circle)
    r_in, r_out = BAND[0] * r, BAND[1] * r
    k = min(max(1.0, min_height_px / (r_out - r_in)), max_height_px / (r_out - r_in))
    height = max(2, round((r_out - r_in) * k))
    r_mid = 0.5 * (r_in + r_out)
    width = max(2, round(ARC_SPAN_RAD * r_mid * k))
    dth = ARC_SPAN_RAD / (width - 1)
    dr = (r_out - r_in) / (height - 1)
    half = ARC_SPAN_RAD / 2
    uu, vv = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    grid = np.column_stack([uu.ravel(), vv.ravel()])
    out = []
    for which, theta0, dtheta, r_top, d_r in (
        ("upper", 1.5 * np.pi - half, dth, r_out, -dr),  # west -> north -> east, tops out
        ("lower", 0.5 * np.pi + half, -dth, r_in, dr),  # west -> south -> east, tops in
    ):
        xy = _arc_points(grid, cx, cy, theta0, dtheta, r_top, d_r)
        mx = xy[:, 0].reshape(height, width).astype(np.float32)
        my = xy[:, 1].reshape(height, width).astype(np.float32)
        img = cv2.remap(rgb, mx, my, cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE)
        out.append(RimStrip(np.ascontiguousarray(img), cx, cy, theta0, dtheta, r_top, d_r, which))
    return out


def read_rims(rgb: NDArray[np.uint8], engine: OcrEngine, config: SpottingConfig) -> list[RawLine]:
    """Lines read along the rims of the round signs in ``rgb``: confident ones
    (``config.rim_min_confidence``) of two or more characters, with their arc outlines and
    word boxes in the pixels of ``rgb``. At most ``config.rim_max_circles`` signs."""
    out = []
    for circle in find_round_signs(rgb, max_circles=int(config.rim_max_circles)):
        for strip in rim_strips(rgb, circle, min_height_px=config.rec_min_height_px):
            for ln in engine.read_lines(strip.image):
                text = clean_text(ln.text)
                if ln.confidence < config.rim_min_confidence or len(text.replace(" ", "")) < 2:
                    continue
                outline = strip.outline(ln.quad)
                pieces = tuple(
                    (t, c, corners(quad_box(strip.outline(q, n=4)))) for t, c, q in ln.pieces
                )
                out.append(
                    RawLine(ln.text, ln.confidence, corners(quad_box(outline)), pieces, outline)
                )
                log.debug("rim text (%s arc) %r (%.2f)", strip.which, text, ln.confidence)
    return out

"""Where an observer who reads street signs can stand: on or beside the map's streets.

A pedestrian reading shop signs and street plates stands on a street, a pavement, a square or a
footway (the map's ``streets`` keep every ``highway`` class a person walks on: footways, paths,
pedestrian areas, service ways). :class:`Walkways` gives each position its distance beyond the
nearest street's carriageway (the centre line's distance minus half the street's width, 0 on
the carriageway; rasterised once per map, to the metre), and :func:`log_standing_prior` turns
it into a soft prior: flat up to ``margin_m`` beyond the carriageway (pavements, forecourts),
then a half-normal of ``scale_m``, never below ``floor`` (a courtyard or a park with no mapped
path is unlikely, not impossible). It is a prior on the observer, not on the signs: it says
nothing of where a sign hangs or which way it faces.

>>> import numpy as np
>>> w = Walkways([np.array([[0.0, 0.0], [100.0, 0.0]])], np.array([10.0]))
>>> w.beyond_m(np.array([[50.0, 3.0], [50.0, 12.5], [50.0, 40.0]])).tolist()
[0.0, 8.0, inf]
>>> np.round(log_standing_prior(np.array([0.0, 4.0, 9.0, 500.0]), 4.0, 5.0, 0.05), 3).tolist()
[0.0, 0.0, -0.5, -2.996]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from geosense.signs.mapcache import PerMap

if TYPE_CHECKING:
    from geosense.maps import LandmarkMap

__all__ = ["Walkways", "log_standing_prior"]

_CACHE: PerMap[Walkways | None] = PerMap()


class Walkways:
    """The map's street centre lines ``lines`` (``(K_i, 2)`` local metres each) with their
    widths ``width_m`` ``(S,)``, rasterised once into the distance beyond the nearest
    carriageway in whole metres up to ``max_m`` (bands drawn around every centre line, the
    narrowest band a cell lies in wins; farther cells read ``inf``). Cells of ``cell_m``
    (coarsened so the raster stays below ``max_cells`` bytes). One lookup per particle."""

    def __init__(
        self,
        lines: Sequence[NDArray[np.float64]],
        width_m: NDArray[np.float64],
        *,
        cell_m: float = 1.0,
        max_m: int = 12,
        max_cells: int = 64_000_000,
    ) -> None:
        from PIL import Image, ImageDraw

        keep = [i for i, ln in enumerate(lines) if len(ln) >= 2]
        if not keep:
            raise ValueError("Walkways needs a street line with two points")
        segs = [np.asarray(lines[i], np.float64) for i in keep]
        half = 0.5 * np.asarray(width_m, np.float64)[keep]
        allxy = np.concatenate(segs)
        pad = float(half.max()) + max_m + 2.0
        lo, hi = allxy.min(0) - pad, allxy.max(0) + pad
        self.cell = max(float(cell_m), math.sqrt(float(np.prod(hi - lo)) / max_cells))
        self.origin = lo
        self.max_m = int(max_m)
        nx = math.ceil((hi[0] - lo[0]) / self.cell) + 1
        ny = math.ceil((hi[1] - lo[1]) / self.cell) + 1
        img = Image.new("L", (nx, ny), 255)
        draw = ImageDraw.Draw(img)
        pix = [((ln - lo) / self.cell - 0.5) for ln in segs]
        for level in range(self.max_m, -1, -1):  # widest band first: narrower ones overwrite
            for p, h in zip(pix, half.tolist(), strict=True):
                w = max(1, round(2.0 * (h + level) / self.cell))
                pts = list(map(tuple, p.tolist()))
                draw.line(pts, fill=level, width=w, joint="curve")
                r = 0.5 * w
                for cx, cy in (pts[0], pts[-1]):  # round caps: the ends reach as far
                    draw.ellipse((cx - r, cy - r, cx + r, cy + r), fill=level)
        self.raster = np.asarray(img, dtype=np.uint8)

    @classmethod
    def for_map(cls, m: LandmarkMap) -> Walkways | None:
        """The (cached) walkways of a map; None when it has no street."""
        st = m.streets
        ok = len(st) and any(len(ln) >= 2 for ln in st.lines)
        return _CACHE.get(m, None, lambda: cls(st.lines, st.width_m) if ok else None)

    def beyond_m(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(P,)`` distance (m, rounded up to whole metres, ``inf`` beyond ``max_m``) of
        positions ``xy`` ``(P, 2)`` beyond the carriageway of the nearest street (0 on it)."""
        xy = np.asarray(xy, np.float64).reshape(-1, 2)
        cx = np.floor((xy[:, 0] - self.origin[0]) / self.cell).astype(np.int64)
        cy = np.floor((xy[:, 1] - self.origin[1]) / self.cell).astype(np.int64)
        ny, nx = self.raster.shape
        ok = (cx >= 0) & (cx < nx) & (cy >= 0) & (cy < ny)
        v = np.full(len(xy), 255, dtype=np.uint8)
        v[ok] = self.raster[cy[ok], cx[ok]]
        return np.where(v == 255, np.inf, v.astype(np.float64))


def log_standing_prior(
    beyond_m: NDArray[np.float64], margin_m: float, scale_m: float, floor: float
) -> NDArray[np.float64]:
    """Log prior ``(P,)`` of standing ``beyond_m`` metres beyond a street's carriageway: 0 up
    to ``margin_m``, then ``-(over / scale_m)^2 / 2``, at least ``log(floor)``."""
    over = np.maximum(np.asarray(beyond_m, np.float64) - margin_m, 0.0)
    return np.maximum(-0.5 * (over / scale_m) ** 2, math.log(floor)) + 0.0  # no -0.0

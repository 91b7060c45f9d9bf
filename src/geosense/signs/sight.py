"""Line of sight through the map's buildings, for the particle filter.

The filter asks two things many thousand times per pose: is this particle inside a building, and
does the segment from this particle to that sign cross a building? Exact polygon tests (shapely)
cost too much at that rate, so the building footprints are rasterised once per map into a grid
of labels (``building index + 1``, 0 = open air) at ``cell_m`` resolution, and every landmark
gets (on first use, cached) an *isovist*: the free distance along each of 180 two-degree
sectors, found by ray casting in the raster. A line-of-sight query is then one table lookup.

A sign hangs on (or stands in) its own building: the buildings within ``own_radius_m`` of the
landmark never block its line of sight, and neither does anything within ``end_margin_m`` of it.

>>> import numpy as np
>>> from geosense.maps import Buildings
>>> sq = np.array([[0, 0], [10, 0], [10, 10], [0, 10], [0, 0]], float)
>>> b = Buildings(np.array(["way/1"], object), [sq], np.array([np.nan]), np.array([np.nan]))
>>> s = Sight(b, landmark_xy=np.array([[20.0, 5.0], [10.0, 5.0]]))
>>> s.inside(np.array([[5.0, 5.0], [15.0, 5.0]])).tolist()
[True, False]
>>> s.blocked(np.array([[-5.0, 5.0], [30.0, 5.0]]), np.array([[20.0, 5.0], [10.0, 5.0]]),
...           np.array([0, 1])).tolist()
[True, False]
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from geosense.signs.mapcache import PerMap

if TYPE_CHECKING:
    from geosense.maps import Buildings, LandmarkMap

__all__ = ["Sight", "SightView"]


class Sight:
    """Rasterised building footprints with point-inside and segment-blocked queries.

    Parameters
    ----------
    buildings:
        The map's footprints (local metres).
    landmark_xy:
        ``(N, 2)`` landmark positions, to find each landmark's own building(s) on demand.
    cell_m:
        Raster resolution, metres (coarsened automatically so that the raster of the
        buildings' bounding box stays below ``max_cells``).
    own_radius_m, end_margin_m:
        See the module docstring.
    n_dirs, max_dist_m:
        Sectors and reach of the per-landmark isovists (:meth:`isovist`); beyond
        ``max_dist_m`` nothing is blocked (signs are read from less than that).
    """

    check_views = True
    """The filter applies :meth:`blocked` (see :class:`SightView` for the inside-only use)."""

    def __init__(
        self,
        buildings: Buildings,
        landmark_xy: NDArray[np.float64],
        *,
        cell_m: float = 1.0,
        max_cells: int = 64_000_000,
        own_radius_m: float = 1.5,
        end_margin_m: float = 2.0,
        n_dirs: int = 180,
        max_dist_m: float = 100.0,
    ) -> None:
        import shapely

        self.n_dirs = int(n_dirs)
        self.max_dist_m = float(max_dist_m)
        self._iso: dict[int, NDArray[np.float32]] = {}
        self.own_radius_m = own_radius_m
        self.end_margin_m = end_margin_m
        self._polys = np.asarray([shapely.Polygon(r) for r in buildings.rings], dtype=object)
        self._tree = shapely.STRtree(self._polys) if len(self._polys) else None
        self._lm_xy = np.asarray(landmark_xy, np.float64)
        self._own: dict[int, frozenset[int]] = {}
        if not len(buildings.rings):
            self.cell, self.origin = float(cell_m), np.zeros(2)
            self.raster = np.zeros((1, 1), dtype=np.int32)
            return
        allxy = np.concatenate(buildings.rings)
        lo, hi = allxy.min(0) - 2.0, allxy.max(0) + 2.0
        area = float(np.prod(hi - lo))
        self.cell = max(float(cell_m), math.sqrt(area / max_cells))
        self.origin = lo
        self.raster = self._rasterize(buildings.rings, lo, hi)

    def _rasterize(self, rings, lo, hi) -> NDArray[np.int32]:
        from PIL import Image, ImageDraw

        nx = math.ceil((hi[0] - lo[0]) / self.cell) + 1
        ny = math.ceil((hi[1] - lo[1]) / self.cell) + 1
        img = Image.new("I", (nx, ny), 0)
        draw = ImageDraw.Draw(img)
        for bi, ring in enumerate(rings):
            # pixel (col, row) covers [lo + col*cell, ...); row 0 is the southern edge
            px = (ring[:, 0] - lo[0]) / self.cell - 0.5
            py = (ring[:, 1] - lo[1]) / self.cell - 0.5
            draw.polygon(list(zip(px.tolist(), py.tolist(), strict=True)), fill=bi + 1)
        return np.asarray(img, dtype=np.int32)

    @classmethod
    def for_map(cls, m: LandmarkMap, cell_m: float = 1.0) -> Sight | None:
        """The (cached) sight model of a map; None when it has no buildings."""
        if not len(m.buildings):
            return None
        return _CACHE.get(m, float(cell_m), lambda: cls(m.buildings, m.xy, cell_m=cell_m))

    def labels(self, xy: NDArray[np.float64]) -> NDArray[np.int32]:
        """``(M,)`` building label at each point (0 = open air, else building index + 1)."""
        xy = np.asarray(xy, np.float64).reshape(-1, 2)
        cx = np.floor((xy[:, 0] - self.origin[0]) / self.cell).astype(np.int64)
        cy = np.floor((xy[:, 1] - self.origin[1]) / self.cell).astype(np.int64)
        ny, nx = self.raster.shape
        ok = (cx >= 0) & (cx < nx) & (cy >= 0) & (cy < ny)
        out = np.zeros(len(xy), dtype=np.int32)
        out[ok] = self.raster[cy[ok], cx[ok]]
        return out

    def inside(self, xy: NDArray[np.float64]) -> NDArray[np.bool_]:
        """``(M,)`` True where the point is inside a building footprint."""
        return self.labels(xy) > 0

    # ----------------------------------------------------------------------- line of sight
    def own_labels(self, landmark: int) -> frozenset[int]:
        """Labels of the buildings within ``own_radius_m`` of a landmark (its own building)."""
        hit = self._own.get(landmark)
        if hit is None:
            if self._tree is None:
                hit = frozenset()
            else:
                import shapely

                p = shapely.Point(self._lm_xy[landmark])
                near = self._tree.query(p, predicate="dwithin", distance=self.own_radius_m)
                hit = frozenset(int(i) + 1 for i in near)
            self._own[landmark] = hit
        return hit

    def isovist(self, landmarks: NDArray[np.intp]) -> NDArray[np.float32]:
        """``(M, n_dirs)`` free distance from each landmark along ``n_dirs`` compass sectors:
        how far an observer can stand in that direction before a building (other than the
        sign's own) blocks the view. Computed once per landmark by ray casting in the raster
        and cached."""
        lms = np.asarray(landmarks, dtype=np.intp).reshape(-1)
        todo = [int(v) for v in np.unique(lms) if int(v) not in self._iso]
        if todo:
            step = self.cell
            radii = self.end_margin_m + step * np.arange(
                math.ceil((self.max_dist_m - self.end_margin_m) / step) + 1
            )
            theta = np.radians((np.arange(self.n_dirs) + 0.5) * (360.0 / self.n_dirs))
            u = np.stack([np.sin(theta), np.cos(theta)], axis=1)  # (D, 2)
            base = self._lm_xy[todo]  # (L, 2)
            pts = base[:, None, None, :] + radii[None, None, :, None] * u[None, :, None, :]
            lab = self.labels(pts.reshape(-1, 2)).reshape(len(todo), self.n_dirs, len(radii))
            for i, li in enumerate(todo):
                own = np.asarray(sorted(self.own_labels(li)), dtype=np.int32)
                hit = (lab[i] > 0) & ~np.isin(lab[i], own)
                first = np.where(hit.any(axis=1), hit.argmax(axis=1), -1)
                free = np.where(first >= 0, radii[np.maximum(first, 0)], np.inf)
                self._iso[li] = free.astype(np.float32)
        return (
            np.stack([self._iso[int(v)] for v in lms])
            if len(lms)
            else np.zeros((0, self.n_dirs), np.float32)
        )

    def blocked(
        self, a: NDArray[np.float64], b: NDArray[np.float64], landmarks: NDArray[np.intp]
    ) -> NDArray[np.bool_]:
        """``(M,)`` True where the view from observer ``a[i]`` to sign ``b[i]`` (the position
        of landmark ``landmarks[i]``) is blocked by a building other than the sign's own.

        Uses the landmark's cached :meth:`isovist` (one lookup per query); see
        :meth:`blocked_exact` for the segment-sampling reference."""
        a = np.asarray(a, np.float64).reshape(-1, 2)
        b = np.asarray(b, np.float64).reshape(-1, 2)
        lms = np.asarray(landmarks, dtype=np.intp).reshape(-1)
        if self._tree is None or not len(a):
            return np.zeros(len(a), dtype=bool)
        d = b - a
        dist = np.hypot(d[:, 0], d[:, 1])
        # direction from the sign to the observer
        brg = np.mod(np.degrees(np.arctan2(-d[:, 0], -d[:, 1])), 360.0)
        sector = np.minimum((brg * self.n_dirs / 360.0).astype(np.intp), self.n_dirs - 1)
        uniq, inv = np.unique(lms, return_inverse=True)
        iso = self.isovist(uniq)
        free = iso[inv.reshape(-1), sector]
        return dist > free

    def blocked_exact(
        self, a: NDArray[np.float64], b: NDArray[np.float64], landmarks: NDArray[np.intp]
    ) -> NDArray[np.bool_]:
        """``(M,)`` True where the segment from observer ``a[i]`` to sign ``b[i]`` (the position
        of landmark ``landmarks[i]``) crosses a building other than the sign's own (sampled
        every cell along the segment)."""
        a = np.asarray(a, np.float64).reshape(-1, 2)
        b = np.asarray(b, np.float64).reshape(-1, 2)
        m = len(a)
        if self._tree is None or not m:
            return np.zeros(m, dtype=bool)
        seg = b - a
        length = np.hypot(seg[:, 0], seg[:, 1])
        usable = np.maximum(length - self.end_margin_m, 0.0)
        step = self.cell
        n_s = math.ceil(float(usable.max()) / step) + 1 if m else 1
        frac = np.arange(n_s, dtype=np.float64) * step  # metres along the segment
        with np.errstate(invalid="ignore", divide="ignore"):
            unit = np.where(length[:, None] > 0, seg / length[:, None], 0.0)
        pts = a[:, None, :] + frac[None, :, None] * unit[:, None, :]
        ok = frac[None, :] <= usable[:, None]
        lab = self.labels(pts.reshape(-1, 2)).reshape(m, n_s)
        lab = np.where(ok, lab, 0)
        hit = lab > 0
        rows = np.flatnonzero(hit.any(axis=1))
        out = np.zeros(m, dtype=bool)
        if not len(rows):
            return out
        lms = np.asarray(landmarks, dtype=np.intp)[rows]
        uniq, inv = np.unique(lms, return_inverse=True)
        owns = [sorted(self.own_labels(int(u))) for u in uniq]
        width = max(1, max(len(o) for o in owns))
        own = np.full((len(uniq), width), -1, dtype=np.int32)
        for i, o in enumerate(owns):
            own[i, : len(o)] = o
        own_r = own[inv.reshape(-1)]  # (R, width)
        lab_r = lab[rows]
        is_own = (lab_r[:, :, None] == own_r[:, None, :]).any(axis=2)
        out[rows] = (hit[rows] & ~is_own).any(axis=1)
        return out


class SightView:
    """A :class:`Sight` as the filter uses it: ``check_views=False`` keeps only the cheap
    inside-a-building test (the isovist line-of-sight test is then skipped)."""

    def __init__(self, sight: Sight, *, check_views: bool = True) -> None:
        self.sight = sight
        self.check_views = check_views

    def inside(self, xy: NDArray[np.float64]) -> NDArray[np.bool_]:
        return self.sight.inside(xy)

    def blocked(
        self, a: NDArray[np.float64], b: NDArray[np.float64], landmarks: NDArray[np.intp]
    ) -> NDArray[np.bool_]:
        if not self.check_views:
            return np.zeros(len(np.asarray(a).reshape(-1, 2)), dtype=bool)
        return self.sight.blocked(a, b, landmarks)


_CACHE: PerMap[Sight] = PerMap()

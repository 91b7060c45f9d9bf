"""Where a landmark's text can be: a point for a place, a stretch of street for a street name.

A street's name is read off any plate along it (at a corner, on a facade), so a street-name
landmark stands for the stretch of its street way that is nearer to it than to the way's other
street-sign landmarks: a straight *span* ``A -> B`` of the centre line. A place is a span of
length zero at its point. The filter's bearing residual to a span (:func:`span_residual`) is
zero when the line of sight along the bearing crosses the span, else the angle to its nearer
end; the distance is the one to where the sight line crosses it (or to that end).

:func:`spans_for_map` is built once per map and cached for the map's lifetime.
"""

from __future__ import annotations

import math
from collections import defaultdict
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from geosense.signs.mapcache import PerMap

if TYPE_CHECKING:
    from geosense.maps import LandmarkMap

__all__ = ["span_residual", "spans_for_map"]

_CACHE: PerMap[NDArray[np.float64]] = PerMap()


def spans_for_map(m: LandmarkMap) -> NDArray[np.float64]:
    """``(N, 2, 2)`` span ``[A, B]`` of every landmark of ``m`` (local metres): its point twice
    for places (and for street landmarks whose way is not in ``m.streets``), the stretch of its
    way's centre line between the midpoints to the neighbouring street-sign landmarks of the
    same way for street names."""
    return _CACHE.get(m, None, lambda: _spans(m))


def _spans(m: LandmarkMap) -> NDArray[np.float64]:
    spans = np.repeat(np.asarray(m.xy, np.float64)[:, None, :], 2, axis=1)
    line_of = {str(w): j for j, w in enumerate(m.streets.ids)}
    by_way: dict[int, list[int]] = defaultdict(list)
    for i in np.flatnonzero(np.asarray(m.is_street, bool)).tolist():
        j = line_of.get(str(m.ids[i]))
        if j is not None and len(m.streets.lines[j]) >= 2:
            by_way[j].append(i)
    for j, members in by_way.items():
        line = np.asarray(m.streets.lines[j], np.float64)
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(line, axis=0).T))])
        if cum[-1] <= 0:
            continue
        s = np.asarray([_project(line, cum, m.xy[i]) for i in members])
        order = np.argsort(s)
        ss = s[order]
        mids = (ss[1:] + ss[:-1]) / 2.0
        lo = np.concatenate([[0.0], mids])
        hi = np.concatenate([mids, [cum[-1]]])
        for k, i in enumerate(np.asarray(members)[order].tolist()):
            spans[i, 0] = _at(line, cum, lo[k])
            spans[i, 1] = _at(line, cum, hi[k])
    return spans


def _project(line: NDArray[np.float64], cum: NDArray[np.float64], p: NDArray[np.float64]) -> float:
    """Arc length (m) of the point of polyline ``line`` ``(K, 2)`` nearest to ``p``."""
    a, b = line[:-1], line[1:]
    d = b - a
    L2 = np.maximum((d**2).sum(axis=1), 1e-12)
    t = np.clip(((p - a) * d).sum(axis=1) / L2, 0.0, 1.0)
    foot = a + t[:, None] * d
    k = int(np.argmin(((foot - p) ** 2).sum(axis=1)))
    return float(cum[k] + t[k] * math.sqrt(L2[k]))


def _at(line: NDArray[np.float64], cum: NDArray[np.float64], s: float) -> NDArray[np.float64]:
    """The point at arc length ``s`` of polyline ``line``."""
    k = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(line) - 2))
    seg = cum[k + 1] - cum[k]
    t = 0.0 if seg <= 0 else (s - cum[k]) / seg
    return line[k] + t * (line[k + 1] - line[k])


def span_residual(
    x: NDArray[np.float64],
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    beta: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Bearing residual (radians, in ``(-pi, pi]``) and distance (m) from observers ``x`` to
    spans ``a -> b``, seen along compass bearings ``beta`` (radians); all broadcast to one
    shape ``(...)``, points as ``(..., 2)`` arrays (east, north).

    The residual is 0 when the sight line along ``beta`` crosses the span (then the distance is
    to the crossing), else the signed angle from ``beta`` to the nearer end (and the distance
    to that end). A zero-length span is a point: the plain bearing residual and distance.

    >>> x = np.zeros(2); a = np.array([-10.0, 20.0]); b = np.array([10.0, 20.0])
    >>> r, d = span_residual(x, a, b, np.radians(np.array([0.0, 90.0])))
    >>> np.round(np.degrees(r), 1).tolist(), np.round(d, 1).tolist()
    ([0.0, 63.4], [20.0, 22.4])
    """
    ax, ay = a[..., 0] - x[..., 0], a[..., 1] - x[..., 1]
    bx, by = b[..., 0] - x[..., 0], b[..., 1] - x[..., 1]
    ang_a = np.arctan2(ax, ay)
    ra = _wrap(beta - ang_a)  # beta relative to A's direction
    span = _wrap(np.arctan2(bx, by) - ang_a)  # B's direction relative to A's
    rb = ra - span  # beta relative to B's direction (no wrap: |span| < pi)
    inside = np.where(span >= 0, (ra >= 0) & (ra <= span), (ra <= 0) & (ra >= span))
    near_a = np.abs(ra) <= np.abs(_wrap(rb))
    resid = np.where(inside, 0.0, np.where(near_a, ra, _wrap(rb)))
    da = np.hypot(ax, ay)
    db_ = np.hypot(bx, by)
    # distance along the sight line u = (sin beta, cos beta) to line A + s (B - A)
    ex, ey = bx - ax, by - ay
    ux, uy = np.sin(beta), np.cos(beta)
    den = ux * ey - uy * ex
    num = ax * ey - ay * ex
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / den
    hit = inside & np.isfinite(t) & (np.abs(den) > 1e-9) & (t > 0)
    dist = np.where(hit, t, np.where(near_a, da, db_))
    return resid, dist


def _wrap(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a`` (radians, within ``(-3 pi, 3 pi]``) wrapped to ``(-pi, pi]``, without ``np.mod``
    (the filter's inner loop).

    >>> np.round(_wrap(np.array([3.5, -3.5, 0.5, 7.0])), 3).tolist()
    [-2.783, 2.783, 0.5, 0.717]
    """
    out = a - (2.0 * math.pi) * (a > math.pi)
    out += (2.0 * math.pi) * (out <= -math.pi)
    return out

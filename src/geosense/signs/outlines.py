"""The geometry a landmark's sign can hang on: a convex outline per landmark (issue 14).

The map has one point per landmark, but a shop's sign hangs somewhere on its building (a corner
shop on two streets, a node anywhere in its footprint, an area seen at the nearest point of its
outline) and a street's name is read off any plate along it. :func:`outlines_for_map` gives
every landmark a small convex polygon of :data:`N_VERTICES` vertices, from data the map already
has (no map format change; old maps get the same outlines):

* a place whose own way is a building of the map (``buildings.ids``) or an area outline the
  map keeps (``areas``, maps built since issue 14), or whose point lies in (or within
  ``touch_m`` of) a building footprint: the convex hull of that outline;
* a street name with a span (:func:`~geosense.signs.spans.spans_for_map`): its stretch of
  centre line ``A -> B`` (a two-vertex outline);
* anything else: no outline (its point, repeated), and ``has_outline`` False.

Hulls with more vertices are simplified (Douglas-Peucker at growing tolerances, then the
minimum rotated rectangle); shorter outlines repeat their last vertex, so every outline is
``(N_VERTICES, 2)`` and the filter vectorizes over particles x candidates x vertices. Vertices
are counter-clockwise (as seen on a map: east right, north up).

:func:`outline_bearing` is the filter's geometric term: the angle from an observed bearing to
the set of bearings the outline subtends from an observer, the subtended width, and the
distance to the outline.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from geosense.signs.mapcache import PerMap

if TYPE_CHECKING:
    from geosense.maps import LandmarkMap
    from geosense.signs.config import SignConfig

__all__ = [
    "HOST",
    "NEAR",
    "NONE",
    "N_VERTICES",
    "OWN",
    "STREET",
    "Frontage",
    "FrontageModel",
    "Outlines",
    "edge_feet",
    "frontage_for_map",
    "frontage_model",
    "nearest_bearing",
    "outline_bearing",
    "outlines_for_map",
    "pad_outline",
    "per_class",
]

N_VERTICES = 8
"""Vertices per outline (padded by repeating the last one)."""

NONE, OWN, HOST, STREET = 0, 1, 2, 3
"""Where a landmark's outline comes from (:attr:`Outlines.source`): none, the place's own area
(its way is a building, or an area outline the map keeps), the building its point lies in or
touches, a street name's stretch of centre line."""

_CACHE: PerMap[Outlines] = PerMap()


def per_class(
    kind: ArrayLike, values: Mapping[int, float], default: float = 0.0
) -> NDArray[np.float64]:
    """``(N,)`` float64: the setting ``values[kind[i]]`` of each landmark's class (``kind``
    ``(N,)``, one of :data:`OWN`, :data:`HOST`, :data:`STREET`, :data:`NEAR`, :data:`NONE`),
    ``default`` for a class ``values`` does not name. The one lookup of the per-class
    settings (outline shares, facing weights, frontage shares).

    >>> per_class(np.array([HOST, OWN, NONE, STREET]), {HOST: 0.5, OWN: 0.25}).tolist()
    [0.5, 0.25, 0.0, 0.0]
    >>> per_class(np.array([], np.int8), {HOST: 1.0}).dtype
    dtype('float64')
    """
    k = np.asarray(kind)
    if not values:
        return np.full(k.shape, float(default))
    conds = [k == c for c in values]
    return np.select(conds, [float(v) for v in values.values()], default).astype(np.float64)


@dataclass(frozen=True)
class Outlines:
    """Per landmark: ``vertices (N, N_VERTICES, 2)`` local metres (counter-clockwise; the
    landmark's point repeated when it has none), ``has_outline (N,)`` bool, ``reach_m (N,)``
    the farthest vertex from the landmark's point (metres, 0 without an outline), ``source
    (N,)`` int8 (:data:`NONE`, :data:`OWN`, :data:`HOST`, :data:`STREET`)."""

    vertices: NDArray[np.float64]
    has_outline: NDArray[np.bool_]
    reach_m: NDArray[np.float64]
    source: NDArray[np.int8]
    n_vertices: NDArray[np.intp]
    """``(N,)`` distinct vertices of each outline (1 without one)."""


def pad_outline(xy: NDArray[np.float64], n: int = N_VERTICES) -> NDArray[np.float64]:
    """``(n, 2)`` counter-clockwise outline from a ring or polyline ``xy`` ``(K, 2)`` (metres)
    with at most ``n`` distinct vertices: a closing vertex is dropped, a clockwise ring reversed,
    and the last vertex repeated to ``n``.

    >>> pad_outline(np.array([[0, 0], [0, 1], [1, 1], [1, 0], [0, 0]], float), 5).tolist()
    [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 1.0]]
    """
    v = np.asarray(xy, np.float64).reshape(-1, 2)
    if len(v) > 1 and np.allclose(v[0], v[-1]):
        v = v[:-1]
    if len(v) > n:
        raise ValueError(f"outline has {len(v)} vertices, at most {n} allowed")
    if len(v) >= 3:
        x, y = v[:, 0], v[:, 1]
        area2 = float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
        if area2 < 0:
            v = v[::-1]
        v = np.roll(v, -int(np.argmin(v[:, 0] * 1e6 + v[:, 1])), axis=0)
    return np.concatenate([v, np.repeat(v[-1:], n - len(v), axis=0)])


def _convex(poly: object, n: int) -> NDArray[np.float64]:
    """The convex hull of a shapely geometry with at most ``n`` vertices, ``(K, 2)`` metres."""
    import shapely

    hull = shapely.convex_hull(poly)
    for tol in (0.0, 0.5, 1.0, 2.0, 4.0):
        h = shapely.simplify(hull, tol) if tol else hull
        if isinstance(h, shapely.Polygon) and len(h.exterior.coords) - 1 <= n:
            return np.asarray(h.exterior.coords, np.float64)
    rect = shapely.minimum_rotated_rectangle(hull)
    return np.asarray(rect.exterior.coords, np.float64)


def outlines_for_map(m: LandmarkMap, touch_m: float = 1.5) -> Outlines:
    """The (cached) :class:`Outlines` of every landmark of ``m`` (see the module docstring):
    a building is a place's outline when it is the place's own way, contains its point, or
    lies within ``touch_m`` metres of it (a node on a facade, an area's facade point)."""
    return _CACHE.get(m, float(touch_m), lambda: _outlines(m, float(touch_m)))


def _outlines(m: LandmarkMap, touch_m: float) -> Outlines:
    import shapely

    from geosense.signs.spans import spans_for_map

    n = len(m)
    xy = np.asarray(m.xy, np.float64).reshape(n, 2)
    verts = np.repeat(xy[:, None, :], N_VERTICES, axis=1)
    has = np.zeros(n, dtype=bool)
    source = np.zeros(n, dtype=np.int8)
    is_street = np.asarray(m.is_street, bool)
    b = m.buildings
    if len(m.areas):
        area_of = {str(i): j for j, i in enumerate(m.areas.ids)}
        for i in np.flatnonzero(~is_street).tolist():
            j = area_of.get(str(m.ids[i]))
            if j is not None:
                verts[i] = pad_outline(_convex(m.areas.polygons[j], N_VERTICES))
                has[i] = True
                source[i] = OWN
    if len(b) and n:
        own = {str(i): j for j, i in enumerate(b.ids)}
        places = np.flatnonzero(~is_street & ~has)
        pts = shapely.points(xy[places])
        qi, bi = b.tree.query(pts, predicate="dwithin", distance=touch_m)
        first: dict[int, int] = {}
        dist = shapely.distance(pts[qi], b.polygons[bi]) if len(qi) else np.zeros(0)
        best_d: dict[int, float] = {}
        for q, j, d in zip(qi.tolist(), bi.tolist(), np.asarray(dist).tolist(), strict=True):
            if q not in best_d or d < best_d[q]:
                best_d[q], first[q] = d, j
        for k, i in enumerate(places.tolist()):
            j = own.get(str(m.ids[i]))
            source[i] = OWN
            if j is None:
                j = first.get(k)
                source[i] = HOST
            if j is None:
                source[i] = NONE
                continue
            verts[i] = pad_outline(_convex(b.polygons[j], N_VERTICES))
            has[i] = True
    if is_street.any():
        sp = spans_for_map(m)
        st = np.flatnonzero(is_street)
        st = st[np.hypot(*(sp[st, 1] - sp[st, 0]).T) > 0.5]  # a span, not a point
        verts[st, 0] = sp[st, 0]  # the segment A -> B, B repeated (as pad_outline does)
        verts[st, 1:] = sp[st, 1][:, None, :]
        has[st] = True
        source[st] = STREET
    reach = np.where(has, np.hypot(*(verts - xy[:, None, :]).transpose(2, 0, 1)).max(axis=1), 0.0)
    distinct = 1 + (np.abs(np.diff(verts, axis=1)).sum(axis=2) > 0).sum(axis=1)
    out = Outlines(verts, has, reach, source, distinct.astype(np.intp))
    return out


def outline_bearing(
    x: NDArray[np.float64],
    verts: NDArray[np.float64],
    beta: NDArray[np.float64],
    n_vertices: int | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The angle from bearing ``beta`` to an outline, its subtended width and its distance.

    Observers ``x`` ``(..., 2)``, outlines ``verts`` ``(..., V, 2)`` (counter-clockwise convex,
    local metres; a two-point outline is a segment; only the first ``n_vertices`` are read,
    default all: :func:`pad_outline` repeats the last vertex) and compass bearings ``beta``
    ``(...)`` (radians) broadcast to one shape ``(...)``. Returns ``(resid, width, dist)``: the
    angle (radians, >= 0) from ``beta`` to the nearest bearing under which some part of the
    outline is seen (0 when the sight line along ``beta`` meets it), the width (radians) of the
    set of bearings it subtends (``2 pi`` from inside it), and the distance (m) from the
    observer to the outline (0 inside). An outline seen from outside subtends less than
    ``pi``; every part of it that faces the observer lies within that set, so this is "some
    visible part of the geometry faces the observer along ``beta``". Loops over the vertices
    (each step elementwise on ``(...)``: the filter calls it on particles x candidates).

    >>> sq = np.array([[0, 10], [10, 10], [10, 20], [0, 20]], float)  # a block to the north
    >>> r, w, d = outline_bearing(np.zeros(2), sq, np.radians(np.array([10.0, 90.0])))
    >>> np.round(np.degrees(r), 1).tolist(), round(float(np.degrees(w)), 1), round(float(d), 1)
    ([0.0, 45.0], 45.0, 10.0)
    >>> r, w, d = outline_bearing(np.array([5.0, 15.0]), sq, np.radians(np.array([200.0])))
    >>> float(r[0]), round(float(np.degrees(w)), 1), float(d)
    (0.0, 360.0, 0.0)
    """
    r, w, d, _ = _outline_geometry(x, verts, beta, n_vertices, False)
    return r, w, d


def nearest_bearing(
    x: NDArray[np.float64],
    verts: NDArray[np.float64],
    beta: NDArray[np.float64],
    n_vertices: int | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """:func:`outline_bearing` plus the angle (radians, in ``[0, pi]``) from ``beta`` to the
    bearing of the outline's **nearest point** (0 from inside a polygon): where an observer
    reads an area or a street it does not stand on, at the part of it nearest to them (the
    park's near edge, the plate at the near end of a cross street). Same arguments; returns
    ``(resid, width, dist, near_resid)`` ``(...)``.

    >>> sq = np.array([[0, 10], [10, 10], [10, 20], [0, 20]], float)  # a block to the north
    >>> _, _, d, n = nearest_bearing(np.array([5.0, 0.0]), sq, np.radians(np.array([0.0, 20.0])))
    >>> float(d), np.round(np.degrees(n), 1).tolist()  # nearest point straight north, 10 m
    (10.0, [0.0, 20.0])
    >>> seg = np.array([[-20.0, 10.0], [20.0, 10.0]])  # a cross street: its nearest point
    >>> _, _, d, n = nearest_bearing(np.array([30.0, 0.0]), seg, np.radians(np.array([315.0])))
    >>> round(float(d), 2), round(float(np.degrees(n[0])), 1)  # is its end at (20, 10)
    (14.14, 0.0)
    """
    r, w, d, near = _outline_geometry(x, verts, beta, n_vertices, True)
    assert near is not None
    return r, w, d, near


def _outline_geometry(
    x: NDArray[np.float64],
    verts: NDArray[np.float64],
    beta: NDArray[np.float64],
    n_vertices: int | None,
    nearest: bool,
) -> tuple[
    NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None
]:
    """:func:`outline_bearing`'s ``(resid, width, dist)`` and, with ``nearest``, the angle
    from ``beta`` to the outline's nearest point (:func:`nearest_bearing`; else None)."""
    nv = verts.shape[-2] if n_vertices is None else max(1, min(int(n_vertices), verts.shape[-2]))
    x0, x1 = x[..., 0], x[..., 1]
    v = verts[..., :nv, :]
    c = v.mean(axis=-2)  # a point inside the outline: its direction is inside the set
    ux, uy = c[..., 0] - x0, c[..., 1] - x1
    ref = np.arctan2(ux, uy)
    # a true polygon (not a segment or a point) can have the observer inside
    e_all = np.roll(v, -1, axis=-2) - v
    area2 = (v[..., 0] * e_all[..., 1] - v[..., 1] * e_all[..., 0]).sum(axis=-1)
    polygon = np.abs(area2) > 1e-6
    lo = hi = d2 = inside = None
    nx = ny = None  # the nearest point, relative to the observer (with ``nearest``)
    for k in range(nv):
        vk = v[..., k, :]
        ex, ey = e_all[..., k, 0], e_all[..., k, 1]
        rx, ry = vk[..., 0] - x0, vk[..., 1] - x1
        # clockwise angle of the vertex from the reference direction, in (-pi, pi]
        a = np.arctan2(rx * uy - ry * ux, rx * ux + ry * uy)
        inv_L2 = 1.0 / np.maximum(ex * ex + ey * ey, 1e-12)
        t = np.minimum(np.maximum(-(rx * ex + ry * ey) * inv_L2, 0.0), 1.0)
        fx, fy = rx + t * ex, ry + t * ey
        dk = fx * fx + fy * fy
        left = rx * ey - ry * ex >= -1e-9
        if lo is None:
            lo, hi, d2, inside = a, a, dk, left
            if nearest:
                nx, ny = fx, fy
        else:
            lo = np.minimum(lo, a)
            hi = np.maximum(hi, a)
            if nearest:
                closer = dk < d2
                nx, ny = np.where(closer, fx, nx), np.where(closer, fy, ny)
            d2 = np.minimum(d2, dk)
            inside = inside & left
    assert lo is not None and hi is not None and d2 is not None and inside is not None
    inside = inside & polygon  # the observer is left of every edge (ccw) of a true polygon
    r = _wrap(beta - ref)
    resid = np.maximum(np.maximum(lo - r, r - hi), 0.0)
    width = np.where(inside, 2.0 * math.pi, hi - lo)
    near = None
    if nearest:
        assert nx is not None and ny is not None
        near = np.where(inside, 0.0, np.abs(_wrap(beta - np.arctan2(nx, ny))))
    return np.where(inside, 0.0, resid), width, np.where(inside, 0.0, np.sqrt(d2)), near


def _wrap(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a`` (radians) wrapped to ``(-pi, pi]``."""
    return a - 2.0 * math.pi * np.floor((a + math.pi) / (2.0 * math.pi))


def _cos_power_integral(theta: NDArray[np.float64], k: int) -> NDArray[np.float64]:
    """``int_0^theta cos^(2k)(t) dt`` (radians) for ``k`` in 0, 1, 2."""
    if k == 0:
        return theta
    if k == 1:
        return 0.5 * theta + 0.25 * np.sin(2.0 * theta)
    return 0.375 * theta + 0.25 * np.sin(2.0 * theta) + np.sin(4.0 * theta) / 32.0


def _facade_density(
    theta: NDArray[np.float64], scale: NDArray[np.float64] | float, power: int
) -> NDArray[np.float64]:
    """Unnormalized bearing density ``cos^(2 power)(theta) * scale`` at incidence ``theta``
    (radians) on a facade whose ``scale`` is ``h^-power``."""
    if not power:
        return np.ones_like(theta)
    return np.cos(theta) ** (2 * power) * scale


def facade_bearing(
    x: NDArray[np.float64],
    verts: NDArray[np.float64],
    beta: NDArray[np.float64],
    sigma: float,
    power: int,
    n_vertices: int | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Log bearing density of a sign on the part of an outline an observer sees, weighted by
    how large it looks; with the residual and the distance of :func:`outline_bearing`.

    Observers ``x`` ``(..., 2)``, outlines ``verts`` ``(..., V, 2)`` (as
    :func:`outline_bearing`), bearings ``beta`` ``(...)`` (radians), compass noise ``sigma``
    (radians). The sign is on a facade the observer sees (an edge whose outer side faces it;
    both sides of a segment). A sign on a facade at incidence ``theta`` (the angle between
    the sight line and the facade's normal) and distance ``d`` looks ``cos(theta) / d`` large
    (its angular width); the bearing density is proportional to that size to the ``power``
    (0, 1 or 2): with the facade's line at distance ``h`` (``d = h / cos(theta)``), ``(cos^2
    theta / h) ^ power``. ``power = 0`` is flat over the subtended bearings (the
    ``outline_bearing`` term), 1 and 2 favour the facade parts that face the observer and are
    near it (a sign read beside a park is on the park's near side, roughly opposite the
    observer). Beyond the subtended set the density at its nearer end falls off with the
    compass noise (Gaussian shoulders); the density is normalized over bearings (the
    shoulders included). Returns ``(log_density, resid, dist)`` ``(...)``: from inside a
    polygon the density is ``1 / (2 pi)``, the residual and distance 0.

    >>> sq = np.array([[-50, 10], [50, 10], [50, 20], [-50, 20]], float)  # a long block north
    >>> b = np.radians(np.array([0.0, 60.0]))
    >>> flat, _, _ = facade_bearing(np.zeros(2), sq, b, 0.1, 0)
    >>> bool(abs(flat[0] - flat[1]) < 1e-9)  # flat: straight ahead is as likely as 60 deg off
    True
    >>> near, _, d = facade_bearing(np.zeros(2), sq, b, 0.1, 1)
    >>> bool(near[0] > near[1] + 1.0), float(d[0])  # weighted: straight ahead, where it looks large
    (True, 10.0)
    >>> lp, r, _ = facade_bearing(np.zeros(2), sq, np.radians(np.array([180.0])), 0.1, 1)
    >>> bool(lp[0] < near[1] - 10.0), bool(r[0] > 1.0)  # behind the observer
    (True, True)
    """
    if power not in (0, 1, 2):
        raise ValueError(f"power must be 0, 1 or 2, got {power}")
    nv = verts.shape[-2] if n_vertices is None else max(1, min(int(n_vertices), verts.shape[-2]))
    x0, x1 = x[..., 0], x[..., 1]
    v = verts[..., :nv, :]
    c = v.mean(axis=-2)
    ux, uy = c[..., 0] - x0, c[..., 1] - x1
    ref = np.arctan2(ux, uy)
    rx_all, ry_all = v[..., 0] - x0[..., None], v[..., 1] - x1[..., None]
    # clockwise angle of each vertex from the reference direction, in (-pi, pi]
    a_all = np.arctan2(
        rx_all * uy[..., None] - ry_all * ux[..., None],
        rx_all * ux[..., None] + ry_all * uy[..., None],
    )
    e_all = np.roll(v, -1, axis=-2) - v
    area2 = (v[..., 0] * e_all[..., 1] - v[..., 1] * e_all[..., 0]).sum(axis=-1)
    polygon = np.abs(area2) > 1e-6
    lo = a_all.min(axis=-1)
    hi = a_all.max(axis=-1)
    r = _wrap(beta - ref)
    clamp = np.minimum(np.maximum(r, lo), hi)
    resid = np.maximum(np.maximum(lo - r, r - hi), 0.0)
    shape = np.broadcast_shapes(lo.shape, np.shape(beta))
    mass = np.zeros(shape)
    g_c = np.zeros(shape)
    n_c = np.zeros(shape)
    g_lo = np.zeros(shape)
    g_hi = np.zeros(shape)
    d2 = np.full(shape, np.inf)
    inside = np.ones(shape, dtype=bool)
    for k in range(nv):
        k1 = (k + 1) % nv
        ex, ey = e_all[..., k, 0], e_all[..., k, 1]
        rx, ry = rx_all[..., k], ry_all[..., k]
        L2 = ex * ex + ey * ey
        inv_L2 = 1.0 / np.maximum(L2, 1e-12)
        cross = rx * ey - ry * ex  # < 0: the observer is on the edge's outer (right) side
        inside = inside & (cross >= -1e-9)
        t_raw = -(rx * ex + ry * ey) * inv_L2
        t = np.minimum(np.maximum(t_raw, 0.0), 1.0)
        fx, fy = rx + t * ex, ry + t * ey
        d2 = np.minimum(d2, fx * fx + fy * fy)
        seen = (cross < -1e-9) & (L2 > 1e-12)
        if not np.any(seen):
            continue
        h = np.maximum(np.abs(cross) * np.sqrt(inv_L2), 1e-6)  # distance to the edge's line
        px, py = rx + t_raw * ex, ry + t_raw * ey  # the foot of the perpendicular
        a0 = np.arctan2(px * uy - py * ux, px * ux + py * uy)
        ea, eb = a_all[..., k], a_all[..., k1]
        elo, ehi = np.minimum(ea, eb), np.maximum(ea, eb)
        th_lo, th_hi = _wrap(elo - a0), _wrap(ehi - a0)
        scale = h ** (-power) if power else 1.0
        mass = mass + np.where(
            seen,
            (_cos_power_integral(th_hi, power) - _cos_power_integral(th_lo, power)) * scale,
            0.0,
        )

        on = seen & (elo <= clamp) & (clamp <= ehi)
        g_c = g_c + np.where(on, _facade_density(clamp - a0, scale, power), 0.0)
        n_c = n_c + on
        g_lo = np.where(seen & (elo == lo), _facade_density(lo - a0, scale, power), g_lo)
        g_hi = np.where(seen & (ehi == hi), _facade_density(hi - a0, scale, power), g_hi)
    inside = inside & polygon
    z = mass + 0.5 * math.sqrt(2.0 * math.pi) * sigma * (g_lo + g_hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        logp = np.log(np.maximum(g_c / np.maximum(n_c, 1.0), 1e-300)) - np.log(z)
    logp = logp - 0.5 * (resid / sigma) ** 2
    logp = np.where(np.isfinite(logp), logp, -700.0)
    return (
        np.where(inside, -math.log(2.0 * math.pi), logp),
        np.where(inside, 0.0, resid),
        np.where(inside, 0.0, np.sqrt(d2)),
    )


# ------------------------------------------------------------------ where a sign hangs
NEAR = 4
""":attr:`Frontage.kind`: a node on no building whose nearest building is within reach."""

_FRONT_CACHE: PerMap[Frontage] = PerMap()
_NEAR_CACHE: PerMap[tuple[NDArray[np.float64], NDArray[np.float64]]] = PerMap()


@dataclass(frozen=True)
class Frontage:
    """Per landmark, where on its building a sign can hang (issue 14's sign-position model):
    ``feet (N, N_VERTICES, 2)`` the foot of the landmark's point on each edge of the
    building's convex outline (local metres), ``normals (N, N_VERTICES, 2)`` each edge's
    outward unit normal, ``log_prior (N, N_VERTICES)`` the log share of the building's signs
    on each edge (``-inf`` for padding, edges shorter than 1 m and edges that face no
    street; the edges with a share come first), and ``kind (N,)`` int8:
    :data:`HOST` (the point lies in or touches the building), :data:`OWN` (the place's own way
    is the building), :data:`NEAR` (the nearest building within ``reach_m``), :data:`NONE`."""

    feet: NDArray[np.float64]
    normals: NDArray[np.float64]
    log_prior: NDArray[np.float64]
    kind: NDArray[np.int8]


def edge_feet(
    point: NDArray[np.float64],
    verts: NDArray[np.float64],
    scale_m: float,
    allowed: NDArray[np.bool_] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The foot of ``point`` ``(2,)`` on each edge of a counter-clockwise convex outline
    ``verts`` ``(V, 2)`` (metres; :func:`pad_outline`'s repeated vertices make zero-length
    edges), the edges' outward unit normals, and the log share of the signs on each edge:
    ``softmax(-distance(point, edge) / scale_m)`` over the edges at least 1 m long (``-inf``
    elsewhere). A shop's sign hangs on the facade in front of its node, less often on the
    building's other facades (a corner shop). ``allowed`` ``(V,)`` (None: all) restricts the
    share to those edges (the street-facing ones) when any of them qualifies. Returns
    ``(feet (V, 2), normals (V, 2), log_prior (V,))``.

    >>> sq = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)
    >>> f, n, lp = edge_feet(np.array([5.0, 2.0]), sq, 4.0)
    >>> f[0].tolist(), n[0].tolist()  # the south facade: the foot straight south, facing south
    ([5.0, 0.0], [0.0, -1.0])
    >>> int(np.argmax(lp)), round(float(np.exp(lp).sum()), 6)
    (0, 1.0)
    """
    v = np.asarray(verts, np.float64)
    e = np.roll(v, -1, axis=0) - v
    L2 = (e * e).sum(axis=1)
    t = np.clip(((point[None] - v) * e).sum(axis=1) / np.maximum(L2, 1e-12), 0.0, 1.0)
    feet = v + t[:, None] * e
    L = np.sqrt(L2)
    normals = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.maximum(L, 1e-12)[:, None]
    ok = L >= 1.0
    if allowed is not None and np.any(ok & allowed):
        ok = ok & allowed
    d = np.hypot(*(feet - point[None]).T)
    score = np.where(ok, -d / max(scale_m, 1e-9), -np.inf)
    if not ok.any():
        return feet, normals, np.full(len(v), -np.inf)
    lp = score - (score[ok].max() + np.log(np.exp(score[ok] - score[ok].max()).sum()))
    return feet, normals, lp


def frontage_for_map(
    m: LandmarkMap, scale_m: float, reach_m: float, street_m: float = 0.0
) -> Frontage:
    """The (cached) :class:`Frontage` of every place of ``m``: its host building (the
    outline of :func:`outlines_for_map`: the building its point lies in or touches, or its own
    way when that is a building; areas and street spans get none), else the nearest building
    within ``reach_m`` metres (:data:`NEAR`); ``scale_m`` is :func:`edge_feet`'s. With
    ``street_m`` > 0 only **street-facing** edges carry signs (when the building has one): an
    edge whose point 2 m out from its middle lies in no building of the map and within
    ``street_m`` metres of a street centre line (a party wall or a back yard has no shop
    sign)."""
    key = (float(scale_m), float(reach_m), float(street_m))
    return _FRONT_CACHE.get(m, key, lambda: _frontage(m, *key))


def _street_facing(
    m: LandmarkMap, verts: NDArray[np.float64], rows: NDArray[np.intp], street_m: float
) -> NDArray[np.bool_]:
    """``(len(rows), V)`` whether each edge of the outlines ``verts[rows]`` faces a street
    (see :func:`frontage_for_map`)."""
    import shapely

    v = verts[rows]  # (R, V, 2)
    e = np.roll(v, -1, axis=1) - v
    L = np.hypot(e[..., 0], e[..., 1])
    nrm = np.stack([e[..., 1], -e[..., 0]], axis=-1) / np.maximum(L, 1e-12)[..., None]
    probe = (v + 0.5 * e + 2.0 * nrm).reshape(-1, 2)
    pts = shapely.points(probe)
    lines = [ln for ln in m.streets.lines if len(ln) >= 2]
    near = np.zeros(len(probe), dtype=bool)
    if lines:
        tree = shapely.STRtree([shapely.LineString(ln) for ln in lines])
        qi, _ = tree.query(pts, predicate="dwithin", distance=street_m)
        near[np.unique(qi)] = True
    free = np.ones(len(probe), dtype=bool)
    if len(m.buildings):
        qi, _ = m.buildings.tree.query(pts, predicate="within")
        free[np.unique(qi)] = False
    return (near & free).reshape(v.shape[:2])


def _frontage(m: LandmarkMap, scale_m: float, reach_m: float, street_m: float) -> Frontage:
    import shapely

    n = len(m)
    xy = np.asarray(m.xy, np.float64).reshape(n, 2)
    ol = outlines_for_map(m)
    feet = np.repeat(xy[:, None, :], N_VERTICES, axis=1)
    normals = np.zeros((n, N_VERTICES, 2))
    lp = np.full((n, N_VERTICES), -np.inf)
    kind = np.zeros(n, dtype=np.int8)
    b = m.buildings
    own_building = {str(i) for i in b.ids} if len(b) else set()
    verts = ol.vertices.copy()
    for i in range(n):
        src = int(ol.source[i])
        if src == HOST or (src == OWN and str(m.ids[i]) in own_building):
            kind[i] = src
    free = np.flatnonzero((ol.source == NONE) & ~np.asarray(m.is_street, bool))
    if len(b) and len(free) and reach_m > 0:
        pts = shapely.points(xy[free])
        qi, bi = b.tree.query(pts, predicate="dwithin", distance=reach_m)
        if len(qi):
            dist = np.asarray(shapely.distance(pts[qi], b.polygons[bi]))
            best: dict[int, tuple[float, int]] = {}
            for q, j, d in zip(qi.tolist(), bi.tolist(), dist.tolist(), strict=True):
                if q not in best or d < best[q][0]:
                    best[q] = (d, j)
            for q, (_, j) in best.items():
                i = int(free[q])
                verts[i] = pad_outline(_convex(b.polygons[j], N_VERTICES))
                kind[i] = NEAR
    rows = np.flatnonzero(kind)
    facing = _street_facing(m, verts, rows, street_m) if street_m > 0 and len(rows) else None
    for j, i in enumerate(rows.tolist()):
        allowed = None if facing is None else facing[j]
        f, nr, lpi = edge_feet(xy[i], verts[i], scale_m, allowed)
        order = np.argsort(~np.isfinite(lpi), kind="stable")  # edges with signs first
        feet[i], normals[i], lp[i] = f[order], nr[order], lpi[order]
        if not np.isfinite(lp[i]).any():
            kind[i] = NONE
    return Frontage(feet, normals, lp, kind)


@dataclass(frozen=True)
class FrontageModel:
    """Issue 14's sign-position model, per landmark ``(N, ...)``: a share ``share (N,)`` of
    its signs hangs on its building's frontage rather than at the map's point, at the foot
    ``feet (N, V, 2)`` of the point on an edge whose outward normal is ``normals (N, V, 2)``,
    with log prior ``log_prior (N, V)`` per edge (:func:`~geosense.signs.outlines.
    frontage_for_map`), spread by ``sd_m`` metres around the foot. ``point_prior`` (``pi0``,
    ``SignConfig.frontage_point_prior``; 0 = off) makes the share a pose's evidence: the
    pose's likelihood is ``pi0 prod_i point_i + (1 - pi0) prod_i mixture_i``, a world in
    which this neighbourhood's nodes are where its signs are, or one where they hang on the
    frontages. ``propose_scale`` (``SignConfig.frontage_propose_scale``): the proposal draws
    ``share * propose_scale`` of a candidate's particles from its feet."""

    share: NDArray[np.float64]
    feet: NDArray[np.float64]
    normals: NDArray[np.float64]
    log_prior: NDArray[np.float64]
    sd_m: float
    point_prior: float = 0.0
    propose_scale: float = 1.0


def frontage_model(m: LandmarkMap, cfg: SignConfig) -> FrontageModel:
    """The filter's :class:`~geosense.signs.outlines.FrontageModel` of ``m`` under ``cfg``
    (``frontage_share`` for a node in or on a building, ``own_frontage_share`` for a place
    whose way is a building, ``near_frontage_share`` for a node on no building with one
    within ``frontage_reach_m``; ``frontage_scale_m`` and ``frontage_sigma_m``)."""
    fr = frontage_for_map(m, cfg.frontage_scale_m, cfg.frontage_reach_m, cfg.frontage_street_m)
    share = per_class(
        fr.kind,
        {HOST: cfg.frontage_share, OWN: cfg.own_frontage_share, NEAR: cfg.near_frontage_share},
    )
    log_prior = fr.log_prior
    if cfg.frontage_near_m > 0:  # the cached per-map part: the near edges' mass and priors
        key = (cfg.frontage_scale_m, cfg.frontage_reach_m, cfg.frontage_street_m)
        far, log_prior = _NEAR_CACHE.get(
            m,
            (*key, float(cfg.frontage_near_m)),
            lambda: near_feet_to_point(np.ones(len(fr.kind)), fr, m.xy, cfg.frontage_near_m),
        )
        share = share * far
    return FrontageModel(
        share,
        fr.feet,
        fr.normals,
        log_prior,
        float(cfg.frontage_sigma_m),
        float(cfg.frontage_point_prior),
        float(cfg.frontage_propose_scale),
    )


def near_feet_to_point(
    share: NDArray[np.float64], fr: Frontage, points: ArrayLike, near_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The frontage shares ``(N,)`` and edge log priors ``(N, V)`` with every foot within
    ``near_m`` metres of its landmark's map point (``points`` ``(N, 2)``, local metres) given
    to the point's own term: a node on its wall hangs its sign at the node, and a frontage
    term ``frontage_sigma_m`` wide around the same place only blurs the point's. The mixture
    ``(1 - q) point + q sum_k prior_k foot_k`` becomes ``(1 - q') point + q' sum_far
    prior'_k foot_k`` with ``q' = q (1 - mass_near)`` and ``prior'_k = prior_k / (1 -
    mass_near)`` on the far edges (``-inf`` on the near ones): the same total weight per
    place, the near edges' part read at the point.

    >>> sq = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)
    >>> f, n, lp = edge_feet(np.array([5.0, 1.0]), sq, 100.0)  # 1 m from the south wall
    >>> fr = Frontage(f[None], n[None], lp[None], np.array([HOST], np.int8))
    >>> q, lq = near_feet_to_point(np.array([0.5]), fr, np.array([[5.0, 1.0]]), 2.0)
    >>> round(float(q[0]), 3), bool(np.isinf(lq[0, 0])), round(float(np.exp(lq[0]).sum()), 6)
    (0.37, True, 1.0)
    """
    xy = np.asarray(points, np.float64).reshape(-1, 1, 2)
    d = np.hypot(*(fr.feet - xy).transpose(2, 0, 1))  # (N, V)
    near = np.isfinite(fr.log_prior) & (d < near_m)
    mass = np.where(near, np.exp(fr.log_prior), 0.0).sum(axis=1)  # (N,)
    far = np.clip(1.0 - mass, 0.0, 1.0)
    with np.errstate(divide="ignore"):
        lp = np.where(near, -np.inf, fr.log_prior - np.log(np.maximum(far, 1e-300))[:, None])
    lp = np.where((far > 1e-12)[:, None], lp, -np.inf)
    return np.asarray(share, np.float64) * far, lp


def frontage_residuals_deg(
    xy: NDArray[np.float64],
    bearings_deg: NDArray[np.float64],
    landmarks: NDArray[np.intp],
    points: NDArray[np.float64],
    fr: FrontageModel,
    sigma_deg: float,
) -> NDArray[np.float64]:
    """``(n,)`` bearing residuals (degrees, >= 0) at the estimate ``xy`` ``(2,)`` of
    observations ``bearings_deg`` ``(n,)`` associated with ``landmarks`` ``(n,)`` (indices
    into the map's ``points`` ``(N, 2)``), under the frontage model ``fr`` with compass noise
    ``sigma_deg``: the root of the squared residuals to the map's point and to the foot on
    each edge the estimate sees from in front, weighted by how much each explains the
    bearing (its posterior share, ``(1 - q) g(r_point)`` and ``q prior_k g(r_k)`` normalized,
    ``g(r) = exp(-r^2 / 2 sigma^2)``, ``q`` the landmark's share). Without a share it is the
    residual to the map's point (:func:`~geosense.signs.misfit.bearing_residuals_deg`,
    unsigned); a sign the model hangs on a facade is judged against that facade, one that
    both explain about equally against both.

    >>> sq = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)
    >>> f, n, lp = edge_feet(np.array([5.0, 5.0]), sq, 4.0)  # four walls, a quarter each
    >>> fr = FrontageModel(np.array([0.5]), f[None], n[None], lp[None], 3.0)
    >>> x, b, i, pt = np.array([5.0, -10.0]), np.array([0.0]), np.array([0]), np.array([[8.0, 5.0]])
    >>> round(float(frontage_residuals_deg(x, b, i, pt, fr, 10.0)[0]), 1)  # foot (5, 0): north
    9.3
    >>> off = FrontageModel(np.array([0.0]), f[None], n[None], lp[None], 3.0)
    >>> round(float(frontage_residuals_deg(x, b, i, pt, off, 10.0)[0]), 1)  # the point's
    11.3
    """
    from geosense.geo import angle_diff_deg, bearing_deg

    s2 = 2.0 * sigma_deg * sigma_deg
    cells = []  # per observation: (point weight, point residual^2, [(foot weight, r^2)])
    for b, li in zip(bearings_deg.tolist(), landmarks.tolist(), strict=True):
        r_pt = float(angle_diff_deg(b, bearing_deg(xy, points[li])))
        feet = []
        if float(fr.share[li]) > 0:
            for foot, nrm, lp in zip(fr.feet[li], fr.normals[li], fr.log_prior[li], strict=True):
                if not np.isfinite(lp) or float((foot - xy) @ nrm) >= 0.0:
                    continue
                r = float(angle_diff_deg(b, bearing_deg(xy, foot)))
                feet.append((math.exp(float(lp) - r * r / s2), r * r))
        cells.append((math.exp(-r_pt * r_pt / s2), r_pt * r_pt, feet))
    scale = 1.0  # the pose-level posterior of the frontage world (point_prior)
    if fr.point_prior > 0:
        qs = [float(fr.share[li]) for li in landmarks.tolist()]
        l_point = math.prod(g for g, _, _ in cells)
        l_mix = math.prod(
            (1 - q) * g + q * sum(f for f, _ in ft) for q, (g, _, ft) in zip(qs, cells, strict=True)
        )
        tot = fr.point_prior * l_point + (1 - fr.point_prior) * l_mix
        scale = (1 - fr.point_prior) * l_mix / tot if tot > 0 else 1.0 - fr.point_prior
    out = np.empty(len(landmarks))
    for j, (li, (g, r2_pt, ft)) in enumerate(zip(landmarks.tolist(), cells, strict=True)):
        q = float(fr.share[li]) * scale
        if q <= 0:
            out[j] = math.sqrt(r2_pt)
            continue
        w = [(1.0 - q) * g, *(q * f for f, _ in ft)]
        r2 = [r2_pt, *(r for _, r in ft)]
        tot = sum(w)
        if tot <= 0:  # nothing explains it: the nearest explanation's residual
            out[j] = math.sqrt(min(r2))
            continue
        out[j] = math.sqrt(sum(wi * ri for wi, ri in zip(w, r2, strict=True)) / tot)
    return out

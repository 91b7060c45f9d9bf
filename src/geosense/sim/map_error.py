"""How the simulated street differs from the map the localizer reads.

OpenStreetMap is not the street. Footprints are traced from aerial imagery that is offset by a
metre or more over whole districts, roofs are traced instead of ground floors, outlines are
simplified; some buildings are missing, some are demolished; a shop's node sits anywhere in
its footprint while its sign hangs on the frontage, on the other street of a corner building or
on a blade board perpendicular to the facade. The simulator builds its world from the map and
then applies these differences, so that a model is never judged only on data made under its
own assumptions. The localizer and every evaluation keep reading the unchanged map.

The model (:class:`MapErrorConfig`, defaults in brackets, measured statistics in
``docs/simulator.md``):

* **Offset** of every mapped outline: a smooth field over the city (two random plane waves
  per component, wavelength ``shift_wavelength_m`` [800] m) whose magnitude stays in
  ``shift_m`` [(1, 3)] m, so neighbouring buildings move together (an imagery offset), plus an
  independent jitter of ``shift_jitter_m`` [0.3] m per axis and a rotation of
  ``rotation_sigma_deg`` [1] deg about the centroid (tracing error).
* **Simplified outline**: ``p_jog`` [0.3] of the buildings have a facade jog the map does not
  show: the middle part (30-60 %) of one street-facing edge of at least ``jog_min_edge_m`` [8]
  m is set back or built out by ``jog_m`` [(1, 3)] m (arcades, bays, set-back ground floors).
* **Only in the map**: ``p_map_only`` [0.03] of the mapped buildings are not built.
* **Only in the world**: ``p_world_only`` [0.03] x (number of mapped buildings) extra
  buildings (kiosks, annexes, new builds) of ``world_only_size_m`` [(4, 12)] m and
  ``world_only_height_m`` [(3, 9)] m stand near streets where the map has nothing (besides the
  frontage blocks the world adds along streets with no mapped building at all).
* **Signs** (shop signs; street-name plates only get the along-wall shift): the sign hangs on
  the frontage of the building that contains its node (any street-facing wall of it, the one
  facing the map's ``facing_deg`` preferred), else on the nearest street-facing wall as
  before; along the wall it is ``sign_shift_sigma_m`` [2] m (Gaussian) from the foot of the
  node. On a corner building (a street-facing wall of the same building, at least 3 m long,
  whose normal differs by at least 45 deg from the chosen one and which comes within
  ``corner_reach_m`` [12] m of the sign: the shop has the corner), ``p_corner_secondary``
  [0.2] of the signs hang on that secondary facade instead and ``p_corner_both`` [0.2] on
  both. ``p_blade`` [0.15] of the signs are blade
  boards: a double-sided board ``blade_width_m`` [(0.6, 1.2)] m long sticking out of the facade
  (0.15 m gap), readable along the street.

Every draw comes from the ``numpy.random.Generator`` passed in; with ``enabled=False`` nothing
here is drawn and the world is the map as before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from geosense.errors import InputError


@dataclass(frozen=True)
class MapErrorConfig:
    """The differences between the simulated world and the map; see the module docstring.

    Attributes
    ----------
    enabled : apply them [True]; ``False`` builds the world exactly from the map.
    shift_m : range of the smooth outline offset [(1, 3)] m.
    shift_wavelength_m : wavelength of the offset field [800] m.
    shift_jitter_m : per-building offset noise, per axis [0.3] m.
    rotation_sigma_deg : per-building rotation error [1.0] deg.
    p_jog : share of buildings with a facade jog the map simplifies away [0.3].
    jog_m : depth of the jog [(1, 3)] m; jog_min_edge_m : shortest edge that gets one [8] m.
    p_map_only : share of mapped buildings missing from the world [0.03].
    p_world_only : extra unmapped buildings, as a share of the mapped ones [0.03].
    world_only_size_m, world_only_height_m : their size and height [(4, 12)], [(3, 9)] m.
    sign_shift_sigma_m : along-wall offset of a sign from the foot of its node [2.0] m.
    p_corner_secondary, p_corner_both : on corner buildings, the sign on the other street's
        facade instead / on both [0.2, 0.2].
    corner_reach_m : how close the other facade must come to the sign [12] m.
    p_blade : share of shop signs that are blade boards [0.15].
    blade_width_m : length of a blade board out of the facade [(0.6, 1.2)] m.
    """

    enabled: bool = True
    shift_m: tuple[float, float] = (1.0, 3.0)
    shift_wavelength_m: float = 800.0
    shift_jitter_m: float = 0.3
    rotation_sigma_deg: float = 1.0
    p_jog: float = 0.3
    jog_m: tuple[float, float] = (1.0, 3.0)
    jog_min_edge_m: float = 8.0
    p_map_only: float = 0.03
    p_world_only: float = 0.03
    world_only_size_m: tuple[float, float] = (4.0, 12.0)
    world_only_height_m: tuple[float, float] = (3.0, 9.0)
    sign_shift_sigma_m: float = 2.0
    p_corner_secondary: float = 0.2
    p_corner_both: float = 0.2
    corner_reach_m: float = 12.0
    p_blade: float = 0.15
    blade_width_m: tuple[float, float] = (0.6, 1.2)

    def __post_init__(self) -> None:
        for name in ("p_jog", "p_map_only", "p_world_only", "p_blade"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise InputError(f"map_error.{name} must be in [0, 1], got {getattr(self, name)}")
        if (
            not 0.0 <= self.p_corner_secondary + self.p_corner_both <= 1.0
            or min(self.p_corner_secondary, self.p_corner_both) < 0
        ):
            raise InputError("map_error.p_corner_secondary + p_corner_both must be in [0, 1]")
        for name in ("shift_m", "jog_m", "world_only_size_m", "world_only_height_m"):
            lo, hi = getattr(self, name)
            if not 0.0 <= lo <= hi:
                raise InputError(f"map_error.{name} must be a range 0 <= lo <= hi, got {(lo, hi)}")
        lo, hi = self.blade_width_m
        if not 0.2 <= lo <= hi:
            raise InputError(f"map_error.blade_width_m must be 0.2 <= lo <= hi, got {(lo, hi)}")
        for name in ("shift_wavelength_m", "jog_min_edge_m", "corner_reach_m"):
            if getattr(self, name) <= 0:
                raise InputError(f"map_error.{name} must be > 0")
        for name in ("shift_jitter_m", "rotation_sigma_deg", "sign_shift_sigma_m"):
            if getattr(self, name) < 0:
                raise InputError(f"map_error.{name} must be >= 0")

    @classmethod
    def presets(cls) -> dict[str, MapErrorConfig]:
        """``"off"``: the world is the map (the simulator before map errors existed)."""
        return {"off": cls(enabled=False)}


OFF = MapErrorConfig(enabled=False)
"""No differences: the world is built exactly from the map."""


@dataclass(frozen=True)
class WorldOutlines:
    """The mapped buildings as the world has them.

    ``rings`` the world's exterior rings (closed, local metres) of the mapped buildings that
    exist; ``map_index (K,)`` the map building each comes from; ``map_only (M,)`` indices of
    the map buildings that are not built; ``shift_xy (K, 2)`` m the offset applied to each;
    ``jogged (K,)`` whether it got a facade jog.
    """

    rings: list[NDArray[np.float64]]
    map_index: NDArray[np.intp]
    map_only: NDArray[np.intp]
    shift_xy: NDArray[np.float64]
    jogged: NDArray[np.bool_]


def offset_field(
    xy: NDArray[np.float64], cfg: MapErrorConfig, rng: np.random.Generator
) -> NDArray[np.float64]:
    """A smooth offset field at ``xy (N, 2)`` m: ``(N, 2)`` m vectors whose length lies in
    ``cfg.shift_m`` and whose direction and length vary over ``cfg.shift_wavelength_m``.

    >>> v = offset_field(np.array([[0.0, 0.0], [5.0, 0.0], [900.0, 0.0]]), MapErrorConfig(),
    ...                  np.random.default_rng(0))
    >>> bool(np.all((np.hypot(*v.T) >= 1.0) & (np.hypot(*v.T) <= 3.0)))
    True
    >>> bool(np.hypot(*(v[0] - v[1])) < 0.1)  # neighbours move together
    True
    """
    lam = cfg.shift_wavelength_m
    xy = np.asarray(xy, np.float64)
    waves = []
    for _ in range(3):  # angle, angle, magnitude
        d = rng.uniform(0, 2 * math.pi)
        waves.append((np.array([math.cos(d), math.sin(d)]), rng.uniform(0, 2 * math.pi)))
    phase = [2 * math.pi * (xy @ k) / lam + p for k, p in waves]
    turn = math.pi / 3 * np.sin(phase[0]) + math.pi / 6 * np.sin(phase[1])
    angle = rng.uniform(0, 2 * math.pi) + turn
    lo, hi = cfg.shift_m
    mag = lo + (hi - lo) * (0.5 + 0.5 * np.sin(phase[2]))
    return np.stack([np.sin(angle), np.cos(angle)], axis=1) * mag[:, None]


def world_outlines(
    rings: list[NDArray[np.float64]],
    street_lines: list[NDArray[np.float64]],
    cfg: MapErrorConfig,
    rng: np.random.Generator,
) -> WorldOutlines:
    """The world's versions of the map's building ``rings``: some dropped, all offset and
    slightly rotated, some with a facade jog toward a street in ``street_lines``."""
    n = len(rings)
    keep = rng.random(n) >= cfg.p_map_only
    cent = (
        np.array([np.asarray(r, np.float64)[:-1].mean(0) for r in rings]) if n else np.zeros((0, 2))
    )
    shift = offset_field(cent, cfg, rng) + rng.normal(0.0, cfg.shift_jitter_m, (n, 2))
    rot = np.radians(rng.normal(0.0, cfg.rotation_sigma_deg, n))
    jog_draw = rng.random(n)
    jog_u = rng.uniform(0.0, 1.0, (n, 4))
    streets = shapely.STRtree([shapely.LineString(s) for s in street_lines if len(s) >= 2])
    out, idx, shifts, jogged = [], [], [], []
    for b in np.flatnonzero(keep):
        r = np.asarray(rings[b], np.float64)
        c, s = math.cos(rot[b]), math.sin(rot[b])
        q = (r - cent[b]) @ np.array([[c, s], [-s, c]]) + cent[b] + shift[b]
        did = False
        if jog_draw[b] < cfg.p_jog:
            jq = _jog(q, jog_u[b], cfg, streets)
            if jq is not None:
                q, did = jq, True
        out.append(q)
        idx.append(b)
        shifts.append(shift[b])
        jogged.append(did)
    return WorldOutlines(
        rings=out,
        map_index=np.asarray(idx, np.intp),
        map_only=np.flatnonzero(~keep).astype(np.intp),
        shift_xy=np.asarray(shifts, np.float64).reshape(-1, 2),
        jogged=np.asarray(jogged, bool),
    )


def _jog(
    ring: NDArray[np.float64], u: NDArray[np.float64], cfg: MapErrorConfig, streets: shapely.STRtree
) -> NDArray[np.float64] | None:
    """``ring`` with the middle of one street-facing long edge set back or built out, or
    ``None`` when no edge qualifies or the result would not be a clean polygon. ``u`` (4,)
    uniform draws: which edge, how long the jog, how deep, set back or built out."""
    r = ring[:-1] if np.allclose(ring[0], ring[-1]) else ring
    if len(r) < 3:
        return None
    area = 0.5 * np.sum(r[:, 0] * np.roll(r[:, 1], -1) - np.roll(r[:, 0], -1) * r[:, 1])
    if area < 0:
        r = r[::-1]
    a, b = r, np.roll(r, -1, axis=0)
    e = b - a
    ln = np.hypot(e[:, 0], e[:, 1])
    normal = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.maximum(ln, 1e-9)[:, None]
    mid = (a + b) / 2
    long = ln >= cfg.jog_min_edge_m
    if streets.geometries.size and long.any():
        probe = shapely.points(mid + normal * 1.0)
        near = streets.geometries[streets.nearest(probe)]
        foot = shapely.get_coordinates(shapely.shortest_line(probe, near)).reshape(-1, 2, 2)[:, 1]
        v = foot - mid
        dist = np.hypot(v[:, 0], v[:, 1])
        long &= (dist < 40.0) & (np.sum(v * normal, 1) > 0.3 * dist)
    edges = np.flatnonzero(long)
    if not len(edges):
        return None
    k = int(edges[min(int(u[0] * len(edges)), len(edges) - 1)])
    frac = 0.3 + 0.3 * u[1]
    t0 = (1 - frac) / 2
    lo, hi = cfg.jog_m
    depth = (lo + (hi - lo) * u[2]) * (1.0 if u[3] < 0.5 else -1.0)
    p0 = a[k] + e[k] * t0
    p1 = a[k] + e[k] * (t0 + frac)
    inset = -normal[k] * depth  # positive depth: set back into the building
    new = np.concatenate([r[: k + 1], [p0, p0 + inset, p1 + inset, p1], r[k + 1 :]])
    poly = shapely.Polygon(new)
    if not poly.is_valid or poly.area < 0.6 * abs(area):
        return None
    return np.vstack([new, new[:1]])


def unmapped_buildings(
    street_lines: list[NDArray[np.float64]],
    street_width_m: NDArray[np.float64],
    existing: list[NDArray[np.float64]],
    n: int,
    cfg: MapErrorConfig,
    rng: np.random.Generator,
    *,
    batch: int = 256,
    max_batches: int = 40,
) -> tuple[list[NDArray[np.float64]], NDArray[np.float64]]:
    """Up to ``n`` small buildings beside streets, clear (2 m) of every ``existing`` ring, of
    the carriageways and of each other: ``(rings, heights_m)``. Candidates are drawn ``batch``
    at a time (a random street point, side, size and set-back), at most ``max_batches``."""
    pairs = zip(street_lines, street_width_m, strict=True)
    lines = [(shapely.LineString(s), float(w)) for s, w in pairs if len(s) >= 2]
    if n <= 0 or not lines:
        return [], np.zeros(0)
    geoms = np.asarray([ln for ln, _ in lines], dtype=object)
    width = np.asarray([w for _, w in lines])
    cum = np.cumsum(shapely.length(geoms))
    if cum[-1] <= 0:
        return [], np.zeros(0)
    blockers = [shapely.Polygon(r) for r in existing if len(r) >= 4]
    blockers += list(shapely.buffer(geoms, width / 2 + 1.0))
    tree = shapely.STRtree(blockers)
    placed: list[shapely.Polygon] = []
    rings: list[NDArray[np.float64]] = []
    lo, hi = cfg.world_only_size_m
    for _ in range(max_batches):
        if len(rings) >= n:
            break
        j = np.minimum(np.searchsorted(cum, rng.uniform(0, cum[-1], batch)), len(geoms) - 1)
        at = rng.uniform(0.0, 1.0, batch) * shapely.length(geoms[j])
        p = shapely.get_coordinates(shapely.line_interpolate_point(geoms[j], at))
        q = shapely.get_coordinates(shapely.line_interpolate_point(geoms[j], at + 1.0))
        d = q - p
        dn = np.hypot(d[:, 0], d[:, 1])
        d = d / np.maximum(dn, 1e-9)[:, None]
        side = np.where(rng.random(batch) < 0.5, 1.0, -1.0)
        nrm = np.stack([d[:, 1], -d[:, 0]], axis=1) * side[:, None]
        size = rng.uniform(lo, hi, (batch, 2))
        start = p + nrm * (width[j] / 2 + rng.uniform(2.0, 6.0, batch))[:, None]
        a, b = d * size[:, :1], nrm * size[:, 1:]
        corners = np.stack([start, start + a, start + a + b, start + b, start], axis=1)
        polys = shapely.polygons(corners)
        hit = np.zeros(batch, bool)
        hit[tree.query(polys, predicate="dwithin", distance=2.0)[0]] = True
        for k in np.flatnonzero(~hit & (dn > 1e-6)).tolist():
            if len(rings) >= n:
                break
            if placed and np.any(shapely.distance(polys[k], np.asarray(placed)) < 2.0):
                continue
            placed.append(polys[k])
            rings.append(corners[k].astype(np.float64))
    return rings, rng.uniform(*cfg.world_only_height_m, len(rings))

"""A street-level world built from a :class:`~geosense.maps.LandmarkMap`.

Geometry is 2.5-D: buildings are vertical prisms (footprint x height) and everything the camera
sees on them is a texture on a vertical wall segment. The world holds, structure-of-arrays:

* **walls** ``F`` segments: ``p0, p1 (F, 2)`` m, outward unit ``normal (F, 2)``, ``length (F,)``,
  ``building (F,)`` index, ``u0 (F,)`` m (where the wall starts along the building's perimeter,
  the horizontal texture coordinate), ``street_facing (F,)`` bool;
* **buildings** ``B``: ``height_m (B,)``, ``perimeter_m (B,)``, ``synthetic (B,)`` (frontage
  blocks made up where a street has no mapped building), ``bseed (B,)``;
* **decals** ``D`` (sign boards, street-name plates, distractor texts, house numbers) on walls:
  ``wall (D,)``, ``u0, u1, v0, v1 (D,)`` m (u along the perimeter, v height), ``letter_m (D,)``,
  ``texts`` (exactly as painted), ``landmark_ids`` (``None`` for distractors), ``kinds``,
  ``centre_xy (D, 2)`` m, ``centre_z (D,)`` m.

Building heights: OSM ``height``, else ``building:levels`` x 3 m, else uniform random in
``WorldConfig.random_height_m``. Textures are generated lazily per wall (LRU-cached).
"""

from __future__ import annotations

import hashlib
import logging
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from geosense.config import from_dict
from geosense.geo import bearing_deg
from geosense.maps import LandmarkMap
from geosense.sim import textures
from geosense.sim.fonts import pick_font, sign_fonts

log = logging.getLogger(__name__)

ROAD_HIGHWAYS = frozenset(
    "primary secondary tertiary residential pedestrian living_street unclassified service trunk "
    "primary_link secondary_link tertiary_link trunk_link".split()
)
"""Streets that get synthetic frontage facades when no building is mapped along them."""
WALK_EXCLUDE = frozenset({"steps", "motorway", "motorway_link", "trunk", "cycleway"})
"""Highways a pedestrian does not stand on."""
DISTRACTORS = (
    "SALE",
    "OPEN",
    "OFFEN",
    "-50%",
    "SALE %",
    "NEU",
    "WLAN",
    "EINGANG",
    "Mo-Fr 9-18",
    "Mo-Sa 10-20",
    "Sa 10-16",
    "24h",
    "TO GO",
    "ATM",
    "EXIT",
    "Geöffnet",
    "COFFEE",
)
"""Texts painted that are not in the map (besides house numbers)."""
BOARD_PALETTE = (
    ((20, 60, 120), (255, 255, 255)),
    ((160, 20, 30), (255, 255, 255)),
    ((250, 250, 245), (20, 20, 20)),
    ((20, 20, 20), (240, 200, 60)),
    ((30, 110, 60), (255, 255, 255)),
    ((240, 200, 40), (30, 30, 30)),
    ((90, 40, 100), (255, 240, 220)),
    ((200, 200, 200), (160, 20, 30)),
    (None, (25, 25, 25)),
    (None, (255, 255, 255)),
    (None, (150, 110, 40)),
    ((70, 70, 75), (250, 250, 250)),
    ((255, 140, 0), (255, 255, 255)),
)
"""(board colour or ``None`` for letters straight on the wall, text colour)."""
PLATE_PALETTE = (((20, 60, 150), (255, 255, 255)), ((250, 250, 250), (10, 10, 10)))
_SUFFIXES = ("gmbh", "gmbh & co. kg", "kg", "ag", "e.v.", "e. v.", "ohg", "ltd", "inc")


@dataclass(frozen=True)
class WorldConfig:
    """World construction parameters (defaults in brackets are documented in docs/simulator.md).

    Attributes
    ----------
    random_height_m: height range for buildings without height/levels tags [(9, 21)] m.
    level_height_m: metres per ``building:levels`` [3.0].
    frontage_height_m: height range of synthetic frontage blocks [(9, 18)] m.
    frontage_depth_m: depth of synthetic frontage blocks [10] m.
    frontage_step_m: length of one synthetic block along the street [14] m.
    sidewalk_m: sidewalk width between the carriageway and a synthetic facade [3] m.
    p_no_sign: fraction of mapped places without a visible sign [0.2].
    p_brand, p_upper, p_abbrev: chance a sign shows the brand / upper-case / abbreviated [.3/.25/.1]
    letter_m: letter (cap) height range of shop signs [(0.2, 0.6)] m.
    plate_letter_m: letter height range of street-name plates [(0.15, 0.25)] m.
    max_sign_distance_m: largest landmark-to-wall distance for mounting its sign [30] m.
    p_distractor: chance per street-facing wall of a distractor text [0.35].
    p_house_number: chance per street-facing wall of a house number [0.5].
    pole_spacing_m: street lamps / sign poles along roads, one per this many metres [30]
        (0 disables); 0.2 m square, 4-6 m high: thin foreground occluders.
    texture_cache: walls whose textures stay in memory [600].
    """

    random_height_m: tuple[float, float] = (9.0, 21.0)
    level_height_m: float = 3.0
    frontage_height_m: tuple[float, float] = (9.0, 18.0)
    frontage_depth_m: float = 10.0
    frontage_step_m: float = 14.0
    sidewalk_m: float = 3.0
    p_no_sign: float = 0.2
    p_brand: float = 0.3
    p_upper: float = 0.25
    p_abbrev: float = 0.1
    letter_m: tuple[float, float] = (0.2, 0.6)
    plate_letter_m: tuple[float, float] = (0.15, 0.25)
    max_sign_distance_m: float = 30.0
    p_distractor: float = 0.35
    p_house_number: float = 0.5
    pole_spacing_m: float = 30.0
    texture_cache: int = 600

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> WorldConfig:
        """Build from a dict; unknown keys are an :class:`InputError`."""
        return from_dict(cls, d, what="world config keys")


@dataclass(eq=False)
class World:
    """See the module docstring. Build with :func:`build_world`."""

    map: LandmarkMap
    config: WorldConfig
    seed: int
    p0: NDArray[np.float64]
    p1: NDArray[np.float64]
    normal: NDArray[np.float64]
    length: NDArray[np.float64]
    building: NDArray[np.intp]
    u0: NDArray[np.float64]
    street_facing: NDArray[np.bool_]
    height_m: NDArray[np.float64]
    perimeter_m: NDArray[np.float64]
    synthetic: NDArray[np.bool_]
    pole: NDArray[np.bool_]
    bseed: NDArray[np.int64]
    first_wall: NDArray[np.intp]
    walk_xy: NDArray[np.float64]
    decals: Decals
    wall_tree: cKDTree = field(repr=False)
    max_half_len: float = 0.0
    _tex: OrderedDict[int, list[NDArray[np.uint8]]] = field(default_factory=OrderedDict, repr=False)
    _dtex: OrderedDict[int, list[NDArray[np.uint8]]] = field(
        default_factory=OrderedDict, repr=False
    )
    _ground: tuple[list[NDArray[np.uint8]], list[NDArray[np.uint8]]] | None = None
    _road: tuple[NDArray[np.uint8], float, float, float] | None = None

    # ------------------------------------------------------------------------ textures
    def facade_mips(self, wall: int) -> list[NDArray[np.uint8]]:
        """Mip pyramid of one wall's facade texture (see :func:`textures.facade_texture`):
        column ``(u - u0[wall]) * facade_ppm(wall)``, row ``(height - v) * facade_ppm(wall)``."""
        hit = self._tex.get(wall)
        if hit is not None:
            self._tex.move_to_end(wall)
            return hit
        b = int(self.building[wall])
        make = textures.pole_texture if self.pole[b] else textures.facade_texture
        tex = make(
            int(self.bseed[b]),
            self.length[wall : wall + 1],
            float(self.height_m[b]),
            self.facade_ppm(wall),
            part=int(wall - self.first_wall[b]),
        )
        mips = textures.mipmaps(tex)
        self._tex[wall] = mips
        while len(self._tex) > self.config.texture_cache:
            self._tex.popitem(last=False)
        return mips

    def facade_ppm(self, wall: int) -> float:
        """Texels per metre of a wall's facade texture."""
        return min(textures.FACADE_PPM, (textures.MAX_TEX_W - 4) / max(self.length[wall], 1.0))

    def decal_mips(self, d: int) -> list[NDArray[np.uint8]]:
        """Mip pyramid of decal ``d``'s RGBA board."""
        hit = self._dtex.get(d)
        if hit is not None:
            self._dtex.move_to_end(d)
            return hit
        dc = self.decals
        tex = textures.decal_texture(
            dc.texts[d],
            sign_fonts()[dc.font[d] % len(sign_fonts())],
            float(dc.letter_m[d]),
            float(dc.u1[d] - dc.u0[d]),
            float(dc.v1[d] - dc.v0[d]),
            dc.board_rgb[d],
            dc.text_rgb[d],
            int(self.seed * 1_000_003 + d) % (2**32),
        )
        mips = textures.mipmaps(tex, 5)
        self._dtex[d] = mips
        while len(self._dtex) > 4 * self.config.texture_cache:
            self._dtex.popitem(last=False)
        return mips

    def ground(self) -> tuple[list[NDArray[np.uint8]], list[NDArray[np.uint8]]]:
        """Mip pyramids of the wrapping (road, sidewalk) ground tiles."""
        if self._ground is None:
            road, side = textures.ground_tiles(self.seed)
            self._ground = (textures.mipmaps(road, 6), textures.mipmaps(side, 6))
        return self._ground

    def road_raster(self) -> tuple[NDArray[np.uint8], float, float, float]:
        """``(mask, x_min, y_max, metres_per_px)``: 255 on carriageways, 0 elsewhere."""
        if self._road is None:
            self._road = _road_raster(self.map)
        return self._road

    # ------------------------------------------------------------------------ queries
    def walls_near(self, xy: NDArray[np.float64], radius_m: float) -> NDArray[np.intp]:
        """Indices of walls with any point within ``radius_m`` of ``xy`` (conservative)."""
        idx = self.wall_tree.query_ball_point(xy, radius_m + self.max_half_len)
        return np.asarray(sorted(idx), dtype=np.intp)

    def cast(
        self, origin: NDArray[np.float64], bearings_deg: NDArray[np.float64], max_m: float = 300.0
    ) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
        """Nearest wall hit of horizontal rays from ``origin`` (2,) along ``bearings_deg`` (R,).

        Returns ``(distance_m (R,), wall (R,))``; ``inf`` and ``-1`` where nothing is hit within
        ``max_m``. Walls are one-sided (hit from outside only).
        """
        b = np.radians(np.asarray(bearings_deg, np.float64))
        d = np.stack([np.sin(b), np.cos(b)], axis=1)
        cand = self.walls_near(np.asarray(origin, np.float64), max_m)
        t, _s = intersect(origin, d, self.p0[cand], self.p1[cand], self.normal[cand])
        if len(cand) == 0:
            return np.full(len(b), np.inf), np.full(len(b), -1, np.intp)
        k = np.argmin(t, axis=0)
        dist = t[k, np.arange(len(b))]
        wall = np.where(np.isfinite(dist) & (dist <= max_m), cand[k], -1)
        return np.where(wall >= 0, dist, np.inf), wall

    def info(self) -> dict[str, Any]:
        """Counts for logs and the dataset manifest."""
        kinds = self.decals.kinds
        return {
            "walls": len(self.p0),
            "buildings": len(self.height_m),
            "synthetic_buildings": int(self.synthetic.sum()),
            "poles": int(self.pole.sum()),
            "signs": int(np.sum(kinds == "sign")),
            "street_plates": int(np.sum(kinds == "plate")),
            "distractors": int(np.sum((kinds == "distractor") | (kinds == "house_number"))),
            "landmarks_without_sign": int(
                len(self.map) - len(set(self.decals.landmark_index) - {-1})
            ),
            "walk_positions": len(self.walk_xy),
        }


@dataclass(frozen=True)
class Decals:
    """Texts on walls; see the module docstring. ``landmark_index`` is -1 for distractors."""

    wall: NDArray[np.intp]
    u0: NDArray[np.float64]
    u1: NDArray[np.float64]
    v0: NDArray[np.float64]
    v1: NDArray[np.float64]
    letter_m: NDArray[np.float64]
    texts: list[str]
    landmark_ids: list[str | None]
    landmark_index: NDArray[np.intp]
    kinds: NDArray[np.object_]
    font: NDArray[np.intp]
    board_rgb: list[tuple[int, int, int] | None]
    text_rgb: list[tuple[int, int, int]]
    centre_xy: NDArray[np.float64]
    centre_z: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.wall)


def intersect(
    origin: NDArray[np.float64],
    dirs: NDArray[np.float64],
    p0: NDArray[np.float64],
    p1: NDArray[np.float64],
    normal: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Ray/wall intersections, one-sided.

    ``origin`` (2,), ``dirs`` (R, 2) unit vectors, walls ``p0, p1, normal`` (F, 2). Returns
    ``(t (F, R), s (F, R))``: distance along each ray (``inf`` when missed or hit from behind)
    and the fraction along the wall.
    """
    f32 = np.float32
    o = np.asarray(origin, np.float64)
    e = (p1 - p0).astype(f32)  # (F, 2)
    w = (p0 - o).astype(f32)  # (F, 2), relative: float32 is exact enough
    dirs = np.asarray(dirs, f32)
    normal = np.asarray(normal, f32)
    denom = dirs[None, :, 0] * e[:, None, 1] - dirs[None, :, 1] * e[:, None, 0]  # cross(d, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[:, 0:1] * e[:, 1:2] - w[:, 1:2] * e[:, 0:1]) / denom
        s = (w[:, 0:1] * dirs[None, :, 1] - w[:, 1:2] * dirs[None, :, 0]) / denom
    front = (dirs @ normal.T).T < 0  # (F, R): ray meets the outside of the wall
    ok = front & (t > 0.05) & (s >= 0) & (s <= 1)
    return np.where(ok, t, np.inf), s


# ---------------------------------------------------------------------------- construction
def build_world(
    m: LandmarkMap, *, seed: int, config: WorldConfig | None = None, progress: bool = False
) -> World:
    """Extrude the map's buildings, add frontage blocks, mount signs and distractors.

    Deterministic for ``(map, seed, config)``. ``progress`` shows a progress bar on stderr.
    """
    import sys

    from tqdm import tqdm

    cfg = config or WorldConfig()
    sign_fonts()  # fail early and clearly when no font is installed
    bar = tqdm(total=4, desc="build world", unit="stage", file=sys.stderr, disable=not progress)
    rng = np.random.default_rng([seed, 4242])
    rings, heights, synthetic = _buildings(m, cfg, rng)
    prings, pheights = _poles(m, cfg, np.random.default_rng([seed, 4343]), rings)
    pole = np.r_[np.zeros(len(rings), bool), np.ones(len(prings), bool)]
    rings = rings + prings
    heights = np.concatenate([heights, pheights])
    synthetic = np.r_[synthetic, np.zeros(len(prings), bool)]
    bar.update(1)
    walls = _walls(rings)
    (p0, p1, normal, length, bidx, u0, first) = walls
    perim = np.array([float(np.sum(length[first[b] : first[b + 1]])) for b in range(len(rings))])
    mid = (p0 + p1) / 2
    tree = cKDTree(mid if len(mid) else np.zeros((0, 2)))
    facing = _street_facing(m, mid, normal)
    bseed = np.array(
        [
            _stable_seed(seed, str(m.buildings.ids[b]) if b < len(m.buildings) else f"s{b}")
            for b in range(len(rings))
        ],
        dtype=np.int64,
    )
    w = World(
        map=m,
        config=cfg,
        seed=seed,
        p0=p0,
        p1=p1,
        normal=normal,
        length=length,
        building=bidx,
        u0=u0,
        street_facing=facing,
        height_m=heights,
        perimeter_m=perim,
        synthetic=synthetic,
        pole=pole,
        bseed=bseed,
        first_wall=first,
        walk_xy=np.zeros((0, 2)),
        decals=_empty_decals(),
        wall_tree=tree,
        max_half_len=float(length.max() / 2) if len(length) else 0.0,
    )
    bar.update(1)
    w.walk_xy = _walk_positions(m, rings, rng)
    bar.update(1)
    w.decals = _mount_decals(w, rng)
    bar.update(1)
    bar.close()
    log.info("world: %s", w.info())
    return w


def _stable_seed(seed: int, key: str) -> int:
    h = hashlib.blake2b(f"{seed}/{key}".encode(), digest_size=8).digest()
    return int.from_bytes(h, "little") & 0x7FFF_FFFF_FFFF_FFFF


def _buildings(
    m: LandmarkMap, cfg: WorldConfig, rng: np.random.Generator
) -> tuple[list[NDArray[np.float64]], NDArray[np.float64], NDArray[np.bool_]]:
    bd = m.buildings
    rings = [np.asarray(r, np.float64) for r in bd.rings]
    h = np.asarray(bd.height_m, np.float64).copy()
    lv = np.asarray(bd.levels, np.float64)
    h = np.where(np.isfinite(h) & (h > 2), h, lv * cfg.level_height_m)
    rnd = rng.uniform(*cfg.random_height_m, len(rings))
    h = np.where(np.isfinite(h) & (h > 2), h, rnd)
    extra, eh = _frontage(m, cfg, rng)
    return (
        rings + extra,
        np.concatenate([h, eh]),
        np.r_[np.zeros(len(rings), bool), np.ones(len(extra), bool)],
    )


def _frontage(
    m: LandmarkMap, cfg: WorldConfig, rng: np.random.Generator
) -> tuple[list[NDArray[np.float64]], NDArray[np.float64]]:
    """Rectangular blocks along road sides that have no mapped building."""
    st = m.streets
    cands: list[shapely.Polygon] = []
    for j in range(len(st)):
        if str(st.highway[j]) not in ROAD_HIGHWAYS or len(st.lines[j]) < 2:
            continue
        line = shapely.LineString(st.lines[j])
        off = float(st.width_m[j]) / 2 + cfg.sidewalk_m
        n = int(line.length // cfg.frontage_step_m)
        for k in range(n):
            a = line.interpolate(k * cfg.frontage_step_m)
            b = line.interpolate((k + 1) * cfg.frontage_step_m)
            d = np.array([b.x - a.x, b.y - a.y])
            dn = np.hypot(*d)
            if dn < 1e-6:
                continue
            d /= dn
            for side in (1.0, -1.0):
                nrm = np.array([d[1], -d[0]]) * side
                pa = np.array([a.x, a.y]) + nrm * off
                pb = np.array([b.x, b.y]) + nrm * off
                q = [pa, pb, pb + nrm * cfg.frontage_depth_m, pa + nrm * cfg.frontage_depth_m]
                cands.append(shapely.Polygon(q))
    if not cands:
        return [], np.zeros(0)
    cand = np.asarray(cands, dtype=object)
    keep = np.ones(len(cand), bool)
    # no overlap with mapped buildings, road carriageways (+1 m) or other blocks
    if len(m.buildings):
        near_bld = shapely.STRtree(m.buildings.polygons).query(
            cand, predicate="dwithin", distance=6.0
        )
        keep[np.unique(near_bld[0])] = False
    roads = [
        shapely.buffer(shapely.LineString(st.lines[j]), float(st.width_m[j]) / 2 + 1.0)
        for j in range(len(st))
        if len(st.lines[j]) >= 2 and str(st.highway[j]) not in {"footway", "path", "steps"}
    ]
    if roads:
        hit = shapely.STRtree(roads).query(cand, predicate="intersects")
        keep[np.unique(hit[0])] = False
    out: list[NDArray[np.float64]] = []
    placed: list[shapely.Polygon] = []
    tree_idx = np.nonzero(keep)[0]
    for i in tree_idx:
        p = cand[i]
        if placed and any(p.intersection(q).area > 0.5 for q in placed[-40:]):
            continue
        placed.append(p)
        out.append(np.asarray(shapely.get_coordinates(p.exterior), np.float64))
    return out, rng.uniform(*cfg.frontage_height_m, len(out))


def _poles(
    m: LandmarkMap, cfg: WorldConfig, rng: np.random.Generator, rings: list[NDArray[np.float64]]
) -> tuple[list[NDArray[np.float64]], NDArray[np.float64]]:
    """Thin square posts at the kerb of roads, alternating sides, away from buildings."""
    if cfg.pole_spacing_m <= 0:
        return [], np.zeros(0)
    st = m.streets
    pts = []
    for j in range(len(st)):
        if str(st.highway[j]) not in ROAD_HIGHWAYS or len(st.lines[j]) < 2:
            continue
        line = shapely.LineString(st.lines[j])
        n = int(line.length // cfg.pole_spacing_m)
        if n < 1:
            continue
        s = (np.arange(n) + rng.uniform(0.2, 0.8, n)) * cfg.pole_spacing_m
        c = shapely.get_coordinates(line.interpolate(s))
        d = shapely.get_coordinates(line.interpolate(np.minimum(s + 1.0, line.length))) - c
        d /= np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]
        side = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)[:, None]
        nrm = np.stack([d[:, 1], -d[:, 0]], axis=1) * side
        pts.append(c + nrm * (float(st.width_m[j]) / 2 + 0.4))
    if not pts:
        return [], np.zeros(0)
    p = np.concatenate(pts)
    polys = [shapely.Polygon(r) for r in rings if len(r) >= 4]
    if polys:
        bad = shapely.STRtree(polys).query(shapely.points(p), predicate="dwithin", distance=1.5)[0]
        p = np.delete(p, np.unique(bad), axis=0)
    h = 0.1
    out = [
        np.array([[x - h, y - h], [x + h, y - h], [x + h, y + h], [x - h, y + h], [x - h, y - h]])
        for x, y in p
    ]
    return out, rng.uniform(4.0, 6.0, len(out))


def _walls(rings: list[NDArray[np.float64]]):  # type: ignore[no-untyped-def]
    p0s, p1s, bs, us, first = [], [], [], [], [0]
    for b, r in enumerate(rings):
        r = np.asarray(r, np.float64)
        if len(r) >= 2 and np.allclose(r[0], r[-1]):
            r = r[:-1]
        area = 0.5 * np.sum(r[:, 0] * np.roll(r[:, 1], -1) - np.roll(r[:, 0], -1) * r[:, 1])
        if area < 0:  # make counter-clockwise: outward normal is to the right of each edge
            r = r[::-1]
        a, c = r, np.roll(r, -1, axis=0)
        seg = np.hypot(*(c - a).T)
        ok = seg > 0.2
        a, c, seg = a[ok], c[ok], seg[ok]
        u = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
        p0s.append(a)
        p1s.append(c)
        bs.append(np.full(len(a), b))
        us.append(u)
        first.append(first[-1] + len(a))
    p0 = np.concatenate(p0s) if p0s else np.zeros((0, 2))
    p1 = np.concatenate(p1s) if p1s else np.zeros((0, 2))
    e = p1 - p0
    length = np.hypot(e[:, 0], e[:, 1])
    normal = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.maximum(length, 1e-9)[:, None]
    return (
        p0,
        p1,
        normal,
        length,
        np.concatenate(bs).astype(np.intp) if bs else np.zeros(0, np.intp),
        np.concatenate(us) if us else np.zeros(0),
        np.asarray(first, np.intp),
    )


def _street_facing(
    m: LandmarkMap, mid: NDArray[np.float64], normal: NDArray[np.float64]
) -> NDArray[np.bool_]:
    """Walls whose outside looks at a street within 40 m."""
    st = m.streets
    lines = [shapely.LineString(ln) for ln in st.lines if len(ln) >= 2]
    if not lines or not len(mid):
        return np.zeros(len(mid), bool)
    tree = shapely.STRtree(lines)
    probe = shapely.points(mid + normal * 1.0)
    idx = tree.nearest(probe)
    geoms = np.asarray(lines, dtype=object)[idx]
    near = shapely.get_coordinates(shapely.shortest_line(probe, geoms)).reshape(-1, 2, 2)[:, 1]
    v = near - mid
    dist = np.hypot(v[:, 0], v[:, 1])
    return (dist < 40.0) & (np.sum(v * normal, axis=1) > 0.3 * dist)


def _walk_positions(
    m: LandmarkMap, rings: list[NDArray[np.float64]], rng: np.random.Generator
) -> NDArray[np.float64]:
    """Points where a pedestrian may stand: along walkable streets, on both sidewalks,
    outside every building (and at least 0.8 m from any wall)."""
    st = m.streets
    pts = []
    for j in range(len(st)):
        if str(st.highway[j]) in WALK_EXCLUDE or len(st.lines[j]) < 2:
            continue
        line = shapely.LineString(st.lines[j])
        n = max(1, int(line.length // 3.0))
        s = (np.arange(n) + rng.uniform(0, 1, n)) * (line.length / n)
        c = shapely.get_coordinates(line.interpolate(s))
        c2 = shapely.get_coordinates(line.interpolate(np.minimum(s + 1.0, line.length)))
        c1 = shapely.get_coordinates(line.interpolate(np.maximum(s - 1.0, 0.0)))
        d = c2 - c1
        d /= np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]
        nrm = np.stack([d[:, 1], -d[:, 0]], axis=1)
        half = float(st.width_m[j]) / 2
        for side in (1.0, -1.0):
            off = half + rng.uniform(0.5, 2.5, n) if half > 2.5 else rng.uniform(0, half + 1.0, n)
            pts.append(c + nrm * (side * off)[:, None])
    if not pts:
        return np.zeros((0, 2))
    p = np.concatenate(pts)
    polys = [shapely.Polygon(r) for r in rings if len(r) >= 4]
    if polys:
        tree = shapely.STRtree(polys)
        bad = tree.query(shapely.points(p), predicate="dwithin", distance=0.8)[0]
        keep = np.ones(len(p), bool)
        keep[bad] = False
        p = p[keep]
    return p


def _road_raster(m: LandmarkMap) -> tuple[NDArray[np.uint8], float, float, float]:
    import cv2

    st = m.streets
    lines = [
        ln
        for ln, h in zip(st.lines, st.highway, strict=True)
        if len(ln) >= 2 and str(h) in ROAD_HIGHWAYS - {"pedestrian", "living_street"}
    ]
    allp = np.concatenate(lines) if lines else np.zeros((1, 2))
    x0, y0 = allp.min(0) - 50
    x1, y1 = allp.max(0) + 50
    res = max(0.25, float(max(x1 - x0, y1 - y0)) / 8000)
    img = np.zeros((int((y1 - y0) / res) + 1, int((x1 - x0) / res) + 1), np.uint8)
    for j, ln in enumerate(st.lines):
        if len(ln) < 2 or str(st.highway[j]) not in ROAD_HIGHWAYS - {"pedestrian", "living_street"}:
            continue
        px = np.stack([(ln[:, 0] - x0) / res, (y1 - ln[:, 1]) / res], 1).round().astype(np.int32)
        cv2.polylines(img, [px], False, 255, max(1, int(float(st.width_m[j]) / res)))
    return img, float(x0), float(y1), res


# ------------------------------------------------------------------------------- decals
def _empty_decals() -> Decals:
    z = np.zeros(0)
    return Decals(
        np.zeros(0, np.intp),
        z,
        z,
        z,
        z,
        z,
        [],
        [],
        np.zeros(0, np.intp),
        np.zeros(0, object),
        np.zeros(0, np.intp),
        [],
        [],
        np.zeros((0, 2)),
        z,
    )


def sign_text(
    name: str, texts: tuple[str, ...], kind: str, rng: np.random.Generator, cfg: WorldConfig
) -> str:
    """What a sign shows: the name, sometimes the brand, upper-cased or abbreviated.

    >>> cfg = WorldConfig(p_brand=0, p_upper=1, p_abbrev=0)
    >>> sign_text("Café Java", ("Café Java",), "amenity=cafe", np.random.default_rng(0), cfg)
    'CAFÉ JAVA'
    """
    t = name
    alts = [x for x in texts[1:] if x and x != name and x.isascii() == name.isascii()]
    if alts and rng.random() < cfg.p_brand:
        t = alts[0]
    if rng.random() < cfg.p_abbrev:
        t = abbreviate(t)
    if rng.random() < cfg.p_upper:
        t = t.upper()
    return t


def abbreviate(text: str) -> str:
    """Shorten a name the way sign makers do: drop legal suffixes and keep two words.

    >>> abbreviate("Müller Drogeriemarkt Filiale Marienplatz GmbH")
    'Müller Drogeriemarkt'
    >>> abbreviate("Hugendubel")
    'Hugendubel'
    """
    t = text.strip()
    low = t.lower()
    for s in _SUFFIXES:
        if low.endswith(" " + s):
            t = t[: -len(s) - 1].rstrip(" ,&")
            low = t.lower()
    words = t.split()
    return " ".join(words[:2]) if len(words) > 2 else t


def _luma(rgb: tuple[float, ...]) -> float:
    return 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2]


def _contrast(colours: tuple, wall: tuple[float, float, float]) -> tuple:
    """Letters painted straight on the wall get a colour that stands out from the wall
    (sign makers do not paint white on white)."""
    board, text = colours
    if board is None and abs(_luma(text) - _luma(wall)) < 90:
        text = (20, 20, 20) if _luma(wall) > 128 else (250, 250, 250)
    return board, text


def _mount_decals(w: World, rng: np.random.Generator) -> Decals:
    m, cfg = w.map, w.config
    rows: dict[str, list[Any]] = {
        k: []
        for k in (
            "wall",
            "u0",
            "u1",
            "v0",
            "v1",
            "letter_m",
            "texts",
            "landmark_ids",
            "landmark_index",
            "kinds",
            "font",
            "board_rgb",
            "text_rgb",
        )
    }
    used: dict[int, list[tuple[float, float, float, float]]] = {}
    nf = len(sign_fonts())
    fac = w.street_facing & ~w.pole[w.building]

    def place(wall: int, centre_u: float, width: float, height: float, v0: float) -> tuple | None:
        """Fit a (width x height) rectangle on ``wall`` near ``centre_u`` (local metres)."""
        ln = float(w.length[wall])
        top = float(w.height_m[w.building[wall]]) - 0.3
        if width > ln - 0.2:
            return None
        for dv in (0.0, height + 0.2, -(height + 0.2), 2 * (height + 0.2)):
            for du in (0.0, width * 0.6, -width * 0.6, width * 1.2, -width * 1.2):
                a = min(max(centre_u + du - width / 2, 0.1), ln - 0.1 - width)
                b0 = v0 + dv
                if b0 < 0.3 or b0 + height > top:
                    continue
                r = (a, a + width, b0, b0 + height)
                if all(
                    r[1] < q[0] or r[0] > q[1] or r[3] < q[2] or r[2] > q[3]
                    for q in used.get(wall, [])
                ):
                    used.setdefault(wall, []).append(r)
                    return r
        return None

    def add(
        wall: int,
        rect: tuple,
        letter: float,
        text: str,
        lid: str | None,
        li: int,
        kind: str,
        font: int,
        colours: tuple,
    ) -> None:
        rows["wall"].append(wall)
        rows["u0"].append(float(w.u0[wall]) + rect[0])
        rows["u1"].append(float(w.u0[wall]) + rect[1])
        rows["v0"].append(rect[2])
        rows["v1"].append(rect[3])
        rows["letter_m"].append(letter)
        rows["texts"].append(text)
        rows["landmark_ids"].append(lid)
        rows["landmark_index"].append(li)
        rows["kinds"].append(kind)
        rows["font"].append(font)
        rows["board_rgb"].append(colours[0])
        rows["text_rgb"].append(colours[1])

    styles: dict[int, tuple[float, float, float]] = {}

    def wall_rgb(wall: int) -> tuple[float, float, float]:
        b = int(w.building[wall])
        if b not in styles:
            styles[b] = textures.FacadeStyle.draw(np.random.default_rng(int(w.bseed[b]))).wall_rgb
        return styles[b]

    for i in range(len(m)):
        if rng.random() < cfg.p_no_sign:
            continue
        xy = m.xy[i]
        cand = w.walls_near(xy, cfg.max_sign_distance_m)
        cand = cand[fac[cand] & (w.length[cand] > 1.5)] if len(cand) else cand
        if not len(cand):
            continue
        e = w.p1[cand] - w.p0[cand]
        s = np.clip(np.sum((xy - w.p0[cand]) * e, 1) / np.maximum(np.sum(e * e, 1), 1e-9), 0, 1)
        foot = w.p0[cand] + s[:, None] * e
        dist = np.hypot(*(foot - xy).T)
        nb = bearing_deg([0, 0], w.normal[cand])
        mis = 1 - np.cos(np.radians(nb - m.facing_deg[i]))
        k = int(np.argmin(dist + 8.0 * mis))
        if dist[k] > cfg.max_sign_distance_m:
            continue
        wall = int(cand[k])
        plate = bool(m.is_street[i])
        text = (
            str(m.names[i])
            if plate
            else sign_text(str(m.names[i]), tuple(m.texts[i]), str(m.kinds[i]), rng, cfg)
        )
        if not text.strip():
            continue
        font = int(rng.integers(nf))
        fpath = pick_font(font, text)
        font = sign_fonts().index(fpath)
        lo, hi = cfg.plate_letter_m if plate else cfg.letter_m
        letter = float(rng.uniform(lo, hi))
        ln = float(w.length[wall])
        tw = textures.text_width_m(fpath, text, letter)
        pad = 0.8 * letter
        while tw + 2 * pad > ln - 0.3 and letter > lo + 1e-6:
            letter = max(lo, letter * 0.85)
            tw = textures.text_width_m(fpath, text, letter)
            pad = 0.8 * letter
        width = min(tw + 2 * pad, max(ln - 0.3, tw * 0.7 + 2 * pad))
        height = letter * (1.9 if not plate else 2.0)
        v0 = float(rng.uniform(2.4, 2.9)) if plate else float(rng.uniform(2.8, 4.2))
        rect = place(wall, s[k] * ln, width, height, v0)
        if rect is None:
            continue
        pal = PLATE_PALETTE if plate else BOARD_PALETTE
        add(
            wall,
            rect,
            letter,
            text,
            str(m.ids[i]),
            i,
            "plate" if plate else "sign",
            font,
            _contrast(pal[int(rng.integers(len(pal)))], wall_rgb(wall)),
        )

    for wall in np.nonzero(fac & (w.length > 4.0))[0]:
        ln = float(w.length[wall])
        if rng.random() < cfg.p_house_number:
            text = str(int(rng.integers(1, 120))) + ("a" if rng.random() < 0.1 else "")
            letter = float(rng.uniform(0.1, 0.2))
            font = int(rng.integers(nf))
            tw = textures.text_width_m(sign_fonts()[font], text, letter)
            rect = place(
                int(wall),
                float(rng.uniform(0.5, ln - 0.5)),
                tw + 1.0 * letter,
                1.8 * letter,
                float(rng.uniform(2.2, 2.6)),
            )
            if rect is not None:
                add(
                    int(wall),
                    rect,
                    letter,
                    text,
                    None,
                    -1,
                    "house_number",
                    font,
                    PLATE_PALETTE[int(rng.integers(2))],
                )
        if rng.random() < cfg.p_distractor:
            text = DISTRACTORS[int(rng.integers(len(DISTRACTORS)))]
            letter = float(rng.uniform(0.1, 0.3))
            font = sign_fonts().index(pick_font(int(rng.integers(nf)), text))
            tw = textures.text_width_m(sign_fonts()[font], text, letter)
            rect = place(
                int(wall),
                float(rng.uniform(0.5, ln - 0.5)),
                tw + 1.2 * letter,
                1.9 * letter,
                float(rng.uniform(1.0, 2.0)),
            )
            if rect is not None:
                add(
                    int(wall),
                    rect,
                    letter,
                    text,
                    None,
                    -1,
                    "distractor",
                    font,
                    _contrast(BOARD_PALETTE[int(rng.integers(len(BOARD_PALETTE)))], wall_rgb(wall)),
                )

    wall = np.asarray(rows["wall"], np.intp)
    u0 = np.asarray(rows["u0"], np.float64)
    u1 = np.asarray(rows["u1"], np.float64)
    v0 = np.asarray(rows["v0"], np.float64)
    v1 = np.asarray(rows["v1"], np.float64)
    local = (u0 + u1) / 2 - w.u0[wall] if len(wall) else np.zeros(0)
    e = (w.p1[wall] - w.p0[wall]) / np.maximum(w.length[wall], 1e-9)[:, None]
    centre = w.p0[wall] + e * local[:, None] if len(wall) else np.zeros((0, 2))
    kinds = np.empty(len(wall), dtype=object)
    kinds[:] = rows["kinds"]
    return Decals(
        wall=wall,
        u0=u0,
        u1=u1,
        v0=v0,
        v1=v1,
        letter_m=np.asarray(rows["letter_m"], np.float64),
        texts=rows["texts"],
        landmark_ids=rows["landmark_ids"],
        landmark_index=np.asarray(rows["landmark_index"], np.intp),
        kinds=kinds,
        font=np.asarray(rows["font"], np.intp),
        board_rgb=rows["board_rgb"],
        text_rgb=rows["text_rgb"],
        centre_xy=centre,
        centre_z=(v0 + v1) / 2,
    )

"""A street-level world built from a :class:`~geosense.maps.LandmarkMap`, deliberately not
identical to it.

Geometry is 2.5-D: buildings are vertical prisms (footprint x height, from ``base_m`` up;
``base_m`` is 0 except for blade sign boards) and everything the camera sees on them is a
texture on a vertical wall segment. The world differs from the map the way the street differs
from OpenStreetMap (offset and simplified outlines, missing and extra buildings, signs away
from their nodes, on corner facades and on blade boards): :mod:`geosense.sim.map_error`. The
world holds, structure-of-arrays:

* **walls** ``F`` segments: ``p0, p1 (F, 2)`` m, outward unit ``normal (F, 2)``, ``length (F,)``,
  ``building (F,)`` index, ``u0 (F,)`` m (where the wall starts along the building's perimeter,
  the horizontal texture coordinate), ``street_facing (F,)`` bool;
* **buildings** ``B``: ``height_m (B,)`` (top), ``base_m (B,)`` (bottom), ``perimeter_m (B,)``,
  ``synthetic (B,)`` (frontage blocks made up where a street has no mapped building),
  ``unmapped (B,)`` (buildings the map lacks), ``pole (B,)``, ``blade (B,)`` (blade sign
  boards), ``map_index (B,)`` (the map building it was built from, -1 for none),
  ``jogged (B,)`` (its outline has a facade jog the map's lacks), ``bseed (B,)``;
  ``map_only (M,)`` lists the map buildings the world does not have;
* **decals** ``D`` (sign boards, street-name plates, distractor texts, house numbers) on walls:
  ``wall (D,)``, ``u0, u1, v0, v1 (D,)`` m (u along the perimeter, v height), ``letter_m (D,)``,
  ``texts`` (exactly as painted), ``landmark_ids`` (``None`` for distractors), ``kinds``,
  ``mount`` (``"facade"``, ``"corner"`` (a corner building's other street), ``"blade"``),
  ``board (D,)`` (the physical board: a blade's two faces share one), ``centre_xy (D, 2)`` m,
  ``centre_z (D,)`` m.

Building heights: OSM ``height``, else ``building:levels`` x 3 m, else uniform random in
``WorldConfig.random_height_m``. Textures are generated lazily per wall (LRU-cached).
"""

from __future__ import annotations

import hashlib
import logging
import math
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from geosense.errors import InputError
from geosense.geo import angle_diff_deg, bearing_deg
from geosense.maps import LandmarkMap
from geosense.sim import map_error, textures
from geosense.sim.fonts import pick_font, sign_fonts, warn_missing_fonts
from geosense.sim.map_error import MapErrorConfig
from geosense.sim.settings import load_config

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
    map_error: how the world differs from the map [on]; see :mod:`geosense.sim.map_error`.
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
    map_error: MapErrorConfig = field(default_factory=MapErrorConfig)

    def __post_init__(self) -> None:
        for name in ("random_height_m", "frontage_height_m", "letter_m", "plate_letter_m"):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise InputError(f"world {name} must be a range 0 < lo <= hi, got {(lo, hi)}")
        for name in (
            "level_height_m",
            "frontage_depth_m",
            "frontage_step_m",
            "max_sign_distance_m",
        ):
            if not getattr(self, name) > 0:
                raise InputError(f"world {name} must be > 0, got {getattr(self, name)}")
        for name in (
            "p_no_sign",
            "p_brand",
            "p_upper",
            "p_abbrev",
            "p_distractor",
            "p_house_number",
        ):
            if not 0 <= getattr(self, name) <= 1:
                raise InputError(f"world {name} must be in [0, 1], got {getattr(self, name)}")
        if self.sidewalk_m < 0 or self.pole_spacing_m < 0 or self.texture_cache < 1:
            raise InputError("world sidewalk_m and pole_spacing_m must be >= 0, texture_cache >= 1")

    @classmethod
    def presets(cls) -> dict[str, WorldConfig]:
        """``"as_map"``: the world is built exactly from the map (no map errors)."""
        return {"as_map": cls(map_error=map_error.OFF)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> WorldConfig:
        """Build from a dict (:func:`geosense.sim.settings.load_config`); unknown keys, wrong
        types and non-finite numbers are an :class:`InputError`."""
        return load_config(cls, d)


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
    base_m: NDArray[np.float64]
    blade: NDArray[np.bool_]
    unmapped: NDArray[np.bool_]
    map_index: NDArray[np.intp]
    map_only: NDArray[np.intp]
    jogged: NDArray[np.bool_]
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
        plain = self.pole[b] or self.blade[b]
        make = textures.pole_texture if plain else textures.facade_texture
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
        """Counts for logs and the dataset manifest (``signs``: physical shop-sign boards)."""
        dc = self.decals
        kinds = dc.kinds
        sign = kinds == "sign"
        return {
            "walls": len(self.p0),
            "buildings": int(np.sum(~self.blade)),
            "synthetic_buildings": int(self.synthetic.sum()),
            "poles": int(self.pole.sum()),
            "signs": len(np.unique(dc.board[sign])),
            "street_plates": int(np.sum(kinds == "plate")),
            "distractors": int(np.sum((kinds == "distractor") | (kinds == "house_number"))),
            "landmarks_without_sign": int(len(self.map) - len(set(dc.landmark_index) - {-1})),
            "walk_positions": len(self.walk_xy),
            "map_error": self.config.map_error.enabled,
            "unmapped_buildings": int(self.unmapped.sum()),
            "map_only_buildings": len(self.map_only),
            "corner_signs": len(np.unique(dc.board[sign & (dc.mount == "corner")])),
            "blade_signs": len(np.unique(dc.board[sign & (dc.mount == "blade")])),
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
    mount: NDArray[np.object_]
    board: NDArray[np.intp]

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
    """Extrude the buildings (as the world has them), add frontage blocks and posts, mount
    signs, street-name plates and distractors.

    Deterministic for ``(map, seed, config)``. ``progress`` shows a progress bar on stderr.
    With ``config.map_error.enabled=False`` the world is the map exactly (the same world, for
    the same seed, as before map errors existed).
    """
    import sys

    from tqdm import tqdm

    cfg = config or WorldConfig()
    sign_fonts()  # fail early and clearly when no font is installed
    warn_missing_fonts()
    bar = tqdm(total=4, desc="build world", unit="stage", file=sys.stderr, disable=not progress)
    rng = np.random.default_rng([seed, 4242])
    err_rng = np.random.default_rng([seed, 4545])  # map errors draw apart: "off" stays as it was
    bl = _buildings(m, cfg, rng, err_rng)
    prings, pheights = _poles(m, cfg, np.random.default_rng([seed, 4343]), bl.rings)
    bl = bl.extended(prings, pheights, kind="pole")
    bar.update(1)
    w = _extrude(m, cfg, seed, bl)
    bar.update(1)
    w.walk_xy = _walk_positions(m, bl.rings[: bl.n_ground], rng)
    bar.update(1)
    rows = _DecalRows(w)
    blades = _mount_landmark_signs(w, rows, rng, err_rng)
    _mount_wall_texts(w, rows, rng)
    _build_blades(w, rows, blades)
    w.decals = rows.finish()
    bar.update(1)
    bar.close()
    log.info("world: %s", w.info())
    return w


def _stable_seed(seed: int, key: str) -> int:
    h = hashlib.blake2b(f"{seed}/{key}".encode(), digest_size=8).digest()
    return int.from_bytes(h, "little") & 0x7FFF_FFFF_FFFF_FFFF


@dataclass(frozen=True)
class _Prisms:
    """Building prisms before extrusion: rings, heights and what each one is."""

    rings: list[NDArray[np.float64]]
    height_m: NDArray[np.float64]
    kind: NDArray[np.object_]  # "mapped" | "frontage" | "unmapped" | "pole" | "blade"
    map_index: NDArray[np.intp]
    base_m: NDArray[np.float64]
    map_only: NDArray[np.intp]
    jogged: NDArray[np.bool_]

    @property
    def n_ground(self) -> int:
        """Prisms standing on the ground (everything but blade boards)."""
        return int(np.sum(self.kind != "blade"))

    def extended(
        self,
        rings: list[NDArray[np.float64]],
        height_m: NDArray[np.float64],
        *,
        kind: str,
        base_m: NDArray[np.float64] | None = None,
    ) -> _Prisms:
        n = len(rings)
        kinds = np.empty(n, dtype=object)
        kinds[:] = kind
        return _Prisms(
            rings=self.rings + list(rings),
            height_m=np.concatenate([self.height_m, np.asarray(height_m, np.float64)]),
            kind=np.concatenate([self.kind, kinds]),
            map_index=np.r_[self.map_index, np.full(n, -1, np.intp)],
            base_m=np.r_[self.base_m, np.zeros(n) if base_m is None else base_m],
            map_only=self.map_only,
            jogged=np.r_[self.jogged, np.zeros(n, bool)],
        )


def _buildings(
    m: LandmarkMap, cfg: WorldConfig, rng: np.random.Generator, err_rng: np.random.Generator
) -> _Prisms:
    """The mapped buildings as the world has them, then frontage blocks, then (with map
    errors) the buildings the map lacks."""
    bd = m.buildings
    rings = [np.asarray(r, np.float64) for r in bd.rings]
    h = np.asarray(bd.height_m, np.float64).copy()
    lv = np.asarray(bd.levels, np.float64)
    h = np.where(np.isfinite(h) & (h > 2), h, lv * cfg.level_height_m)
    rnd = rng.uniform(*cfg.random_height_m, len(rings))
    h = np.where(np.isfinite(h) & (h > 2), h, rnd)
    err = cfg.map_error
    index = np.arange(len(rings), dtype=np.intp)
    map_only = np.zeros(0, np.intp)
    jogged = np.zeros(len(rings), bool)
    if err.enabled:
        wo = map_error.world_outlines(rings, m.streets.lines, err, err_rng)
        rings, index, map_only, jogged = wo.rings, wo.map_index, wo.map_only, wo.jogged
        h = h[index]
    kinds = np.empty(len(rings), dtype=object)
    kinds[:] = "mapped"
    out = _Prisms(rings, h, kinds, index, np.zeros(len(rings)), map_only, jogged)
    extra, eh = _frontage(m, cfg, rng)
    out = out.extended(extra, eh, kind="frontage")
    if err.enabled:
        n_new = round(err.p_world_only * len(bd))
        new, nh = map_error.unmapped_buildings(
            m.streets.lines, m.streets.width_m, out.rings, n_new, err, err_rng
        )
        out = out.extended(new, nh, kind="unmapped")
    return out


def _extrude(m: LandmarkMap, cfg: WorldConfig, seed: int, bl: _Prisms) -> World:
    """Walls of every prism, their street-facing flags and texture seeds: the world without
    walk positions and decals."""
    (p0, p1, normal, length, bidx, u0, first) = _walls(bl.rings)
    perim = np.array([float(np.sum(length[first[b] : first[b + 1]])) for b in range(len(bl.rings))])
    mid = (p0 + p1) / 2
    keys = [
        str(m.buildings.ids[i]) if i >= 0 else f"s{b}" for b, i in enumerate(bl.map_index.tolist())
    ]
    return World(
        map=m,
        config=cfg,
        seed=seed,
        p0=p0,
        p1=p1,
        normal=normal,
        length=length,
        building=bidx,
        u0=u0,
        street_facing=_street_facing(m, mid, normal),
        height_m=bl.height_m,
        perimeter_m=perim,
        synthetic=bl.kind == "frontage",
        pole=bl.kind == "pole",
        bseed=np.array([_stable_seed(seed, k) for k in keys], dtype=np.int64),
        first_wall=first,
        walk_xy=np.zeros((0, 2)),
        base_m=bl.base_m,
        blade=bl.kind == "blade",
        unmapped=bl.kind == "unmapped",
        map_index=bl.map_index,
        map_only=bl.map_only,
        jogged=bl.jogged,
        decals=_empty_decals(),
        wall_tree=cKDTree(mid if len(mid) else np.zeros((0, 2))),
        max_half_len=float(length.max() / 2) if len(length) else 0.0,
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
        np.zeros(0, object),
        np.zeros(0, np.intp),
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


_DECAL_COLUMNS = (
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
    "mount",
    "board",
)
_BLADE_GAP_M = 0.15
"""Gap between the facade and a blade board (the bracket)."""
_BLADE_THICKNESS_M = 0.06
_BLADE_MAX_M = 1.6
"""Longest blade board (out of the facade)."""


class _DecalRows:
    """The decal table being filled row by row, and the rectangles already taken per wall."""

    def __init__(self, w: World) -> None:
        self.w = w
        self.used: dict[int, list[tuple[float, float, float, float]]] = {}
        self.rows: dict[str, list[Any]] = {k: [] for k in _DECAL_COLUMNS}
        self.n_boards = 0
        self._styles: dict[int, tuple[float, float, float]] = {}

    def place(
        self, wall: int, centre_u: float, width: float, height: float, v0: float
    ) -> tuple[float, float, float, float] | None:
        """A free ``width x height`` rectangle ``(u0, u1, v0, v1)`` (wall-local metres) on
        ``wall`` near ``centre_u`` and height ``v0``, now taken; ``None`` when none fits."""
        w = self.w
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
                    for q in self.used.get(wall, [])
                ):
                    self.used.setdefault(wall, []).append(r)
                    return r
        return None

    def new_board(self) -> int:
        """A new physical board id."""
        self.n_boards += 1
        return self.n_boards - 1

    def add(
        self,
        wall: int,
        rect: tuple[float, float, float, float],
        letter: float,
        text: str,
        lid: str | None,
        li: int,
        kind: str,
        font: int,
        colours: tuple,
        *,
        mount: str = "facade",
        board: int | None = None,
    ) -> None:
        """One decal row; ``rect`` in wall-local metres (see :meth:`place`)."""
        w, rows = self.w, self.rows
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
        rows["mount"].append(mount)
        rows["board"].append(self.new_board() if board is None else board)

    def wall_rgb(self, wall: int) -> tuple[float, float, float]:
        """The base colour of the facade ``wall`` belongs to."""
        b = int(self.w.building[wall])
        if b not in self._styles:
            rng = np.random.default_rng(int(self.w.bseed[b]))
            self._styles[b] = textures.FacadeStyle.draw(rng).wall_rgb
        return self._styles[b]

    def finish(self) -> Decals:
        """The :class:`Decals` table (centres from the world's current walls)."""
        w, rows = self.w, self.rows
        wall = np.asarray(rows["wall"], np.intp)
        u0 = np.asarray(rows["u0"], np.float64)
        u1 = np.asarray(rows["u1"], np.float64)
        v0 = np.asarray(rows["v0"], np.float64)
        v1 = np.asarray(rows["v1"], np.float64)
        local = (u0 + u1) / 2 - w.u0[wall] if len(wall) else np.zeros(0)
        e = (w.p1[wall] - w.p0[wall]) / np.maximum(w.length[wall], 1e-9)[:, None]
        centre = w.p0[wall] + e * local[:, None] if len(wall) else np.zeros((0, 2))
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
            kinds=_objects(rows["kinds"]),
            font=np.asarray(rows["font"], np.intp),
            board_rgb=rows["board_rgb"],
            text_rgb=rows["text_rgb"],
            centre_xy=centre,
            centre_z=(v0 + v1) / 2,
            mount=_objects(rows["mount"]),
            board=np.asarray(rows["board"], np.intp),
        )


def _objects(values: list[Any]) -> NDArray[np.object_]:
    out = np.empty(len(values), dtype=object)
    out[:] = values
    return out


# ------------------------------------------------------------------------ landmark signs
@dataclass(frozen=True)
class _SignSite:
    """Where a landmark's board hangs: ``walls`` (the first decides the board's size) with
    the wall-local centre ``centre_u`` (m) and ``mount`` of each; ``blade_m`` the length of a
    blade board out of the first wall, or ``None`` for boards flat on the walls."""

    walls: list[int]
    centre_u: list[float]
    mount: list[str]
    blade_m: float | None = None


@dataclass(frozen=True)
class _BladePlan:
    """A blade board to build once every flat decal is placed."""

    wall: int
    centre_u: float
    v0: float
    length_m: float
    letter_m: float
    text: str
    landmark_id: str
    landmark_index: int
    font: int
    colours: tuple
    board: int


def _mount_landmark_signs(
    w: World, rows: _DecalRows, rng: np.random.Generator, err_rng: np.random.Generator
) -> list[_BladePlan]:
    """A board per landmark (shop signs, street-name plates) where the world hangs it;
    returns the blade boards still to be built."""
    m, cfg = w.map, w.config
    sign_walls = w.street_facing & ~w.pole[w.building]
    owners = _owner_buildings(w) if cfg.map_error.enabled else None
    nf = len(sign_fonts())
    blades: list[_BladePlan] = []
    for i in range(len(m)):
        if rng.random() < cfg.p_no_sign:
            continue
        site = _sign_site(w, i, sign_walls, owners, err_rng)
        if site is None:
            continue
        plate = bool(m.is_street[i])
        text = (
            str(m.names[i])
            if plate
            else sign_text(str(m.names[i]), tuple(m.texts[i]), str(m.kinds[i]), rng, cfg)
        )
        if not text.strip():
            continue
        font = sign_fonts().index(pick_font(int(rng.integers(nf)), text))
        lo, hi = cfg.plate_letter_m if plate else cfg.letter_m
        letter = float(rng.uniform(lo, hi))
        v0 = float(rng.uniform(2.4, 2.9)) if plate else float(rng.uniform(2.8, 4.2))
        first = site.walls[0]
        board = _fit_board(sign_fonts()[font], text, letter, lo, float(w.length[first]), plate)
        rect = None
        if site.blade_m is None:
            rect = rows.place(first, site.centre_u[0], board[1], board[2], v0)
            if rect is None:
                continue
        pal = PLATE_PALETTE if plate else BOARD_PALETTE
        colours = pal[int(rng.integers(len(pal)))]
        kind = "plate" if plate else "sign"
        if site.blade_m is not None:
            blades.append(
                _blade_plan(site, text, letter, v0, str(m.ids[i]), i, font, colours, rows)
            )
            continue
        board_id = rows.new_board()
        for k, wall in enumerate(site.walls):
            r = rect if k == 0 else rows.place(wall, site.centre_u[k], *board[1:], v0)
            if r is not None:
                rows.add(
                    wall,
                    r,
                    board[0],
                    text,
                    str(m.ids[i]),
                    i,
                    kind,
                    font,
                    _contrast(colours, rows.wall_rgb(wall)),
                    mount=site.mount[k],
                    board=board_id if k == 0 else None,
                )
    return blades


def _fit_board(
    font: Any, text: str, letter: float, min_letter: float, wall_m: float, plate: bool
) -> tuple[float, float, float]:
    """``(letter_m, width_m, height_m)`` of a flat board: letters shrunk (down to
    ``min_letter``) until the text fits the wall, the board at most the wall's length."""
    tw = textures.text_width_m(font, text, letter)
    pad = 0.8 * letter
    while tw + 2 * pad > wall_m - 0.3 and letter > min_letter + 1e-6:
        letter = max(min_letter, letter * 0.85)
        tw = textures.text_width_m(font, text, letter)
        pad = 0.8 * letter
    width = min(tw + 2 * pad, max(wall_m - 0.3, tw * 0.7 + 2 * pad))
    return letter, width, letter * (2.0 if plate else 1.9)


def _sign_site(
    w: World,
    i: int,
    sign_walls: NDArray[np.bool_],
    owners: NDArray[np.intp] | None,
    err_rng: np.random.Generator,
) -> _SignSite | None:
    """Where landmark ``i``'s board hangs. Without map errors (``owners is None``): on the
    street-facing wall within ``max_sign_distance_m`` nearest to the node, walls facing the
    map's ``facing_deg`` preferred, at the foot of the node. With them: see
    :mod:`geosense.sim.map_error` (the owner building's frontage, corner facades, blades,
    along-wall shift)."""
    m, cfg = w.map, w.config
    xy = m.xy[i]
    cand, limit = _owner_walls(w, owners, i, sign_walls), math.inf
    if cand is None:
        cand, limit = w.walls_near(xy, cfg.max_sign_distance_m), cfg.max_sign_distance_m
        cand = cand[sign_walls[cand] & (w.length[cand] > 1.5)] if len(cand) else cand
        if not len(cand):
            return None
    e = w.p1[cand] - w.p0[cand]
    s = np.clip(np.sum((xy - w.p0[cand]) * e, 1) / np.maximum(np.sum(e * e, 1), 1e-9), 0, 1)
    dist = np.hypot(*(w.p0[cand] + s[:, None] * e - xy).T)
    nb = bearing_deg([0, 0], w.normal[cand])
    mis = 1 - np.cos(np.radians(nb - m.facing_deg[i]))
    k = int(np.argmin(dist + 8.0 * mis))
    if dist[k] > limit:
        return None
    if owners is None:
        return _SignSite([int(cand[k])], [float(s[k] * w.length[cand[k]])], ["facade"])
    err = cfg.map_error
    picks, mounts = [k], ["facade"]
    if not m.is_street[i]:
        turn = np.abs(angle_diff_deg(nb, nb[k]))
        same = w.building[cand] == w.building[cand[k]]
        foot = w.p0[cand[k]] + s[k] * e[k]
        reach = shapely.distance(
            shapely.points(foot), shapely.linestrings(np.stack([w.p0[cand], w.p1[cand]], 1))
        )
        corner = same & (turn >= 45.0) & (w.length[cand] >= 3.0) & (reach <= err.corner_reach_m)
        other = np.flatnonzero(corner)
        if len(other):
            j = int(other[np.argmin(dist[other])])
            u = err_rng.random()
            if u < err.p_corner_secondary:
                picks, mounts = [j], ["corner"]
            elif u < err.p_corner_secondary + err.p_corner_both:
                picks, mounts = [k, j], ["facade", "corner"]
    centre = [
        float(s[p] * w.length[cand[p]] + err_rng.normal(0.0, err.sign_shift_sigma_m)) for p in picks
    ]
    blade = None
    if not m.is_street[i] and err_rng.random() < err.p_blade:
        blade = float(err_rng.uniform(*err.blade_width_m))
        picks, mounts, centre = picks[:1], ["blade"], centre[:1]
    return _SignSite([int(cand[p]) for p in picks], centre, mounts, blade)


def _owner_walls(
    w: World, owners: NDArray[np.intp] | None, i: int, sign_walls: NDArray[np.bool_]
) -> NDArray[np.intp] | None:
    """The street-facing walls of the building that holds landmark ``i``'s node, or
    ``None`` (no map errors, no such building, or it has no street-facing wall)."""
    if owners is None or owners[i] < 0:
        return None
    b = int(owners[i])
    walls = np.arange(w.first_wall[b], w.first_wall[b + 1], dtype=np.intp)
    walls = walls[sign_walls[walls] & (w.length[walls] > 1.5)]
    return walls if len(walls) else None


def _owner_buildings(w: World) -> NDArray[np.intp]:
    """``(N,)`` the world building built from the map building that contains (within 1 m)
    each landmark's node, or -1."""
    m = w.map
    owner = np.full(len(m), -1, np.intp)
    if not len(m) or not len(m.buildings):
        return owner
    world_of = np.full(len(m.buildings), -1, np.intp)
    built = np.flatnonzero(w.map_index >= 0)
    world_of[w.map_index[built]] = built
    pts = shapely.points(m.xy)
    li, bi = m.buildings.tree.query(pts, predicate="dwithin", distance=1.0)
    d = shapely.distance(pts[li], m.buildings.polygons[bi])
    order = np.argsort(-d, kind="stable")  # the nearest building is written last
    owner[li[order]] = world_of[bi[order]]
    return owner


def _blade_plan(
    site: _SignSite,
    text: str,
    letter: float,
    v0: float,
    lid: str,
    li: int,
    font: int,
    colours: tuple,
    rows: _DecalRows,
) -> _BladePlan:
    """A blade board of ``site.blade_m`` with ``text``: letters shrunk to fit its length."""
    per_letter = textures.text_width_m(sign_fonts()[font], text, 1.0) + 1.6
    # a long name gets a longer board (up to 1.6 m) before its letters go below 0.12 m
    length = min(max(float(site.blade_m or 0.0), 0.12 * per_letter + 0.1), _BLADE_MAX_M)
    letter = max(0.06, min(letter, (length - 0.1) / per_letter))
    board = colours[0] if colours[0] is not None else (245, 245, 240)
    ln = float(rows.w.length[site.walls[0]])
    centre = min(max(site.centre_u[0], 0.3), max(ln - 0.3, 0.3))
    return _BladePlan(
        site.walls[0], centre, v0, length, letter, text, lid, li, font, (board, colours[1]),
        rows.new_board(),
    )  # fmt: skip


def _build_blades(w: World, rows: _DecalRows, blades: list[_BladePlan]) -> None:
    """Add each blade board to ``w`` as a thin floating prism perpendicular to its facade,
    with the sign on both faces."""
    if not blades:
        return
    rings, heights, bases = [], [], []
    t = _BLADE_THICKNESS_M / 2
    for bp in blades:
        e = (w.p1[bp.wall] - w.p0[bp.wall]) / max(float(w.length[bp.wall]), 1e-9)
        n = w.normal[bp.wall]
        p = w.p0[bp.wall] + e * bp.centre_u
        a, b = p + n * _BLADE_GAP_M, p + n * (_BLADE_GAP_M + bp.length_m)
        rings.append(np.array([a - e * t, b - e * t, b + e * t, a + e * t, a - e * t]))
        heights.append(bp.v0 + max(1.9 * bp.letter_m, 0.3))
        bases.append(bp.v0)
    (p0, p1, normal, length, bidx, u0, first) = _walls(rings)
    n_walls, n_bld = len(w.p0), len(w.height_m)
    w.p0, w.p1 = np.concatenate([w.p0, p0]), np.concatenate([w.p1, p1])
    w.normal, w.length = np.concatenate([w.normal, normal]), np.concatenate([w.length, length])
    w.building = np.concatenate([w.building, bidx + n_bld])
    w.u0 = np.concatenate([w.u0, u0])
    w.street_facing = np.r_[w.street_facing, np.zeros(len(p0), bool)]
    w.first_wall = np.r_[w.first_wall[:-1], first + n_walls]
    nb = len(blades)
    w.height_m = np.r_[w.height_m, heights]
    w.base_m = np.r_[w.base_m, bases]
    w.perimeter_m = np.r_[w.perimeter_m, [2 * bp.length_m for bp in blades]]
    for name in ("synthetic", "pole", "unmapped", "jogged"):
        setattr(w, name, np.r_[getattr(w, name), np.zeros(nb, bool)])
    w.blade = np.r_[w.blade, np.ones(nb, bool)]
    w.map_index = np.r_[w.map_index, np.full(nb, -1, np.intp)]
    keys = [f"blade{n_bld + j}" for j in range(nb)]
    w.bseed = np.r_[w.bseed, np.array([_stable_seed(w.seed, k) for k in keys], np.int64)]
    w.wall_tree = cKDTree((w.p0 + w.p1) / 2)
    w.max_half_len = float(w.length.max() / 2)
    for j, bp in enumerate(blades):
        for face in range(w.first_wall[n_bld + j], w.first_wall[n_bld + j + 1]):
            rect = (0.02, float(w.length[face]) - 0.02, bp.v0, float(w.height_m[n_bld + j]))
            rows.add(
                int(face), rect, bp.letter_m, bp.text, bp.landmark_id, bp.landmark_index,
                "sign", bp.font, bp.colours, mount="blade", board=bp.board,
            )  # fmt: skip


# ------------------------------------------------------------------ distractors, numbers
@dataclass(frozen=True)
class _SmallText:
    """How a small text not in the map is painted: board width = text + ``pad`` letters,
    height ``rows`` letters, bottom height range ``v_m``, letter range ``letter_m``."""

    kind: str
    letter_m: tuple[float, float]
    pad: float
    rows: float
    v_m: tuple[float, float]


_HOUSE_NUMBER = _SmallText("house_number", (0.1, 0.2), 1.0, 1.8, (2.2, 2.6))
_DISTRACTOR = _SmallText("distractor", (0.1, 0.3), 1.2, 1.9, (1.0, 2.0))


def _mount_wall_texts(w: World, rows: _DecalRows, rng: np.random.Generator) -> None:
    """House numbers and distractor texts ("SALE", opening hours, ...) on street-facing
    walls longer than 4 m."""
    cfg = w.config
    nf = len(sign_fonts())
    fac = w.street_facing & ~w.pole[w.building]
    for wall in np.nonzero(fac & (w.length > 4.0))[0].tolist():
        if rng.random() < cfg.p_house_number:
            text = str(int(rng.integers(1, 120))) + ("a" if rng.random() < 0.1 else "")
            letter = float(rng.uniform(*_HOUSE_NUMBER.letter_m))
            font = int(rng.integers(nf))
            rect = _small_rect(w, rows, wall, text, letter, font, _HOUSE_NUMBER, rng)
            if rect is not None:
                colours = PLATE_PALETTE[int(rng.integers(2))]
                rows.add(wall, rect, letter, text, None, -1, "house_number", font, colours)
        if rng.random() < cfg.p_distractor:
            text = DISTRACTORS[int(rng.integers(len(DISTRACTORS)))]
            letter = float(rng.uniform(*_DISTRACTOR.letter_m))
            font = sign_fonts().index(pick_font(int(rng.integers(nf)), text))
            rect = _small_rect(w, rows, wall, text, letter, font, _DISTRACTOR, rng)
            if rect is not None:
                colours = BOARD_PALETTE[int(rng.integers(len(BOARD_PALETTE)))]
                colours = _contrast(colours, rows.wall_rgb(wall))
                rows.add(wall, rect, letter, text, None, -1, "distractor", font, colours)


def _small_rect(
    w: World,
    rows: _DecalRows,
    wall: int,
    text: str,
    letter: float,
    font: int,
    spec: _SmallText,
    rng: np.random.Generator,
) -> tuple[float, float, float, float] | None:
    """A free rectangle for a small text at a random place along ``wall`` (see ``spec``)."""
    ln = float(w.length[wall])
    tw = textures.text_width_m(sign_fonts()[font], text, letter)
    centre_u = float(rng.uniform(0.5, ln - 0.5))
    v0 = float(rng.uniform(*spec.v_m))
    return rows.place(wall, centre_u, tw + spec.pad * letter, spec.rows * letter, v0)

"""Tiled landmark maps: sign localization past one machine.

A city map fits in memory; a country or the planet does not, and one process should not have to
hold it. :func:`split_map` cuts a :class:`~geosense.maps.LandmarkMap` into square tiles of its
local frame, each a self-contained map folder (its own local frame, its landmarks, streets and
buildings) that any worker on any machine can load. Every tile carries a margin of
``max(range_m)`` around its core, so every sign readable from a point in the core is in the tile:
a pose is solved by one tile, never by stitching several.

A small *router* (the normalized words of every tile, a few MB for a large city) decides which
tiles can explain the words a user read, so a request touches only a handful of tiles::

    TILES/
      tiles.json            format, tile size, margin, source map, one entry per tile
      router.parquet        normalized word -> tile numbers
      t_<i>_<j>/            a map folder per tile (``geosense map info`` works on it)

``geosense map split MAP -o TILES`` writes it; :func:`geosense.signs.tiled.locate_tiled` routes,
solves the chosen tiles (each one an independent job that a worker pool or another machine can
run) and keeps the best answer. This module is the map layer only: it imports no localizer.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geosense.errors import InputError, MapError
from geosense.geo import LocalFrame
from geosense.maps import Buildings, LandmarkMap, Streets, project_many
from geosense.text import normalize_text

FORMAT = "geosense-tiles"
ROUTER_CELL_M = 150.0
"""Router resolution: words are indexed per 150 m cell, and a tile scores the largest number of
a request's words found within one 3 x 3 block of cells (450 m), i.e. words seen *together*."""
VERSION = 1


@dataclass(frozen=True)
class TileInfo:
    """One tile: grid cell ``(i, j)``, folder name, core bounds in the source frame (metres)."""

    i: int
    j: int
    name: str
    core_m: tuple[float, float, float, float]
    """``(x0, y0, x1, y1)`` of the tile's core in the source map's frame, metres."""
    center_lat: float
    center_lon: float
    n_landmarks: int


def _subset(
    m: LandmarkMap,
    frame: LocalFrame,
    keep_lm: NDArray[np.bool_],
    keep_st: NDArray[np.bool_],
    keep_bd: NDArray[np.bool_],
) -> LandmarkMap:
    """The part of ``m`` selected by the masks, re-expressed in ``frame``."""
    lm = np.flatnonzero(keep_lm)
    st = np.flatnonzero(keep_st)
    bd = np.flatnonzero(keep_bd)

    def reproject(arrays: list[NDArray[np.float64]]) -> list[NDArray[np.float64]]:
        lonlat = project_many(m.frame, arrays, to_local=False)
        return project_many(frame, lonlat, to_local=True)

    streets = Streets(
        ids=m.streets.ids[st],
        names=m.streets.names[st],
        highway=m.streets.highway[st],
        width_m=m.streets.width_m[st],
        lines=reproject([m.streets.lines[k] for k in st]),
    )
    buildings = Buildings(
        ids=m.buildings.ids[bd],
        rings=reproject([m.buildings.rings[k] for k in bd]),
        height_m=m.buildings.height_m[bd],
        levels=m.buildings.levels[bd],
    )
    kept_ids = {str(i) for i in m.ids[lm]}
    ar = np.asarray([str(i) in kept_ids for i in m.areas.ids], dtype=bool)
    ar = np.flatnonzero(ar) if len(ar) else np.zeros(0, np.intp)
    areas = Buildings(  # the outlines of the kept area landmarks
        ids=m.areas.ids[ar],
        rings=reproject([m.areas.rings[k] for k in ar]),
        height_m=m.areas.height_m[ar],
        levels=m.areas.levels[ar],
    )
    x, y = frame.to_xy(m.lat[lm], m.lon[lm])
    return LandmarkMap(
        frame=frame,
        ids=m.ids[lm],
        names=m.names[lm],
        texts=m.texts[lm],
        kinds=m.kinds[lm],
        is_street=m.is_street[lm],
        lat=m.lat[lm],
        lon=m.lon[lm],
        xy=np.stack([x, y], axis=1),
        facing_deg=m.facing_deg[lm],
        range_m=m.range_m[lm],
        streets=streets,
        buildings=buildings,
        meta={**m.meta, "tile_of": m.meta.get("source")},
        areas=areas,
    )


def default_margin_m(m: LandmarkMap) -> float:
    """``2 * max(range_m) + 10`` metres (see :func:`split_map`)."""
    return 2.0 * float(np.max(m.range_m)) + 10.0


def _bounds(arrays: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    """``(K, 4)`` bounding boxes ``x0, y0, x1, y1`` of ``K`` coordinate arrays."""
    if not arrays:
        return np.zeros((0, 4))
    return np.asarray([[*a.min(axis=0), *a.max(axis=0)] for a in arrays], dtype=np.float64)


def split_map(
    m: LandmarkMap, *, tile_m: float = 2000.0, margin_m: float | None = None
) -> list[tuple[TileInfo, LandmarkMap]]:
    """Cut ``m`` into square tiles of ``tile_m`` metres with an overlap margin.

    Parameters
    ----------
    tile_m:
        Side of a tile's core, metres (default 2 km).
    margin_m:
        Overlap around each core; default ``2 * max(range_m) + 10``: an observer who can read a
        landmark of the core stands within ``max(range_m)`` of it, and every other sign that
        observer can read is within ``max(range_m)`` again, so the landmark's own tile holds all
        of them.

    Returns only non-empty tiles, ordered by grid cell.
    """
    if not (math.isfinite(tile_m) and tile_m >= 100.0):
        raise InputError(f"tile size must be at least 100 m, got {tile_m}")
    if len(m) == 0:
        raise MapError("cannot split an empty map")
    margin = default_margin_m(m) if margin_m is None else float(margin_m)
    if not (math.isfinite(margin) and margin >= 0):
        raise InputError(f"margin must be a non-negative number of metres, got {margin_m}")
    origin = m.xy.min(axis=0)
    cell = np.floor((m.xy - origin) / tile_m).astype(np.int64)
    st_box = _bounds(m.streets.lines)
    bd_box = _bounds(m.buildings.rings)
    out: list[tuple[TileInfo, LandmarkMap]] = []
    for i, j in sorted({(int(a), int(b)) for a, b in cell}):
        x0, y0 = origin + np.array([i, j], dtype=np.float64) * tile_m
        x1, y1 = x0 + tile_m, y0 + tile_m
        lo, hi = np.array([x0 - margin, y0 - margin]), np.array([x1 + margin, y1 + margin])
        keep_lm = np.all((m.xy >= lo) & (m.xy < hi), axis=1)

        def overlaps(box: NDArray[np.float64], lo: NDArray = lo, hi: NDArray = hi) -> NDArray:
            if not len(box):
                return np.zeros(0, dtype=bool)
            return np.all((box[:, :2] <= hi) & (box[:, 2:] >= lo), axis=1)

        clat, clon = m.frame.to_latlon((x0 + x1) / 2, (y0 + y1) / 2)
        frame = LocalFrame(float(clat), float(clon))
        tile = _subset(m, frame, keep_lm, overlaps(st_box), overlaps(bd_box))
        info = TileInfo(
            i=i,
            j=j,
            name=f"t_{i}_{j}",
            core_m=(float(x0), float(y0), float(x1), float(y1)),
            center_lat=float(clat),
            center_lon=float(clon),
            n_landmarks=len(tile),
        )
        out.append((info, tile))
    return out


def _tokens(norm_texts: Iterable[str]) -> set[str]:
    """Full normalized texts and their words of two or more letters."""
    out: set[str] = set()
    for t in norm_texts:
        if t:
            out.add(t)
            out.update(w for w in t.split() if len(w) >= 2)
    return out


def write_tiles(
    m: LandmarkMap, out: str | Path, *, tile_m: float = 2000.0, margin_m: float | None = None
) -> Path:
    """Split ``m`` and write the tile folder atomically (see the module docstring)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from geosense.atomic import output_dir

    tiles = split_map(m, tile_m=tile_m, margin_m=margin_m)
    rows: dict[tuple[str, int, int, int], None] = {}
    cell = np.floor(m.xy / ROUTER_CELL_M).astype(np.int64)
    home = {  # landmark id -> the tile whose core holds it (overlap copies are not routed to)
        (i, j): k for k, (info, _) in enumerate(tiles) for i, j in [(info.i, info.j)]
    }
    origin = m.xy.min(axis=0)
    tile_of = np.floor((m.xy - origin) / tile_m).astype(np.int64)
    with output_dir(out, kind="map-tiles") as tmp:
        for info, tile in tiles:
            tile.save(tmp / info.name)
        for li in range(len(m)):
            k = home[(int(tile_of[li, 0]), int(tile_of[li, 1]))]
            for w in _tokens(m.norm[li]):
                rows[(w, k, int(cell[li, 0]), int(cell[li, 1]))] = None
        keys = sorted(rows)
        table = pa.table(
            {
                "word": [r[0] for r in keys],
                "tile": pa.array([r[1] for r in keys], pa.int32()),
                "cx": pa.array([r[2] for r in keys], pa.int32()),
                "cy": pa.array([r[3] for r in keys], pa.int32()),
            }
        )
        pq.write_table(table, tmp / "router.parquet")
        doc = {
            "format": FORMAT,
            "version": VERSION,
            "tile_m": tile_m,
            "margin_m": margin_m if margin_m is not None else default_margin_m(m),
            "source": m.meta.get("source"),
            "source_sha256": m.meta.get("source_sha256"),
            "tiles": [info.__dict__ for info, _ in tiles],
        }
        (tmp / "tiles.json").write_text(json.dumps(doc, indent=2, ensure_ascii=False), "utf-8")
    return Path(out)


@dataclass(frozen=True)
class TileSet:
    """A tile folder opened for routing: tile list + word router. Tiles load on demand."""

    path: Path
    tiles: tuple[TileInfo, ...]
    words: tuple[str, ...]
    """Distinct router words, sorted."""
    word_rows: tuple[NDArray[np.int64], ...]
    """Per word: ``(R, 3)`` rows of ``[tile, cell_x, cell_y]`` where it occurs."""

    @classmethod
    def load(cls, path: str | Path) -> TileSet:
        """Open ``path`` (written by :func:`write_tiles`); raises :class:`MapError`."""
        import pyarrow.parquet as pq

        path = Path(path)
        meta = path / "tiles.json"
        if not meta.is_file():
            raise MapError(f"not a geosense tile folder (no tiles.json): {path}")
        try:
            doc = json.loads(meta.read_text("utf-8"))
            if doc.get("format") != FORMAT or doc.get("version") != VERSION:
                raise MapError(f"unsupported tile folder format in {meta}")
            tiles = tuple(TileInfo(**{**t, "core_m": tuple(t["core_m"])}) for t in doc["tiles"])
            table = pq.read_table(path / "router.parquet")
            word = np.asarray(table.column("word").to_pylist(), dtype=object)
            cols = np.stack(
                [table.column(c).to_numpy().astype(np.int64) for c in ("tile", "cx", "cy")], axis=1
            )
        except MapError:
            raise
        except Exception as exc:
            raise MapError(f"cannot read tile folder {path}: {type(exc).__name__}: {exc}") from None
        starts = np.flatnonzero(np.r_[True, word[1:] != word[:-1]]) if len(word) else []
        bounds = [*list(starts), len(word)]
        return cls(
            path=path,
            tiles=tiles,
            words=tuple(word[b] for b in bounds[:-1]),
            word_rows=tuple(cols[a:b] for a, b in itertools.pairwise(bounds)),
        )

    def tile_map(self, k: int) -> LandmarkMap:
        """Load tile ``k`` (cached per process)."""
        return _load_tile(str(self.path / self.tiles[k].name))

    def route(
        self,
        texts: Sequence[str],
        *,
        max_tiles: int = 3,
        min_score: float = 75.0,
        near: tuple[float, float, float] | None = None,
        common_cells: int = 40,
    ) -> list[tuple[int, float]]:
        """``(tile, score)`` of the tiles that explain the most of ``texts`` *at one place*,
        best first.

        Each text is matched against the router's words (full names and their words, rapidfuzz
        ``ratio`` >= ``min_score``); it votes, with its best similarity, for every 3 x 3 block
        of router cells holding a match. A tile scores its best block: words read together must
        be found together, and exact reads outvote near misses. A single word of a longer text
        ("VOLKSBANK" of "Volksbank Freiburg") votes too, unless it is common (found in more than
        ``common_cells`` cells: "street", "avenue", "cafe" say nothing about where one is).
        ``near = (lat, lon, radius_m)`` keeps only tiles whose core lies within ``radius_m`` of
        a GPS fix.
        """
        from rapidfuzz import fuzz, process

        votes: dict[tuple[int, int, int], float] = {}
        for text in texts:
            q = normalize_text(text)
            if len(q) < 2:
                continue
            queries = {q, *(w for w in q.split() if len(w) >= 3)}
            best: dict[tuple[int, int, int], float] = {}
            for qq in queries:
                hits = process.extract(
                    qq, self.words, scorer=fuzz.ratio, score_cutoff=min_score, limit=32
                )
                for _, sim, w in hits:
                    rows = self.word_rows[w]
                    if qq != q and len(rows) > common_cells:
                        continue
                    for dx in (-1, 0, 1):
                        for dy in (-1, 0, 1):
                            for c in zip(rows[:, 0], rows[:, 1] + dx, rows[:, 2] + dy, strict=True):
                                if sim > best.get(c, 0.0):
                                    best[c] = sim
            for c, sim in best.items():
                votes[c] = votes.get(c, 0.0) + sim / 100.0
        score = np.zeros(len(self.tiles))
        for (t, _, _), v in votes.items():
            score[t] = max(score[t], v)
        ok = score > 0
        if near is not None:
            ok &= self._near(*near)
        order = sorted(np.flatnonzero(ok), key=lambda t: (-score[t], t))
        return [(int(t), float(score[t])) for t in order[:max_tiles]]

    def _near(self, lat: float, lon: float, radius_m: float) -> NDArray[np.bool_]:
        from geosense.geo import haversine_m

        c = np.asarray([[t.center_lat, t.center_lon] for t in self.tiles])
        half_diag = np.asarray([(t.core_m[2] - t.core_m[0]) / math.sqrt(2) for t in self.tiles])
        return haversine_m(lat, lon, c[:, 0], c[:, 1]) <= radius_m + half_diag


@lru_cache(maxsize=128)
def _load_tile(path: str) -> LandmarkMap:
    return LandmarkMap.load(path)


def load_tile(path: str | Path) -> LandmarkMap:
    """The tile map folder ``path`` (cached per process: a worker loads a tile once)."""
    return _load_tile(str(path))


def __getattr__(name: str) -> Any:
    """The sign localizer over a tile set moved to :mod:`geosense.signs.tiled`; the old name
    ``geosense.tiles.locate_tiled`` stays for one release (a map layer imports no localizer:
    the new module is looked up only when the old name is used)."""
    if name == "locate_tiled":
        import importlib
        import warnings

        warnings.warn(
            "geosense.tiles.locate_tiled moved to geosense.signs.tiled.locate_tiled; the old "
            "path goes in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        return importlib.import_module("geosense.signs.tiled").locate_tiled
    raise AttributeError(f"module 'geosense.tiles' has no attribute {name!r}")


__all__ = ["TileInfo", "TileSet", "load_tile", "split_map", "write_tiles"]

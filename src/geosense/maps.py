"""The landmark map: every named place a sign could show, plus streets and buildings.

A :class:`LandmarkMap` is columnar (structure of arrays) and lives on disk as a folder::

    MAP/
      meta.json            format version, source file + sha256, build date, frame origin, counts
      landmarks.parquet    GeoParquet, points (EPSG:4326)
      streets.parquet      GeoParquet, centre lines (EPSG:4326)
      buildings.parquet    GeoParquet, footprints (EPSG:4326)

Landmark columns (N landmarks):

============  ==========================  ===============================================
``ids``       (N,) str                    OSM id: ``node/123``, ``way/45``, ``relation/6``
``names``     (N,) str                    display text (the ``name`` tag)
``texts``     (N,) tuple[str, ...]        all texts a sign may show (name, brand, name:*, ...)
``norm``      (N,) tuple[str, ...]        the same, :func:`~geosense.text.normalize_text`-ed
``kinds``     (N,) str                    ``shop=bakery``, ``amenity=cafe``, ``highway=primary``
``is_street`` (N,) bool                   street-name sign (from a named highway)
``lat, lon``  (N,) float64 degrees
``xy``        (N, 2) float64 metres       local frame, x east / y north
``facing_deg``(N,) float64 degrees        compass direction the text faces (towards the street)
``range_m``   (N,) float64 metres         farthest distance the sign can be read from
============  ==========================  ===============================================
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geosense.errors import MapError
from geosense.geo import LocalFrame
from geosense.text import normalize_text

FORMAT_VERSION = 1
LAYERS = ("landmarks", "streets", "buildings")


@dataclass(frozen=True)
class Streets:
    """Street centre lines in the local frame.

    ``lines[i]`` is a ``(K_i, 2)`` float64 array of metres; ``width_m``, ``names``, ``highway``,
    ``ids`` are ``(S,)`` arrays.
    """

    ids: NDArray[np.object_]
    names: NDArray[np.object_]
    highway: NDArray[np.object_]
    width_m: NDArray[np.float64]
    lines: list[NDArray[np.float64]]

    def __len__(self) -> int:
        return len(self.ids)


@dataclass(frozen=True)
class Buildings:
    """Building footprints in the local frame.

    ``rings[i]`` is the ``(K_i, 2)`` float64 exterior ring in metres (closed: first == last);
    ``height_m`` and ``levels`` are ``(B,)`` float64 with NaN where OSM has no tag.
    """

    ids: NDArray[np.object_]
    rings: list[NDArray[np.float64]]
    height_m: NDArray[np.float64]
    levels: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.ids)

    @cached_property
    def polygons(self) -> NDArray[np.object_]:
        """``(B,)`` shapely Polygons in local metres."""
        import shapely

        return np.asarray([shapely.Polygon(r) for r in self.rings], dtype=object)

    @cached_property
    def tree(self) -> Any:
        """A shapely ``STRtree`` over :attr:`polygons` (built on first use)."""
        import shapely

        return shapely.STRtree(self.polygons)


@dataclass(frozen=True)
class LandmarkMap:
    """Columnar landmark map; see the module docstring for the columns."""

    frame: LocalFrame
    ids: NDArray[np.object_]
    names: NDArray[np.object_]
    texts: NDArray[np.object_]
    kinds: NDArray[np.object_]
    is_street: NDArray[np.bool_]
    lat: NDArray[np.float64]
    lon: NDArray[np.float64]
    xy: NDArray[np.float64]
    facing_deg: NDArray[np.float64]
    range_m: NDArray[np.float64]
    streets: Streets
    buildings: Buildings
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.ids)

    # ----------------------------------------------------------------- derived, built on demand
    @cached_property
    def norm(self) -> NDArray[np.object_]:
        """``(N,)`` tuples of normalized texts, aligned with :attr:`texts`."""
        out = np.empty(len(self), dtype=object)
        out[:] = [tuple(dict.fromkeys(normalize_text(t) for t in ts if t)) for ts in self.texts]
        return out

    @cached_property
    def kdtree(self) -> Any:
        """A ``scipy.spatial.cKDTree`` over :attr:`xy` (built on first use)."""
        from scipy.spatial import cKDTree

        return cKDTree(self.xy if len(self) else np.zeros((0, 2)))

    def near(self, xy: NDArray[np.float64], radius_m: float) -> NDArray[np.intp]:
        """Indices of landmarks within ``radius_m`` metres of the point ``xy`` (2,)."""
        return np.asarray(sorted(self.kdtree.query_ball_point(xy, radius_m)), dtype=np.intp)

    # ------------------------------------------------------------------------ construction
    @classmethod
    def from_arrays(
        cls,
        *,
        frame: LocalFrame,
        ids: list[str],
        names: list[str],
        xy: NDArray[np.float64],
        facing_deg: NDArray[np.float64],
        range_m: NDArray[np.float64],
        texts: list[tuple[str, ...]] | None = None,
        kinds: list[str] | None = None,
        is_street: NDArray[np.bool_] | None = None,
        streets: Streets | None = None,
        buildings: Buildings | None = None,
        meta: dict[str, Any] | None = None,
    ) -> LandmarkMap:
        """Build a map from plain arrays (synthetic maps in tests and benchmarks).

        ``xy`` is ``(N, 2)`` metres in ``frame``; lat/lon are derived from it.
        """
        n = len(ids)
        xy = np.asarray(xy, dtype=np.float64).reshape(n, 2)
        lat, lon = frame.to_latlon(xy[:, 0], xy[:, 1]) if n else (np.zeros(0), np.zeros(0))
        texts = texts if texts is not None else [(nm,) for nm in names]
        return cls(
            frame=frame,
            ids=_obj(ids),
            names=_obj(names),
            texts=_obj(texts),
            kinds=_obj(kinds if kinds is not None else ["unknown"] * n),
            is_street=np.zeros(n, bool) if is_street is None else np.asarray(is_street, bool),
            lat=np.asarray(lat, np.float64),
            lon=np.asarray(lon, np.float64),
            xy=xy,
            facing_deg=np.asarray(facing_deg, np.float64).reshape(n),
            range_m=np.asarray(range_m, np.float64).reshape(n),
            streets=streets or empty_streets(),
            buildings=buildings or empty_buildings(),
            meta=dict(meta or {}),
        )

    # ------------------------------------------------------------------------------- I/O
    def save(self, path: str | Path) -> Path:
        """Write the map folder atomically (temp folder, then rename). Returns ``path``."""
        from geosense.atomic import output_dir

        with output_dir(path) as tmp:
            _write_layers(self, tmp)
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> LandmarkMap:
        """Load a map folder written by :meth:`save` / ``geosense map build``.

        Raises
        ------
        MapError
            When the folder is missing, is not a geosense map, or a layer is unreadable.
        """
        path = Path(path)
        if not path.exists():
            raise MapError(f"map not found: {path}")
        meta_path = path / "meta.json"
        if not path.is_dir() or not meta_path.is_file():
            raise MapError(f"not a geosense map folder (no meta.json): {path}")
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
            if meta.get("format") != "geosense-map" or meta.get("version") != FORMAT_VERSION:
                raise MapError(f"unsupported map format in {meta_path}")
            return _read_layers(path, meta)
        except MapError:
            raise
        except Exception as exc:  # corrupt parquet, bad JSON, missing columns
            raise MapError(f"cannot read map {path}: {type(exc).__name__}: {exc}") from None

    def info(self) -> dict[str, Any]:
        """Counts, bounding box and provenance (the ``map info --json`` document)."""
        if len(self):
            bbox = [
                float(self.lon.min()),
                float(self.lat.min()),
                float(self.lon.max()),
                float(self.lat.max()),
            ]
        else:
            bbox = self.meta.get("bbox")
        return {
            "landmarks": len(self),
            "streets": len(self.streets),
            "buildings": len(self.buildings),
            "street_signs": int(self.is_street.sum()),
            "bbox": bbox,
            "source": self.meta.get("source"),
            "source_sha256": self.meta.get("source_sha256"),
            "built_at": self.meta.get("built_at"),
            "geosense_version": self.meta.get("geosense_version"),
            "origin": [self.frame.lat0, self.frame.lon0],
        }


def _obj(values: Any) -> NDArray[np.object_]:
    out = np.empty(len(values), dtype=object)
    out[:] = list(values)
    return out


def project_many(
    frame: LocalFrame, arrays: list[NDArray[np.float64]], *, to_local: bool
) -> list[NDArray[np.float64]]:
    """Project many ``(K_i, 2)`` arrays in one pyproj call.

    ``to_local=True``: ``[lon, lat]`` degrees -> ``[x, y]`` metres; ``False``: the reverse.
    """
    if not arrays:
        return []
    allc = np.concatenate(arrays, axis=0)
    if to_local:
        out = frame.xy(allc[:, 1], allc[:, 0])
    else:
        lat, lon = frame.to_latlon(allc[:, 0], allc[:, 1])
        out = np.stack([lon, lat], axis=1)
    return np.split(out, np.cumsum([len(a) for a in arrays])[:-1])


def empty_streets() -> Streets:
    return Streets(_obj([]), _obj([]), _obj([]), np.zeros(0), [])


def empty_buildings() -> Buildings:
    return Buildings(_obj([]), [], np.zeros(0), np.zeros(0))


def _write_layers(m: LandmarkMap, folder: Path) -> None:
    import geopandas as gpd
    import shapely

    f = m.frame
    lm = gpd.GeoDataFrame(
        {
            "osm_id": list(m.ids),
            "name": list(m.names),
            "texts": [list(t) for t in m.texts],
            "kind": list(m.kinds),
            "is_street": m.is_street,
            "x_m": m.xy[:, 0],
            "y_m": m.xy[:, 1],
            "facing_deg": m.facing_deg,
            "range_m": m.range_m,
        },
        geometry=shapely.points(m.lon, m.lat) if len(m) else [],
        crs="EPSG:4326",
    )
    lm.to_parquet(folder / "landmarks.parquet")

    st = gpd.GeoDataFrame(
        {
            "osm_id": list(m.streets.ids),
            "name": list(m.streets.names),
            "highway": list(m.streets.highway),
            "width_m": m.streets.width_m,
        },
        geometry=[shapely.LineString(a) for a in project_many(f, m.streets.lines, to_local=False)],
        crs="EPSG:4326",
    )
    st.to_parquet(folder / "streets.parquet")
    bd = gpd.GeoDataFrame(
        {
            "osm_id": list(m.buildings.ids),
            "height_m": m.buildings.height_m,
            "levels": m.buildings.levels,
        },
        geometry=[shapely.Polygon(r) for r in project_many(f, m.buildings.rings, to_local=False)],
        crs="EPSG:4326",
    )
    bd.to_parquet(folder / "buildings.parquet")
    meta = dict(m.meta)
    meta.update(
        format="geosense-map",
        version=FORMAT_VERSION,
        origin={"lat": f.lat0, "lon": f.lon0, "max_extent_m": f.max_extent_m},
        counts={"landmarks": len(m), "streets": len(m.streets), "buildings": len(m.buildings)},
    )
    if len(m):
        meta["bbox"] = m.info()["bbox"]
    (folder / "meta.json").write_text(json.dumps(meta, indent=2, ensure_ascii=False), "utf-8")


def _split_coords(frame: LocalFrame, geoms: Any) -> list[NDArray[np.float64]]:
    """Coordinates of each geometry as local ``(K_i, 2)`` metres (one projection call)."""
    import shapely

    if len(geoms) == 0:
        return []
    coords, index = shapely.get_coordinates(geoms, return_index=True)
    counts = np.bincount(index, minlength=len(geoms))
    xy = frame.xy(coords[:, 1], coords[:, 0])
    return np.split(xy, np.cumsum(counts)[:-1])


def _read_layers(path: Path, meta: dict[str, Any]) -> LandmarkMap:
    import geopandas as gpd
    import shapely

    o = meta["origin"]
    frame = LocalFrame(float(o["lat"]), float(o["lon"]), float(o.get("max_extent_m", 200_000.0)))
    lm = gpd.read_parquet(path / "landmarks.parquet")
    st = gpd.read_parquet(path / "streets.parquet")
    bd = gpd.read_parquet(path / "buildings.parquet")

    streets = Streets(
        ids=_obj(st["osm_id"]),
        names=_obj(st["name"]),
        highway=_obj(st["highway"]),
        width_m=st["width_m"].to_numpy(np.float64),
        lines=_split_coords(frame, st.geometry.values),
    )
    buildings = Buildings(
        ids=_obj(bd["osm_id"]),
        rings=_split_coords(frame, shapely.get_exterior_ring(bd.geometry.values)),
        height_m=bd["height_m"].to_numpy(np.float64),
        levels=bd["levels"].to_numpy(np.float64),
    )
    pts = shapely.get_coordinates(lm.geometry.values) if len(lm) else np.zeros((0, 2))
    return LandmarkMap(
        frame=frame,
        ids=_obj(lm["osm_id"]),
        names=_obj(lm["name"]),
        texts=_obj([tuple(t) for t in lm["texts"]]),
        kinds=_obj(lm["kind"]),
        is_street=lm["is_street"].to_numpy(bool),
        lat=pts[:, 1].astype(np.float64),
        lon=pts[:, 0].astype(np.float64),
        xy=np.stack([lm["x_m"].to_numpy(np.float64), lm["y_m"].to_numpy(np.float64)], axis=1),
        facing_deg=lm["facing_deg"].to_numpy(np.float64),
        range_m=lm["range_m"].to_numpy(np.float64),
        streets=streets,
        buildings=buildings,
        meta=meta,
    )

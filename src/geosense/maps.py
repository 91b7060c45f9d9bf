"""The landmark map: every named place a sign could show, plus streets and buildings.

A :class:`LandmarkMap` is columnar (structure of arrays) and lives on disk as a folder::

    MAP/
      meta.json            format version, source file + sha256, build date, frame origin, counts
      landmarks.parquet    GeoParquet, points (EPSG:4326)
      streets.parquet      GeoParquet, centre lines (EPSG:4326)
      buildings.parquet    GeoParquet, footprints (EPSG:4326)
      areas.parquet        GeoParquet, outlines of area landmarks that are no building
                           (optional: maps built before it have none; issue 14)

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
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geosense.errors import InputError, MapError
from geosense.geo import MAX_EXTENT_M, LocalFrame
from geosense.text import normalize_text

FORMAT = "geosense-map"
FORMAT_VERSION = 1
LAYERS = ("landmarks", "streets", "buildings")
MAP_KIND = "landmark-map"
"""Output kind of a map folder (:mod:`geosense.atomic`): ``-o`` replaces only another map."""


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
    areas: Buildings = field(default_factory=lambda: empty_buildings())
    """Outlines of the area landmarks (ways, relations) that are not a building of
    :attr:`buildings` (a park, a square, a campus), keyed by the landmark's OSM id; empty for
    maps built before the layer existed (then only buildings give landmarks an outline,
    :mod:`geosense.signs.outlines`)."""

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
        areas: Buildings | None = None,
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
            ids=object_array(ids),
            names=object_array(names),
            texts=object_array(texts),
            kinds=object_array(kinds if kinds is not None else ["unknown"] * n),
            is_street=np.zeros(n, bool) if is_street is None else np.asarray(is_street, bool),
            lat=np.asarray(lat, np.float64),
            lon=np.asarray(lon, np.float64),
            xy=xy,
            facing_deg=np.asarray(facing_deg, np.float64).reshape(n),
            range_m=np.asarray(range_m, np.float64).reshape(n),
            streets=streets or empty_streets(),
            buildings=buildings or empty_buildings(),
            meta=dict(meta or {}),
            areas=areas or empty_buildings(),
        )

    # ------------------------------------------------------------------------------- I/O
    def save(self, path: str | Path) -> Path:
        """Write the map folder atomically (temp folder, then rename). Returns ``path``.

        Raises
        ------
        InputError
            When ``path`` exists and is not a map folder (see :func:`geosense.atomic.output_dir`)
            or cannot be written.
        """
        from geosense.atomic import output_dir

        with output_dir(path, kind=MAP_KIND) as tmp:
            self.write_folder(tmp)
        return Path(path)

    def write_folder(self, folder: str | Path) -> None:
        """Write the layers and ``meta.json`` into the existing folder ``folder`` (not atomic by
        itself: :meth:`save` and :func:`geosense.osm.build.write_map` call it inside an atomic
        output folder)."""
        _write_layers(self, Path(folder))

    @classmethod
    def load(cls, path: str | Path) -> LandmarkMap:
        """Load a map folder written by :meth:`save` / ``geosense map build``.

        Raises
        ------
        MapError
            When the folder is missing, is not a geosense map, or ``meta.json`` or a layer is
            unreadable or holds values a map cannot have (non-finite coordinates, missing
            columns); the message names the file.
        """
        path = Path(path)
        meta = read_meta(path)
        return _read_layers(path, meta)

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


def object_array(values: Any) -> NDArray[np.object_]:
    """A 1-D numpy object array of ``values`` (strings, tuples), never a 2-D one.

    >>> object_array([("a", "b"), ("c",)]).shape
    (2,)
    """
    out = np.empty(len(values), dtype=object)
    out[:] = list(values)
    return out


_obj = object_array  # deprecated private name, kept for one release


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
    return Streets(object_array([]), object_array([]), object_array([]), np.zeros(0), [])


def empty_buildings() -> Buildings:
    return Buildings(object_array([]), [], np.zeros(0), np.zeros(0))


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
    ar = gpd.GeoDataFrame(
        {"osm_id": list(m.areas.ids)},
        geometry=[shapely.Polygon(r) for r in project_many(f, m.areas.rings, to_local=False)],
        crs="EPSG:4326",
    )
    ar.to_parquet(folder / "areas.parquet")
    meta = dict(m.meta)
    meta.update(
        format=FORMAT,
        version=FORMAT_VERSION,
        origin={"lat": f.lat0, "lon": f.lon0, "max_extent_m": f.max_extent_m},
        counts={
            "landmarks": len(m),
            "streets": len(m.streets),
            "buildings": len(m.buildings),
            "areas": len(m.areas),
        },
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


# ------------------------------------------------------------------------------- reading
def _finite(value: Any) -> bool:
    if not isinstance(value, int | float) or isinstance(value, bool):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer of hundreds of digits
        return False


def read_meta(path: str | Path) -> dict[str, Any]:
    """The checked ``meta.json`` of the map folder ``path``.

    Checks what loading relies on: a JSON object of format ``geosense-map`` and a supported
    version, an ``origin`` with finite ``lat`` in [-85, 85] and ``lon`` in [-180, 180] (and a
    positive ``max_extent_m`` when given), and a ``bbox`` of four finite numbers when given.

    Raises
    ------
    MapError
        One line naming the folder or file and what is wrong with it.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     _ = Path(d, "meta.json").write_text('{"format": "geosense-map", "version": 1, '
    ...                                         '"origin": {"lat": NaN, "lon": 0}}')
    ...     try:
    ...         read_meta(d)
    ...     except MapError as exc:
    ...         print(str(exc).replace(d, "MAP"))
    MAP/meta.json: origin.lat must be a finite number in [-85, 85], got nan
    """
    path = Path(path)
    if not path.exists():
        raise MapError(f"map not found: {path}")
    meta_path = path / "meta.json"
    if not path.is_dir() or not meta_path.is_file():
        if (path / "tiles.json").is_file():
            raise MapError(f"{path} is a map tile set (from `geosense map split`), not a map")
        raise MapError(f"not a geosense map folder (no meta.json): {path}")
    try:
        raw = meta_path.read_bytes()
    except OSError as exc:
        reason = (exc.strerror or "unreadable").lower()
        raise MapError(f"cannot read {meta_path}: {reason}") from None
    try:
        meta = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise MapError(f"{meta_path} is not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise MapError(f"{meta_path} is not valid JSON (line {exc.lineno})") from None
    except RecursionError:
        raise MapError(f"{meta_path} is nested too deeply to be a map's metadata") from None
    if not isinstance(meta, dict):
        raise MapError(f"{meta_path} must hold a JSON object, got {type(meta).__name__}")
    if meta.get("format") != FORMAT:
        raise MapError(f"{meta_path} is not a geosense map (format {_short(meta.get('format'))})")
    if meta.get("version") != FORMAT_VERSION or isinstance(meta.get("version"), bool):
        raise MapError(
            f"{meta_path}: unsupported map version {_short(meta.get('version'))} "
            f"(this geosense reads version {FORMAT_VERSION}; rebuild the map)"
        )
    origin = meta.get("origin")
    if not isinstance(origin, dict):
        raise MapError(f"{meta_path}: origin must be an object with lat and lon")
    for key, lim in (("lat", 85.0), ("lon", 180.0)):
        v = origin.get(key)
        if not (_finite(v) and abs(v) <= lim):
            raise MapError(
                f"{meta_path}: origin.{key} must be a finite number in [-{lim:g}, {lim:g}], "
                f"got {_short(v)}"
            )
    ext = origin.get("max_extent_m", MAX_EXTENT_M)
    if not (_finite(ext) and ext > 0):
        raise MapError(f"{meta_path}: origin.max_extent_m must be a positive number")
    bbox = meta.get("bbox")
    if bbox is not None and not (
        isinstance(bbox, list) and len(bbox) == 4 and all(_finite(v) for v in bbox)
    ):
        raise MapError(f"{meta_path}: bbox must be a list of four finite numbers")
    return meta


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _read_layer(path: Path, layer: str, columns: tuple[str, ...], geom: tuple[str, ...]) -> Any:
    """One GeoParquet layer with its columns and geometry types checked."""
    import geopandas as gpd

    f = path / f"{layer}.parquet"
    if not f.is_file():
        raise MapError(f"map {path} has no {layer} layer ({f.name} is missing)")
    try:
        df = gpd.read_parquet(f)
    except Exception:  # pyarrow / geopandas raise many types for a corrupt or foreign file
        raise MapError(f"{f} is not a readable GeoParquet layer") from None
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise MapError(f"{f}: missing column(s) {', '.join(missing)}")
    types = set(df.geometry.geom_type.dropna()) if len(df) else set()
    if df.geometry.isna().any() or not types <= set(geom):
        raise MapError(f"{f}: geometries must be {' or '.join(geom)}")
    return df


def _numbers(f: Path, df: Any, column: str, *, finite: bool = True) -> NDArray[np.float64]:
    try:
        v = df[column].to_numpy(np.float64)
    except (TypeError, ValueError):
        raise MapError(f"{f}: column {column} must hold numbers") from None
    if finite and not np.all(np.isfinite(v)):
        raise MapError(f"{f}: column {column} has {int((~np.isfinite(v)).sum())} non-finite values")
    return v


def _strings(f: Path, df: Any, column: str) -> NDArray[np.object_]:
    values = list(df[column])
    if not all(isinstance(v, str) for v in values):
        raise MapError(f"{f}: column {column} must hold text")
    return object_array(values)


def _coords(f: Path, frame: LocalFrame, geoms: Any) -> list[NDArray[np.float64]]:
    """Local ``(K_i, 2)`` metres of each geometry, checked to be finite and inside the frame."""
    import shapely

    if len(geoms) == 0:
        return []
    coords = shapely.get_coordinates(geoms)
    if not np.all(np.isfinite(coords)):
        bad = int((~np.isfinite(coords).all(axis=1)).sum())
        raise MapError(f"{f}: {bad} non-finite coordinates")
    try:
        return _split_coords(frame, geoms)
    except InputError as exc:  # outside [-90, 90] x [-180, 180] or far from the frame origin
        raise MapError(f"{f}: {exc}") from None


def _read_layers(path: Path, meta: dict[str, Any]) -> LandmarkMap:
    import shapely

    o = meta["origin"]
    frame = LocalFrame(float(o["lat"]), float(o["lon"]), float(o.get("max_extent_m", MAX_EXTENT_M)))
    lm = _read_layer(path, "landmarks", _LANDMARK_COLUMNS, ("Point",))
    st = _read_layer(path, "streets", ("osm_id", "name", "highway", "width_m"), ("LineString",))
    bd = _read_layer(path, "buildings", ("osm_id", "height_m", "levels"), ("Polygon",))
    fl, fs, fb = (path / f"{k}.parquet" for k in LAYERS)

    streets = Streets(
        ids=_strings(fs, st, "osm_id"),
        names=_strings(fs, st, "name"),
        highway=_strings(fs, st, "highway"),
        width_m=_numbers(fs, st, "width_m"),
        lines=_coords(fs, frame, st.geometry.values),
    )
    rings = shapely.get_exterior_ring(bd.geometry.values) if len(bd) else bd.geometry.values
    buildings = Buildings(
        ids=_strings(fb, bd, "osm_id"),
        rings=_coords(fb, frame, rings),
        height_m=_numbers(fb, bd, "height_m", finite=False),
        levels=_numbers(fb, bd, "levels", finite=False),
    )
    areas = empty_buildings()
    fa = path / "areas.parquet"
    if fa.is_file():  # optional (issue 14): older maps have none
        ar = _read_layer(path, "areas", ("osm_id",), ("Polygon",))
        ar_rings = shapely.get_exterior_ring(ar.geometry.values) if len(ar) else ar.geometry.values
        ids = _strings(fa, ar, "osm_id")
        nan = np.full(len(ids), np.nan)
        areas = Buildings(ids=ids, rings=_coords(fa, frame, ar_rings), height_m=nan, levels=nan)
    pts = shapely.get_coordinates(lm.geometry.values) if len(lm) else np.zeros((0, 2))
    _coords(fl, frame, lm.geometry.values)  # finite and inside the frame
    texts = list(lm["texts"])
    if not all(_is_text_list(t) for t in texts):
        raise MapError(f"{fl}: column texts must hold lists of text")
    is_street = list(lm["is_street"])
    if not all(isinstance(v, bool | np.bool_) for v in is_street):
        raise MapError(f"{fl}: column is_street must hold true/false")
    return LandmarkMap(
        frame=frame,
        ids=_strings(fl, lm, "osm_id"),
        names=_strings(fl, lm, "name"),
        texts=object_array([tuple(t) for t in texts]),
        kinds=_strings(fl, lm, "kind"),
        is_street=np.asarray(is_street, dtype=bool),
        lat=pts[:, 1].astype(np.float64),
        lon=pts[:, 0].astype(np.float64),
        xy=np.stack([_numbers(fl, lm, "x_m"), _numbers(fl, lm, "y_m")], axis=1),
        facing_deg=_numbers(fl, lm, "facing_deg"),
        range_m=_numbers(fl, lm, "range_m"),
        streets=streets,
        buildings=buildings,
        meta=meta,
        areas=areas,
    )


_LANDMARK_COLUMNS = (
    "osm_id", "name", "texts", "kind", "is_street", "x_m", "y_m", "facing_deg", "range_m",
)  # fmt: skip


def _is_text_list(value: Any) -> bool:
    if isinstance(value, str) or not hasattr(value, "__iter__"):
        return False
    return all(isinstance(t, str) for t in value)

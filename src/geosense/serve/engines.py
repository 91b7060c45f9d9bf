"""The server's one doorway into the geosense library.

Every name the server takes from the library is imported in this module and nowhere else in
``geosense.serve``: the routes call :class:`MapEngine` and :class:`PhotoEngine`, and the JSON
they answer comes from the library's own result types through :func:`estimate_document`,
:func:`images_document` and :func:`photo_document` (the same documents ``geosense signs locate
--json`` / ``--geojson`` and ``geosense photos locate --json`` print).

Heavy parts of the library (the sign engine, text spotting, pycolmap) are imported inside the
functions that use them, so importing this module stays cheap; the server imports them once at
start when it opens its maps and indexes.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from geosense._version import __version__
from geosense.config import load as load_config
from geosense.config import load_file as load_config_file
from geosense.config import settings as parse_settings
from geosense.config import to_dict as config_dict
from geosense.errors import GeosenseError, InputError, MapError, PhotoIndexError
from geosense.imagefile import check_image_file

log = logging.getLogger(__name__)

__all__ = [
    "GeosenseError",
    "InputError",
    "MapEngine",
    "MapError",
    "PhotoEngine",
    "PhotoIndexError",
    "__version__",
    "check_gps",
    "check_image_file",
    "config_dict",
    "estimate_document",
    "images_document",
    "load_config",
    "load_config_file",
    "parse_settings",
    "photo_document",
    "probe_index",
    "probe_map",
]

Format = Literal["json", "geojson", "both"]
LAYERS = ("buildings", "streets", "landmarks")
"""Feature layers of ``GET /v1/maps/{name}/features``."""
COORD_DIGITS = 7
"""Decimal places of the map geometry the page draws (1e-7 degrees is about 1 cm)."""


# --------------------------------------------------------------------------- result documents
def _finite(obj: Any) -> Any:
    """``obj`` with non-finite floats as None (JSON has no NaN)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


def json_bytes(obj: Any) -> bytes:
    """UTF-8 JSON; a non-finite float (which JSON cannot carry) becomes null."""
    try:
        text = json.dumps(obj, ensure_ascii=False, allow_nan=False)
    except ValueError:
        log.warning("answer held a non-finite number; sent as null")
        text = json.dumps(_finite(obj), ensure_ascii=False, allow_nan=False)
    return text.encode("utf-8")


def estimate_document(estimate: Any, fmt: Format) -> dict[str, Any]:
    """A sign estimate as ``signs locate --json`` (``"json"``), ``--geojson`` (``"geojson"``) or
    both in one envelope (``"both"``: ``{"estimate": ..., "geojson": ...}``, for the page)."""
    if fmt == "json":
        return estimate.to_dict()
    if fmt == "geojson":
        return estimate.to_geojson()
    return {"estimate": estimate.to_dict(), "geojson": estimate.to_geojson()}


def solve_signs(
    engine: MapEngine, doc: dict[str, Any], seed: int | None, fmt: Format
) -> tuple[bytes, float, float]:
    """One ``POST /v1/signs/locate``: the answer's bytes and when the solve started and ended
    (``time.perf_counter``, a clock shared by the server's processes on Linux)."""
    started = time.perf_counter()
    body = json_bytes(estimate_document(engine.locate(doc, seed=seed), fmt))
    return body, started, time.perf_counter()


def images_document(result: Any, fmt: Format) -> dict[str, Any]:
    """A photos-of-signs result as ``signs locate --image ... --json`` (the estimate plus the
    words read in each photo); ``"geojson"``: the estimate's GeoJSON; ``"both"``: both."""
    if fmt == "json":
        return result.to_dict()
    if fmt == "geojson":
        return result.estimate.to_geojson()
    return {"estimate": result.to_dict(), "geojson": result.estimate.to_geojson()}


def photo_document(context: Any) -> dict[str, Any]:
    """A photo-geotagging result as ``photos locate --json``."""
    return context.to_dict()


# ------------------------------------------------------------------------------ map features
@dataclass(frozen=True)
class FeatureIndex:
    """The map's own geometry as pre-serialized GeoJSON features, with their boxes.

    ``boxes[layer]`` is ``(N, 4)`` float64 ``[min_lon, min_lat, max_lon, max_lat]`` degrees,
    aligned with ``features[layer]`` (each a JSON text of one GeoJSON Feature).
    """

    features: dict[str, list[str]]
    boxes: dict[str, NDArray[np.float64]]
    bbox: tuple[float, float, float, float] | None

    def count(self) -> dict[str, int]:
        return {k: len(v) for k, v in self.features.items()}

    def select(self, bbox: Sequence[float], layers: Sequence[str]) -> dict[str, list[int]]:
        """Indices per layer of the features whose box intersects ``bbox``
        ``(min_lon, min_lat, max_lon, max_lat)``."""
        x0, y0, x1, y1 = bbox
        out = {}
        for layer in layers:
            b = self.boxes[layer]
            hit = (b[:, 0] <= x1) & (b[:, 2] >= x0) & (b[:, 1] <= y1) & (b[:, 3] >= y0)
            out[layer] = np.flatnonzero(hit).tolist()
        return out


def _num_or_none(v: Any) -> float | None:
    f = float(v)
    return f if math.isfinite(f) else None


def _round(a: NDArray[np.float64]) -> list[Any]:
    return np.round(a, COORD_DIGITS).tolist()


def _lonlat(frame: Any, arrays: list[NDArray[np.float64]]) -> list[NDArray[np.float64]]:
    """Local ``(K_i, 2)`` metre arrays -> ``(K_i, 2)`` ``[lon, lat]`` degrees, one projection."""
    if not arrays:
        return []
    allxy = np.concatenate(arrays, axis=0)
    lat, lon = frame.to_latlon(allxy[:, 0], allxy[:, 1])
    out = np.stack([lon, lat], axis=1)
    return np.split(out, np.cumsum([len(a) for a in arrays])[:-1])


def _map_features(m: Any, seen: set[tuple[Any, ...]]) -> dict[str, list[tuple[str, list[float]]]]:
    """(feature JSON, box) per layer of one landmark map, skipping features already in
    ``seen`` (the same layer, OSM id and box: the copy of a feature in a neighbouring tile)."""
    out: dict[str, list[tuple[str, list[float]]]] = {k: [] for k in LAYERS}

    def add(layer: str, fid: str, geom: dict[str, Any], props: dict[str, Any], box: Any) -> None:
        key = (layer, fid, *np.round(box, 6).tolist())
        if key in seen:
            return
        seen.add(key)
        feat = {"type": "Feature", "id": fid, "geometry": geom, "properties": props}
        out[layer].append((json.dumps(feat, ensure_ascii=False, allow_nan=False), box))

    b = m.buildings
    for i, ring in enumerate(_lonlat(m.frame, list(b.rings))):
        if len(ring) < 4:
            continue
        props = {
            "layer": "building",
            "id": str(b.ids[i]),
            "height_m": _num_or_none(b.height_m[i]),
            "levels": _num_or_none(b.levels[i]),
        }
        box = [*ring.min(axis=0).tolist(), *ring.max(axis=0).tolist()]
        add(
            "buildings",
            str(b.ids[i]),
            {"type": "Polygon", "coordinates": [_round(ring)]},
            props,
            box,
        )
    s = m.streets
    for i, line in enumerate(_lonlat(m.frame, list(s.lines))):
        if len(line) < 2:
            continue
        props = {
            "layer": "street",
            "id": str(s.ids[i]),
            "name": str(s.names[i]) if s.names[i] is not None else None,
            "highway": str(s.highway[i]) if s.highway[i] is not None else None,
        }
        box = [*line.min(axis=0).tolist(), *line.max(axis=0).tolist()]
        add(
            "streets",
            str(s.ids[i]),
            {"type": "LineString", "coordinates": _round(line)},
            props,
            box,
        )
    for i in range(len(m)):
        lon, lat = float(m.lon[i]), float(m.lat[i])
        props = {
            "layer": "landmark",
            "id": str(m.ids[i]),
            "name": str(m.names[i]),
            "kind": str(m.kinds[i]),
            "is_street": bool(m.is_street[i]),
        }
        geom = {"type": "Point", "coordinates": _round(np.array([lon, lat]))}
        add("landmarks", str(m.ids[i]), geom, props, [lon, lat, lon, lat])
    return out


def build_features(maps: Sequence[Any]) -> FeatureIndex:
    """The :class:`FeatureIndex` of one map, or of the tiles of a tile set (a feature in the
    overlap of two tiles is kept once)."""
    seen: set[tuple[Any, ...]] = set()
    feats: dict[str, list[str]] = {k: [] for k in LAYERS}
    boxes: dict[str, list[list[float]]] = {k: [] for k in LAYERS}
    for m in maps:
        for layer, items in _map_features(m, seen).items():
            feats[layer].extend(f for f, _ in items)
            boxes[layer].extend(b for _, b in items)
    arrays = {k: np.asarray(v, dtype=np.float64).reshape(-1, 4) for k, v in boxes.items()}
    allb = np.concatenate(list(arrays.values()), axis=0)
    bbox = None
    if len(allb):
        bbox = (
            float(allb[:, 0].min()),
            float(allb[:, 1].min()),
            float(allb[:, 2].max()),
            float(allb[:, 3].max()),
        )
    return FeatureIndex(feats, arrays, bbox)


# ------------------------------------------------------------------------------------ maps
def check_gps(gps: Any) -> None:
    """:class:`InputError` unless ``gps`` is a GPS prior the sign engine accepts (``null`` or
    ``{lat, lon, accuracy_m}``), with the engine's own message."""
    from geosense.signs.observations import parse_observations

    parse_observations({"observations": [{"text": "-", "bearing_deg": 0.0}], "gps": gps})


def probe_map(path: Path) -> Literal["map", "tiles"]:
    """What ``path`` holds, from its marker file alone (no layers read): a map folder
    (``meta.json``) or a tile set (``tiles.json``); :class:`MapError` otherwise."""
    if (path / "tiles.json").is_file():
        return "tiles"
    if (path / "meta.json").is_file():
        return "map"
    if not path.exists():
        raise MapError(f"map not found: {path}")
    raise MapError(f"not a geosense map or tile folder (no meta.json or tiles.json): {path}")


def _warm(m: Any) -> None:
    """One solve on ``m`` so everything the sign engine builds per map on first use (the
    word-match index, the building raster) exists before the first request."""
    from geosense.signs.config import SignConfig
    from geosense.signs.locate import locate_signs
    from geosense.signs.sight import Sight

    cfg = SignConfig()
    if cfg.line_of_sight or cfg.avoid_buildings:  # the building raster, which a solve whose
        Sight.for_map(m, cfg.sight_cell_m)  # two words never co-occur would not build
    names = list(dict.fromkeys(str(n) for n in m.names if n))[:2]
    if len(names) < 2:
        return
    obs = [{"text": names[0], "bearing_deg": 0.0}, {"text": names[1], "bearing_deg": 90.0}]
    locate_signs(m, obs, rng=0)


@dataclass
class MapEngine:
    """One loaded sign map (a map folder or a tile set), warmed for solving.

    Attributes
    ----------
    name:
        The name requests use (``--map NAME=PATH``); paths never leave the server.
    kind:
        ``"map"`` (a ``map build`` folder) or ``"tiles"`` (a ``map split`` folder).
    features:
        The map's geometry for the page.
    """

    name: str
    kind: Literal["map", "tiles"]
    features: FeatureIndex
    path: Path | None = None
    """The folder it was loaded from (for the sign-solver processes; never sent to clients)."""
    _map: Any = field(default=None, repr=False)
    _tiles: Any = field(default=None, repr=False)
    _info: dict[str, Any] = field(default_factory=dict, repr=False)

    @classmethod
    def open(cls, name: str, path: str | os.PathLike[str]) -> MapEngine:
        """Load the map (every tile of a tile set) and warm the sign engine on it.

        Raises
        ------
        MapError
            Not a map or tile folder, or an unreadable one.
        """
        p = Path(path)
        kind = probe_map(p)
        if kind == "tiles":
            from geosense.tiles import TileSet

            ts = TileSet.load(p)
            tiles = [ts.tile_map(k) for k in range(len(ts.tiles))]
            for t in tiles:
                _warm(t)
            feats = build_features(tiles)
            info = {
                "kind": "tiles",
                "tiles": len(ts.tiles),
                **{k: len(v) for k, v in feats.features.items()},
                "bbox": list(feats.bbox) if feats.bbox else None,
            }
            return cls(name, "tiles", feats, p.resolve(), _tiles=ts, _info=info)
        from geosense.maps import LandmarkMap

        m = LandmarkMap.load(p)
        _warm(m)
        info = {"kind": "map", **m.info()}
        if info.get("source"):
            info["source"] = Path(str(info["source"])).name  # no server paths in answers
        return cls(name, "map", build_features([m]), p.resolve(), _map=m, _info=info)

    def info(self) -> dict[str, Any]:
        """``GET /v1/maps/{name}``: the map's counts, box and provenance (``map info --json``;
        the source file by name only)."""
        return {"name": self.name, **self._info}

    def locate(self, doc: dict[str, Any], *, seed: int | None) -> Any:
        """Solve one observation document (``OBS.json``'s fields); returns the library's
        estimate. Raises :class:`InputError` for malformed observations."""
        from geosense.signs.locate import locate_signs
        from geosense.signs.observations import parse_observations

        obs = parse_observations(doc)
        if self._tiles is not None:
            from geosense.signs.tiled import locate_tiled

            est, _tile = locate_tiled(
                self._tiles,
                obs.readings,
                rng=np.random.default_rng(seed),
                gps=obs.gps,
                n_images=obs.n_images,
            )
            return est
        return locate_signs(self._map, obs, rng=seed)

    def locate_images(
        self,
        images: Sequence[tuple[Path, str]],
        headings_deg: Sequence[float | None],
        *,
        seed: int | None,
        hfov_deg: float | None,
        bearing: Literal["word", "photo"],
        gps: dict[str, Any] | None,
    ) -> Any:
        """Photos of signs -> text spotting -> estimate (``signs locate --image``).

        ``images`` are ``(file, name)``: the result names each photo by ``name`` (the upload's
        name), never by the server's file.
        """
        from geosense.signs.from_photos import locate_images
        from geosense.spotting.images import load_image

        if self._map is None:
            raise InputError(
                f"map {self.name!r} is a tile set: photos of signs need a map folder "
                "(as `geosense signs locate --image` does)"
            )
        loaded = [dataclasses.replace(load_image(p), path=name) for p, name in images]
        heads = list(headings_deg) if any(h is not None for h in headings_deg) else None
        try:
            return locate_images(
                self._map,
                loaded,
                heads,
                rng=seed,
                hfov_deg=hfov_deg,
                bearing=bearing,
                gps=gps,
            )
        except InputError as exc:
            # the library's message names the command-line option; name the form field
            raise InputError(str(exc).replace("--heading DEG", "a heading_deg field")) from None


# ---------------------------------------------------------------------------------- photos
def probe_index(path: Path) -> None:
    """:class:`PhotoIndexError` unless ``path`` holds a photo index manifest."""
    if not (path / "index.json").is_file():
        raise PhotoIndexError(f"not a photo index (no index.json): {path}")


def _import_pycolmap() -> None:
    """Import pycolmap now, in the main thread, and give SIGTERM back to its handler.

    pycolmap's logging library (glog) installs, on import, a SIGTERM handler that prints a
    stack trace and aborts the process; imported lazily by the first photo query, it would
    turn the server's graceful shutdown into a crash."""
    import signal

    previous = signal.getsignal(signal.SIGTERM)
    import pycolmap  # noqa: F401

    if previous is not None:
        signal.signal(signal.SIGTERM, previous)


@dataclass
class PhotoEngine:
    """One opened photo index (``--index NAME=PATH``)."""

    name: str
    index: Any = field(repr=False)
    lmap: Any = field(default=None, repr=False)
    """The map the index recorded (``photos index --map``), loaded once: queries are anchored
    on it as ``photos locate`` anchors without ``--map``; ``None``: AMIGO's fit."""

    @classmethod
    def open(cls, name: str, path: str | os.PathLike[str]) -> PhotoEngine:
        """Open the index (manifest, database and vocabulary checked) and the map it recorded;
        :class:`PhotoIndexError` when the index is missing or corrupt, :class:`MapError` when
        its recorded map is missing or changed (:func:`geosense.photos.map_record.
        recorded_map_path`), both before the server takes its port."""
        from geosense.maps import LandmarkMap
        from geosense.photos.index import PhotoIndex
        from geosense.photos.map_record import recorded_map_path

        index = PhotoIndex.load(Path(path))
        map_path = recorded_map_path(index.map, index.root)
        lmap = None if map_path is None else LandmarkMap.load(map_path)
        _import_pycolmap()
        return cls(name, index, lmap)

    @property
    def lock_key(self) -> str:
        """Identifies the index on disk, for the lock that serializes its queries."""
        return str(Path(self.index.root).resolve())

    def info(self) -> dict[str, Any]:
        """``GET /v1/indexes/{name}``: ``photos index --json`` without server paths, plus
        where each GPS-tagged photo is (for the page)."""
        d = dict(self.index.info())
        for key in ("index", "photo_dir"):
            d.pop(key, None)
        if d.get("map"):  # the recorded map without its server path
            d["map"] = {k: v for k, v in d["map"].items() if k != "path"}
        photos = [
            {"name": p.name, "lat": p.lat, "lon": p.lon} for p in self.index.photos if p.has_gps
        ]
        return {"name": self.name, **d, "photos": photos}

    def locate(self, image: Path) -> Any:
        """Geotag one query photo with the default settings (``photos locate``), anchored on
        the index's recorded map when it has one."""
        from geosense.photos.config import PhotoConfig
        from geosense.photos.locate import geotag_photo

        return geotag_photo(self.index, image, config=PhotoConfig(), lmap=self.lmap)

    def photo_file(self, photo: str) -> Path | None:
        """The collection file of the photo named ``photo`` (a name from the index's own list,
        never a path); None when the index has no such photo or the file is gone."""
        rec = self.index.by_name.get(photo)
        if rec is None:
            return None
        p = Path(self.index.photo_dir) / rec.name
        return p if p.is_file() else None

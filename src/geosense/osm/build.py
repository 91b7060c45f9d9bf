"""OSM records -> :class:`~geosense.maps.LandmarkMap` (paper 1, section III-A).

For every landmark: its texts, position, facing direction (the normal of the nearest street
segment, pointing at the street: text faces the road) and the farthest distance it can be read
from, derived from the width of the nearest street. Street names become street-sign landmarks
placed along their streets.
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass, fields
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import shapely
from numpy.typing import NDArray

from geosense._version import __version__
from geosense.atomic import sha256_file
from geosense.errors import InputError, MapError
from geosense.geo import LocalFrame, bearing_deg
from geosense.maps import MAP_KIND, Buildings, LandmarkMap, Streets, object_array, project_many
from geosense.osm import tags as T
from geosense.osm.reader import OsmRecords, read_osm
from geosense.text import normalize_text

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MapConfig:
    """How landmarks get their facing direction and reading range.

    Attributes
    ----------
    frontage_search_m:
        A place looks for the nearest *frontage* street (not a footpath or service lane)
        within this radius, metres.
    any_street_search_m:
        Otherwise the nearest street of any class within this radius, metres.
    range_base_m, range_per_width:
        Reading range = ``range_base_m + range_per_width * width`` of the nearest street,
        clipped to ``[range_min_m, range_max_m]``: a sign is read across its own street and some
        way along it, but not from two streets away (paper 1: size from the nearest street width).
    default_range_m:
        Range of a place with no street near it.
    street_sign_spacing_m:
        Street-name signs stand at both ends of every named street way and at least every this
        many metres along it.
    street_sign_merge_m:
        Street-name signs of the same name closer than this are merged into one.
    max_extent_m:
        Largest distance from the map centre (the local frame's extent), metres.

    Every value must be a positive number. Load one from a user's settings with
    ``geosense.config.load(MapConfig, mapping)`` (``geosense map build --config/--set``).
    """

    frontage_search_m: float = 60.0
    any_street_search_m: float = 200.0
    range_base_m: float = 15.0
    range_per_width: float = 3.0
    range_min_m: float = 25.0
    range_max_m: float = 60.0
    default_range_m: float = 30.0
    street_sign_spacing_m: float = 120.0
    street_sign_merge_m: float = 40.0
    max_extent_m: float = 1_000_000.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InputError(f"MapConfig: {f.name} must be a positive number, got {v!r}")
        if self.range_min_m > self.range_max_m:
            raise InputError("MapConfig: range_min_m must not exceed range_max_m")


def build_map(
    path: str | Path, *, config: MapConfig | None = None, progress: bool = False
) -> LandmarkMap:
    """Read an OSM extract and build its landmark map (in memory; ``.save()`` writes it).

    Raises
    ------
    MapError
        Unreadable OSM data, or a file with no named places and no streets.
    """
    cfg = config or MapConfig()
    path = Path(path)
    rec = read_osm(path, progress=progress)
    if not rec.places and not rec.streets:
        raise MapError(f"{path.name} has no named places and no streets: nothing to localize on")
    frame = _frame_for(rec, cfg)
    streets = _streets(rec, frame)
    buildings = _buildings(rec, frame)
    areas = _areas(rec, frame, buildings)
    places = _place_landmarks(rec, frame, streets, cfg)
    signs = _street_sign_landmarks(streets, cfg)
    cols = {k: places[k] + signs[k] for k in places}
    xy = np.asarray(cols["xy"], dtype=np.float64).reshape(-1, 2)
    meta = {
        "source": path.name,
        "source_path": str(path.resolve()),
        "source_sha256": sha256_file(path),
        "built_at": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "geosense_version": __version__,
        "config": asdict(cfg),
    }
    m = LandmarkMap.from_arrays(
        frame=frame,
        ids=cols["ids"],
        names=cols["names"],
        texts=cols["texts"],
        kinds=cols["kinds"],
        is_street=np.asarray(cols["is_street"], dtype=bool),
        xy=xy,
        facing_deg=np.asarray(cols["facing_deg"]),
        range_m=np.asarray(cols["range_m"]),
        streets=streets,
        buildings=buildings,
        meta=meta,
        areas=areas,
    )
    log.info("map: %d landmarks (%d street signs)", len(m), int(m.is_street.sum()))
    return m


def write_map(
    osm_file: str | Path,
    out: str | Path,
    *,
    config: MapConfig | None = None,
    progress: bool = False,
) -> LandmarkMap:
    """Build the map of ``osm_file`` into the map folder ``out`` (what ``geosense map build``
    does); returns the map.

    ``out`` is checked before the OSM file is read, and the map is built in a temporary folder
    that replaces ``out`` only when complete: an error, Ctrl-C or SIGTERM leaves ``out`` as it
    was.

    Raises
    ------
    InputError
        ``out`` exists and is not a map folder, is the working directory or a parent of it, or
        cannot be written.
    MapError
        As :func:`build_map`.
    """
    from geosense.atomic import output_dir

    with output_dir(out, kind=MAP_KIND) as tmp:
        m = build_map(osm_file, config=config, progress=progress)
        m.write_folder(tmp)
    return m


# --------------------------------------------------------------------------------- helpers
def _frame_for(rec: OsmRecords, cfg: MapConfig) -> LocalFrame:
    pts = [c for _, _, c in rec.places] + [c for _, _, c in rec.streets]
    allc = np.concatenate(pts, axis=0)
    lon, lat = allc[:, 0], allc[:, 1]
    frame = LocalFrame(
        float((lat.min() + lat.max()) / 2), float((lon.min() + lon.max()) / 2), cfg.max_extent_m
    )
    frame.to_xy(lat, lon)  # raises a clear error when the extract is larger than the frame allows
    return frame


def _to_xy_many(frame: LocalFrame, arrays: list[NDArray[np.float64]]) -> list[NDArray[np.float64]]:
    return project_many(frame, arrays, to_local=True)


def _streets(rec: OsmRecords, frame: LocalFrame) -> Streets:
    return Streets(
        ids=object_array([i for i, _, _ in rec.streets]),
        names=object_array([t.get("name", "") for _, t, _ in rec.streets]),
        highway=object_array([t["highway"] for _, t, _ in rec.streets]),
        width_m=np.asarray([T.street_width_m(t) for _, t, _ in rec.streets], dtype=np.float64),
        lines=_to_xy_many(frame, [c for _, _, c in rec.streets]),
    )


def _buildings(rec: OsmRecords, frame: LocalFrame) -> Buildings:
    hl = np.asarray([T.building_height_m(t) for _, t, _ in rec.buildings]).reshape(-1, 2)
    return Buildings(
        ids=object_array([i for i, _, _ in rec.buildings]),
        rings=_to_xy_many(frame, [c for _, _, c in rec.buildings]),
        height_m=hl[:, 0].astype(np.float64),
        levels=hl[:, 1].astype(np.float64),
    )


def _range(width_m: NDArray[np.float64], cfg: MapConfig) -> NDArray[np.float64]:
    r = cfg.range_base_m + cfg.range_per_width * width_m
    return np.clip(r, cfg.range_min_m, cfg.range_max_m)


def _areas(rec: OsmRecords, frame: LocalFrame, buildings: Buildings) -> Buildings:
    """The outlines of area places that are not a building (their own id is not among the
    buildings'): a park, a square, a campus; the first outer ring, like the landmark."""
    built = {str(i) for i in buildings.ids}
    keep = [(i, c) for i, _, c in rec.places if len(c) >= 4 and i not in built]
    nan = np.full(len(keep), np.nan)
    return Buildings(
        ids=object_array([i for i, _ in keep]),
        rings=_to_xy_many(frame, [c for _, c in keep]),
        height_m=nan,
        levels=nan,
    )


def _nearest_street(
    pts: NDArray[np.object_], streets: Streets, cfg: MapConfig
) -> tuple[NDArray[np.intp], NDArray[np.object_]]:
    """Index of the nearest street for each point (-1: none) and the nearest point on it."""
    n = len(pts)
    best = np.full(n, -1, dtype=np.intp)
    near_pt = np.empty(n, dtype=object)
    if not len(streets) or not n:
        return best, near_pt
    lines = np.asarray([shapely.LineString(a) for a in streets.lines], dtype=object)
    frontage = np.asarray([h in T.FRONTAGE_CLASSES for h in streets.highway], dtype=bool)
    for mask, radius in (
        (frontage, cfg.frontage_search_m),
        (np.ones_like(frontage), cfg.any_street_search_m),
    ):
        idx = np.flatnonzero(mask)
        todo = np.flatnonzero(best < 0)
        if not len(idx) or not len(todo):
            continue
        tree = shapely.STRtree(lines[idx])
        qi, ti = tree.query_nearest(pts[todo], max_distance=radius, all_matches=False)
        best[todo[qi]] = idx[ti]
    ok = np.flatnonzero(best >= 0)
    if len(ok):
        ls = lines[best[ok]]
        s = shapely.line_locate_point(ls, pts[ok])
        near_pt[ok] = shapely.line_interpolate_point(ls, s)
    return best, near_pt


def _place_landmarks(
    rec: OsmRecords, frame: LocalFrame, streets: Streets, cfg: MapConfig
) -> dict[str, list]:
    geoms = [
        shapely.Point(xy[0]) if len(xy) == 1 else shapely.Polygon(xy)
        for xy in _to_xy_many(frame, [c for _, _, c in rec.places])
    ]
    geoms_a = np.asarray(geoms, dtype=object)
    reps = shapely.point_on_surface(geoms_a) if len(geoms_a) else geoms_a
    best, near_pt = _nearest_street(reps, streets, cfg)
    out: dict[str, list] = {
        k: []
        for k in ("ids", "names", "texts", "kinds", "is_street", "xy", "facing_deg", "range_m")
    }
    for i, (osm_id, tags, _) in enumerate(rec.places):
        g, p = geoms_a[i], reps[i]
        if best[i] >= 0:
            street_pt = near_pt[i]
            if isinstance(g, shapely.Polygon):
                # the sign hangs on the facade that faces the street
                p = shapely.get_point(shapely.shortest_line(g.exterior, street_pt), 0)
            xy = np.array([p.x, p.y])
            sxy = np.array([street_pt.x, street_pt.y])
            if np.hypot(*(sxy - xy)) < 0.5:  # mapped on the street line: use the segment normal
                facing = _segment_normal(streets.lines[best[i]], sxy)
            else:
                facing = float(bearing_deg(xy, sxy))
            rng_m = float(_range(np.array([streets.width_m[best[i]]]), cfg)[0])
        else:
            xy = np.array([p.x, p.y])
            facing, rng_m = 0.0, cfg.default_range_m
        out["ids"].append(osm_id)
        out["names"].append(tags["name"].strip())
        out["texts"].append(T.sign_texts(tags))
        out["kinds"].append(T.landmark_kind(tags))
        out["is_street"].append(False)
        out["xy"].append(xy)
        out["facing_deg"].append(facing)
        out["range_m"].append(rng_m)
    return out


def _segment_normal(line: NDArray[np.float64], at: NDArray[np.float64]) -> float:
    """Compass bearing of the left normal of ``line`` at the point nearest ``at``."""
    seg = np.diff(line, axis=0)
    mid = (line[:-1] + line[1:]) / 2
    k = int(np.argmin(np.hypot(*(mid - at).T)))
    return float(bearing_deg([0, 0], [-seg[k, 1], seg[k, 0]]))


def _street_sign_landmarks(streets: Streets, cfg: MapConfig) -> dict[str, list]:
    """Street-name plates: at both ends of each named street way and every ``spacing`` metres,
    set back half the street width (plus 1 m of sidewalk) to the right, facing the centre line."""
    out: dict[str, list] = {
        k: []
        for k in ("ids", "names", "texts", "kinds", "is_street", "xy", "facing_deg", "range_m")
    }
    placed: dict[str, list[tuple[float, float]]] = {}
    widths = streets.width_m
    ranges = _range(widths, cfg)
    for j in range(len(streets)):
        name = str(streets.names[j]).strip()
        if not name:
            continue
        line = shapely.LineString(streets.lines[j])
        length = line.length
        if length < 1.0:
            continue
        n_seg = max(1, math.ceil(length / cfg.street_sign_spacing_m))
        key = normalize_text(name)
        for s in np.linspace(0.0, length, n_seg + 1):
            a = line.interpolate(max(0.0, s - 1.0))
            b = line.interpolate(min(length, s + 1.0))
            c = line.interpolate(s)
            d = np.array([b.x - a.x, b.y - a.y])
            if not np.any(d):
                continue
            d /= np.hypot(*d)
            right = np.array([d[1], -d[0]])
            xy = np.array([c.x, c.y]) + right * (widths[j] / 2 + 1.0)
            prev = placed.setdefault(key, [])
            if prev and np.min(np.hypot(*(np.asarray(prev) - xy).T)) < cfg.street_sign_merge_m:
                continue
            prev.append((float(xy[0]), float(xy[1])))
            out["ids"].append(str(streets.ids[j]))
            out["names"].append(name)
            out["texts"].append((name,))
            out["kinds"].append(f"highway={streets.highway[j]}")
            out["is_street"].append(True)
            out["xy"].append(xy)
            out["facing_deg"].append(float(bearing_deg([0, 0], -right)))
            out["range_m"].append(float(ranges[j]))
    return out

"""Stream an OSM file with pyosmium into the few plain records the map builder needs.

Memory stays bounded for large extracts: node locations live in pyosmium's ``flex_mem`` index,
and only tagged objects of interest (named places, streets, buildings) are kept as Python
records. Reads ``.osm.pbf``, ``.osm``, ``.osm.bz2`` and ``.osm.gz``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from geosense.errors import MapError, first_line
from geosense.osm import tags as T

log = logging.getLogger(__name__)

SUFFIXES = (".osm.pbf", ".pbf", ".osm", ".osm.bz2", ".osm.gz", ".osm.xml")


@dataclass
class OsmRecords:
    """What one pass over an OSM file yields; coordinates are ``(K, 2)`` ``[lon, lat]`` arrays."""

    places: list[tuple[str, dict[str, str], NDArray[np.float64]]] = field(default_factory=list)
    """Named landmark candidates: (osm id, tags, point (1,2) or exterior ring (K,2))."""
    streets: list[tuple[str, dict[str, str], NDArray[np.float64]]] = field(default_factory=list)
    """Highway ways: (osm id, tags, polyline (K,2))."""
    buildings: list[tuple[str, dict[str, str], NDArray[np.float64]]] = field(default_factory=list)
    """Building outer rings: (osm id, tags, ring (K,2)); a ring is closed (first == last)."""
    n_objects: int = 0


def check_osm_path(path: str | Path) -> Path:
    """Validate that ``path`` names a readable, non-empty OSM file with a known suffix."""
    path = Path(path)
    if not path.exists():
        raise MapError(f"OSM file not found: {path}")
    if not path.is_file():
        raise MapError(f"not a file: {path}")
    if path.stat().st_size == 0:
        raise MapError(f"OSM file is empty: {path}")
    if not path.name.lower().endswith(SUFFIXES):
        raise MapError(f"unknown OSM file type (expected {', '.join(SUFFIXES)}): {path.name}")
    return path


def _coords(nodes: object) -> NDArray[np.float64]:
    locs = [n.location for n in nodes]  # type: ignore[attr-defined]
    pts = [(loc.lon, loc.lat) for loc in locs if loc.valid()]
    return np.asarray(pts, dtype=np.float64).reshape(-1, 2)


def read_osm(path: str | Path, *, progress: bool = False) -> OsmRecords:
    """One streaming pass over ``path``; see :class:`OsmRecords`.

    Raises
    ------
    MapError
        Missing, empty, truncated or non-OSM files, or a file with no OSM objects.
    """
    import osmium

    path = check_osm_path(path)
    out = OsmRecords()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            desc=f"reading {path.name}", unit=" objects", unit_scale=True, leave=False, disable=None
        )
    try:
        fp = (
            osmium.FileProcessor(str(path))
            .with_locations("flex_mem")
            .with_areas()
            .with_filter(osmium.filter.EmptyTagFilter())
            .with_filter(osmium.filter.KeyFilter("name", "highway", "building"))
        )
        for i, obj in enumerate(fp):
            if bar is not None and i % 10_000 == 0:
                bar.update(10_000)
            out.n_objects += 1
            _take(obj, out)
    except MapError:
        raise
    except Exception as exc:  # pyosmium raises RuntimeError for truncated / non-OSM data
        msg = first_line(exc)
        raise MapError(f"cannot read OSM file {path.name}: {msg}") from None
    finally:
        if bar is not None:
            bar.close()
    if out.n_objects == 0:
        raise MapError(f"no OSM objects in {path.name} (empty or not OSM data)")
    log.info(
        "%s: %d objects, %d places, %d street ways, %d buildings",
        path.name, out.n_objects, len(out.places), len(out.streets), len(out.buildings),
    )  # fmt: skip
    return out


def _take(obj: object, out: OsmRecords) -> None:
    import osmium

    tags = dict(obj.tags)  # type: ignore[attr-defined]
    if isinstance(obj, osmium.osm.Node):
        if T.landmark_kind(tags):
            out.places.append((f"node/{obj.id}", tags, np.array([[obj.lon, obj.lat]])))
    elif isinstance(obj, osmium.osm.Way):
        if T.street_class(tags):
            line = _coords(obj.nodes)
            if len(line) >= 2:
                out.streets.append((f"way/{obj.id}", tags, line))
    elif isinstance(obj, osmium.osm.Area):
        is_place = T.landmark_kind(tags) is not None
        is_building = tags.get("building", "no") != "no"
        if not (is_place or is_building):
            return
        osm_id = f"{'way' if obj.from_way() else 'relation'}/{obj.orig_id()}"
        for ring in obj.outer_rings():
            coords = _coords(ring)
            if len(coords) < 4:
                continue
            if is_building:
                out.buildings.append((osm_id, tags, coords))
            if is_place:
                out.places.append((osm_id, tags, coords))
                is_place = False  # one landmark per area: its first outer ring

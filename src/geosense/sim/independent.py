"""An independent protocol for sign localization, built from the raw OSM extract only.

The simulator's sign walk renders a world derived from the landmark map the localizer reads;
however much that world is perturbed, it shares the map builder's choices (which tags make a
landmark, where an area's point is, street-sign placement). This generator shares none of
them: it reads the *raw* extract itself with pyosmium and uses only raw geometry, distance and
line of sight, never a facing direction or a reading range.

For each pose:

* a walker stands at a random point of a walkable street of the extract (uniform along the
  centre lines of ``highway`` ways other than motorways, trunks, steps, cycleways and ways in
  tunnels), up to ``street_offset_m`` [3] m to either side, outside every building footprint;
* the places it can name are the extract's *named* objects with a ``shop``, ``amenity``,
  ``tourism``, ``office``, ``craft``, ``leisure`` or ``healthcare`` tag (a node, or the
  nearest point of an area's outline) and, with ``include_streets``, named streets other than
  the ones it stands on (the nearest point of the street's centre line, at least
  ``min_street_distance_m`` [8] m away; every way of that name farther than that), within
  ``max_distance_m`` [40] m whose straight sight line crosses no building footprint except
  the place's own (footprints within ``own_radius_m`` [1.5] m of the target point);
* a pose needs at least ``min_places`` [2] of them and reports up to ``max_places`` [3],
  drawn at random, each with its exact ``name`` and the true bearing plus Gaussian compass
  noise of ``compass_sigma_deg`` [8] deg, plus one phone GPS fix (``PHONE`` model).

Output: a sign dataset in the format of a text-only ``simulate signs`` dataset (one
pseudo-photo per observation, no images) that ``geosense eval signs DATASET --map MAP --mode
text`` evaluates, plus ``obs/pNNNNN.json`` per pose in the ``signs locate`` OBS.json format
(``"gps": null``; the fix is in ``poses.jsonl``). This module imports nothing of
``geosense.maps`` or ``geosense.osm``.
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from tqdm import tqdm

from geosense.atomic import output_dir, sha256_file
from geosense.errors import InputError
from geosense.geo import LocalFrame, bearing_deg, wrap_deg
from geosense.sim.gps_error import PHONE, GpsErrorModel
from geosense.sim.settings import MAX_POSES, check_count, check_output, check_seed

PROTOCOL = "independent"
SIGNS_FORMAT = "geosense-signs-dataset"
VERSION = 1
PLACE_KEYS = ("shop", "amenity", "tourism", "office", "craft", "leisure", "healthcare")
"""Tags that make a named object a place a sign could name."""
NOT_WALKABLE = frozenset(
    "motorway motorway_link trunk trunk_link steps cycleway construction proposed "
    "bus_guideway raceway platform elevator corridor".split()
)
"""``highway`` values a walker does not stand on."""
OSM_SUFFIXES = (".osm.pbf", ".pbf", ".osm", ".osm.bz2", ".osm.gz", ".osm.xml")


@dataclass(frozen=True)
class ProtocolConfig:
    """The independent protocol; see the module docstring for what each setting does."""

    max_distance_m: float = 40.0
    min_places: int = 2
    max_places: int = 3
    compass_sigma_deg: float = 8.0
    include_streets: bool = True
    min_street_distance_m: float = 8.0
    street_offset_m: float = 3.0
    own_radius_m: float = 1.5
    gps: GpsErrorModel = field(default_factory=lambda: PHONE)
    max_tries: int = 500

    def __post_init__(self) -> None:
        if not 1 <= self.min_places <= self.max_places:
            raise InputError("need 1 <= min_places <= max_places")
        if self.max_distance_m <= 0 or self.compass_sigma_deg < 0 or self.max_tries < 1:
            raise InputError("need max_distance_m > 0, compass_sigma_deg >= 0, max_tries >= 1")
        if min(self.min_street_distance_m, self.street_offset_m, self.own_radius_m) < 0:
            raise InputError("min_street_distance_m, street_offset_m, own_radius_m must be >= 0")


@dataclass(frozen=True)
class RawExtract:
    """What the protocol reads from an OSM file, in a local frame (metres).

    ``buildings`` footprints ``(B,)`` shapely Polygons; places: ``place_ids``, ``place_names``,
    ``place_kinds`` (``key=value``), ``place_geoms`` (Points or outline LineStrings),
    ``place_areas`` (the area's Polygon, ``None`` for nodes);
    streets: ``street_ids``, ``street_names`` (``""`` when unnamed), ``street_lines``
    (LineStrings), ``walkable (S,)`` bool.
    """

    frame: LocalFrame
    buildings: NDArray[np.object_]
    place_ids: list[str]
    place_names: list[str]
    place_kinds: list[str]
    place_geoms: NDArray[np.object_]
    place_areas: NDArray[np.object_]
    street_ids: list[str]
    street_names: list[str]
    street_lines: NDArray[np.object_]
    walkable: NDArray[np.bool_]
    source_sha256: str

    def info(self) -> dict[str, int]:
        return {
            "buildings": len(self.buildings),
            "places": len(self.place_ids),
            "streets": len(self.street_ids),
            "named_streets": sum(1 for n in self.street_names if n),
            "walkable_streets": int(self.walkable.sum()),
        }


def _place_kind(tags: dict[str, str]) -> str | None:
    if not tags.get("name", "").strip():
        return None
    for k in PLACE_KEYS:
        if tags.get(k, "no") != "no":
            return f"{k}={tags[k]}"
    return None


def read_extract(path: str | Path) -> RawExtract:
    """Read buildings, named places and streets from ``path`` (.osm/.osm.pbf/...) with
    pyosmium.

    Raises
    ------
    InputError
        A missing, empty or unreadable file, or one with no walkable street.
    """
    import osmium

    path = Path(path)
    if not path.is_file():
        raise InputError(f"OSM file not found: {path}")
    if not path.name.lower().endswith(OSM_SUFFIXES):
        raise InputError(f"unknown OSM file type (expected {', '.join(OSM_SUFFIXES)}): {path}")
    if path.stat().st_size == 0:
        raise InputError(f"OSM file is empty: {path}")
    nodes: list[tuple[str, str, str, float, float]] = []
    areas: list[tuple[str, dict[str, str], NDArray[np.float64]]] = []
    ways: list[tuple[str, dict[str, str], NDArray[np.float64]]] = []
    try:
        fp = (
            osmium.FileProcessor(str(path))
            .with_locations("flex_mem")
            .with_areas()
            .with_filter(osmium.filter.EmptyTagFilter())
        )
        for obj in fp:
            tags = dict(obj.tags)
            if isinstance(obj, osmium.osm.Node):
                kind = _place_kind(tags)
                if kind:
                    nodes.append((f"node/{obj.id}", tags["name"], kind, obj.lat, obj.lon))
            elif isinstance(obj, osmium.osm.Way):
                if "highway" in tags:
                    pts = [(n.lon, n.lat) for n in obj.nodes if n.location.valid()]
                    if len(pts) >= 2:
                        ways.append((f"way/{obj.id}", tags, np.asarray(pts, np.float64)))
            elif isinstance(obj, osmium.osm.Area):
                if tags.get("building", "no") == "no" and not _place_kind(tags):
                    continue
                kind = "way" if obj.from_way() else "relation"
                for ring in obj.outer_rings():
                    pts = [(n.lon, n.lat) for n in ring if n.location.valid()]
                    if len(pts) >= 4:
                        areas.append((f"{kind}/{obj.orig_id()}", tags, np.asarray(pts)))
    except Exception as exc:  # pyosmium raises RuntimeError on truncated or non-OSM data
        text = str(exc).strip().splitlines()
        raise InputError(f"cannot read OSM file {path.name}: {text[0] if text else exc}") from None
    return _to_local(path, nodes, areas, ways)


def _to_local(
    path: Path,
    nodes: list[tuple[str, str, str, float, float]],
    areas: list[tuple[str, dict[str, str], NDArray[np.float64]]],
    ways: list[tuple[str, dict[str, str], NDArray[np.float64]]],
) -> RawExtract:
    if not ways:
        raise InputError(f"no streets in {path.name}: nowhere for a walker to stand")
    allpts = np.concatenate([w[2] for w in ways])
    frame = LocalFrame.around(allpts[:, 1], allpts[:, 0])

    def local(lonlat: NDArray[np.float64]) -> NDArray[np.float64]:
        return frame.xy(lonlat[:, 1], lonlat[:, 0])

    buildings = [shapely.Polygon(local(c)) for _, t, c in areas if t.get("building", "no") != "no"]
    buildings = [b if b.is_valid else shapely.make_valid(b) for b in buildings]
    ids, names, kinds, geoms, polys = [], [], [], [], []
    for oid, name, kind, lat, lon in nodes:
        ids.append(oid)
        names.append(name)
        kinds.append(kind)
        geoms.append(shapely.Point(frame.xy(lat, lon)))
        polys.append(None)
    seen: set[str] = set()
    for oid, tags, c in areas:
        kind = _place_kind(tags)
        if kind and oid not in seen:  # one place per area: its first outer ring
            seen.add(oid)
            ids.append(oid)
            names.append(tags["name"])
            kinds.append(kind)
            geoms.append(shapely.LineString(local(c)))
            polys.append(shapely.Polygon(local(c)))
    walkable = [
        t["highway"] not in NOT_WALKABLE and t.get("tunnel", "no") in ("no", "building_passage")
        for _, t, _ in ways
    ]
    return RawExtract(
        frame=frame,
        buildings=_objects(buildings),
        place_ids=ids,
        place_names=names,
        place_kinds=kinds,
        place_geoms=_objects(geoms),
        place_areas=_objects(polys),
        street_ids=[w[0] for w in ways],
        street_names=[w[1].get("name", "").strip() for w in ways],
        street_lines=_objects([shapely.LineString(local(c)) for _, _, c in ways]),
        walkable=np.asarray(walkable, bool),
        source_sha256=sha256_file(path),
    )


def _objects(values: list[Any]) -> NDArray[np.object_]:
    out = np.empty(len(values), dtype=object)
    out[:] = values
    return out


@dataclass(frozen=True)
class Sighting:
    """A place in sight of a walker: what it is, where it is seen (target point, m)."""

    landmark_id: str
    text: str
    kind: str
    target_xy: NDArray[np.float64]
    distance_m: float


class Protocol:
    """The spatial indexes of one extract, and the walkers drawn on it."""

    def __init__(self, ex: RawExtract, cfg: ProtocolConfig) -> None:
        self.ex, self.cfg = ex, cfg
        self.buildings = shapely.STRtree(ex.buildings)
        self.places = shapely.STRtree(ex.place_geoms)
        self.streets = shapely.STRtree(ex.street_lines)
        walk = ex.street_lines[ex.walkable]
        self.walk_lines = walk
        self.walk_len = shapely.length(walk).astype(np.float64) if len(walk) else np.zeros(0)
        if not len(walk) or self.walk_len.sum() <= 0:
            raise InputError("the extract has no walkable street for a walker")

    def walker(self, rng: np.random.Generator) -> NDArray[np.float64] | None:
        """A random street point outside every building, or ``None`` (this draw fell inside
        one)."""
        k = int(rng.choice(len(self.walk_lines), p=self.walk_len / self.walk_len.sum()))
        line = self.walk_lines[k]
        at = float(rng.uniform(0, line.length))
        p = shapely.get_coordinates(line.interpolate(at))[0]
        q = shapely.get_coordinates(line.interpolate(min(at + 0.5, line.length)))[0]
        r = shapely.get_coordinates(line.interpolate(max(at - 0.5, 0.0)))[0]
        d = q - r
        n = np.hypot(*d)
        side = np.array([d[1], -d[0]]) / n if n > 1e-9 else np.zeros(2)
        xy = p + side * rng.uniform(-self.cfg.street_offset_m, self.cfg.street_offset_m)
        if len(self.buildings.query(shapely.Point(xy), predicate="intersects")):
            return None
        return xy

    def sightings(self, xy: NDArray[np.float64]) -> list[Sighting]:
        """Every place and named street in sight of ``xy`` (module docstring)."""
        cfg, ex = self.cfg, self.ex
        me = shapely.Point(xy)
        out: list[Sighting] = []
        for i in self.places.query(me, predicate="dwithin", distance=cfg.max_distance_m):
            area = ex.place_areas[i]
            if area is not None and area.is_valid and area.contains(me):
                continue  # standing inside the place's own area: no sign to look at
            target = np.asarray(
                shapely.get_coordinates(shapely.shortest_line(me, ex.place_geoms[i]))[1]
            )
            out.append(Sighting(ex.place_ids[i], ex.place_names[i], ex.place_kinds[i], target, 0.0))
        if cfg.include_streets:
            out += self._street_sightings(me)
        seen = []
        for s in out:
            d = float(np.hypot(*(s.target_xy - xy)))
            if 0.5 <= d <= cfg.max_distance_m and self._clear(xy, s.target_xy):
                seen.append(Sighting(s.landmark_id, s.text, s.kind, s.target_xy, d))
        return seen

    def _street_sightings(self, me: shapely.Point) -> list[Sighting]:
        cfg, ex = self.cfg, self.ex
        near = self.streets.query(me, predicate="dwithin", distance=cfg.max_distance_m)
        best: dict[str, tuple[float, int]] = {}
        on: set[str] = set()
        for j in near.tolist():
            name = ex.street_names[j]
            if not name:
                continue
            d = float(me.distance(ex.street_lines[j]))
            if d < cfg.min_street_distance_m:
                on.add(name)
            elif name not in best or d < best[name][0]:
                best[name] = (d, j)
        out = []
        for name, (_d, j) in sorted(best.items()):
            if name in on:
                continue
            target = np.asarray(
                shapely.get_coordinates(shapely.shortest_line(me, ex.street_lines[j]))[1]
            )
            out.append(Sighting(ex.street_ids[j], name, "highway", target, 0.0))
        return out

    def _clear(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
        """No footprint crosses the sight line ``a -> b`` except those within
        ``own_radius_m`` of ``b``."""
        seg = shapely.LineString([a, b])
        hit = self.buildings.query(seg, predicate="intersects")
        if not len(hit):
            return True
        own = self.buildings.query(
            shapely.Point(b), predicate="dwithin", distance=self.cfg.own_radius_m
        )
        return bool(np.all(np.isin(hit, own)))


def simulate_protocol(
    osm_path: str | Path,
    out: str | Path,
    *,
    poses: int,
    seed: int,
    config: ProtocolConfig | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Write an independent-protocol sign dataset to ``out``; returns its manifest.

    Pose ``k`` draws from ``numpy.random.default_rng([seed, 8, k])``.

    Raises
    ------
    InputError
        A bad count, seed or extract, an output folder that is not empty, or no walker
        position with ``min_places`` places in sight within ``max_tries`` draws.
    """
    cfg = config or ProtocolConfig()
    poses = check_count("--poses", poses, MAX_POSES)
    seed = check_seed(seed)
    out = check_output(out)
    ex = read_extract(osm_path)
    proto = Protocol(ex, cfg)
    records = []
    bar = tqdm(
        total=poses, desc="independent protocol", unit="pose", file=sys.stderr, disable=not progress
    )
    for pid in range(poses):
        records.append(draw_pose(proto, pid, seed))
        bar.update(1)
    bar.close()
    manifest = {
        "format": SIGNS_FORMAT,
        "version": VERSION,
        "protocol": PROTOCOL,
        "map_sha256": ex.source_sha256,
        "source": Path(osm_path).name,
        "seed": int(seed),
        "params": {"poses": int(poses), **json.loads(json.dumps(asdict(cfg)))},
        "n_poses": int(poses),
        "n_photos": sum(len(r["photos"]) for r in records),
        "n_observations": sum(len(r["photos"]) for r in records),
        "extract": ex.info(),
    }
    with output_dir(out, kind="signs-dataset", overwrite=False) as tmp:
        (tmp / "obs").mkdir()
        (tmp / "poses.jsonl").write_text(
            "".join(json.dumps(r, ensure_ascii=False) + "\n" for r in records), encoding="utf-8"
        )
        for r in records:
            (tmp / "obs" / f"p{r['pose_id']:05d}.json").write_text(
                json.dumps(observation_file(r), ensure_ascii=False, indent=1) + "\n", "utf-8"
            )
        (tmp / "manifest.json").write_text(
            json.dumps(manifest, indent=2, ensure_ascii=False) + "\n", encoding="utf-8"
        )
    return manifest


def draw_pose(proto: Protocol, pid: int, seed: int) -> dict[str, Any]:
    """Pose ``pid`` of the protocol dataset of ``seed`` (the ``poses.jsonl`` record that
    :func:`simulate_protocol` writes), drawn from ``numpy.random.default_rng([seed, 8, pid])``;
    for in-process benchmarks that read the extract once.

    Raises
    ------
    InputError
        No walker position with ``min_places`` places in sight within ``max_tries`` draws.
    """
    return _pose(proto, pid, np.random.default_rng([seed, 8, pid]))


def _pose(proto: Protocol, pid: int, rng: np.random.Generator) -> dict[str, Any]:
    cfg, ex = proto.cfg, proto.ex
    for _ in range(cfg.max_tries):
        xy = proto.walker(rng)
        if xy is None:
            continue
        seen = proto.sightings(xy)
        if len(seen) >= cfg.min_places:
            break
    else:
        raise InputError(
            f"pose {pid}: no street point with {cfg.min_places} named places in sight "
            f"within {cfg.max_tries} draws (is the extract a city centre?)"
        )
    pick = rng.permutation(len(seen))[: cfg.max_places]
    photos = []
    for k in pick.tolist():
        s = seen[k]
        true_b = float(bearing_deg(xy, s.target_xy))
        noisy = float(wrap_deg(true_b + rng.normal(0.0, cfg.compass_sigma_deg)))
        photos.append(
            {
                "heading_deg": round(noisy, 3) % 360.0,
                "true_heading_deg": round(true_b, 3) % 360.0,
                "visible": [
                    {
                        "landmark_id": s.landmark_id,
                        "text": s.text,
                        "kind": s.kind,
                        "true_bearing_deg": round(true_b, 3) % 360.0,
                        "distance_m": round(s.distance_m, 2),
                    }
                ],
            }
        )
    off, acc = cfg.gps.sample(1, rng)
    lat, lon = ex.frame.to_latlon(xy[0], xy[1])
    glat, glon = ex.frame.to_latlon(xy[0] + off[0, 0], xy[1] + off[0, 1])
    return {
        "pose_id": pid,
        "lat": round(float(lat), 7),
        "lon": round(float(lon), 7),
        "x_m": round(float(xy[0]), 3),
        "y_m": round(float(xy[1]), 3),
        "gps": {
            "lat": round(float(glat), 7),
            "lon": round(float(glon), 7),
            "accuracy_m": float(acc[0]),
        },
        "photos": photos,
    }


def observation_file(pose: dict[str, Any]) -> dict[str, Any]:
    """A protocol pose as an ``OBS.json`` document (one image per observation, no GPS).

    >>> doc = observation_file({"photos": [{"heading_deg": 12.5, "visible": [{"text": "Cafe"}]}]})
    >>> doc["observations"], doc["gps"], doc["n_images"]
    ([{'text': 'Cafe', 'bearing_deg': 12.5, 'confidence': 1.0, 'image': 0}], None, 1)
    """
    obs = [
        {
            "text": ph["visible"][0]["text"],
            "bearing_deg": ph["heading_deg"],
            "confidence": 1.0,
            "image": j,
        }
        for j, ph in enumerate(pose["photos"])
    ]
    return {"observations": obs, "gps": None, "n_images": len(obs)}

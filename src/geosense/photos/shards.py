"""Geo-sharded photo index: one sub-index per GPS cell, a router, and routed queries.

A query only needs the photos within AMIGO's cluster radius (500 m) of where it may be, so a
city- or planet-scale collection is cut into square GPS cells of ``shard_m``; every photo goes
into the shard of its own cell **and** into every neighbouring cell it is within ``margin_m``
of (default: the cluster radius), so a query in a cell finds every photo its cluster can hold
in that cell's shard alone. Each shard is an ordinary :class:`~geosense.photos.index.
PhotoIndex` (its own database, visual index and scene cache) built by
:func:`~geosense.photos.index.build_index`; shards are independent, so they can be built and
queried on different machines. They share one vocabulary: the visual words trained once on
the seeded subset of the whole collection that a single index of it would train on (a shard
of a few photos would otherwise train a few dozen words on them, and a planet of shards one
k-means per cell); each shard's visual index is that vocabulary plus its own photos.

Layout of a sharded ``INDEX`` folder::

    shards.json         manifest + router: format, version, shard_m, margin_m, photo folder,
                        per shard its cell key, folder, photo count and bounds (lat/lon);
                        the photos without GPS (see below); the shared vocabulary's file
                        and sha256
    vocabulary.bin      the shared vocabulary (a pycolmap ``VisualIndex`` without photos);
                        shards added later take it too. Sharded indexes built before it
                        have none: their new shards train their own, as they did
    shards/<key>/       one photo index per cell (``r<row>_c<col>``)

Cells: rows of ``shard_m`` metres of latitude from the south pole, each row cut into columns
of ``shard_m`` metres of longitude at the row's central latitude (an equal-area-ish grid that
works anywhere on the globe, no projection zone to pick).

Photos without GPS cannot tag a query (the tags are what geotagging fits to) and an index
needs at least one tagged photo, so they are listed in ``shards.json`` (``no_gps``) instead of
a catch-all index of their own; an incremental run picks them up once they have a tag.

Our additions: the margin rule, the row/column grid, and queries without a coarse position
sent to every shard (in parallel, :mod:`geosense.parallel`) keeping the best answer.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from hashlib import sha256
from pathlib import Path
from typing import Any

import numpy as np

from geosense.atomic import check_output_dir, output_dir, write_json
from geosense.errors import InputError, PhotoIndexError
from geosense.photos.collection import read_collection, read_exif_gps

__all__ = [
    "SHARDS_FORMAT",
    "ShardedIndex",
    "assign_cells",
    "build_sharded_index",
    "cell_bounds",
    "cell_of",
    "is_sharded",
    "locate_sharded",
    "parse_near",
]

log = logging.getLogger(__name__)

SHARDS_FORMAT = "geosense-sharded-photo-index"
SHARDS_VERSION = 1
VOCABULARY_FILE = "vocabulary.bin"
M_PER_DEG_LAT = 111_320.0
"""Metres per degree of latitude (spherical Earth; cells need no better)."""


def _dlat(shard_m: float) -> float:
    return shard_m / M_PER_DEG_LAT


def cell_of(lat: float, lon: float, shard_m: float) -> tuple[int, int]:
    """``(row, col)`` of the cell holding ``lat, lon`` (degrees) on a grid of ``shard_m``.

    >>> cell_of(60.17, 24.94, 1000.0)
    (16716, 11349)
    """
    dlat = _dlat(shard_m)
    row = math.floor((lat + 90.0) / dlat)
    mid = -90.0 + (row + 0.5) * dlat
    dlon = dlat / max(math.cos(math.radians(mid)), 1e-6)
    return row, math.floor((lon + 180.0) / dlon)


def cell_bounds(row: int, col: int, shard_m: float) -> tuple[float, float, float, float]:
    """``(lat0, lon0, lat1, lon1)`` degrees of cell ``(row, col)``."""
    dlat = _dlat(shard_m)
    lat0 = -90.0 + row * dlat
    dlon = dlat / max(math.cos(math.radians(lat0 + 0.5 * dlat)), 1e-6)
    lon0 = -180.0 + col * dlon
    return lat0, lon0, lat0 + dlat, lon0 + dlon


def _box_distance_m(lat: float, lon: float, box: Sequence[float]) -> float:
    """Metres from ``lat, lon`` to the nearest point of the lat/lon ``box`` (0 inside);
    local equirectangular approximation (good to a fraction of a percent at cell sizes)."""
    lat0, lon0, lat1, lon1 = box
    dy = max(lat0 - lat, 0.0, lat - lat1) * M_PER_DEG_LAT
    dx = max(lon0 - lon, 0.0, lon - lon1) * M_PER_DEG_LAT * math.cos(math.radians(lat))
    return math.hypot(dx, dy)


def _key(row: int, col: int) -> str:
    return f"r{row}_c{col}"


def assign_cells(
    lat: Sequence[float], lon: Sequence[float], shard_m: float, margin_m: float
) -> dict[str, list[int]]:
    """Cell key -> indices of the photos it holds: each photo's own cell plus every cell of
    the surrounding ring (rows +-1, the columns of those rows that come near) whose box is
    within ``margin_m`` of it. ``lat``, ``lon``: ``(N,)`` degrees. Keys sorted; indices
    ascending.

    >>> assign_cells([60.17, 60.1700001], [24.94, 24.94], 1000.0, 0.0)
    {'r16716_c11349': [0, 1]}
    """
    if not (math.isfinite(shard_m) and shard_m >= 100.0):
        raise InputError(f"--shard-m must be a number >= 100 (metres), got {shard_m}")
    if not (math.isfinite(margin_m) and 0.0 <= margin_m <= shard_m):
        raise InputError(f"--shard-margin-m must be in [0, --shard-m], got {margin_m}")
    out: dict[str, list[int]] = {}
    for i, (la, lo) in enumerate(zip(lat, lon, strict=True)):
        row, _ = cell_of(la, lo, shard_m)
        keys = set()
        for r in (row - 1, row, row + 1):
            # the columns of row r near this longitude: its own, and one either side
            c = cell_of(-90.0 + (r + 0.5) * _dlat(shard_m), lo, shard_m)[1]
            for cc in (c - 1, c, c + 1):
                if _box_distance_m(la, lo, cell_bounds(r, cc, shard_m)) <= margin_m:
                    keys.add(_key(r, cc))
        keys.add(_key(*cell_of(la, lo, shard_m)))
        for k in keys:
            out.setdefault(k, []).append(i)
    return dict(sorted(out.items()))


@dataclass(frozen=True)
class ShardInfo:
    """One shard of the router: its cell, folder (relative), photo count and bounds."""

    key: str
    folder: str
    n_photos: int
    bounds: tuple[float, float, float, float]

    def to_dict(self) -> dict[str, Any]:
        return {"key": self.key, "folder": self.folder, "n_photos": self.n_photos,
                "bounds": list(self.bounds)}  # fmt: skip


@dataclass(frozen=True)
class ShardedIndex:
    """An opened sharded index folder (``shards.json``)."""

    root: Path
    photo_dir: Path
    shard_m: float
    margin_m: float
    shards: tuple[ShardInfo, ...]
    no_gps: tuple[str, ...]
    visible_scenes: Mapping[str, frozenset[str]] | None = None
    """When set, per shard folder the only cached scenes a query finds (an evaluation's
    snapshot: :meth:`frozen`). Not stored."""

    def frozen(self) -> ShardedIndex:
        """This index with every shard's scene cache frozen as it is now
        (:func:`geosense.photos.cache.freeze_scene_cache`); already frozen: itself."""
        import dataclasses

        from geosense.photos.cache import scene_keys

        if self.visible_scenes is not None:
            return self
        keys = {s.folder: scene_keys(self.root / s.folder) for s in self.shards}
        return dataclasses.replace(self, visible_scenes=keys)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> ShardedIndex:
        """Open ``path``; :class:`PhotoIndexError` when it is not a whole sharded index."""
        root = Path(path)
        man = root / "shards.json"
        try:
            d = json.loads(man.read_text(encoding="utf-8"))
            if d.get("format") != SHARDS_FORMAT or d.get("version") != SHARDS_VERSION:
                raise PhotoIndexError(f"{man} is not a {SHARDS_FORMAT} v{SHARDS_VERSION}")
            shards = tuple(
                ShardInfo(str(s["key"]), str(s["folder"]), int(s["n_photos"]),
                          tuple(float(b) for b in s["bounds"]))  # type: ignore[arg-type]
                for s in d["shards"]
            )  # fmt: skip
            idx = cls(root, Path(d["photo_dir"]), float(d["shard_m"]), float(d["margin_m"]),
                      shards, tuple(str(n) for n in d.get("no_gps", [])))  # fmt: skip
        except PhotoIndexError:
            raise
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            raise PhotoIndexError(f"corrupt sharded photo index manifest {man}") from None
        for s in idx.shards:
            if not (root / s.folder / "index.json").is_file():
                raise PhotoIndexError(f"sharded photo index incomplete: {root / s.folder}")
        return idx

    def route(self, lat: float, lon: float, radius_m: float) -> list[ShardInfo]:
        """Shards whose cell lies within ``radius_m`` of ``lat, lon``, nearest first."""
        d = [(_box_distance_m(lat, lon, s.bounds), s.key, s) for s in self.shards]
        return [s for dist, _, s in sorted(d) if dist <= radius_m]

    def info(self) -> dict[str, Any]:
        """Summary for ``geosense photos index --json``."""
        counts = [s.n_photos for s in self.shards]
        return {
            "format": SHARDS_FORMAT,
            "index": str(self.root),
            "photo_dir": str(self.photo_dir),
            "shard_m": self.shard_m,
            "margin_m": self.margin_m,
            "n_shards": len(self.shards),
            "photos_per_shard": {
                "min": min(counts, default=0),
                "max": max(counts, default=0),
                "total": sum(counts),
            },
            "n_no_gps": len(self.no_gps),
            "no_gps": list(self.no_gps),
            "shards": [s.to_dict() for s in self.shards],
        }


def is_sharded(path: str | os.PathLike[str]) -> bool:
    """``path`` is a sharded index folder (has ``shards.json``)."""
    return (Path(path) / "shards.json").is_file()


def build_sharded_index(
    photo_dir: str | os.PathLike[str],
    out: str | os.PathLike[str],
    gps_csv: str | os.PathLike[str] | None = None,
    *,
    shard_m: float = 1000.0,
    margin_m: float = 500.0,
    config: Any = None,
    workers: int | None = 1,
    ray_address: str | None = None,
) -> ShardedIndex:
    """Index ``photo_dir`` into one sub-index per GPS cell of ``shard_m`` (plus ``margin_m``)
    under ``out`` (created, or extended: new photos join their shards, new cells get new
    shards). ``config`` and ``workers`` / ``ray_address`` as
    :func:`~geosense.photos.index.build_index` (one runtime for every shard).

    Raises :class:`InputError` for bad sizes, a folder that is not a sharded index, or the
    collection's own errors (:func:`~geosense.photos.index.build_index`).
    """
    from geosense.parallel import check_workers, resolve_address

    resolve_address(ray_address, check_workers(workers))
    assign_cells([], [], shard_m, margin_m)  # the sizes checked before any work
    photo_dir = Path(photo_dir).resolve()
    out = Path(out)
    if is_sharded(out):
        old = ShardedIndex.load(out)
        if (old.shard_m, old.margin_m) != (float(shard_m), float(margin_m)):
            raise InputError(
                f"{out} keeps --shard-m {old.shard_m:g} and --shard-margin-m {old.margin_m:g}"
            )
        if old.photo_dir.resolve() != photo_dir:
            raise InputError(f"index {out} was built from {old.photo_dir}; add photos there")
    else:
        check_output_dir(out, kind="sharded-photo-index")
    scan = read_collection(photo_dir, gps_csv)
    tagged = [r for r in scan.records if r.has_gps]
    if not tagged:
        raise InputError(f"no photo in {photo_dir} has a GPS tag: nothing to geotag with")
    cells = assign_cells([r.lat for r in tagged], [r.lon for r in tagged], shard_m, margin_m)
    names = {k: sorted(tagged[i].name for i in members) for k, members in cells.items()}
    doc = {
        "format": SHARDS_FORMAT,
        "version": SHARDS_VERSION,
        "photo_dir": str(photo_dir),
        "shard_m": float(shard_m),
        "margin_m": float(margin_m),
        "shards": [],
        "no_gps": sorted(r.name for r in scan.records if not r.has_gps),
    }
    where = {"workers": workers, "ray_address": ray_address}
    if is_sharded(out):  # each shard is extended under its own lock; the router is rewritten
        doc["shards"] = _build_shards(out, photo_dir, gps_csv, names, shard_m, config, where)
        _record_vocabulary(out, doc)
        write_json(out / "shards.json", doc)
    else:
        with output_dir(out, kind="sharded-photo-index") as tmp:
            doc["shards"] = _build_shards(tmp, photo_dir, gps_csv, names, shard_m, config, where,
                                          fresh=True)  # fmt: skip
            _record_vocabulary(tmp, doc)
            write_json(tmp / "shards.json", doc)
    return ShardedIndex.load(out)


def _record_vocabulary(root: Path, doc: dict[str, Any]) -> None:
    """The shared vocabulary's entry in the router (when the index has one)."""
    from geosense.atomic import sha256_file

    path = root / VOCABULARY_FILE
    if path.is_file():
        doc["vocabulary"] = {"file": VOCABULARY_FILE, "sha256": sha256_file(path)}


def shared_vocabulary(
    root: Path, names: dict[str, list[str]], source: Any, config: Any, *, fresh: bool
) -> bytes | None:
    """The vocabulary every shard of ``root`` is built with: the stored one, or for a new
    sharded index the one trained on the seeded subset
    (:func:`~geosense.photos.index.vocabulary_photos`) of all the shards' photos, read from
    the one extraction ``source`` (stored as :data:`VOCABULARY_FILE`); ``None`` for an older
    sharded index without one (its new shards train their own, as before)."""
    from geosense.atomic import write_bytes
    from geosense.photos.colmap import database
    from geosense.photos.index import train_vocabulary, vocabulary_photos, vocabulary_sample

    path = root / VOCABULARY_FILE
    if path.is_file():
        data = path.read_bytes()
        try:
            want = json.loads((root / "shards.json").read_text(encoding="utf-8"))["vocabulary"]
        except (OSError, ValueError, KeyError, TypeError):
            want = None
        if not isinstance(want, dict) or want.get("sha256") != sha256(data).hexdigest():
            raise PhotoIndexError(f"corrupt sharded photo index: {path} does not match its sha256")
        return data
    if not fresh or source is None:
        return None
    every = sorted(set().union(*names.values()))
    first = vocabulary_photos(every, config)
    with database(source.db_path) as db:
        blocks = [np.asarray(db.read_descriptors(db.read_image_with_name(n).image_id).data)
                  for n in first]  # fmt: skip
    sample, words = vocabulary_sample(blocks, len(every), config)
    del blocks
    data = train_vocabulary(sample, words, config)
    write_bytes(path, data)
    return data


def _build_shards(
    root: Path,
    photo_dir: Path,
    gps_csv: Any,
    names: dict[str, list[str]],
    shard_m: float,
    config: Any,
    where: dict[str, Any],
    *,
    fresh: bool = False,
) -> list[dict[str, Any]]:
    import tempfile

    from geosense.parallel import runtime
    from geosense.photos.index import extract_once

    infos = []
    (root / "shards").mkdir(exist_ok=True)
    cfg = _shard_config(root, names, config)
    new = _new_photos(root, names)
    with (
        runtime(where["workers"], where["ray_address"]) as rt,
        tempfile.TemporaryDirectory(prefix=".features-", dir=root) as tmp,
    ):  # one Ray start for all shards; each new photo's SIFT once for all its shards
        source = vocabulary = None
        if cfg is not None and new:
            source = extract_once(photo_dir, new, Path(tmp) / "features.db", cfg, rt)
            entries = sum(len(v) for v in names.values())
            log.info("SIFT of %d new photos, once, for %d shard entries", len(new), entries)
            vocabulary = shared_vocabulary(root, names, source, cfg, fresh=fresh)
        shard_cfg = cfg if cfg is not None else config  # a new cell: its neighbours' settings
        for key, members in names.items():
            idx = _build_shard(root / "shards" / key, photo_dir, gps_csv, shard_cfg, members,
                               where, source, vocabulary)  # fmt: skip
            row, col = (int(x[1:]) for x in key.split("_"))
            info = ShardInfo(key, f"shards/{key}", len(idx.photos), cell_bounds(row, col, shard_m))
            infos.append(info.to_dict())
    return infos


def _build_shard(
    out: Path,
    photo_dir: Path,
    gps_csv: Any,
    config: Any,
    members: list[str],
    where: dict[str, Any],
    source: Any,
    vocabulary: bytes | None = None,
) -> Any:
    from geosense.photos.index import build_index

    return build_index(photo_dir, out, gps_csv, config=config, names=members, features=source,
                       vocabulary=vocabulary, **where)  # fmt: skip


def _shard_config(root: Path, names: dict[str, list[str]], config: Any) -> Any:
    """The :class:`IndexConfig` every shard is (or will be) built with, or ``None`` when the
    existing shards disagree (then each extracts its own photos, as before)."""
    from geosense.config import load
    from geosense.photos.index import IndexConfig, PhotoIndex

    existing = [root / "shards" / k for k in names if (root / "shards" / k / "index.json").exists()]
    configs = {PhotoIndex.load(d).config for d in existing}
    if isinstance(config, Mapping):
        if configs:
            configs = {load(IndexConfig, config, base=c) for c in configs}
        else:
            configs = {load(IndexConfig, config)}
    elif config is not None:
        configs |= {config}
    configs = configs or {IndexConfig()}
    return configs.pop() if len(configs) == 1 else None


def _new_photos(root: Path, names: dict[str, list[str]]) -> list[str]:
    """Photos some shard does not hold yet (sorted)."""
    from geosense.photos.index import PhotoIndex

    new: set[str] = set()
    for key, members in names.items():
        d = root / "shards" / key
        have = PhotoIndex.load(d).image_ids if (d / "index.json").exists() else {}
        new.update(n for n in members if n not in have)
    return sorted(new)


@dataclass(frozen=True)
class _ShardQuery:
    shard_dir: str
    image: str
    config: Any
    map_dir: str | None = None
    scenes: frozenset[str] | None = None


def _locate_in_shard(q: _ShardQuery) -> Any:
    from geosense.photos.locate import geotag_photo

    index: Any = q.shard_dir
    if q.scenes is not None:
        from geosense.photos.cache import freeze_scene_cache
        from geosense.photos.index import PhotoIndex

        index = freeze_scene_cache(PhotoIndex.load(q.shard_dir), q.scenes)
    return geotag_photo(index, q.image, config=q.config, lmap=q.map_dir)


def _rank(res: Any) -> tuple[float, float, float]:
    """Best answer first: located, most tag inliers, largest verified cluster."""
    ok = bool(getattr(res, "ok", False))
    return (0.0 if ok else 1.0, -float(getattr(res, "inliers", 0) or 0),
            -float(getattr(res, "cluster_photos", 0) or 0))  # fmt: skip


def locate_sharded(
    index: ShardedIndex | str | os.PathLike[str],
    image: str | os.PathLike[str],
    *,
    config: Any = None,
    near: tuple[float, float, float] | None = None,
    workers: int | None = 1,
    ray_address: str | None = None,
    map_dir: str | os.PathLike[str] | None = None,
) -> tuple[Any, str | None]:
    """Geotag ``image`` with a sharded index; returns ``(GeoContext, shard key or None)``.

    The shards asked: those within ``near = (lat, lon, radius_m)`` of the given position
    (``radius_m = 0``: the shard of that cell alone, which holds every photo within the
    index margin of the cell), else the shard of the query's EXIF GPS tag, else all of them
    (as parallel tasks with ``workers``); the best answer wins (located, most tag inliers,
    largest cluster). With a position and no shard near it, the nearest shard answers.
    ``map_dir`` (a map folder) anchors every shard's answer on the map, as
    :func:`~geosense.photos.locate.geotag_photo`'s ``lmap`` does.
    """
    from geosense.parallel import runtime

    idx = index if isinstance(index, ShardedIndex) else ShardedIndex.load(index)
    if not idx.shards:
        raise PhotoIndexError(f"sharded photo index {idx.root} has no shards")
    pos = near
    if pos is None:
        tag = read_exif_gps(image)
        if tag is not None:
            pos = (tag[0], tag[1], 0.0)
    if pos is not None:
        lat, lon, radius_m = pos
        chosen = idx.route(lat, lon, radius_m) or idx.route(lat, lon, math.inf)[:1]
    else:
        chosen = list(idx.shards)
    md = None if map_dir is None else str(map_dir)
    vis = idx.visible_scenes
    jobs = [
        _ShardQuery(str(idx.root / s.folder), str(image), config, md,
                    None if vis is None else vis.get(s.folder, frozenset()))
        for s in chosen
    ]  # fmt: skip
    with runtime(workers, ray_address) as rt:
        results = rt.map_ordered(_locate_in_shard, jobs, desc="shards", unit="shard",
                                 progress=len(jobs) > 1)  # fmt: skip
    order = sorted(range(len(results)), key=lambda i: (_rank(results[i]), i))
    best = order[0]
    return results[best], chosen[best].key


def parse_near(text: str) -> tuple[float, float, float]:
    """``"LAT,LON,RADIUS_M"`` -> floats, checked.

    >>> parse_near("60.17,24.94,300")
    (60.17, 24.94, 300.0)
    """
    parts = text.split(",")
    try:
        lat, lon, r = (float(p) for p in parts)
    except ValueError:
        raise InputError(f"--near must be LAT,LON,RADIUS_M, got {text!r}") from None
    if not (np.isfinite([lat, lon, r]).all() and -90 <= lat <= 90 and -180 <= lon <= 180):
        raise InputError(f"--near must be LAT,LON,RADIUS_M on the globe, got {text!r}")
    if r <= 0:
        raise InputError(f"--near radius must be > 0 metres, got {r:g}")
    return lat, lon, r

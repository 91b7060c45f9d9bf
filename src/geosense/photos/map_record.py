"""The map an index remembers: ``photos index --map MAP`` records the map folder (its path and
a digest of its content) in ``index.json``; ``photos locate`` and ``eval photos`` anchor on it
when no ``--map`` is given (an explicit ``--map`` wins and is not compared with the record).

A recorded map that is gone, or whose content changed since the index was built (a map
rebuilt from newer OSM data, another map written to the same folder), is a one-line
:class:`~geosense.errors.MapError` (exit 2), never a silent anchoring on another map and
never a silent fall-back to AMIGO: the user gives ``--map`` (used as given) or records the
map again (``photos index PHOTO_DIR -o INDEX --map MAP`` on the existing index).

The digest is the SHA-256 over the folder's files in name order (each file's relative name
and SHA-256), so it changes when any layer or ``meta.json`` does, and not when the folder is
only touched.
"""

from __future__ import annotations

import hashlib
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from geosense.atomic import sha256_file
from geosense.errors import InputError, MapError

__all__ = ["check_map_covers", "map_digest", "map_record", "recorded_map_path"]


def _map_extent(m: Any) -> tuple[float, float, float, float] | None:
    xs, ys = [m.xy[:, 0]] if len(m) else [], [m.xy[:, 1]] if len(m) else []
    for ring in m.buildings.rings:
        xs.append(ring[:, 0])
        ys.append(ring[:, 1])
    if not xs:
        return None
    x, y = np.concatenate(xs), np.concatenate(ys)
    return float(x.min()), float(y.min()), float(x.max()), float(y.max())


def check_map_covers(m: Any, lat: float, lon: float) -> None:
    """:class:`~geosense.errors.MapError` unless ``(lat, lon)`` lies inside the extent of the
    map's landmarks and buildings (a map of another place, or one that does not reach the
    scene, cannot anchor it)."""
    ext = _map_extent(m)
    try:
        cx, cy = (float(v) for v in np.ravel(m.frame.xy(lat, lon)))
    except InputError:  # farther from the map's origin than a local frame reaches
        cx = cy = math.inf
    if ext is None or not (ext[0] <= cx <= ext[2] and ext[1] <= cy <= ext[3]):
        raise MapError(
            f"the map does not cover the scene at {float(lat):.6f}, {float(lon):.6f} "
            "(use the map of the collection's area)"
        )


def map_digest(path: str | os.PathLike[str]) -> str:
    """SHA-256 (hex) of a map folder's content: its files' relative names and SHA-256s, in
    name order (hidden files and sub-folders' hidden files ignored)."""
    root = Path(path)
    h = hashlib.sha256()
    files = sorted(
        p
        for p in root.rglob("*")
        if p.is_file() and not any(s.startswith(".") for s in p.relative_to(root).parts)
    )
    for p in files:
        h.update(p.relative_to(root).as_posix().encode("utf-8") + b"\0")
        h.update(sha256_file(p).encode("ascii") + b"\n")
    return h.hexdigest()


def map_record(
    path: str | os.PathLike[str], positions: Sequence[tuple[float, float]] = ()
) -> dict[str, Any]:
    """The manifest's ``"map"`` entry for the map folder ``path``: ``{"path"`` (absolute),
    ``"sha256"`` (:func:`map_digest`), ``"source_sha256"``, ``"built_at"}`` (from its
    ``meta.json``). The map is loaded first, and when ``positions`` (the collection's GPS
    tags, ``(lat, lon)`` degrees) are given it must cover their median.

    Raises :class:`~geosense.errors.MapError` for a missing or unreadable map, or one that does
    not cover the collection (a map of another city).
    """
    from geosense.maps import LandmarkMap

    root = Path(path).resolve()
    m = LandmarkMap.load(root)
    if len(positions):
        ll = np.asarray(positions, dtype=np.float64)
        lat, lon = np.median(ll, axis=0)
        try:
            check_map_covers(m, float(lat), float(lon))
        except MapError:
            raise MapError(
                f"the map {path} does not cover the collection (its photos' median GPS tag "
                f"{lat:.6f}, {lon:.6f}); use the map of the collection's area"
            ) from None
    return {
        "path": str(root),
        "sha256": map_digest(root),
        "source_sha256": m.meta.get("source_sha256"),
        "built_at": m.meta.get("built_at"),
    }


def recorded_map_path(
    record: dict[str, Any] | None, index_root: str | os.PathLike[str]
) -> Path | None:
    """The map folder an index recorded (``None`` when it recorded none), checked: it must
    still exist and hold the same content (:func:`map_digest`).

    Raises :class:`~geosense.errors.MapError` (one line: what, where, what to do) when it is
    missing or changed.
    """
    if not record:
        return None
    path = Path(str(record.get("path", "")))
    if not path.is_dir():
        raise MapError(
            f"index {index_root} was built with the map {path}, which is missing: "
            "give --map MAP (or record one with `photos index ... --map MAP`)"
        )
    if map_digest(path) != record.get("sha256"):
        raise MapError(
            f"the map {path} recorded by index {index_root} has changed since the index was "
            "built: give --map MAP to use it anyway, or record it again with "
            "`photos index PHOTO_DIR -o INDEX --map MAP`"
        )
    return path

"""The scene cache: levelled scene models stored in the index, so later queries only register.

Scene models are cached in ``INDEX/scenes/<key>/``::

    scene.json   {"format": "geosense-scene", "version": 2, "key", "names" (requested photos),
                  "registered" (photos SfM placed), "up" (3, model frame), "n_points",
                  "files": {"model/cameras.bin": sha256, ...}}
    model/       the Reconstruction (COLMAP binary: cameras.bin, images.bin, points3D.bin, ...)

A scene is written into a temporary folder inside ``scenes/`` and renamed into place under the
index lock; an existing valid scene of the same key is kept (another process wrote the same
model). The model files' SHA-256 are checked before pycolmap reads them: a damaged file can
crash COLMAP. A scene that is unreadable, damaged or of another version is treated as absent:
it is removed (with one warning when damaged) and rebuilt by the next query that needs it.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from geosense.atomic import sha256_file, write_json
from geosense.errors import PhotoIndexError
from geosense.photos.colmap import index_lock
from geosense.photos.index import PhotoIndex
from geosense.photos.sfm import SceneModel, level_rotation, scene_key

__all__ = [
    "FAILED_SFM_FORMAT",
    "SCENE_FORMAT",
    "SCENE_VERSION",
    "cached_scenes",
    "failed_sfm_key",
    "find_cached_scene",
    "freeze_scene_cache",
    "load_cached_scene",
    "load_scene",
    "record_failed_sfm",
    "save_scene",
    "scene_key",
    "scene_keys",
    "sfm_failed_before",
]

log = logging.getLogger(__name__)

SCENE_FORMAT = "geosense-scene"
SCENE_VERSION = 2
FAILED_SFM_FORMAT = "geosense-failed-sfm"

_warned: set[str] = set()


def _manifest(scene: SceneModel, files: dict[str, str]) -> dict[str, Any]:
    return {
        "format": SCENE_FORMAT,
        "version": SCENE_VERSION,
        "key": scene.key,
        "names": sorted(scene.names),
        "registered": scene.registered,
        "up": scene.up.tolist(),
        "n_points": int(scene.rec.num_points3D()),
        "up_degenerate": bool(scene.up_degenerate),
        "files": files,
    }


def _read_manifest(folder: Path) -> dict[str, Any] | None:
    """``scene.json`` of a scene folder, or ``None`` when unreadable or of another version."""
    try:
        d = json.loads((folder / "scene.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    if not isinstance(d, dict) or d.get("format") != SCENE_FORMAT:
        return None
    if d.get("version") != SCENE_VERSION or not isinstance(d.get("files"), dict):
        return None
    if not isinstance(d.get("registered"), list) or d.get("key") != folder.name:
        return None
    return d


def _files_intact(folder: Path, files: dict[str, Any]) -> bool:
    try:
        return bool(files) and all(
            (folder / rel).is_file() and sha256_file(folder / rel) == sha
            for rel, sha in files.items()
        )
    except (OSError, TypeError, ValueError):
        return False


def _usable(folder: Path) -> bool:
    meta = _read_manifest(folder)
    return meta is not None and _files_intact(folder, meta["files"])


def _discard(idx: PhotoIndex, folder: Path, why: str) -> None:
    """Remove a cached scene that cannot be used, unless another process has replaced it by
    a good one meanwhile (checked again under the index lock); warn once per process for a
    damaged one."""
    with index_lock(idx.root):
        if not folder.exists() or _usable(folder):
            return
        shutil.rmtree(folder, ignore_errors=True)
    if why != "stale" and str(folder) not in _warned:
        _warned.add(str(folder))
        log.warning("ignoring %s cached scene %s (removed; it is rebuilt when needed)", why, folder)


def save_scene(idx: PhotoIndex, scene: SceneModel) -> Path:
    """Write a scene model into the index's cache (atomically; a valid scene of the same key
    written meanwhile by another process is kept). Returns its folder."""
    dest = idx.scenes_dir / scene.key
    with index_lock(idx.root):
        idx.scenes_dir.mkdir(exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{scene.key}.", suffix=".tmp", dir=idx.scenes_dir))
    try:
        os.chmod(tmp, 0o755)
        (tmp / "model").mkdir()
        scene.rec.write(tmp / "model")
        files = {f"model/{p.name}": sha256_file(p) for p in sorted((tmp / "model").iterdir())}
        write_json(tmp / "scene.json", _manifest(scene, files))
        with index_lock(idx.root):
            if dest.exists() and _usable(dest):
                return dest
            if dest.exists():
                shutil.rmtree(dest)
            os.replace(tmp, dest)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return dest


def cached_scenes(idx: PhotoIndex) -> list[dict[str, Any]]:
    """Manifests (``scene.json``) of the cached scene models, by key. Folders that are not a
    readable scene of this version are removed (see the module docstring); temporary folders
    of scenes being written are left alone."""
    out: list[dict[str, Any]] = []
    if not idx.scenes_dir.is_dir():
        return out
    visible = getattr(idx, "visible_scenes", None)
    for folder in sorted(p for p in idx.scenes_dir.iterdir() if p.is_dir()):
        if folder.name.startswith(".") or (visible is not None and folder.name not in visible):
            continue
        d = _read_manifest(folder)
        if d is None:
            stale = _is_other_version(folder)
            _discard(idx, folder, "stale" if stale else "unreadable")
            continue
        out.append(d)
    return out


def scene_keys(root: Path) -> frozenset[str]:
    """Keys of the scenes cached in the index at ``root`` now (folder names; temporary
    folders of scenes being written excluded; nothing is read or checked)."""
    d = Path(root) / "scenes"
    if not d.is_dir():
        return frozenset()
    return frozenset(p.name for p in d.iterdir() if p.is_dir() and not p.name.startswith("."))


def freeze_scene_cache(idx: PhotoIndex, keys: frozenset[str] | None = None) -> PhotoIndex:
    """A view of ``idx`` that finds only the scenes cached now (or ``keys``): queries answered
    through it give the same answers in any order and on any number of workers, because none
    of them reads a scene another one wrote meanwhile (new scenes are still saved, for later
    runs). Already frozen: kept as it is."""
    import dataclasses

    if idx.visible_scenes is not None and keys is None:
        return idx
    return dataclasses.replace(
        idx, visible_scenes=scene_keys(idx.root) if keys is None else frozenset(keys)
    )


def _is_other_version(folder: Path) -> bool:
    try:
        d = json.loads((folder / "scene.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return False
    return (
        isinstance(d, dict)
        and d.get("format") == SCENE_FORMAT
        and d.get("version") != SCENE_VERSION
    )


def find_cached_scene(
    idx: PhotoIndex,
    cluster: list[str],
    *,
    verified: list[str] | None = None,
    exclude: set[str] = frozenset(),  # type: ignore[assignment]
    min_overlap: float = 0.5,
    min_photos: int = 2,
) -> dict[str, Any] | None:
    """The cached scene best placed to register the query, or ``None``.

    It must have registered at least ``min_overlap`` of the ``verified`` photos (the retrieved
    photos the query geometrically matches, whose matches become its 2D-3D correspondences;
    the whole ``cluster`` when not given) and ``min_photos`` of the cluster, and no
    ``exclude``d photo. Among those, most verified photos win, then most cluster photos. (A
    500 m cluster can hold several places, each its own model: overlap with the whole cluster
    would reject the right one and accept a neighbour's.)
    """
    target = set(verified) if verified else set(cluster)
    cl = set(cluster)
    best, best_n = None, (0, 0)
    for d in cached_scenes(idx):
        reg = set(d.get("registered", []))
        if reg & set(exclude):
            continue
        n = (len(reg & target), len(reg & cl))
        if n[0] >= max(1.0, min_overlap * len(target)) and n[1] >= min_photos and n > best_n:
            best, best_n = d, n
    return best


def load_scene(idx: PhotoIndex, key: str) -> SceneModel:
    """Load a cached scene model; :class:`PhotoIndexError` when it is absent or damaged."""
    import pycolmap

    folder = idx.scenes_dir / key
    with index_lock(idx.root):
        meta = _read_manifest(folder)
        if meta is None or not _files_intact(folder, meta["files"]):
            raise PhotoIndexError(f"corrupt cached scene {folder}")
        try:
            up = np.asarray(meta["up"], dtype=np.float64).reshape(3)
            names = [str(n) for n in meta["names"]]
            degenerate = bool(meta.get("up_degenerate", False))
            if not (np.all(np.isfinite(up)) and np.linalg.norm(up) > 0):
                raise ValueError("bad upright vector")
            rec = pycolmap.Reconstruction(folder / "model")
        except (RuntimeError, ValueError, IndexError, KeyError, TypeError):
            raise PhotoIndexError(f"corrupt cached scene {folder}") from None
    return SceneModel(
        key, names, rec, up, level_rotation(up), cached=True, up_degenerate=degenerate
    )


def load_cached_scene(idx: PhotoIndex, key: str) -> SceneModel | None:
    """:func:`load_scene`, with a damaged scene treated as absent (removed, one warning)."""
    try:
        return load_scene(idx, key)
    except PhotoIndexError:
        folder = idx.scenes_dir / key
        if folder.exists():
            _discard(idx, folder, "damaged")
        return None


# ------------------------------------------------------------------------ failed reconstructions


def failed_sfm_key(
    names: list[str],
    query_sha256: str,
    *,
    seed: int,
    mapper_threads: int,
    query_features: Any = None,
    narrow: bool = False,
) -> str:
    """Key of one reconstruction attempt: the cluster's photos (order-free; their features are
    the index's), the query's content and the features SfM is given for it
    (``query_features``, a :class:`~geosense.photos.index.Features`: they depend on
    ``query_first_octave`` and its fallback, not only on the file), the settings that decide
    the mapping's outcome (seeded, so the same key gives the same result) and the pycolmap
    version (another COLMAP may succeed where this one failed). ``narrow``: the
    narrow-baseline attempt (``PhotoConfig.sfm_narrow_retry``; keys without it unchanged)."""
    import pycolmap

    doc: dict[str, Any] = {"names": sorted(names), "query_sha256": query_sha256,
                           "seed": int(seed), "mapper_threads": int(mapper_threads),
                           "pycolmap": str(getattr(pycolmap, "__version__", "?"))}  # fmt: skip
    if query_features is not None:
        h = hashlib.sha256()
        for a in (query_features.keypoints, query_features.descriptors):
            arr = np.ascontiguousarray(a)
            h.update(f"{arr.dtype}{arr.shape}".encode())
            h.update(arr.tobytes())
        doc["query_features"] = h.hexdigest()
    if narrow:
        doc["narrow"] = True
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:24]


def sfm_failed_before(idx: PhotoIndex, key: str) -> bool:
    """Whether the reconstruction ``key`` (:func:`failed_sfm_key`) failed before and was
    recorded in ``INDEX/failed/<key>.json`` (an unreadable record counts as none)."""
    try:
        d = json.loads((idx.root / "failed" / f"{key}.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return False
    return isinstance(d, dict) and d.get("format") == FAILED_SFM_FORMAT and d.get("key") == key


def record_failed_sfm(idx: PhotoIndex, key: str, names: list[str], query_sha256: str) -> Path:
    """Remember that the reconstruction ``key`` failed (``INDEX/failed/<key>.json``, written
    atomically), so the same query on the same cluster does not run it again."""
    folder = idx.root / "failed"
    with index_lock(idx.root):
        folder.mkdir(exist_ok=True)
    return write_json(folder / f"{key}.json", {
        "format": FAILED_SFM_FORMAT, "version": 1, "key": key, "names": sorted(names),
        "query_sha256": query_sha256,
    })  # fmt: skip

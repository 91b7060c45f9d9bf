"""The words a scene's photos show, lifted onto the scene model's 3-D points (sign anchors).

Each registered collection photo of a scene is read once with geosense's text spotting
(:func:`geosense.spotting.pipeline.spot`, RapidOCR by default): one entry per text line (a
sign's name is one line), its confidence and box. The readings are cached per scene in
``INDEX/words/<scene key>.json`` (each photo's entry keyed by the photo's SHA-256 and the
spotting settings, so a changed photo or other settings are read again), so a query on a
cached scene runs no OCR.

Reading at index time (``photos index --words``, :func:`read_index_words`): every photo of the
index is read once, the readings kept per photo in ``INDEX/words/photos.json`` (same keys: the
photo's SHA-256 and the spotting settings), spread over the index's workers like its SIFT; a
scene's first query then takes its photos' lines from there and runs no OCR either.

Lifting: a line's box (grown by ``grow`` of its size on each side) holds the 2-D keypoints of
that photo that the model triangulated; the median of their 3-D points (levelled) is where
the sign stands in the model. A box with fewer than ``min_points`` such points is not lifted.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geosense.atomic import write_json
from geosense.config import to_dict
from geosense.photos.sfm import SceneModel

__all__ = [
    "WORDS_FORMAT",
    "SceneWord",
    "lift_words",
    "read_index_words",
    "read_lines",
    "scene_lines",
]

log = logging.getLogger(__name__)

WORDS_FORMAT = "geosense-scene-words"
WORDS_VERSION = 1
PHOTO_WORDS_FORMAT = "geosense-photo-words"
PHOTO_WORDS_FILE = "photos.json"  # INDEX/words/photos.json: the index-time readings


@dataclass(frozen=True)
class SceneWord:
    """A text line read in a scene photo and lifted to the model.

    ``xyz`` (3,) levelled model coordinates (median of the box's 3-D points), ``camera_xyz``
    (3,) that photo's levelled camera centre, ``n_points`` how many 3-D points the box held;
    ``box`` ``[x0, y0, x1, y1]`` pixels.
    """

    text: str
    confidence: float
    image: str
    box: tuple[float, float, float, float]
    xyz: NDArray[np.float64]
    camera_xyz: NDArray[np.float64]
    n_points: int


def read_lines(path: str | os.PathLike[str], config: Any = None, engine: Any = None) -> list[
        dict[str, Any]]:  # fmt: skip
    """The text lines of one photo: ``[{"text", "confidence", "box"}]`` (box in pixels)."""
    from geosense.spotting.pipeline import spot

    res = spot(path, config=config, engine=engine)
    return [
        {"text": ln.text, "confidence": round(float(ln.confidence), 4),
         "box": [round(float(v), 2) for v in ln.box]}
        for ln in res.lines
    ]  # fmt: skip


def _cache_path(index_root: Path, key: str) -> Path:
    return index_root / "words" / f"{key}.json"


def _read_entries(path: Path, fmt: str) -> dict[str, Any]:
    """The ``"photos"`` entries of a words file of format ``fmt`` (``{}`` when absent, of
    another format or version, or unreadable: those photos are read again)."""
    if not path.is_file():
        return {}
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        if doc.get("format") != fmt or doc.get("version") != WORDS_VERSION:
            return {}
        return dict(doc.get("photos") or {})
    except (OSError, ValueError, AttributeError, TypeError):
        log.warning("ignoring unreadable words file %s", path)
        return {}


def _is_hit(hit: Any, sha256: str, settings: dict[str, Any]) -> bool:
    return (
        isinstance(hit, dict)
        and hit.get("sha256") == sha256
        and hit.get("settings") == settings
        and isinstance(hit.get("lines"), list)
    )


def _store(index_root: Path, path: Path, fmt: str, new: dict[str, Any]) -> None:
    """Merge ``new`` entries into the words file ``path`` under the index lock (re-read
    there, so a concurrent writer's entries are kept) and write it atomically."""
    from geosense.photos.colmap import index_lock

    with index_lock(index_root):
        merged = _read_entries(path, fmt)
        merged.update(new)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(path, {"format": fmt, "version": WORDS_VERSION, "photos": merged})


def scene_lines(
    index: Any,
    key: str,
    names: Sequence[str],
    *,
    config: Any = None,
    store: bool = True,
) -> tuple[dict[str, list[dict[str, Any]]], int]:
    """The text lines of the photos ``names`` of ``index`` (a
    :class:`~geosense.photos.index.PhotoIndex`) for the scene ``key``, read once and cached;
    returns ``(lines by photo name, photos read now)``. ``config`` a
    :class:`~geosense.spotting.config.SpottingConfig` (default settings when ``None``).
    ``store=False`` uses what is cached but writes nothing into the index (a query run with
    ``use_cache=False``, AMIGO's way, caches nothing)."""
    from geosense.spotting.config import SpottingConfig
    from geosense.spotting.engines import get_engine

    cfg = config or SpottingConfig()
    settings = to_dict(cfg)
    root = Path(index.root)
    path = _cache_path(root, key)
    cached = _read_entries(path, WORDS_FORMAT)
    at_index: dict[str, Any] | None = None  # INDEX/words/photos.json, read when needed
    recs = index.by_name
    out: dict[str, list[dict[str, Any]]] = {}
    todo = []
    for n in names:
        if n not in recs:
            continue
        hit = cached.get(n)
        if not _is_hit(hit, recs[n].sha256, settings):
            if at_index is None:
                at_index = _read_entries(root / "words" / PHOTO_WORDS_FILE, PHOTO_WORDS_FORMAT)
            hit = at_index.get(n)
        if _is_hit(hit, recs[n].sha256, settings):
            out[n] = hit["lines"]
        else:
            todo.append(n)
    if todo:
        engine = get_engine(cfg)
        new: dict[str, Any] = {}
        for n in todo:
            lines = read_lines(index.photo_dir / n, cfg, engine)
            out[n] = lines
            new[n] = {"sha256": recs[n].sha256, "settings": settings, "lines": lines}
        if store:
            _store(root, path, WORDS_FORMAT, new)
    return out, len(todo)


@dataclass(frozen=True)
class ReadJob:
    """One task of index-time reading: the photos ``names`` of ``photo_dir`` read with the
    spotting settings ``config`` (a :class:`~geosense.spotting.config.SpottingConfig`).
    Picklable: a Ray task's argument."""

    photo_dir: Path
    names: tuple[str, ...]
    config: Any


def read_chunk(job: ReadJob) -> list[list[dict[str, Any]]]:
    """The text lines of each photo of ``job``, in order (:func:`read_lines`; one OCR engine
    for the chunk). Writes nothing; runs wherever the photo folder is visible."""
    from geosense.spotting.engines import get_engine

    engine = get_engine(job.config)
    return [read_lines(job.photo_dir / n, job.config, engine) for n in job.names]


def _read_job_size(job: ReadJob) -> int:
    return len(job.names)


def read_index_words(
    index: Any,
    rt: Any = None,
    *,
    config: Any = None,
    progress: bool = True,
) -> int:
    """Read every photo of ``index`` (a :class:`~geosense.photos.index.PhotoIndex`) not read
    yet with these settings, into ``INDEX/words/photos.json``; returns how many were read now.

    ``rt`` a :class:`~geosense.parallel.Runtime` (default in-process): chunks of photos as its
    tasks, a progress bar over photos; each finished chunk is merged into the file under the
    index lock and written atomically, so an interrupted run keeps what it read and a query
    reading the file meanwhile sees a whole one. ``config`` a
    :class:`~geosense.spotting.config.SpottingConfig` (default settings when ``None``); the
    same settings a query's :func:`scene_lines` uses, or its entries are not hits.
    """
    from geosense.parallel import Runtime
    from geosense.spotting.config import SpottingConfig

    rt = rt or Runtime(workers=1)
    cfg = config or SpottingConfig()
    settings = to_dict(cfg)
    root = Path(index.root)
    path = root / "words" / PHOTO_WORDS_FILE
    have = _read_entries(path, PHOTO_WORDS_FORMAT)
    recs = index.by_name
    todo = sorted(n for n in recs if not _is_hit(have.get(n), recs[n].sha256, settings))
    if not todo:
        return 0
    size = 8 if rt.in_process else max(1, min(8, -(-len(todo) // (4 * rt.parallelism))))
    jobs = [ReadJob(Path(index.photo_dir), tuple(todo[i : i + size]), cfg)
            for i in range(0, len(todo), size)]  # fmt: skip
    results = rt.imap_ordered(read_chunk, jobs, desc="words", unit="photo",
                              progress=progress, size=_read_job_size)  # fmt: skip
    for job, lines in zip(jobs, results, strict=True):
        new = {n: {"sha256": recs[n].sha256, "settings": settings, "lines": ln}
               for n, ln in zip(job.names, lines, strict=True)}  # fmt: skip
        _store(root, path, PHOTO_WORDS_FORMAT, new)
    return len(todo)


def lift_words(
    scene: SceneModel,
    lines: dict[str, list[dict[str, Any]]],
    *,
    grow: float = 0.1,
    min_points: int = 3,
) -> list[SceneWord]:
    """Each line of each registered photo lifted to the model (see the module docstring);
    photos not in the model and boxes without ``min_points`` 3-D points are left out."""
    rec = scene.rec
    out: list[SceneWord] = []
    xyz_of = None
    for name in sorted(lines):
        if not lines[name]:
            continue
        im = rec.find_image_with_name(name)
        if im is None or not im.has_pose:
            continue
        obs = im.get_observation_points2D()
        if not len(obs):
            continue
        if xyz_of is None:
            xyz_of = {k: p.xyz for k, p in rec.points3D.items()}
        uv = np.array([p.xy for p in obs], dtype=np.float64).reshape(-1, 2)
        ids = [p.point3D_id for p in obs]
        cam = scene.level(np.asarray(im.projection_center(), dtype=np.float64))
        for ln in lines[name]:
            x0, y0, x1, y1 = (float(v) for v in ln["box"])
            gx, gy = grow * (x1 - x0), grow * (y1 - y0)
            inside = np.flatnonzero(
                (uv[:, 0] >= x0 - gx) & (uv[:, 0] <= x1 + gx)
                & (uv[:, 1] >= y0 - gy) & (uv[:, 1] <= y1 + gy)
            )  # fmt: skip
            if len(inside) < min_points:
                continue
            pts = scene.level(np.array([xyz_of[ids[i]] for i in inside], dtype=np.float64))
            word = SceneWord(
                text=str(ln["text"]), confidence=float(ln["confidence"]), image=name,
                box=(x0, y0, x1, y1), xyz=np.median(pts, axis=0), camera_xyz=cam,
                n_points=len(inside),
            )  # fmt: skip
            out.append(word)
    return out


def words_path(index_root: str | os.PathLike[str], key: str) -> Path:
    """Where the scene ``key``'s readings are cached."""
    return _cache_path(Path(index_root), key)

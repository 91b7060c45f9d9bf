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

import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geosense.config import to_dict
from geosense.photos.index_words import (
    PHOTO_WORDS_FILE,
    PHOTO_WORDS_FORMAT,
    is_hit,
    read_entries,
    read_index_words,
    read_lines,
    store_entries,
)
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


def _cache_path(index_root: Path, key: str) -> Path:
    return index_root / "words" / f"{key}.json"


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
    cached = read_entries(path, WORDS_FORMAT)
    at_index: dict[str, Any] | None = None  # INDEX/words/photos.json, read when needed
    recs = index.by_name
    out: dict[str, list[dict[str, Any]]] = {}
    todo = []
    for n in names:
        if n not in recs:
            continue
        hit = cached.get(n)
        if not is_hit(hit, recs[n].sha256, settings):
            if at_index is None:
                at_index = read_entries(root / "words" / PHOTO_WORDS_FILE, PHOTO_WORDS_FORMAT)
            hit = at_index.get(n)
        if is_hit(hit, recs[n].sha256, settings):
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
            store_entries(root, path, WORDS_FORMAT, new)
    return out, len(todo)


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

"""Text spotting of an index's photos for the sign anchors, and the words files' shared rules.

:func:`read_lines` reads one photo (geosense's spotting, RapidOCR by default): one entry per
text line, its confidence and box. :func:`read_index_words` (``photos index --words``) reads
every photo of an index once into ``INDEX/words/photos.json`` (each entry keyed by the photo's
SHA-256 and the spotting settings, so a changed photo or other settings are read again),
spread over the index's workers like its SIFT, so a scene's first query runs no OCR
(:func:`geosense.photos.scene_words.scene_lines` takes its lines from there). Every words file
is merged under the index lock and written atomically (:func:`store_entries`).
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from geosense.atomic import write_json
from geosense.config import to_dict

__all__ = [
    "PHOTO_WORDS_FILE",
    "PHOTO_WORDS_FORMAT",
    "WORDS_VERSION",
    "ReadJob",
    "is_hit",
    "read_chunk",
    "read_entries",
    "read_index_words",
    "read_lines",
    "store_entries",
]

log = logging.getLogger(__name__)

WORDS_VERSION = 1
PHOTO_WORDS_FORMAT = "geosense-photo-words"
PHOTO_WORDS_FILE = "photos.json"  # INDEX/words/photos.json: the index-time readings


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


def read_entries(path: Path, fmt: str) -> dict[str, Any]:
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


def is_hit(hit: Any, sha256: str, settings: dict[str, Any]) -> bool:
    return (
        isinstance(hit, dict)
        and hit.get("sha256") == sha256
        and hit.get("settings") == settings
        and isinstance(hit.get("lines"), list)
    )


def store_entries(index_root: Path, path: Path, fmt: str, new: dict[str, Any]) -> None:
    """Merge ``new`` entries into the words file ``path`` under the index lock (re-read
    there, so a concurrent writer's entries are kept) and write it atomically."""
    from geosense.photos.colmap import index_lock

    with index_lock(index_root):
        merged = read_entries(path, fmt)
        merged.update(new)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(path, {"format": fmt, "version": WORDS_VERSION, "photos": merged})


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
    have = read_entries(path, PHOTO_WORDS_FORMAT)
    recs = index.by_name
    todo = sorted(n for n in recs if not is_hit(have.get(n), recs[n].sha256, settings))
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
        store_entries(root, path, PHOTO_WORDS_FORMAT, new)
    return len(todo)

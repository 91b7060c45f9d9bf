"""One-call evaluations: read the dataset, run the pipeline, write the report folder.

These are what ``geosense eval signs|photos`` and ``geosense demo`` call.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from geosense.atomic import check_output_dir
from geosense.eval import report
from geosense.eval.datasets import load_photos_dataset, load_signs_dataset
from geosense.eval.photos_eval import (
    PhotosEvalConfig,
    check_map_covers_photos,
    evaluate_photos,
    open_index,
)
from geosense.eval.signs_eval import SignsEvalConfig, check_map_matches, evaluate_signs

log = logging.getLogger(__name__)

HEADLINE_SIGNS = (
    "n_poses", "mean_error_m", "median_error_m", "within_10m", "within_25m", "failure_rate",
    "text_spotting_failure_rate", "association_failure_rate", "ambiguous_rate",
    "inside_radius_rate", "confident_far", "gps",
)  # fmt: skip
HEADLINE_PHOTOS = ("n_queries", "located_fraction", "user", "scene", "distance", "heading",
                   "gps_sensor", "amigo", "n_anchored", "n_rotation_only",
                   "n_ambiguous")  # fmt: skip


def eval_signs(
    dataset: str | Path,
    map_path: str | Path | Any,
    out: str | Path,
    cfg: SignsEvalConfig = SignsEvalConfig(),
    *,
    engine_config: Any = None,
    locators: dict[str, Any] | None = None,
    progress: bool = True,
    workers: int | None = 1,
    ray_address: str | None = None,
) -> dict[str, Any]:
    """Evaluate sign localization on ``dataset`` with the map at ``map_path`` (a folder or a
    loaded :class:`~geosense.maps.LandmarkMap`); write ``out``; return ``results.json``.

    ``out`` is checked first: a folder that is not a report is refused before any work (and
    ``workers`` / ``ray_address``, see :func:`~geosense.eval.signs_eval.evaluate_signs`).
    """
    from geosense.maps import LandmarkMap
    from geosense.parallel import check_workers, resolve_address

    check_output_dir(out, kind=report.REPORT_KIND)
    resolve_address(ray_address, check_workers(workers))
    ds = load_signs_dataset(dataset)
    lmap = map_path if isinstance(map_path, LandmarkMap) else LandmarkMap.load(map_path)
    warn = check_map_matches(lmap, ds)
    if warn:
        log.warning(warn)
    ev = evaluate_signs(
        lmap, ds, cfg, engine_config=engine_config, locators=locators, progress=progress,
        workers=workers, ray_address=ray_address,
    )  # fmt: skip
    return report.write_signs_report(ev, lmap, ds, out)


def eval_photos(
    dataset: str | Path,
    out: str | Path,
    cfg: PhotosEvalConfig = PhotosEvalConfig(),
    *,
    index_path: str | Path | None = None,
    rebuild_index: bool = False,
    map_path: str | Path | None = None,
    photo_config: Any = None,
    geotagger: Any = None,
    index: Any = None,
    progress: bool = True,
    workers: int | None = 1,
    ray_address: str | None = None,
) -> dict[str, Any]:
    """Evaluate photo geotagging on ``dataset``; the index is built at ``index_path`` (default
    ``DATASET/index``) or reused when it is already there. ``map_path`` (optional; default
    the map the index recorded with ``photos index --map``) anchors every query on the map
    (:mod:`geosense.photos.anchor`; ``photo_config.anchor=False`` keeps AMIGO's fit) and
    gives the bird's-eye views streets and buildings; it must cover
    the collection (:class:`~geosense.errors.MapError`). Writes ``out``; returns
    ``results.json``.

    ``out`` is checked first: a folder that is not a report is refused before any work (and
    ``workers`` / ``ray_address``, see :func:`~geosense.eval.photos_eval.evaluate_photos`).
    """
    from geosense.parallel import check_workers, resolve_address

    check_output_dir(out, kind=report.REPORT_KIND)
    resolve_address(ray_address, check_workers(workers))
    ds = load_photos_dataset(dataset)
    lmap = None
    if map_path is not None:  # checked before an index is built
        from geosense.maps import LandmarkMap

        lmap = LandmarkMap.load(map_path)
        check_map_covers_photos(lmap, ds)
    ipath = Path(index_path) if index_path else ds.root / "index"
    if index is None:
        index = open_index(ds, ipath, rebuild=rebuild_index, workers=workers,
                           ray_address=ray_address)  # fmt: skip
    if map_path is None and getattr(index, "map", None):
        # the map the index remembers (`photos index --map`); missing or changed: MapError
        from geosense.maps import LandmarkMap
        from geosense.photos.map_record import recorded_map_path

        map_path = recorded_map_path(index.map, index.root)
        lmap = LandmarkMap.load(map_path)
        check_map_covers_photos(lmap, ds)
    from geosense.photos.shards import ShardedIndex

    if geotagger is None and isinstance(index, ShardedIndex):
        from geosense.eval.photos_eval import sharded_geotagger

        geotagger = sharded_geotagger(ds, photo_config, map_dir=map_path)
    ev = evaluate_photos(
        ds, index, cfg, photo_config=photo_config, geotagger=geotagger, progress=progress,
        index_path=ipath, lmap=lmap, workers=workers, ray_address=ray_address,
    )  # fmt: skip
    return report.write_photos_report(ev, ds, out, lmap=lmap)


def headline(res: dict[str, Any], keys: tuple[str, ...]) -> dict[str, Any]:
    """The summary part of a results document (no per-pose / per-query rows)."""
    return {k: res[k] for k in keys if k in res}

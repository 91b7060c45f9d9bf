"""Evaluation of photo geotagging (AMIGO, Section 4) on a simulated photo dataset.

The collection is indexed once (or an existing index is reused), every query is geotagged and
its user location, scene location, user-scene distance and viewing angle are compared with the
truth; the phone GPS fix of each query is the "GPS sensor" baseline of AMIGO's Table 1. As in the
paper, the error statistics are over the queries that were located; the located fraction is
reported beside them. A query that raises is recorded with ``status="error"``; the evaluation
goes on.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from geosense.config import load
from geosense.errors import GeosenseError, InputError
from geosense.eval import metrics
from geosense.eval.datasets import PhotosDataset

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PhotosEvalConfig:
    """Settings of a photo evaluation.

    n_views : number of sample queries drawn as bird's-eye views (AMIGO Fig. 3). Default 3.
    """

    n_views: int = 3

    def __post_init__(self) -> None:
        if self.n_views < 0:
            raise InputError("n_views must be >= 0")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PhotosEvalConfig:
        """Deprecated spelling of ``geosense.config.load(PhotosEvalConfig, d)``."""
        return load(cls, d)


Geotagger = Callable[[Any, Path], dict[str, Any]]
"""``geotagger(index, image_path) -> GeoContext.to_dict()``."""


def default_geotagger(photo_config: Any = None, lmap: Any = None) -> Geotagger:
    """:func:`geosense.photos.locate.geotag_photo` (anchored on ``lmap`` when given),
    returning the ``to_dict()`` document."""

    def run(index: Any, image: Path) -> dict[str, Any]:
        from geosense.photos.locate import geotag_photo

        kw: dict[str, Any] = {"config": photo_config} if photo_config is not None else {}
        if lmap is not None:
            kw["lmap"] = lmap
        return geotag_photo(index, image, **kw).to_dict()

    return run


def check_map_covers_photos(lmap: Any, ds: PhotosDataset) -> None:
    """:class:`~geosense.errors.MapError` unless the map covers the middle of the dataset's
    query GPS fixes (a map of another city is refused before any query runs)."""
    from geosense.photos.anchor import check_map_covers

    fixes = [q["gps"] for q in ds.queries if q.get("gps")]
    if not fixes:
        return
    lat = float(np.median([g["lat"] for g in fixes]))
    lon = float(np.median([g["lon"] for g in fixes]))
    check_map_covers(lmap, lat, lon)


def sharded_geotagger(
    ds: PhotosDataset, photo_config: Any = None, map_dir: str | Path | None = None
) -> Geotagger:
    """:func:`geosense.photos.shards.locate_sharded` for a sharded index: each query routed
    by its phone GPS fix to the shard of the fix's cell (which holds every photo within the
    index margin of the cell), like a phone that sends its coarse position; a query without
    a fix asks every shard. ``map_dir`` anchors each answer on that map."""
    fixes = {ds.root / q["name"]: q.get("gps") for q in ds.queries}

    def run(index: Any, image: Path) -> dict[str, Any]:
        from geosense.photos.shards import locate_sharded

        g = fixes.get(image)
        near = None if not g else (float(g["lat"]), float(g["lon"]), 0.0)
        res, _ = locate_sharded(index, image, config=photo_config, near=near, map_dir=map_dir)
        return res.to_dict()

    return run


def open_index(
    ds: PhotosDataset,
    index_path: Path,
    *,
    rebuild: bool = False,
    workers: int | None = 1,
    ray_address: str | None = None,
) -> Any:
    """Load the index at ``index_path`` or build it from the dataset's collection there
    (on ``workers`` / ``ray_address``, :func:`geosense.photos.index.build_index`).

    Raises
    ------
    InputError
        ``index_path`` is a non-empty folder that is not a photo index (it is never replaced).
    """
    from geosense.atomic import check_output_dir
    from geosense.photos.index import PhotoIndex, build_index
    from geosense.photos.shards import ShardedIndex, is_sharded

    if is_sharded(index_path) and not rebuild:  # built by `photos index --shard-m`
        return ShardedIndex.load(index_path)
    if index_path.exists() and not rebuild:
        try:
            return PhotoIndex.load(index_path)
        except GeosenseError as exc:
            check_output_dir(index_path, kind="photo-index")  # only an index is rebuilt over
            log.warning("cannot reuse index %s (%s); rebuilding", index_path, exc)
    else:
        check_output_dir(index_path, kind="photo-index")
    log.info("indexing %s -> %s", ds.collection_dir, index_path)
    return build_index(ds.collection_dir, index_path, gps_csv=ds.collection_csv,
                       workers=workers, ray_address=ray_address)  # fmt: skip


def _get(d: Any, *keys: str) -> Any:
    for k in keys:
        if not isinstance(d, dict):
            return None
        d = d.get(k)
    return d


def evaluate_query(
    index: Any, ds: PhotosDataset, query: dict[str, Any], geotagger: Geotagger
) -> dict[str, Any]:
    """Geotag one query and score it; never raises for a failing geotagger."""
    name = query["name"]
    truth = ds.truth[name]
    rec: dict[str, Any] = {
        "name": name,
        "true_lat": float(truth["lat"]),
        "true_lon": float(truth["lon"]),
        "true_heading_deg": float(truth["heading_deg"]),
        "true_scene": truth.get("scene"),
        "true_distance_m": truth.get("distance_m"),
    }
    gps = query.get("gps")
    rec["gps_error_m"] = (
        float(metrics.position_errors_m(gps["lat"], gps["lon"], truth["lat"], truth["lon"]))
        if gps
        else None
    )
    rec["gps"] = gps
    t0 = time.perf_counter()
    try:
        ctx = geotagger(index, ds.root / name)
    except Exception as exc:  # a failing query is counted, not fatal
        log.warning("query %s failed: %s: %s", name, type(exc).__name__, exc)
        ctx = {"status": "error", "reason": f"{type(exc).__name__}: {exc}"}
    rec["seconds"] = time.perf_counter() - t0
    status = str(ctx.get("status", "unknown"))
    ok = status == "ok" and ctx.get("lat") is not None and ctx.get("lon") is not None
    rec["status"] = status
    rec["reason"] = ctx.get("reason")
    rec["lat"] = float(ctx["lat"]) if ok else None
    rec["lon"] = float(ctx["lon"]) if ok else None
    rec["heading_deg"] = metrics.json_float(ctx.get("heading_deg")) if ok else None
    rec["scene"] = ctx.get("scene") if ok else None
    rec["distance_m"] = metrics.json_float(ctx.get("distance_m")) if ok else None
    rec["cluster"] = ctx.get("cluster")
    rec["anchor_status"] = _get(ctx, "details", "anchor", "status")
    amigo = _get(ctx, "details", "amigo") if ok else None
    rec["amigo_user_error_m"] = (
        float(metrics.position_errors_m(amigo["lat"], amigo["lon"], truth["lat"], truth["lon"]))
        if amigo
        else None
    )
    rec["amigo_heading_error_deg"] = (
        float(metrics.angular_errors_deg(amigo["heading_deg"], truth["heading_deg"]))
        if amigo and amigo.get("heading_deg") is not None
        else None
    )
    rec["references"] = _references(ctx)
    rec["user_error_m"] = (
        float(metrics.position_errors_m(rec["lat"], rec["lon"], truth["lat"], truth["lon"]))
        if ok
        else None
    )
    slat, slon = _get(ctx, "scene", "lat"), _get(ctx, "scene", "lon")
    tlat, tlon = _get(truth, "scene", "lat"), _get(truth, "scene", "lon")
    rec["scene_error_m"] = (
        float(metrics.position_errors_m(slat, slon, tlat, tlon))
        if ok and None not in (slat, slon, tlat, tlon)
        else None
    )
    rec["distance_error_m"] = (
        abs(float(rec["distance_m"]) - float(truth["distance_m"]))
        if ok and rec["distance_m"] is not None and truth.get("distance_m") is not None
        else None
    )
    rec["heading_error_deg"] = (
        float(metrics.angular_errors_deg(rec["heading_deg"], truth["heading_deg"]))
        if ok and rec["heading_deg"] is not None
        else None
    )
    return rec


def _references(ctx: dict[str, Any]) -> list[dict[str, Any]]:
    """The reference photos of the scene: SfM-refined positions, else the cluster candidates."""
    refs = ctx.get("refined") or [
        c for c in ctx.get("candidates") or [] if isinstance(c, dict) and c.get("in_cluster")
    ]
    out = []
    for r in refs:
        if isinstance(r, dict) and isinstance(r.get("name"), str):
            out.append({k: r.get(k) for k in ("name", "lat", "lon")})
    return out


def _col(rows: Sequence[dict[str, Any]], key: str) -> np.ndarray:
    return np.asarray([np.nan if r.get(key) is None else float(r[key]) for r in rows], np.float64)


def _stats_m(e: np.ndarray) -> dict[str, Any]:
    s = metrics.summarize(e)
    return {
        "mean_error_m": metrics.json_float(s.mean),
        "median_error_m": metrics.json_float(s.median),
        "std_m": metrics.json_float(s.std),
        "n": s.n_finite,
    }


def summarize_photos(per_query: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The rows of AMIGO's Table 1 (over located queries) plus the located fraction.

    ``gps_sensor`` is over the same located queries (paired, like the paper);
    ``gps_sensor_all`` over every query.
    """
    n = len(per_query)
    located = [r for r in per_query if r["status"] == "ok" and r.get("user_error_m") is not None]
    h = metrics.summarize(_col(located, "heading_error_deg"))
    return {
        "n_queries": n,
        "n_located": len(located),
        "n_errors": sum(r["status"] == "error" for r in per_query),
        "located_fraction": metrics.json_float(len(located) / n if n else float("nan")),
        "user": _stats_m(_col(located, "user_error_m")),
        "scene": _stats_m(_col(located, "scene_error_m")),
        "distance": _stats_m(_col(located, "distance_error_m")),
        "heading": {
            "mean_error_deg": metrics.json_float(h.mean),
            "median_error_deg": metrics.json_float(h.median),
            "std_deg": metrics.json_float(h.std),
            "n": h.n_finite,
        },
        "gps_sensor": _stats_m(_col(located, "gps_error_m")),
        "gps_sensor_all": _stats_m(_col(per_query, "gps_error_m")),
        "amigo": _amigo_stats(located),
        "n_anchored": sum(r.get("anchor_status") == "anchored" for r in located),
        "n_rotation_only": sum(r.get("anchor_status") == "rotation_only" for r in located),
        "n_ambiguous": sum(r.get("anchor_status") == "ambiguous" for r in located),
        "user_within_20m": metrics.json_float(
            metrics.within_fraction(_col(located, "user_error_m"), 20.0)
        ),
    }


def _amigo_stats(located: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """AMIGO's own answer on the same located queries when they were anchored on a map
    (``details.amigo``), else ``None``: the anchored figures side by side with AMIGO's."""
    rows = [r for r in located if r.get("amigo_user_error_m") is not None]
    if not rows:
        return None
    h = metrics.summarize(_col(rows, "amigo_heading_error_deg"))
    return {
        "user": _stats_m(_col(rows, "amigo_user_error_m")),
        "heading": {
            "mean_error_deg": metrics.json_float(h.mean),
            "median_error_deg": metrics.json_float(h.median),
            "n": h.n_finite,
        },
    }


@dataclass(frozen=True)
class PhotosEvaluation:
    """Result of :func:`evaluate_photos`."""

    config: PhotosEvalConfig
    per_query: list[dict[str, Any]]
    parameters: dict[str, Any]

    def results(self) -> dict[str, Any]:
        """The ``results.json`` document (see ``docs/evaluation.md``)."""
        from geosense._version import __version__

        doc = summarize_photos(self.per_query)
        doc["per_query"] = self.per_query
        doc["parameters"] = self.parameters
        doc["geosense_version"] = __version__
        return doc


def freeze_index(index: Any) -> Any:
    """``index`` with its scene cache frozen as it is now (a :class:`PhotoIndex` or a
    :class:`ShardedIndex`; anything else, a test's stand-in, as it is): every query of an
    evaluation then finds only the scenes cached before the run, so its answer does not
    depend on the order of the queries or on how many workers share them."""
    from geosense.photos.cache import freeze_scene_cache
    from geosense.photos.index import PhotoIndex
    from geosense.photos.shards import ShardedIndex

    if isinstance(index, PhotoIndex):
        return freeze_scene_cache(index)
    if isinstance(index, ShardedIndex):
        return index.frozen()
    return index


@dataclass(frozen=True)
class _QueryState:
    """What a worker holds for the whole evaluation (made once per Ray actor)."""

    index: Any
    ds: PhotosDataset
    geotagger: Geotagger


def _make_state(index: Any, ds: PhotosDataset, geotagger: Geotagger) -> _QueryState:
    return _QueryState(index, ds, geotagger)


def _evaluate_item(state: _QueryState, k: int) -> dict[str, Any]:
    """The record of query ``k`` of the dataset."""
    return evaluate_query(state.index, state.ds, state.ds.queries[k], state.geotagger)


def evaluate_photos(
    ds: PhotosDataset,
    index: Any,
    cfg: PhotosEvalConfig = PhotosEvalConfig(),
    *,
    photo_config: Any = None,
    geotagger: Geotagger | None = None,
    progress: bool = True,
    index_path: Path | None = None,
    lmap: Any = None,
    workers: int | None = 1,
    ray_address: str | None = None,
) -> PhotosEvaluation:
    """Geotag every query of ``ds`` against ``index`` with a progress bar on stderr
    (anchored on ``lmap`` when given).

    The index's scene cache is frozen for the run (:func:`freeze_index`: new scenes are
    saved, but no query reads one another query of the run wrote), so every record is the
    same whatever the order. ``workers`` / ``ray_address``
    (:func:`geosense.parallel.runtime`): 1 geotags the queries in-process, one after the
    other; otherwise they are spread over Ray actors that each receive the index (its
    paths: on a cluster, storage every node sees) and the map once. The records are the
    same either way (except their ``seconds``).
    """
    import functools

    from geosense.parallel import runtime

    tagger = geotagger or default_geotagger(photo_config, lmap)
    frozen = freeze_index(index)
    with runtime(workers, ray_address) as rt:
        make = functools.partial(_make_state, frozen, ds, tagger)
        rows = rt.actor_map(
            make, _evaluate_item, list(range(len(ds.queries))), desc="photos", unit="query",
            progress=progress,
        )  # fmt: skip
    params = {
        "dataset": str(ds.root),
        "dataset_seed": ds.manifest.get("seed"),
        "dataset_params": ds.manifest.get("params", {}),
        "index": str(index_path) if index_path else None,
        "eval": asdict(cfg),
        "photo_config": _config_dict(photo_config),
        "map": lmap.info().get("source") if lmap is not None else None,
    }
    return PhotosEvaluation(config=cfg, per_query=rows, parameters=params)


def _config_dict(c: Any) -> dict[str, Any] | None:
    if c is None:
        try:
            from geosense.photos.locate import PhotoConfig

            c = PhotoConfig()
        except Exception:
            return None
    try:
        return asdict(c)
    except TypeError:
        return {"repr": repr(c)}


def sample_queries(per_query: Sequence[dict[str, Any]], k: int) -> list[dict[str, Any]]:
    """Up to ``k`` located queries for the bird's-eye views: best, median, worst."""
    ok = sorted(
        (r for r in per_query if r.get("user_error_m") is not None), key=lambda r: r["user_error_m"]
    )
    if not ok or k <= 0:
        return []
    idx = np.unique(np.round(np.linspace(0, len(ok) - 1, min(k, len(ok)))).astype(int))
    return [ok[i] for i in idx]

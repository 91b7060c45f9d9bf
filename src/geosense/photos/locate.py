"""The photo-geotagging pipeline (AMIGO + cached scene models): query photo -> GeoContext.

:func:`geotag_photo` is one page of stage calls, each stage a function with a typed output:

1. :func:`~geosense.photos.retrieve.retrieve_and_verify` -> :class:`Retrieval`: SIFT on the
   query, top-k retrieval with spatial verification, two-view verification of the best few;
2. :func:`~geosense.photos.cluster.cluster_retrieved` -> :class:`Cluster`: GPS single linkage
   (500 m) of the retrieved photos; the largest cluster must hold at least 6 ("more than five");
3. :func:`~geosense.photos.register.locate_in_scene` -> :class:`ScenePose`: a cached scene
   model (the "beyond AMIGO" part), else pycolmap SfM of the cluster with the query, levelled by
   the upright vector and cached; the query's absolute pose in it;
4. :func:`~geosense.photos.georegister.fit_to_tags` -> :class:`SimilarityFit`: the 2-D
   similarity (RANSAC + least squares) from the levelled model to the tags;
5. :func:`~geosense.photos.georegister.place_query` -> :class:`Placement`: user position,
   heading, scene centre, distance and refined positions of the cluster photos;
6. with a map (``lmap``) and ``config.anchor``: :func:`~geosense.photos.anchor.anchor_on_map`
   -> :class:`Anchoring`: the fit re-searched against the map's building outlines and the
   photos' compass readings; when it is anchored (not ambiguous), the placement is redone
   through the anchored similarity and AMIGO's answer is kept in ``details.amigo``.

With ``config.query_expansion``, a query whose stages 2-3 give no registered scene (too few
photos, SfM failed, not registered) tries them once more with the photos it verified and
their verified neighbours (:func:`~geosense.photos.expansion.expand_from_verified`;
``details.query_expansion``).

Every "unknown" carries its reason and the timing of the stages that ran.
"""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from geosense.config import to_dict
from geosense.photos.anchor import Anchoring, AnchorSettings, anchor_on_map
from geosense.photos.cluster import Cluster, cluster_retrieved
from geosense.photos.collection import DEFAULT_ACCURACY_M, read_exif_gps
from geosense.photos.compass import read_exif_direction
from geosense.photos.config import PhotoConfig
from geosense.photos.expansion import expand_from_verified
from geosense.photos.georegister import (
    GeoContext,
    Placement,
    SceneTags,
    SimilarityFit,
    collinearity,
    credible_reach_m,
    fit_to_tags,
    place_query,
    tags_in_scene,
)
from geosense.photos.index import PhotoIndex
from geosense.photos.register import ScenePose, locate_in_scene
from geosense.photos.retrieve import Retrieval, retrieve_and_verify, retrieve_more
from geosense.photos.scene_words import lift_words, scene_lines
from geosense.photos.timing import StageTimer

__all__ = [
    "GeoContext",
    "PhotoConfig",
    "config_to_dict",
    "credible_reach_m",
    "geotag_photo",
    "load_index",
]

log = logging.getLogger(__name__)


def geotag_photo(
    index: PhotoIndex | str | os.PathLike[str],
    image: str | os.PathLike[str],
    *,
    config: PhotoConfig | None = None,
    lmap: Any = None,
    query_gps: tuple[float, float, float | None] | None = None,
) -> GeoContext:
    """Locate a query photo with a photo index (see the module docstring for the stages).

    ``lmap`` (a :class:`~geosense.maps.LandmarkMap` or a map folder) anchors the fit on the
    map (stage 6); ``None`` is AMIGO's fit exactly. A map that does not cover the scene is a
    :class:`~geosense.errors.MapError`. ``query_gps``: the query's own fix ``(lat, lon,
    accuracy_m | None)``, used with ``config.anchor_query_gps`` (default: its EXIF tag).

    Returns a :class:`GeoContext` with ``status "ok"`` or ``"unknown"`` plus the reason
    (nothing retrieved or verified, no tags, cluster too small, SfM failed, query not
    registered, fewer than two tags in the model, collinear tags, a degenerate fit or
    geo-registration). The same ``config.seed`` gives the same numbers. Raises
    :class:`~geosense.errors.InputError` for a missing or unusable query and
    :class:`~geosense.errors.PhotoIndexError` for a missing or corrupt index.
    """
    config = config or PhotoConfig()
    idx = index if isinstance(index, PhotoIndex) else PhotoIndex.load(index)
    if lmap is not None and not hasattr(lmap, "buildings"):
        from geosense.maps import LandmarkMap

        lmap = LandmarkMap.load(lmap)
    rng = np.random.default_rng(config.seed)
    timer = StageTimer()
    out = _Result(timer)

    found = retrieve_and_verify(idx, image, config, timer)
    out.retrieval(found, idx)
    if not found.names:
        return out.unknown("no collection photo matches the query")
    if not found.verified:
        return out.unknown(
            f"no collection photo matches the query (none of the top {len(found.matches)} "
            f"retrieved photos has {config.min_verified_matches} verified matches)"
        )
    verified = found.verified if config.cluster_by_verified else None
    cluster = cluster_retrieved(
        list(found.names), idx.by_name, radius_m=config.cluster_radius_m,
        include_untagged=config.include_untagged, default_accuracy_m=DEFAULT_ACCURACY_M,
        verified=verified,
    )  # fmt: skip
    if (
        cluster is not None
        and len(cluster.photos) < config.min_cluster_photos
        and config.expand_top_k > config.top_k
        and verified
        and any(n in verified for n in cluster.photos)
    ):  # the query's own scene, too few of its photos in the top k: retrieve deeper
        found = retrieve_more(idx, found, config, config.expand_top_k, timer)
        out.retrieval(found, idx)
        out.details["expanded_top_k"] = config.expand_top_k
        cluster = cluster_retrieved(
            list(found.names), idx.by_name, radius_m=config.cluster_radius_m,
            include_untagged=config.include_untagged, default_accuracy_m=DEFAULT_ACCURACY_M,
            verified=verified,
        )  # fmt: skip
    if cluster is None:
        return out.unknown("none of the retrieved photos has a GPS tag")
    out.cluster(cluster)
    pose = None
    if len(cluster.photos) >= config.min_cluster_photos:
        pose = locate_in_scene(idx, found, cluster, config, timer)
        out.scene(pose)
    if config.query_expansion and (pose is None or pose.registration is None):
        retry = _expanded(idx, found, cluster, config, timer, out.details)
        if retry is not None:  # the second attempt located it: its stages replace the first's
            found, cluster, pose = retry
            for key in ("register_extra_photos", "sfm_failed_before"):  # the first attempt's
                out.details.pop(key, None)
            out.retrieval(found, idx)
            out.cluster(cluster)
            out.scene(pose)
    if pose is None:
        return out.unknown(
            f"too few photos: the largest GPS cluster of the {len(found.names)} retrieved "
            f"photos has {len(cluster.photos)} (need at least {config.min_cluster_photos})"
        )
    if pose.scene is None:
        return out.unknown("structure-from-motion failed for the cluster")
    if pose.registration is None:
        return out.unknown("the query could not be registered into the scene model")

    tags = tags_in_scene(pose.scene, cluster)
    out.tags(tags)
    if len(tags.names) < 2:
        return out.unknown(
            f"fewer than two GPS-tagged photos in the scene model ({len(tags.names)})"
        )
    if len(tags.names) >= 3 and tags.collinearity < config.collinear_ratio:
        return out.unknown(
            f"the GPS tags of the {len(tags.names)} reconstructed photos are collinear "
            f"(spread ratio {tags.collinearity:.3f} < {config.collinear_ratio}): "
            "orientation is undetermined"
        )
    fit = fit_to_tags(
        tags, rng=rng, threshold_m=config.ransac_threshold_m,
        min_threshold_m=config.min_threshold_m, allow_reflection=config.allow_reflection,
    )  # fmt: skip
    out.similarity(fit)
    n_inl = int(fit.inliers.sum())
    if n_inl < 2 or (
        n_inl >= 3 and collinearity(tags.tags_xy[fit.inliers]) < config.collinear_ratio
    ):
        return out.unknown("the similarity fit kept fewer than two non-collinear tags")

    place = place_query(
        pose.scene, pose.registration, fit, tags, cluster.reconstruct,
        cluster_radius_m=config.cluster_radius_m,
    )  # fmt: skip
    if not np.isfinite(place.far_m):
        return out.unknown(
            "degenerate geo-registration: the user or the scene maps to infinity "
            "(no matched 3-D points, or a camera at infinity)"
        )
    if not place.credible:
        return out.unknown(
            f"degenerate geo-registration: it puts the user or the scene "
            f"{place.far_m / 1000:.1f} km from the photos' GPS tags "
            f"(more than {place.reach_m / 1000:.1f} km)"
        )
    timer.lap("georegister_s")
    if lmap is not None and config.anchor:
        cpu0 = time.process_time()
        anch = _anchor(idx, image, pose, tags, fit, cluster, lmap, config, rng, out.details,
                       query_gps)  # fmt: skip
        timer.lap("anchor_s")
        out.details["anchor_cpu_s"] = round(time.process_time() - cpu0, 4)
        anchored = out.anchoring(anch, place, cluster)
        if anch.ok and anch.sim is not None:
            afit = SimilarityFit(anch.sim, fit.inliers,
                                 np.linalg.norm(anch.sim.apply(tags.model_xy) - tags.tags_xy,
                                                axis=1), fit.threshold_m)  # fmt: skip
            aplace = place_query(
                pose.scene, pose.registration, afit, tags, cluster.reconstruct,
                cluster_radius_m=config.cluster_radius_m,
            )  # fmt: skip
            if np.isfinite(aplace.far_m) and aplace.credible:
                place = aplace
            else:
                anchored["status"] = "not_credible"
    return out.located(place, cluster)


def _expanded(
    idx: PhotoIndex,
    found: Retrieval,
    cluster: Cluster,
    config: PhotoConfig,
    timer: StageTimer,
    details: dict[str, Any],
) -> tuple[Retrieval, Cluster, ScenePose] | None:
    """``config.query_expansion``'s second attempt: the query's verified photos and their
    verified neighbours (:func:`~geosense.photos.expansion.expand_from_verified`) clustered
    and located as the first attempt was; ``None`` (the first attempt's answer stands) when
    it finds no neighbour, a cluster under ``min_cluster_photos``, the same cluster, or no
    registered query. Reported in ``details.query_expansion``."""
    ex = expand_from_verified(
        idx, found, top_k=config.expansion_top_k, rounds=config.expansion_rounds,
        max_photos=config.expansion_max_photos, seed=config.seed, timer=timer,
    )  # fmt: skip
    info: dict[str, Any] = ex.to_dict()
    details["query_expansion"] = info
    c2 = cluster_retrieved(
        list(ex.retrieval.names), idx.by_name, radius_m=config.cluster_radius_m,
        include_untagged=config.include_untagged, default_accuracy_m=DEFAULT_ACCURACY_M,
        verified=found.verified,
    )  # fmt: skip
    if not ex.neighbours or c2 is None:
        info["result"] = "no verified neighbour with a GPS tag"
        return None
    info["cluster_photos"] = len(c2.photos)
    if len(c2.photos) < config.min_cluster_photos:
        info["result"] = f"too few photos ({len(c2.photos)})"
        return None
    if set(c2.reconstruct) == set(cluster.reconstruct):
        info["result"] = "the same cluster"
        return None
    pose = locate_in_scene(idx, ex.retrieval, c2, config, timer)
    if pose.scene is None or pose.registration is None:
        info["result"] = "not located"
        return None
    info["result"] = "located"
    return ex.retrieval, c2, pose


def _anchor(
    idx: PhotoIndex,
    image: str | os.PathLike[str],
    pose: ScenePose,
    tags: SceneTags,
    fit: SimilarityFit,
    cluster: Cluster,
    lmap: Any,
    config: PhotoConfig,
    rng: np.random.Generator,
    details: dict[str, Any],
    query_gps: tuple[float, float, float | None] | None = None,
) -> Anchoring:
    """Stage 6's inputs gathered from the stages before it (the collection's compass
    readings as stored in the index, the query's from its EXIF; with
    ``config.anchor_query_gps`` the query's own fix as one more tag)."""
    assert pose.scene is not None and pose.registration is not None
    settings = AnchorSettings(
        facades=config.anchor_facades, compass=config.anchor_compass,
        compass_sigma_deg=config.compass_sigma_deg, ambiguity_nll=config.anchor_ambiguity_nll,
        scale_range=config.anchor_scale_range, allow_reflection=config.allow_reflection,
        signs=config.anchor_signs, sign_sigma_m=config.sign_sigma_m,
        free_clear_m=config.anchor_free_clear_m,
        height_scale_range=config.anchor_height_scale_range,
        scale_steps=config.anchor_scale_steps,
        height_scale_sigma=config.anchor_height_scale_sigma,
        sight_samples=config.anchor_sight_samples,
        w_tags=config.anchor_tags_weight, facade_trunc_m=config.anchor_facade_trunc_m,
    )  # fmt: skip
    compass: dict[str, float] = {}
    if config.anchor_compass:
        registered = set(pose.scene.registered)
        recs = idx.by_name
        for name in cluster.reconstruct:
            if name in registered and name in recs:
                deg = recs[name].compass(idx.photo_dir)  # stored at index time
                if deg is not None:
                    compass[name] = deg
    q_deg = read_exif_direction(image) if config.anchor_compass else None
    words: list[Any] = []
    if config.anchor_signs:
        t0 = time.perf_counter()
        registered = [n for n in pose.scene.registered if n in idx.by_name]
        lines, n_read = scene_lines(idx, pose.scene.key, registered, store=config.use_cache)
        words = lift_words(pose.scene, lines)
        details["scene_words"] = {
            "photos": len(lines), "read_now": n_read, "lines": sum(map(len, lines.values())),
            "lifted": len(words), "s": round(time.perf_counter() - t0, 4),
        }  # fmt: skip
    inl = fit.inliers
    tm, txy, tsig = tags.model_xy[inl], tags.tags_xy[inl], tags.accuracy_m[inl]
    if config.anchor_query_gps:
        fix = query_gps if query_gps is not None else read_exif_gps(image)
        if fix is not None:  # the phone's own fix: one more tag, at the query's camera
            acc = float(fix[2]) if fix[2] is not None else DEFAULT_ACCURACY_M
            qxy = np.ravel(cluster.frame.xy(float(fix[0]), float(fix[1])))
            tm = np.vstack([tm, pose.scene.level(pose.registration.centre)[:2]])
            txy, tsig = np.vstack([txy, qxy]), np.append(tsig, acc)
            details["query_gps"] = {"accuracy_m": acc}
    return anchor_on_map(
        pose.scene, query_view_dir=pose.registration.view_dir, query_compass_deg=q_deg,
        photo_compass_deg=compass, tag_model_xy=tm, tag_xy=txy, tag_sigma_m=tsig, amigo=fit.sim,
        lmap=lmap if (config.anchor_facades or config.anchor_signs) else None,
        frame=cluster.frame, settings=settings, rng=rng, words=words,
    )  # fmt: skip


class _Result:
    """The GeoContext being filled in stage by stage (candidates, cluster, details), so that
    an "unknown" at any stage reports what the stages before it found, and its timing."""

    def __init__(self, timer: StageTimer) -> None:
        self.timer = timer
        self.details: dict[str, Any] = {"excluded": [], "timing": {}}
        self.fields: dict[str, Any] = {"candidates": [], "details": self.details}

    def retrieval(self, found: Retrieval, idx: PhotoIndex) -> None:
        recs = idx.by_name
        self.details["excluded"] = list(found.excluded)
        self.fields["candidates"] = [
            {
                "name": n,
                "rank": r + 1,
                "lat": recs[n].lat,
                "lon": recs[n].lon,
                "in_cluster": False,
                "verified_matches": len(found.matches[n]) if n in found.matches else None,
            }
            for r, n in enumerate(found.names)
        ]
        if found.names:
            self.details["verified"] = found.verified

    def cluster(self, cluster: Cluster) -> None:
        members = set(cluster.photos)
        for c in self.fields["candidates"]:
            c["in_cluster"] = c["name"] in members
        self.fields["cluster_photos"] = len(cluster.photos)

    def scene(self, pose: ScenePose) -> None:
        if pose.extra_photos:
            self.details["register_extra_photos"] = list(pose.extra_photos)
        if pose.failed_before:
            self.details["sfm_failed_before"] = True
        if pose.scene is None:
            return
        self.details.update(
            scene_key=pose.scene.key,
            scene_cached=pose.scene.cached,
            scene_registered=len(pose.scene.registered),
            up_degenerate=pose.scene.up_degenerate,
        )
        if pose.registration is not None:
            self.details.update(
                pose_inliers=pose.registration.num_inliers,
                pose_matches=pose.registration.num_matches,
            )

    def tags(self, tags: SceneTags) -> None:
        if len(tags.names) >= 2:
            self.details["tag_collinearity"] = round(tags.collinearity, 4)

    def similarity(self, fit: SimilarityFit) -> None:
        self.fields["inliers"] = int(fit.inliers.sum())
        self.details["similarity"] = {
            "scale": fit.sim.scale,
            "rotation_deg": fit.sim.rotation_deg,
            "reflect": fit.sim.reflect,
            "rms_m": fit.rms_m,
            "threshold_m": fit.threshold_m,
        }

    def anchoring(self, anch: Anchoring, amigo: Placement, cluster: Cluster) -> dict[str, Any]:
        """``details.anchor`` (status, reason, best and runner-up hypotheses),
        ``details.anchors`` (per kind) and ``details.amigo`` (AMIGO's own answer)."""
        lat, lon = cluster.frame.to_latlon(amigo.user_xy[0], amigo.user_xy[1])
        self.details["amigo"] = {
            "lat": float(lat),
            "lon": float(lon),
            "heading_deg": None if amigo.heading_deg is None else round(amigo.heading_deg, 3),
        }
        doc = anch.to_dict()
        if anch.sim is not None:
            doc["similarity"] = {
                "scale": anch.sim.scale,
                "rotation_deg": anch.sim.rotation_deg,
                "reflect": anch.sim.reflect,
            }
        self.details["anchor"] = doc
        self.details["anchors"] = anch.anchors
        return doc

    def unknown(self, reason: str) -> GeoContext:
        log.info("unknown: %s", reason)
        self.details["timing"] = self.timer.as_dict()
        return GeoContext(status="unknown", reason=reason, **self.fields)

    def located(self, place: Placement, cluster: Cluster) -> GeoContext:
        frame = cluster.frame
        self.details["refined_dropped"] = list(place.dropped)
        self.details["timing"] = self.timer.as_dict()
        if "anchor_cpu_s" in self.details:
            self.details["timing"]["anchor_cpu_s"] = self.details.pop("anchor_cpu_s")
        lat, lon = frame.to_latlon(place.user_xy[0], place.user_xy[1])
        slat, slon = frame.to_latlon(place.scene_xy[0], place.scene_xy[1])
        names = list(place.refined)
        rxy = np.array([place.refined[n] for n in names]).reshape(-1, 2)
        rlat, rlon = frame.to_latlon(rxy[:, 0], rxy[:, 1])
        refined = [
            {"name": n, "lat": float(a), "lon": float(b)}
            for n, a, b in zip(names, rlat, rlon, strict=True)
        ]
        return GeoContext(
            status="ok",
            reason=None,
            lat=float(lat),
            lon=float(lon),
            heading_deg=None if place.heading_deg is None else round(place.heading_deg, 3),
            scene_lat=float(slat),
            scene_lon=float(slon),
            distance_m=round(place.distance_m, 3),
            refined=refined,
            **self.fields,
        )


def config_to_dict(config: PhotoConfig) -> dict[str, Any]:
    """Plain-dict form of a config (for reports)."""
    return to_dict(config)


def load_index(path: str | os.PathLike[str]) -> PhotoIndex:
    """Open an index folder (:class:`~geosense.errors.PhotoIndexError` when missing/corrupt)."""
    return PhotoIndex.load(Path(path))

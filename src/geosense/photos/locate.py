"""The photo-geotagging pipeline (AMIGO + cached scene models): query photo -> GeoContext.

1. SIFT on the query (same settings as the index), retrieval of the top-k collection photos
   with spatial verification;
2. GPS clustering of the retrieved photos (single linkage, 500 m), accept the largest cluster
   when it has more than 5 photos;
3. a scene model of the cluster: a cached one when the index has one covering the cluster
   (the "beyond AMIGO" part), else pycolmap incremental SfM, levelled by the upright vector,
   stored in the cache;
4. query registration by 2D-3D matching + ``estimate_and_refine_absolute_pose``;
5. 2-D similarity (RANSAC + least squares) from the levelled model to the tags, then user
   position, heading, scene centre, distance and refined positions of the cluster photos.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geosense.atomic import sha256_file
from geosense.config import from_dict
from geosense.errors import InputError
from geosense.geo import LocalFrame
from geosense.photos.georegister import (
    GeoContext,
    collinearity,
    heading_from_vector,
    ransac_similarity,
)
from geosense.photos.index import PhotoIndex, extract_query_features, retrieve
from geosense.photos.scene import (
    build_scene_with_query,
    find_cached_scene,
    gps_clusters,
    load_scene,
    match_query,
    query_image_name,
    register_query,
)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PhotoConfig:
    """Settings of :func:`geotag_photo` (defaults from AMIGO where it gives them).

    Attributes
    ----------
    top_k:
        Photos retrieved (AMIGO: top 20 after spatial verification).
    verify:
        Spatially verify (re-rank) the retrieved photos. Default True.
    cluster_radius_m:
        GPS single-linkage radius (AMIGO: 500 m).
    min_cluster_photos:
        Smallest accepted cluster (AMIGO: "more than five", so 6).
    include_untagged:
        Reconstruct retrieved photos without GPS along with the cluster (they never enter
        the similarity fit). Default True.
    use_cache:
        Reuse and store scene models in ``INDEX/scenes``; False reconstructs for every query
        (AMIGO's way) and writes nothing.
    cache_min_overlap:
        A cached scene is reused when it registered at least this fraction of the retrieved
        photos the query was verified against (see :func:`~geosense.photos.scene.
        find_cached_scene`).
    exclude_query_photo:
        A query whose file is itself in the collection is located from the other photos
        (its own tag is not used). Default True.
    register_images:
        Best-ranked retrieved photos the query is matched to (pycolmap matching + two-view
        geometric verification); their inliers give the 2D-3D correspondences. Default 3.
    min_verified_matches:
        Verified matches a retrieved photo needs to count as showing the query's scene; none
        among ``register_images`` -> "no collection photo matches". Default 30.
    min_pose_inliers:
        2D-3D inliers needed to accept the query pose. Default 30.
    pose_max_error_px:
        RANSAC reprojection threshold for the query pose (full-resolution pixels). Default 12.
    ransac_threshold_m:
        Inlier threshold of the similarity RANSAC; ``None``: 3x the median tag accuracy, at
        least ``min_threshold_m``.
    min_threshold_m:
        Floor of the automatic threshold. Default 2 m.
    collinear_ratio:
        Three or more tags whose minor/major spread ratio is below this are collinear ->
        "unknown" (as OpenSfM's align.py). Exactly two tags are AMIGO's minimal case (eq. 3)
        and are fitted without the reflection test.
    allow_reflection:
        Also try a mirrored model in the similarity fit. Default True.
    query_first_octave:
        SIFT first octave for the query photo; ``None`` extracts it exactly like the
        collection. Default 0: no upsampling, about 4x less SIFT time on a 1024-px query,
        while the collection (and so every scene model) keeps its own setting, COLMAP's -1.
        SIFT is scale-invariant, so the query's coarser features still match the
        collection's; only its finest-scale ones are lost. A query these features verify
        against no retrieved photo is tried once more with the collection's setting.
    seed:
        Seed of every random choice (SfM, RANSAC).
    """

    top_k: int = 20
    verify: bool = True
    cluster_radius_m: float = 500.0
    min_cluster_photos: int = 6
    include_untagged: bool = True
    use_cache: bool = True
    cache_min_overlap: float = 0.5
    exclude_query_photo: bool = True
    register_images: int = 3
    min_verified_matches: int = 30
    min_pose_inliers: int = 30
    pose_max_error_px: float = 12.0
    ransac_threshold_m: float | None = None
    min_threshold_m: float = 2.0
    collinear_ratio: float = 0.02
    allow_reflection: bool = True
    query_first_octave: int | None = 0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.top_k < 1:
            raise InputError("top_k must be >= 1")
        if self.cluster_radius_m <= 0:
            raise InputError("cluster_radius_m must be positive")
        if self.min_cluster_photos < 2:
            raise InputError("min_cluster_photos must be >= 2 (a similarity needs two tags)")
        if self.ransac_threshold_m is not None and self.ransac_threshold_m <= 0:
            raise InputError("ransac_threshold_m must be positive")
        if self.query_first_octave not in (None, -1, 0, 1):
            raise InputError(
                f"query_first_octave must be -1, 0, 1 or None, got {self.query_first_octave}"
            )

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PhotoConfig:
        return from_dict(cls, d, what="photo config keys", lists_to_tuples=False)


def credible_reach_m(tag_xy: NDArray[np.float64], cluster_radius_m: float) -> float:
    """How far from the centroid of the fitted tags ``(N, 2)`` (metres) a geo-registered
    position can credibly be: the tags' own spread plus twice the clustering radius. Beyond
    it, the similarity is extrapolating a degenerate model (cameras or points near infinity).

    >>> credible_reach_m(np.array([[0.0, 0.0], [20.0, 0.0]]), 500.0)
    1010.0
    """
    c = tag_xy.mean(axis=0)
    return float(np.max(np.linalg.norm(tag_xy - c, axis=1))) + 2.0 * cluster_radius_m


def _unknown(reason: str, **kw: Any) -> GeoContext:
    log.info("unknown: %s", reason)
    return GeoContext(status="unknown", reason=reason, **kw)


def geotag_photo(
    index: PhotoIndex | str | os.PathLike[str],
    image: str | os.PathLike[str],
    *,
    config: PhotoConfig | None = None,
) -> GeoContext:
    """Locate a query photo with a photo index (see the module docstring for the stages).

    Returns a :class:`GeoContext` with ``status "ok"`` or ``"unknown"`` plus the reason
    (nothing retrieved, cluster too small, SfM failed, query not registered, fewer than two
    tags, collinear tags). Raises :class:`InputError` for a missing or unreadable query and
    :class:`~geosense.errors.IndexError_` for a missing or corrupt index.
    """
    config = config or PhotoConfig()
    idx = index if isinstance(index, PhotoIndex) else PhotoIndex.load(index)
    rng = np.random.default_rng(config.seed)
    t0 = time.perf_counter()
    c0 = time.process_time()
    timing: dict[str, float] = {}

    def lap(name: str, since: float) -> float:
        now = time.perf_counter()
        timing[name] = round(now - since, 4)
        timing["total_s"] = round(now - t0, 4)
        timing["cpu_s"] = round(time.process_time() - c0, 4)
        return now

    q_cfg = idx.config
    if config.query_first_octave is not None:
        q_cfg = replace(q_cfg, first_octave=config.query_first_octave)
    q = extract_query_features(image, q_cfg)  # also validates the file
    t = lap("features_s", t0)
    q_sha = sha256_file(image)
    exclude: set[str] = set()
    if config.exclude_query_photo:
        exclude = {p.name for p in idx.photos if p.sha256 == q_sha}
    while True:
        names = [
            n
            for n in retrieve(idx, q, top_k=config.top_k + len(exclude), verify=config.verify)
            if n not in exclude
        ][: config.top_k]
        t = lap("retrieval_s", t)
        # geometric verification (RANSAC, two-view) of the best-ranked photos; their inlier
        # matches are reused to register the query
        top = names[: config.register_images]
        matches = dict(zip(top, match_query(idx, q, top), strict=True)) if top else {}
        verified = {n: len(m) for n, m in matches.items() if len(m) >= config.min_verified_matches}
        t = lap("verification_s", t)
        if verified or q_cfg == idx.config:
            break
        # the fast query features matched nothing: once more with the collection's own
        # setting (finer features retrieve small or distant scenes better)
        log.info("no verified match with the fast query features; retrying at the index's")
        q_cfg = idx.config
        q = extract_query_features(image, q_cfg)
        t = lap("features_retry_s", t)
    recs = idx.by_name
    details: dict[str, Any] = {"excluded": sorted(exclude), "timing": timing}
    candidates = [
        {"name": n, "rank": r + 1, "lat": recs[n].lat, "lon": recs[n].lon, "in_cluster": False}
        for r, n in enumerate(names)
    ]
    base: dict[str, Any] = {"candidates": candidates, "details": details}
    if not names:
        lap("end_s", t)
        return _unknown("no collection photo matches the query", **base)
    details["verified"] = verified
    for c in candidates:
        c["verified_matches"] = len(matches[c["name"]]) if c["name"] in matches else None
    if not verified:
        lap("end_s", t)
        return _unknown(
            f"no collection photo matches the query (none of the top {len(top)} retrieved "
            f"photos has {config.min_verified_matches} verified matches)",
            **base,
        )
    tagged = [n for n in names if recs[n].has_gps]
    if not tagged:
        return _unknown("none of the retrieved photos has a GPS tag", **base)
    frame = LocalFrame.around([recs[n].lat for n in tagged], [recs[n].lon for n in tagged])
    txy = frame.xy([recs[n].lat for n in tagged], [recs[n].lon for n in tagged])
    labels = gps_clusters(txy, config.cluster_radius_m)
    cluster = [n for n, lab in zip(tagged, labels, strict=True) if lab == 0]
    for c in candidates:
        c["in_cluster"] = c["name"] in cluster
    base["cluster_photos"] = len(cluster)
    if len(cluster) < config.min_cluster_photos:
        lap("end_s", t)
        return _unknown(
            f"too few photos: the largest GPS cluster of the {len(names)} retrieved photos "
            f"has {len(cluster)} (need at least {config.min_cluster_photos})",
            **base,
        )
    untagged = [n for n in names if not recs[n].has_gps] if config.include_untagged else []
    recon_names = cluster + untagged

    reg_opts = dict(
        min_inliers=config.min_pose_inliers, max_error_px=config.pose_max_error_px,
        seed=config.seed,
    )  # fmt: skip
    scene, reg = None, None
    if config.use_cache:
        meta = find_cached_scene(
            idx, recon_names, verified=sorted(verified), exclude=exclude,
            min_overlap=config.cache_min_overlap,
        )  # fmt: skip
        if meta is not None:
            scene = load_scene(idx, meta["key"])
            t = lap("scene_s", t)
            reg = register_query(scene, q, matches, **reg_opts)
            if reg is None:
                # too few 2D-3D matches through the verified photos: match the query to more
                # of the scene's photos (a few pairs cost far less than a reconstruction)
                in_scene = set(scene.registered)
                more = [n for n in names if n in in_scene and n not in matches]
                more = more[: config.register_images]
                if more:
                    matches.update(zip(more, match_query(idx, q, more), strict=True))
                    reg = register_query(scene, q, matches, **reg_opts)
                    details["register_extra_photos"] = more
            t = lap("register_s", t)
    if reg is None:
        # no cached model (or the query does not register into it): reconstruct the cluster
        # with the query added, AMIGO's way; the model is cached for later queries
        if scene is not None:
            log.info("query did not register into cached scene %s; reconstructing", scene.key)
        scene, reg = build_scene_with_query(
            idx, recon_names, q, query_image_name(q_sha), cache=config.use_cache,
            seed=config.seed,
        )  # fmt: skip
        if scene is not None and reg is None:
            reg = register_query(scene, q, matches, **reg_opts)
        t = lap("reconstruct_s", t)
    if scene is None:
        return _unknown("structure-from-motion failed for the cluster", **base)
    details.update(
        scene_key=scene.key,
        scene_cached=scene.cached,
        scene_registered=len(scene.registered),
        up_degenerate=scene.up_degenerate,
    )
    if reg is None:
        lap("end_s", t)
        return _unknown("the query could not be registered into the scene model", **base)
    details.update(pose_inliers=reg.num_inliers, pose_matches=reg.num_matches)

    registered = set(scene.registered)
    geo_names = [n for n in cluster if n in registered]
    if len(geo_names) < 2:
        return _unknown(
            f"fewer than two GPS-tagged photos in the scene model ({len(geo_names)})", **base
        )
    model_xy = scene.camera_centres(geo_names)[:, :2]
    tag_xy = frame.xy([recs[n].lat for n in geo_names], [recs[n].lon for n in geo_names])
    lin = collinearity(tag_xy)
    details["tag_collinearity"] = round(lin, 4)
    if len(geo_names) >= 3 and lin < config.collinear_ratio:
        return _unknown(
            f"the GPS tags of the {len(geo_names)} reconstructed photos are collinear "
            f"(spread ratio {lin:.3f} < {config.collinear_ratio}): orientation is undetermined",
            **base,
        )
    acc = np.array([recs[n].accuracy_m or 10.0 for n in geo_names])
    thr = config.ransac_threshold_m or max(config.min_threshold_m, 3.0 * float(np.median(acc)))
    # two tags (AMIGO eq. 3, the minimal case) cannot tell a mirrored model: proper only
    fit = ransac_similarity(
        model_xy,
        tag_xy,
        threshold_m=thr,
        rng=rng,
        allow_reflection=config.allow_reflection and len(geo_names) >= 3,
    )
    base["inliers"] = int(fit.inliers.sum())
    details.update(
        similarity={
            "scale": fit.sim.scale,
            "rotation_deg": fit.sim.rotation_deg,
            "reflect": fit.sim.reflect,
            "rms_m": fit.rms_m,
            "threshold_m": thr,
        }
    )
    n_inl = int(fit.inliers.sum())
    if n_inl < 2 or (n_inl >= 3 and collinearity(tag_xy[fit.inliers]) < config.collinear_ratio):
        return _unknown("the similarity fit kept fewer than two non-collinear tags", **base)

    user_xy = fit.sim.apply(scene.level(reg.centre)[:2])
    vd = fit.sim.apply_vector(scene.level(reg.view_dir)[:2])
    heading = heading_from_vector(vd) if np.linalg.norm(vd) > 1e-6 else None
    # the median of the matched points: a few points near infinity in a weak model must not
    # drag the scene centre away
    scene_xy = fit.sim.apply(np.median(scene.level(reg.points3D), axis=0)[:2])
    reach = credible_reach_m(tag_xy[fit.inliers], config.cluster_radius_m)
    centre = tag_xy[fit.inliers].mean(axis=0)
    far = max(float(np.linalg.norm(user_xy - centre)), float(np.linalg.norm(scene_xy - centre)))
    if not np.isfinite(far) or far > reach:
        return _unknown(
            f"degenerate geo-registration: it puts the user or the scene {far / 1000:.1f} km "
            f"from the photos' GPS tags (more than {reach / 1000:.1f} km)",
            **base,
        )
    lat, lon = frame.to_latlon(user_xy[0], user_xy[1])
    slat, slon = frame.to_latlon(scene_xy[0], scene_xy[1])
    refined_names = [n for n in recon_names if n in registered]
    rxy = fit.sim.apply(scene.camera_centres(refined_names)[:, :2])
    keep = np.isfinite(rxy).all(axis=1) & (np.linalg.norm(rxy - centre, axis=1) <= reach)
    details["refined_dropped"] = [n for n, k in zip(refined_names, keep, strict=True) if not k]
    refined_names = [n for n, k in zip(refined_names, keep, strict=True) if k]
    rlat, rlon = frame.to_latlon(rxy[keep, 0], rxy[keep, 1])
    refined = [
        {"name": n, "lat": float(a), "lon": float(b)}
        for n, a, b in zip(refined_names, rlat, rlon, strict=True)
    ]
    lap("georegister_s", t)
    return GeoContext(
        status="ok",
        reason=None,
        lat=float(lat),
        lon=float(lon),
        heading_deg=None if heading is None else round(heading, 3),
        scene_lat=float(slat),
        scene_lon=float(slon),
        distance_m=round(float(np.linalg.norm(scene_xy - user_xy)), 3),
        refined=refined,
        **base,
    )


def config_to_dict(config: PhotoConfig) -> dict[str, Any]:
    """Plain-dict form of a config (for reports)."""
    return asdict(config)


def load_index(path: str | os.PathLike[str]) -> PhotoIndex:
    """Open an index folder (:class:`~geosense.errors.IndexError_` when missing/corrupt)."""
    return PhotoIndex.load(Path(path))

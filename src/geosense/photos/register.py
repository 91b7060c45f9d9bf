"""Registering the query into a scene model: a cached one, else the cluster reconstructed with it.

With the scene cache (beyond AMIGO), a query of a scene seen before only registers: its verified
2D-2D matches to collection photos are lifted to those photos' triangulated points, and
``pycolmap.estimate_and_refine_absolute_pose`` (LO-RANSAC + refinement) finds the pose. Without a
usable cached model (or when the query does not register into it), AMIGO's way: the cluster is
reconstructed together with the query, and the model is cached for later queries.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geosense.photos.cache import (
    failed_sfm_key,
    find_cached_scene,
    load_cached_scene,
    record_failed_sfm,
    save_scene,
    sfm_failed_before,
)
from geosense.photos.cluster import Cluster
from geosense.photos.colmap import quiet_colmap, seed_colmap
from geosense.photos.config import PhotoConfig
from geosense.photos.index import Features, PhotoIndex
from geosense.photos.retrieve import Retrieval, match_query
from geosense.photos.sfm import SceneModel, build_scene, query_image_name
from geosense.photos.timing import StageTimer

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Registration:
    """A query pose in a scene model.

    ``cam_from_world`` is the pycolmap ``Rigid3d``; ``centre`` (3,) and ``view_dir`` (3,) are
    in model coordinates (not levelled); ``points3D`` ``(M, 3)`` are the inlier 2D-3D matches'
    model points; ``num_inliers`` of ``num_matches`` 2D-3D candidates; ``camera`` the pycolmap
    camera used.
    """

    cam_from_world: Any
    centre: NDArray[np.float64]
    view_dir: NDArray[np.float64]
    points3D: NDArray[np.float64]
    num_inliers: int
    num_matches: int
    camera: Any


@dataclass(frozen=True)
class ScenePose:
    """The scene stage's output: the model (``None``: SfM failed), the query's pose in it
    (``None``: not registered), and the photos matched beyond the verified ones
    (``extra_photos``) to register into a cached model."""

    scene: SceneModel | None
    registration: Registration | None
    extra_photos: tuple[str, ...] = ()
    failed_before: bool = False
    """SfM was not run: this query's reconstruction of this cluster failed before."""


def registration_in_model(rec: Any, image_name: str) -> Registration | None:
    """The pose of image ``image_name`` that SfM placed in ``rec`` (a query reconstructed with
    the cluster), or ``None``."""
    qim = rec.find_image_with_name(image_name)
    if qim is None or not qim.has_pose:
        return None
    pose = qim.cam_from_world()
    R = np.asarray(pose.rotation.matrix())
    pts = np.array(
        [rec.points3D[p.point3D_id].xyz for p in qim.points2D if p.has_point3D()],
        dtype=np.float64,
    ).reshape(-1, 3)
    return Registration(
        pose, -R.T @ np.asarray(pose.translation), R[2].copy(), pts, len(pts), len(pts),
        rec.cameras[qim.camera_id],
    )  # fmt: skip


def _query_camera(query: Features, scene: SceneModel) -> tuple[Any, bool]:
    """The query's camera; without an EXIF focal length, the focal length SfM found for
    scene cameras of the same image size (median) when there are any. Returns
    ``(camera, refine_focal)``."""
    import pycolmap

    cam = query.camera
    if cam.has_prior_focal_length:
        return cam, False
    same = [
        c
        for c in scene.rec.cameras.values()
        if c.width == cam.width and c.height == cam.height and c.model == cam.model
    ]
    if not same:
        return cam, True
    params = np.median(np.array([np.asarray(c.params) for c in same]), axis=0)
    new = pycolmap.Camera(
        model=cam.model_name, width=cam.width, height=cam.height, params=params.tolist()
    )
    return new, False


def register_query(
    scene: SceneModel,
    query: Features,
    matches: dict[str, NDArray[np.int64]],
    *,
    min_inliers: int = 30,
    max_error_px: float = 12.0,
    seed: int = 0,
) -> Registration | None:
    """Register a query into a scene from its verified 2D-2D ``matches`` ``{photo name: (M, 2)
    [query keypoint, photo keypoint]}`` (see :func:`~geosense.photos.retrieve.match_query`):
    matches to photos the scene contains are lifted to their 3-D points, then
    ``estimate_and_refine_absolute_pose`` (LO-RANSAC + refinement, seeded) finds the pose.
    ``None`` when fewer than ``min_inliers`` 2D-3D inliers support a pose."""
    import pycolmap

    quiet_colmap()
    q_idx: list[NDArray[np.int64]] = []
    p_ids: list[NDArray[np.int64]] = []
    for name, m in matches.items():
        im = scene.rec.find_image_with_name(name)
        if im is None or not im.has_pose or len(m) == 0:
            continue
        pid = np.array(
            [p.point3D_id if p.has_point3D() else -1 for p in im.points2D], dtype=np.int64
        )
        sel = pid[m[:, 1].astype(np.int64)]
        ok = sel >= 0
        q_idx.append(m[ok, 0].astype(np.int64))
        p_ids.append(sel[ok])
    if not q_idx:
        return None
    qi = np.concatenate(q_idx)
    pi = np.concatenate(p_ids)
    if len(qi) < max(min_inliers, 4):  # (none at all: matches only to points without 3-D)
        return None
    # one 3-D point per query keypoint: the one most photos agree on
    pairs, counts = np.unique(np.stack([qi, pi], axis=1), axis=0, return_counts=True)
    order = np.lexsort((-counts, pairs[:, 0]))
    pairs = pairs[order]
    first = np.concatenate([[True], pairs[1:, 0] != pairs[:-1, 0]])
    pairs = pairs[first]
    if len(pairs) < max(min_inliers, 4):
        return None
    pts2d = query.keypoints[pairs[:, 0], :2].astype(np.float64)
    pts3d = np.array([scene.rec.points3D[int(p)].xyz for p in pairs[:, 1]], dtype=np.float64)
    cam, refine_focal = _query_camera(query, scene)
    est = pycolmap.AbsolutePoseEstimationOptions()
    est.ransac.max_error = max_error_px
    est.ransac.random_seed = seed
    est.estimate_focal_length = refine_focal
    ref = pycolmap.AbsolutePoseRefinementOptions()
    ref.refine_focal_length = refine_focal
    ref.refine_extra_params = refine_focal
    seed_colmap(seed)
    res = pycolmap.estimate_and_refine_absolute_pose(pts2d, pts3d, cam, est, ref)
    if res is None or int(res["num_inliers"]) < min_inliers:
        return None
    pose = res["cam_from_world"]
    R = np.asarray(pose.rotation.matrix())
    t = np.asarray(pose.translation)
    centre = -R.T @ t
    mask = np.asarray(res["inlier_mask"], dtype=bool)
    return Registration(
        pose, centre, R[2].copy(), pts3d[mask], int(res["num_inliers"]), len(pairs), cam
    )


def locate_in_scene(
    idx: PhotoIndex,
    retrieval: Retrieval,
    cluster: Cluster,
    config: PhotoConfig,
    timer: StageTimer,
) -> ScenePose:
    """A scene model of the cluster and the query's pose in it.

    With ``use_cache``: the cached scene that registered most of the verified photos
    (:func:`~geosense.photos.cache.find_cached_scene`; a damaged one counts as absent); the
    query registers through its verified matches, else through matches to up to
    ``register_images`` more of the scene's photos (laps ``scene_s``, ``register_s``). Failing
    that, or without the cache: the cluster reconstructed with the query added, AMIGO's way,
    and cached when ``use_cache`` (lap ``reconstruct_s``).
    """
    q = retrieval.query
    matches = dict(retrieval.matches)
    reg_opts: dict[str, Any] = dict(
        min_inliers=config.min_pose_inliers, max_error_px=config.pose_max_error_px,
        seed=config.seed,
    )  # fmt: skip
    scene: SceneModel | None = None
    reg: Registration | None = None
    extra: tuple[str, ...] = ()
    if config.use_cache:
        meta = find_cached_scene(
            idx, cluster.reconstruct, verified=sorted(retrieval.verified),
            exclude=set(retrieval.excluded), min_overlap=config.cache_min_overlap,
        )  # fmt: skip
        scene = load_cached_scene(idx, meta["key"]) if meta is not None else None
        if scene is not None:
            timer.lap("scene_s")
            reg = register_query(scene, q, matches, **reg_opts)
            if reg is None:
                # too few 2D-3D matches through the verified photos: match the query to more
                # of the scene's photos (a few pairs cost far less than a reconstruction)
                in_scene = set(scene.registered)
                more = [n for n in retrieval.names if n in in_scene and n not in matches]
                more = more[: config.register_images]
                if more:
                    found = match_query(idx, q, more, seed=config.seed)
                    matches.update(zip(more, found, strict=True))
                    reg = register_query(scene, q, matches, **reg_opts)
                    extra = tuple(more)
            timer.lap("register_s")
    if reg is None:
        if scene is not None:
            log.info("query did not register into cached scene %s; reconstructing", scene.key)
        fkey = (
            failed_sfm_key(cluster.reconstruct, retrieval.query_sha256, seed=config.seed,
                           mapper_threads=config.mapper_threads, query_features=q)
            if config.use_cache else None
        )  # fmt: skip
        failed_before = fkey is not None and sfm_failed_before(idx, fkey)
        if failed_before:
            timer.lap("failed_sfm_s")
            scene = None
        else:
            scene, reg = _reconstruct_with_query(
                idx, retrieval, matches, cluster, config, fkey, narrow=False
            )
        if reg is None and config.sfm_narrow_retry:
            # the cluster did not give a model holding the query: once more with the
            # narrow-baseline mapping (photos that all look along one street)
            nkey = (
                failed_sfm_key(cluster.reconstruct, retrieval.query_sha256, seed=config.seed,
                               mapper_threads=config.mapper_threads, query_features=q,
                               narrow=True)
                if config.use_cache else None
            )  # fmt: skip
            if nkey is None or not sfm_failed_before(idx, nkey):
                s2, r2 = _reconstruct_with_query(
                    idx, retrieval, matches, cluster, config, nkey, narrow=True
                )
                if r2 is not None:
                    scene, reg, failed_before = s2, r2, False
        if failed_before:
            return ScenePose(None, None, extra, failed_before=True)
        timer.lap("reconstruct_s")
    return ScenePose(scene, reg, extra)


def _reconstruct_with_query(
    idx: PhotoIndex,
    retrieval: Retrieval,
    matches: dict[str, NDArray[np.int64]],
    cluster: Cluster,
    config: PhotoConfig,
    fkey: str | None,
    *,
    narrow: bool,
) -> tuple[SceneModel | None, Registration | None]:
    """AMIGO's way: the cluster reconstructed with the query (``narrow``: the narrow-baseline
    mapping), cached when ``config.use_cache``, a failure recorded under ``fkey``; the
    query's pose in it (SfM's, else registered from its verified ``matches``)."""
    q = retrieval.query
    qname = query_image_name(retrieval.query_sha256)
    scene = build_scene(
        idx, cluster.reconstruct, query=q, query_name=qname, seed=config.seed,
        mapper_threads=config.mapper_threads, narrow=narrow,
    )  # fmt: skip
    if scene is None:
        if fkey is not None:
            record_failed_sfm(idx, fkey, cluster.reconstruct, retrieval.query_sha256)
        return None, None
    if config.use_cache:
        save_scene(idx, scene)
    reg = registration_in_model(scene.rec, qname)
    if reg is None or reg.num_inliers < config.min_pose_inliers:
        # SfM did not place the query (or placed it on too few points): register it into
        # the new model from its matches, under the same inlier rule
        reg = register_query(
            scene, q, matches, min_inliers=config.min_pose_inliers,
            max_error_px=config.pose_max_error_px, seed=config.seed,
        )  # fmt: skip
    return scene, reg

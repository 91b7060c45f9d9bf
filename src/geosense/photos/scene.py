"""Scenes: GPS clustering, structure-from-motion (pycolmap), upright vector, query registration.

A *scene model* is a pycolmap ``Reconstruction`` of one cluster of collection photos, levelled
by the AMIGO upright vector (3.2). Scene models are cached in ``INDEX/scenes/<key>/``::

    scene.json   {"format": "geosense-scene", "version": 1, "key", "names" (requested photos),
                  "registered" (photos SfM placed), "up" (3, model frame), "n_points"}
    model/       the Reconstruction (COLMAP binary: cameras.bin, images.bin, points3D.bin, ...)

so a later query of the same scene skips reconstruction and only registers: 2D-3D matches
(query SIFT matched to the retrieved photos' features, lifted to their triangulated points),
then ``pycolmap.estimate_and_refine_absolute_pose``.
"""

from __future__ import annotations

import hashlib
import json
import logging
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from geosense.atomic import output_dir, write_json
from geosense.errors import IndexError_
from geosense.photos.index import Features, PhotoIndex, _quiet_colmap

log = logging.getLogger(__name__)

SCENE_FORMAT = "geosense-scene"
SCENE_VERSION = 1


# --------------------------------------------------------------------------------------------
# GPS clustering (AMIGO 3.1)


def gps_clusters(xy: NDArray[np.float64], radius_m: float) -> NDArray[np.int64]:
    """Single-linkage clusters: photos within ``radius_m`` of each other share a cluster.

    ``xy`` is ``(N, 2)`` metres in a local frame; returns ``(N,)`` labels, label 0 being the
    largest cluster (ties: the one containing the earliest point).

    >>> gps_clusters(np.array([[0.0, 0], [400, 0], [800, 0], [5000, 0]]), 500.0).tolist()
    [0, 0, 0, 1]
    >>> gps_clusters(np.zeros((0, 2)), 500.0).tolist()
    []
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    n = len(xy)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    pairs = cKDTree(xy).query_pairs(radius_m, output_type="ndarray")
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(g, directed=False)
    sizes = np.bincount(labels)
    first = np.full(len(sizes), n)
    np.minimum.at(first, labels, np.arange(n))
    order = sorted(range(len(sizes)), key=lambda c: (-sizes[c], first[c]))
    remap = np.empty(len(sizes), dtype=np.int64)
    remap[order] = np.arange(len(sizes))
    return remap[labels]


# --------------------------------------------------------------------------------------------
# Upright vector (AMIGO 3.2, after Szeliski)


def upright_vector(
    x_axes: NDArray[np.float64], up_hint: NDArray[np.float64], *, degenerate_ratio: float = 1e-2
) -> tuple[NDArray[np.float64], bool]:
    """Least-squares upright vector: the unit ``u`` minimising ``sum_i (x_i . u)^2``.

    ``x_axes`` ``(N, 3)``: each camera's horizontal image axis in model coordinates (people
    hold cameras level, so these are perpendicular to the vertical); ``up_hint`` ``(N, 3)``:
    each camera's image-up axis, used only to choose the sign (and, when all ``x_i`` are
    parallel so the problem is degenerate, the direction within the solution plane).
    Returns ``(u, degenerate)``.

    >>> u, deg = upright_vector(np.array([[1.0, 0, 0], [0, 1, 0], [1, 1, 0]]),
    ...                         np.array([[0, 0, -1.0]] * 3))
    >>> (u.round(6) + 0.0).tolist(), deg
    ([0.0, 0.0, -1.0], False)
    """
    x = np.asarray(x_axes, dtype=np.float64)
    h = np.asarray(up_hint, dtype=np.float64).mean(axis=0)
    w, v = np.linalg.eigh(x.T @ x)
    degenerate = bool(len(x) < 2 or w[1] <= degenerate_ratio * max(w[2], 1e-12))
    if degenerate:
        # every x_i is (nearly) parallel: u lies in the plane spanned by v0, v1; take the
        # camera-up direction projected into that plane.
        basis = v[:, :2]
        u = basis @ (basis.T @ h)
        nrm = np.linalg.norm(u)
        u = v[:, 0] if nrm < 1e-9 else u / nrm
    else:
        u = v[:, 0]
    if float(u @ h) < 0:
        u = -u
    return u / np.linalg.norm(u), degenerate


def level_rotation(up: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation ``R`` (3, 3) with ``R @ up = [0, 0, 1]`` (the smallest such rotation).

    >>> R = level_rotation(np.array([0.0, 1.0, 0.0]))
    >>> (R @ [0.0, 1.0, 0.0]).round(9).tolist()
    [0.0, 0.0, 1.0]
    """
    a = np.asarray(up, dtype=np.float64)
    a = a / np.linalg.norm(a)
    b = np.array([0.0, 0.0, 1.0])
    v = np.cross(a, b)
    c = float(a @ b)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k * (1.0 / (1.0 + c))


# --------------------------------------------------------------------------------------------
# Scene models


@dataclass
class SceneModel:
    """A reconstructed, levelled scene.

    ``rec`` is the pycolmap ``Reconstruction`` (model frame as SfM left it); ``up`` (3,) the
    upright vector in that frame; ``R_level`` (3, 3) rotates model coordinates so ``up`` is +z;
    ``key`` names the cache folder; ``cached`` tells whether it came from the cache.
    """

    key: str
    names: list[str]
    rec: Any
    up: NDArray[np.float64]
    R_level: NDArray[np.float64]
    cached: bool
    up_degenerate: bool = False

    @property
    def registered(self) -> list[str]:
        return sorted(im.name for im in self.rec.images.values() if im.has_pose)

    def camera_centres(self, names: list[str]) -> NDArray[np.float64]:
        """Levelled camera centres ``(len(names), 3)`` model units (NaN if not registered)."""
        out = np.full((len(names), 3), np.nan)
        for k, n in enumerate(names):
            im = self.rec.find_image_with_name(n)
            if im is not None and im.has_pose:
                out[k] = self.R_level @ np.asarray(im.projection_center())
        return out

    def level(self, pts: NDArray[np.float64]) -> NDArray[np.float64]:
        """Model points ``(..., 3)`` -> levelled ``(..., 3)`` (z up)."""
        return np.asarray(pts, dtype=np.float64) @ self.R_level.T


def scene_key(names: list[str]) -> str:
    """Cache key of a set of photo names (order-free)."""
    return hashlib.sha1("\n".join(sorted(names)).encode()).hexdigest()[:16]


def _model_key(rec: Any, names: list[str]) -> str:
    """Cache key of a model: the collection photos it registered (not the whole cluster, so
    the models of different places in one 500 m cluster are cached side by side)."""
    wanted = set(names)
    return scene_key([im.name for im in rec.images.values() if im.has_pose and im.name in wanted])


def camera_axes(rec: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Horizontal (x) and up (-y) image axes of every registered camera in model coordinates,
    ``(N, 3)`` each."""
    xs, ups = [], []
    for im in rec.images.values():
        if not im.has_pose:
            continue
        R = np.asarray(im.cam_from_world().rotation.matrix())
        xs.append(R[0])
        ups.append(-R[1])
    return np.array(xs).reshape(-1, 3), np.array(ups).reshape(-1, 3)


def _make_scene(key: str, names: list[str], rec: Any, cached: bool) -> SceneModel:
    x, up_hint = camera_axes(rec)
    up, degenerate = upright_vector(x, up_hint)
    return SceneModel(key, names, rec, up, level_rotation(up), cached, degenerate)


def _match_pairs(
    db_path: Path, pairs: list[tuple[str, str]], work_dir: Path, num_threads: int
) -> None:
    """pycolmap ``match_image_pairs`` (SIFT matching + two-view geometric verification, CPU)
    on the named ``pairs`` of the photos in ``db_path``; the pair list is written to
    ``work_dir``."""
    import pycolmap

    pairs_file = work_dir / "pairs.txt"
    pairs_file.write_text("".join(f"{a} {b}\n" for a, b in pairs), encoding="utf-8")
    mo = pycolmap.FeatureMatchingOptions()
    mo.num_threads = num_threads
    mo.use_gpu = False
    po = pycolmap.ImportedPairingOptions()
    po.match_list_path = pairs_file
    pycolmap.match_image_pairs(
        db_path, matching_options=mo, pairing_options=po, device=pycolmap.Device.cpu
    )


def _match_missing_pairs(idx: PhotoIndex, names: list[str], num_threads: int) -> int:
    import pycolmap

    db = pycolmap.Database.open(idx.db_path)
    try:
        ids = [idx.image_ids[n] for n in names]
        missing = [
            (names[a], names[b])
            for a in range(len(ids))
            for b in range(a + 1, len(ids))
            if not db.exists_two_view_geometry(ids[a], ids[b])
        ]
    finally:
        db.close()
    if not missing:
        return 0
    log.info("matching %d photo pairs", len(missing))
    with tempfile.TemporaryDirectory(prefix="geosense-pairs-") as tmp:
        _match_pairs(idx.db_path, missing, Path(tmp), num_threads)
    return len(missing)


def _incremental_map(
    db_path: Path,
    image_dir: Path,
    names: list[str],
    *,
    num_threads: int,
    seed: int,
    prefer: str | None = None,
) -> Any | None:
    """pycolmap incremental mapping of ``names`` in ``db_path``; one model or None.

    A GPS cluster (500 m) can hold several places, so several models may come out: the one
    containing ``prefer`` (the query) is taken, else the largest. Default COLMAP settings
    first; when the chosen model lacks ``prefer`` or places fewer than half the photos (small
    clusters, narrow phone baselines), a second try with a relaxed initial pair (4 deg
    triangulation angle, 50 inliers)."""

    def has(rec: Any) -> bool:
        im = rec.find_image_with_name(prefer) if prefer else None
        return im is not None and im.has_pose

    def rank(rec: Any) -> tuple[bool, int]:
        return (has(rec), rec.num_reg_images())

    import pycolmap

    best = None
    for relaxed in (False, True):
        opts = pycolmap.IncrementalPipelineOptions()
        opts.image_names = list(names)
        opts.num_threads = num_threads
        opts.random_seed = seed
        opts.extract_colors = False
        opts.multiple_models = prefer is not None
        opts.min_model_size = 2
        if relaxed:
            opts.mapper.init_min_tri_angle = 4.0
            opts.mapper.init_min_num_inliers = 50
            opts.init_num_trials = 400
        with tempfile.TemporaryDirectory(prefix="geosense-sfm-") as tmp:
            recs = pycolmap.incremental_mapping(db_path, image_dir, tmp, options=opts)
        if recs:
            rec = max(recs.values(), key=rank)
            if best is None or rank(rec) > rank(best):
                best = rec
        if best is not None and (
            has(best) or (prefer is None and best.num_reg_images() >= max(2, len(names) // 2))
        ):
            break
        log.info("SfM registered %s of %d photos; retrying with a relaxed initial pair",
                 0 if best is None else best.num_reg_images(), len(names))  # fmt: skip
    return best


def reconstruct(
    idx: PhotoIndex, names: list[str], *, num_threads: int = -1, seed: int = 0
) -> Any | None:
    """Incremental SfM (pycolmap) of the photos ``names``; the largest model or ``None``.

    Pairwise matches missing from the index database are computed and stored there first
    (so later scenes sharing photos reuse them).
    """
    _quiet_colmap()
    _match_missing_pairs(idx, names, num_threads)
    return _incremental_map(idx.db_path, idx.photo_dir, names, num_threads=num_threads, seed=seed)


def build_scene(idx: PhotoIndex, names: list[str], *, cache: bool = True, seed: int = 0) -> Any:
    """Reconstruct ``names`` into a levelled :class:`SceneModel` (``None`` when SfM fails);
    with ``cache``, store it in ``INDEX/scenes/<key>/``."""
    rec = reconstruct(idx, names, num_threads=idx.config.num_threads, seed=seed)
    if rec is None or rec.num_reg_images() < 2:
        return None
    scene = _make_scene(_model_key(rec, names), list(names), rec, cached=False)
    if cache:
        save_scene(idx, scene)
    return scene


def query_image_name(query_sha256: str) -> str:
    """Name a query gets inside a scene reconstructed together with it."""
    return f"__query__{query_sha256[:12]}"


def _copy_photos(
    src: Any, dst: Any, idx: PhotoIndex, names: list[str], *, geometries: bool = True
) -> None:
    """Cameras, images, keypoints, descriptors of ``names`` and (``geometries``) the matches
    and two-view geometries between them, from the index database ``src`` into the scratch
    database ``dst``."""
    import pycolmap

    ids = [idx.image_ids[n] for n in names]
    for n, iid in zip(names, ids, strict=True):
        im = src.read_image(iid)
        cid = dst.write_camera(src.read_camera(im.camera_id))
        dst.write_image(pycolmap.Image(name=n, camera_id=cid, image_id=iid), True)
        dst.write_keypoints(iid, src.read_keypoints(iid))
        dst.write_descriptors(iid, src.read_descriptors(iid))
    if not geometries:
        return
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            i, j = ids[a], ids[b]
            if src.exists_two_view_geometry(i, j):
                if src.exists_matches(i, j):
                    dst.write_matches(i, j, src.read_matches(i, j))
                dst.write_two_view_geometry(i, j, src.read_two_view_geometry(i, j))


def build_scene_with_query(
    idx: PhotoIndex,
    names: list[str],
    query: Features,
    query_name: str,
    *,
    cache: bool = True,
    seed: int = 0,
) -> tuple[SceneModel | None, Registration | None]:
    """AMIGO's way: reconstruct the cluster ``names`` *together with the query* (the query is
    added to the reconstruction), level it, and (``cache``) store it so later queries of the
    scene only register. Works in a scratch database: the index keeps only the cluster's
    pairwise matches. Returns ``(scene, registration)``; either may be ``None``."""
    import pycolmap

    _quiet_colmap()
    nt = idx.config.num_threads
    _match_missing_pairs(idx, names, nt)
    with tempfile.TemporaryDirectory(prefix="geosense-scene-") as tmp:
        db_path = Path(tmp) / "scene.db"
        src = pycolmap.Database.open(idx.db_path)
        db = pycolmap.Database.open(db_path)
        try:
            _copy_photos(src, db, idx, names)
            _write_query(db, query, query_name)
        finally:
            src.close()
            db.close()
        _match_pairs(db_path, [(query_name, n) for n in names], Path(tmp), nt)
        rec = _incremental_map(
            db_path, idx.photo_dir, [*names, query_name], num_threads=nt, seed=seed,
            prefer=query_name,
        )  # fmt: skip
    if rec is None or sum(im.name in set(names) for im in rec.images.values()) < 2:
        return None, None
    scene = _make_scene(_model_key(rec, names), list(names), rec, cached=False)
    if cache:
        save_scene(idx, scene)
    qim = rec.find_image_with_name(query_name)
    if qim is None or not qim.has_pose:
        return scene, None
    pose = qim.cam_from_world()
    R = np.asarray(pose.rotation.matrix())
    pts = np.array(
        [rec.points3D[p.point3D_id].xyz for p in qim.points2D if p.has_point3D()],
        dtype=np.float64,
    ).reshape(-1, 3)
    reg = Registration(
        pose, -R.T @ np.asarray(pose.translation), R[2].copy(), pts, len(pts), len(pts),
        rec.cameras[qim.camera_id],
    )  # fmt: skip
    return scene, reg


def save_scene(idx: PhotoIndex, scene: SceneModel) -> Path:
    """Write a scene model into the index's cache (atomically)."""
    idx.scenes_dir.mkdir(exist_ok=True)
    dest = idx.scenes_dir / scene.key
    with output_dir(dest, kind="scene-model") as tmp:
        (tmp / "model").mkdir()
        scene.rec.write(tmp / "model")
        write_json(
            tmp / "scene.json",
            {
                "format": SCENE_FORMAT,
                "version": SCENE_VERSION,
                "key": scene.key,
                "names": sorted(scene.names),
                "registered": scene.registered,
                "up": scene.up.tolist(),
                "n_points": int(scene.rec.num_points3D()),
            },
        )
    return dest


def cached_scenes(idx: PhotoIndex) -> list[dict[str, Any]]:
    """Manifests (``scene.json``) of the cached scene models; unreadable ones are skipped."""
    out = []
    if not idx.scenes_dir.is_dir():
        return out
    for f in sorted(idx.scenes_dir.glob("*/scene.json")):
        try:
            d = json.loads(f.read_text(encoding="utf-8"))
            if d.get("format") == SCENE_FORMAT and d.get("version") == SCENE_VERSION:
                out.append(d)
        except (OSError, ValueError):
            log.warning("ignoring unreadable cached scene %s", f)
    return out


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
    """Load a cached scene model."""
    import pycolmap

    d = idx.scenes_dir / key
    try:
        meta = json.loads((d / "scene.json").read_text(encoding="utf-8"))
        rec = pycolmap.Reconstruction(d / "model")
    except Exception as exc:
        raise IndexError_(f"corrupt cached scene {d}: {exc}") from exc
    up = np.asarray(meta["up"], dtype=np.float64)
    return SceneModel(key, list(meta["names"]), rec, up, level_rotation(up), cached=True)


# --------------------------------------------------------------------------------------------
# Query registration


@dataclass
class Registration:
    """A query pose in a scene model.

    ``cam_from_world`` is the pycolmap ``Rigid3d``; ``centre`` (3,) and ``view_dir`` (3,) are
    in model coordinates (not levelled); ``points3D`` ``(M, 3)`` are the inlier 2D-3D matches'
    model points; ``num_matches`` the 2D-3D candidates tried.
    """

    cam_from_world: Any
    centre: NDArray[np.float64]
    view_dir: NDArray[np.float64]
    points3D: NDArray[np.float64]
    num_inliers: int
    num_matches: int
    camera: Any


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


def match_query(idx: PhotoIndex, query: Features, names: list[str]) -> list[NDArray[np.int64]]:
    """Geometrically verified SIFT matches ``(M, 2)`` [query keypoint, photo keypoint] between
    the query and each photo in ``names``, computed by pycolmap ``match_image_pairs`` in a
    scratch database holding only these photos' features (the index database is untouched)."""
    import pycolmap

    from geosense.photos.index import QUERY_IMAGE_ID

    with tempfile.TemporaryDirectory(prefix="geosense-reg-") as tmp:
        db_path = Path(tmp) / "register.db"
        src = pycolmap.Database.open(idx.db_path)
        db = pycolmap.Database.open(db_path)
        try:
            _copy_photos(src, db, idx, names, geometries=False)
            _write_query(db, query, "__query__")
        finally:
            src.close()
            db.close()
        _match_pairs(db_path, [("__query__", n) for n in names], Path(tmp), idx.config.num_threads)
        db = pycolmap.Database.open(db_path)
        try:
            out = []
            for n in names:
                iid = idx.image_ids[n]
                if not db.exists_two_view_geometry(QUERY_IMAGE_ID, iid):
                    out.append(np.zeros((0, 2), dtype=np.int64))
                    continue
                tvg = db.read_two_view_geometry(QUERY_IMAGE_ID, iid)
                out.append(np.asarray(tvg.inlier_matches, dtype=np.int64).reshape(-1, 2))
        finally:
            db.close()
    return out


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
    [query keypoint, photo keypoint]}`` (see :func:`match_query`): matches to photos the
    scene contains are lifted to their 3-D points, then
    ``estimate_and_refine_absolute_pose`` (LO-RANSAC + refinement) finds the pose.
    ``None`` when fewer than ``min_inliers`` 2D-3D inliers support a pose."""
    import pycolmap

    _quiet_colmap()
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


def _write_query(db: Any, query: Any, name: str) -> None:
    """Write the query photo's camera, image, keypoints and descriptors into a scratch database."""
    import pycolmap

    from geosense.photos.index import QUERY_IMAGE_ID

    cid = db.write_camera(query.camera)
    db.write_image(pycolmap.Image(name=name, camera_id=cid, image_id=QUERY_IMAGE_ID), True)
    db.write_keypoints(QUERY_IMAGE_ID, query.keypoints)
    db.write_descriptors(QUERY_IMAGE_ID, query.colmap_descriptors())

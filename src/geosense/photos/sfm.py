"""Scene models: structure-from-motion of a GPS cluster (pycolmap), levelled by the upright vector.

A *scene model* is a pycolmap ``Reconstruction`` of one cluster of collection photos (AMIGO
3.2: "3D reconstruction"), levelled by the AMIGO upright vector (after Szeliski): the cameras'
horizontal image axes are perpendicular to the vertical, so the vertical is the direction
least aligned with all of them.

Reconstruction runs in a scratch database: the cluster's photos (and the pairwise matches the
index already holds) are copied out of ``INDEX/database.db`` under the index lock, the missing
pairs are matched there, and the new pairs' matches are copied back (so later scenes sharing
photos reuse them). COLMAP is seeded and, with one mapper thread (the default), deterministic.
"""

from __future__ import annotations

import hashlib
import logging
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geosense.photos.colmap import (
    copy_image,
    copy_two_view_geometries,
    database,
    index_lock,
    match_pairs,
    quiet_colmap,
    scratch_name,
    seed_colmap,
    write_query,
)
from geosense.photos.index import Features, PhotoIndex

log = logging.getLogger(__name__)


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


# --------------------------------------------------------------------------------------------
# Scene models


def scene_key(names: list[str]) -> str:
    """Cache key of a set of photo names (order-free)."""
    return hashlib.sha1("\n".join(sorted(names)).encode()).hexdigest()[:16]


@dataclass
class SceneModel:
    """A reconstructed, levelled scene.

    ``rec`` is the pycolmap ``Reconstruction`` (model frame as SfM left it); ``up`` (3,) the
    upright vector in that frame; ``R_level`` (3, 3) rotates model coordinates so ``up`` is +z;
    ``key`` names the cache folder (:func:`scene_key` of the collection photos the model
    registered); ``names`` the photos it was asked to reconstruct; ``cached`` tells whether it
    came from the cache.
    """

    key: str
    names: list[str]
    rec: Any
    up: NDArray[np.float64]
    R_level: NDArray[np.float64]
    cached: bool
    up_degenerate: bool = False

    @classmethod
    def from_reconstruction(
        cls, rec: Any, names: list[str], *, cached: bool = False, key: str | None = None
    ) -> SceneModel:
        """Level ``rec`` by its cameras' upright vector. The key defaults to the collection
        photos it registered (not the whole cluster, so the models of different places in one
        500 m cluster are cached side by side)."""
        x, up_hint = camera_axes(rec)
        up, degenerate = upright_vector(x, up_hint)
        if key is None:
            wanted = set(names)
            placed = [im.name for im in rec.images.values() if im.has_pose and im.name in wanted]
            key = scene_key(placed)
        return cls(key, list(names), rec, up, level_rotation(up), cached, degenerate)

    @property
    def registered(self) -> list[str]:
        """Names of the images SfM placed (sorted)."""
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


def query_image_name(query_sha256: str) -> str:
    """Name a query gets inside a scene reconstructed together with it."""
    return f"__query__{query_sha256[:12]}"


# --------------------------------------------------------------------------------------------
# Reconstruction


def _scratch_database(idx: PhotoIndex, names: list[str], db_path: Path) -> list[tuple[int, int]]:
    """Copy the photos ``names`` (named by :func:`~geosense.photos.colmap.scratch_name`) and the
    two-view geometries the index has between them into a new scratch database; returns the
    image-id pairs still to match.

    Each pair is ``(smaller id, larger id)``: matching is not symmetric in its last digits,
    so a pair is matched the same way whichever query's cluster (in whichever order) asks
    for it first, and the geometries stored in the index do not depend on the order the
    queries ran in."""
    ids = [idx.image_ids[n] for n in names]
    pairs = [
        (min(ids[a], ids[b]), max(ids[a], ids[b]))
        for a in range(len(ids))
        for b in range(a + 1, len(ids))
    ]
    with index_lock(idx.root), database(idx.db_path) as src, database(db_path) as dst:
        for iid in ids:
            copy_image(src, dst, iid, keep_id=True, name=scratch_name(iid))
        copy_two_view_geometries(src, dst, pairs)
        return [(i, j) for i, j in pairs if not dst.exists_two_view_geometry(i, j)]


def _store_matches(idx: PhotoIndex, db_path: Path, pairs: list[tuple[int, int]]) -> None:
    """Copy the scratch database's matches of the collection image-id ``pairs`` back into the
    index (pairs another process stored meanwhile are kept as they are)."""
    if not pairs:
        return
    with index_lock(idx.root), database(db_path) as src, database(idx.db_path) as dst:
        n = copy_two_view_geometries(src, dst, pairs, skip_existing=True)
    log.info("stored %d new photo pairs in the index", n)


def pair_inliers(
    idx: PhotoIndex, pairs: list[tuple[str, str]], *, seed: int = 0
) -> dict[tuple[str, str], int]:
    """Verified inlier matches ``{(a, b): count}`` of collection photo pairs, by the same
    matching as a reconstruction (pycolmap SIFT matching + seeded two-view geometry, pairs
    ordered by image id): pairs the index already holds are read, the others matched in a
    scratch database and copied back into the index (so a later reconstruction of these
    photos reuses them). A pair without a verified geometry counts 0."""
    if not pairs:
        return {}
    quiet_colmap()
    ids = idx.image_ids
    names = sorted({n for p in pairs for n in p})
    id_pairs = sorted({(min(ids[a], ids[b]), max(ids[a], ids[b])) for a, b in pairs if a != b})
    counts: dict[tuple[int, int], int] = {}
    with tempfile.TemporaryDirectory(prefix="geosense-pairs-") as tmp:
        db_path = Path(tmp) / "pairs.db"
        with index_lock(idx.root), database(idx.db_path) as src, database(db_path) as dst:
            for n in names:
                copy_image(src, dst, ids[n], keep_id=True, name=scratch_name(ids[n]))
            copy_two_view_geometries(src, dst, id_pairs)
            missing = [(i, j) for i, j in id_pairs if not dst.exists_two_view_geometry(i, j)]
        todo = [(scratch_name(i), scratch_name(j)) for i, j in missing]
        match_pairs(db_path, todo, Path(tmp), num_threads=idx.config.threads, seed=seed)
        _store_matches(idx, db_path, missing)
        with database(db_path) as db:
            for i, j in id_pairs:
                if db.exists_two_view_geometry(i, j):
                    tvg = db.read_two_view_geometry(i, j)
                    counts[i, j] = len(np.asarray(tvg.inlier_matches).reshape(-1, 2))
    out = {}
    for a, b in pairs:
        key = (min(ids[a], ids[b]), max(ids[a], ids[b]))
        out[a, b] = counts.get(key, 0) if a != b else 0
    return out


NARROW_BASELINE: dict[str, float] = {
    "init_min_tri_angle": 1.0,
    "abs_pose_min_num_inliers": 15,
    "abs_pose_min_inlier_ratio": 0.1,
}
"""COLMAP mapper settings of the narrow-baseline attempt (``IncrementalMapperOptions``; its
defaults are 16 deg, 30 and 0.25). Issue #15: a Munich scene whose photos all look along
one street (headings 179-187 deg) reconstructed with these and with neither the defaults
nor the relaxed initial pair."""


def _incremental_map(
    db_path: Path,
    image_dir: Path,
    names: list[str],
    *,
    num_threads: int,
    seed: int,
    prefer: str | None = None,
    narrow: bool = False,
) -> Any | None:
    """pycolmap incremental mapping of ``names`` in ``db_path``; one model or None.

    A GPS cluster (500 m) can hold several places, so several models may come out: the one
    containing ``prefer`` (the query) is taken, else the largest. Default COLMAP settings
    first; when the chosen model lacks ``prefer`` or places fewer than half the photos (small
    clusters, narrow phone baselines), a second try with a relaxed initial pair (4 deg
    triangulation angle, 50 inliers, 400 trials). ``narrow``: one try only, with the
    narrow-baseline settings (:data:`NARROW_BASELINE`: a 1 deg initial pair and images
    registered on 15 inliers at a 0.1 inlier ratio), for a cluster whose photos look along one
    direction (see ``PhotoConfig.sfm_narrow_retry``)."""

    def has(rec: Any) -> bool:
        im = rec.find_image_with_name(prefer) if prefer else None
        return im is not None and im.has_pose

    def rank(rec: Any) -> tuple[bool, int]:
        return (has(rec), rec.num_reg_images())

    import pycolmap

    best = None
    for relaxed in (False,) if narrow else (False, True):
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
        if narrow:
            for key, value in NARROW_BASELINE.items():
                setattr(opts.mapper, key, value)
        seed_colmap(seed)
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
    idx: PhotoIndex,
    names: list[str],
    *,
    query: Features | None = None,
    query_name: str | None = None,
    seed: int = 0,
    mapper_threads: int = 1,
    narrow: bool = False,
) -> Any | None:
    """Incremental SfM (pycolmap) of the collection photos ``names`` (and, AMIGO's way, the
    ``query`` photo under ``query_name``); the chosen model (see :func:`_incremental_map`,
    ``narrow`` its narrow-baseline attempt) or ``None``.

    Matching runs on the index's threads (each pair's RANSAC is seeded, so threads do not
    change it); mapping and bundle adjustment on ``mapper_threads``.
    """
    quiet_colmap()
    seed_colmap(seed)
    nt = idx.config.threads
    with tempfile.TemporaryDirectory(prefix="geosense-scene-") as tmp:
        db_path = Path(tmp) / "scene.db"
        missing = _scratch_database(idx, names, db_path)
        todo = [(scratch_name(i), scratch_name(j)) for i, j in missing]
        images = [scratch_name(idx.image_ids[n]) for n in names]
        qname = None
        if query is not None:
            qname = query_name or "__query__"
            with database(db_path) as db:
                write_query(db, query, qname)
            todo += [(qname, n) for n in images]
        if todo:
            log.info("matching %d photo pairs", len(todo))
            match_pairs(db_path, todo, Path(tmp), num_threads=nt, seed=seed)
        _store_matches(idx, db_path, missing)
        rec = _incremental_map(
            db_path, idx.photo_dir, images + ([qname] if qname else []),
            num_threads=mapper_threads, seed=seed, prefer=qname, narrow=narrow,
        )  # fmt: skip
    if rec is not None:
        real = {scratch_name(i): n for n, i in idx.image_ids.items()}
        for im in rec.images.values():
            im.name = real.get(im.name, im.name)
    return rec


def build_scene(
    idx: PhotoIndex,
    names: list[str],
    *,
    query: Features | None = None,
    query_name: str | None = None,
    seed: int = 0,
    mapper_threads: int = 1,
    narrow: bool = False,
) -> SceneModel | None:
    """Reconstruct ``names`` (with the query, when given) into a levelled :class:`SceneModel`;
    ``None`` when the model holds fewer than two of the collection photos (registered, without
    a query). ``narrow``: the narrow-baseline mapping (:data:`NARROW_BASELINE`) instead of
    the default and relaxed ones. Nothing is cached here (see
    :func:`geosense.photos.cache.save_scene`)."""
    rec = reconstruct(
        idx, names, query=query, query_name=query_name, seed=seed,
        mapper_threads=mapper_threads, narrow=narrow,
    )  # fmt: skip
    if rec is None:
        return None
    wanted = set(names)
    if query is None and rec.num_reg_images() < 2:
        return None
    if query is not None and sum(im.name in wanted for im in rec.images.values()) < 2:
        return None
    return SceneModel.from_reconstruction(rec, list(names))

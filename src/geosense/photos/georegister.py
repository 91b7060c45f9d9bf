"""Geo-registration: the 2-D similarity from a levelled scene model to the GPS tags.

AMIGO eq. 1-3: with the model levelled, only its horizontal projection matters and

    [E, N]^T = [[u, -v], [v, u]] [x, y]^T + [tx, ty]^T        (u = s cos t, v = s sin t)

is linear in ``(u, v, tx, ty)``: two tagged photos determine it, more are solved by least
squares. Tags are noisy, so RANSAC over pairs picks the inliers and a least-squares refit on
all inliers gives the final transform. A mirrored model (wrong upright sign) is handled by also
fitting ``(x, -y)`` and keeping the better one. Degenerate cases are explicit, as in OpenSfM's
``align.py``: fewer than two tagged photos, or tags on a line.

The stage (:func:`tags_in_scene` -> :func:`fit_to_tags` -> :func:`place_query`) maps a
registered query through that similarity: the user's position and heading, the scene's centre,
and refined positions of the cluster photos. :class:`GeoContext` is the pipeline's result.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geosense.errors import InputError
from geosense.photos.cluster import Cluster
from geosense.photos.register import Registration
from geosense.photos.sfm import SceneModel


@dataclass(frozen=True)
class Similarity2D:
    """``dst = [[u, -v], [v, u]] @ (F @ src) + t`` with ``F = diag(1, -1)`` when ``reflect``.

    >>> s = Similarity2D(0.0, 2.0, 1.0, 0.0)          # scale 2, rotation +90 deg
    >>> s.apply(np.array([[1.0, 0.0]])).tolist()
    [[1.0, 2.0]]
    >>> round(s.scale, 6), round(s.rotation_deg, 6)
    (2.0, 90.0)
    """

    u: float
    v: float
    tx: float
    ty: float
    reflect: bool = False

    @property
    def scale(self) -> float:
        return float(np.hypot(self.u, self.v))

    @property
    def rotation_deg(self) -> float:
        return float(np.degrees(np.arctan2(self.v, self.u)))

    @property
    def linear(self) -> NDArray[np.float64]:
        """The 2x2 linear part (rotation * scale, with the reflection when ``reflect``)."""
        A = np.array([[self.u, -self.v], [self.v, self.u]])
        return A @ np.diag([1.0, -1.0]) if self.reflect else A

    def apply(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Transform points ``(..., 2)``."""
        return np.asarray(xy, dtype=np.float64) @ self.linear.T + np.array([self.tx, self.ty])

    def apply_vector(self, d: NDArray[np.float64]) -> NDArray[np.float64]:
        """Transform direction vectors ``(..., 2)`` (no translation)."""
        return np.asarray(d, dtype=np.float64) @ self.linear.T


def fit_similarity(
    src: NDArray[np.float64], dst: NDArray[np.float64], *, reflect: bool = False
) -> Similarity2D:
    """Least-squares similarity (AMIGO eq. 2-3) mapping ``src (N, 2)`` onto ``dst (N, 2)``.

    Raises :class:`InputError` with fewer than two points or coincident ``src`` points.

    >>> src = np.array([[0.0, 0.0], [1.0, 0.0]]); dst = np.array([[10.0, 5.0], [10.0, 8.0]])
    >>> s = fit_similarity(src, dst)
    >>> round(s.scale, 9), round(s.rotation_deg, 9), round(s.tx, 9), round(s.ty, 9)
    (3.0, 90.0, 10.0, 5.0)
    """
    src = np.asarray(src, dtype=np.float64).reshape(-1, 2)
    dst = np.asarray(dst, dtype=np.float64).reshape(-1, 2)
    if len(src) < 2:
        raise InputError("a 2-D similarity needs at least two point pairs")
    if reflect:
        src = src * np.array([1.0, -1.0])
    x, y = src[:, 0], src[:, 1]
    one, zero = np.ones_like(x), np.zeros_like(x)
    A = np.empty((2 * len(src), 4))
    A[0::2] = np.stack([x, -y, one, zero], axis=1)
    A[1::2] = np.stack([y, x, zero, one], axis=1)
    b = dst.reshape(-1)
    if np.linalg.matrix_rank(A) < 4:
        raise InputError("a 2-D similarity needs two distinct model points")
    u, v, tx, ty = np.linalg.lstsq(A, b, rcond=None)[0]
    return Similarity2D(float(u), float(v), float(tx), float(ty), reflect)


@dataclass(frozen=True)
class SimilarityFit:
    """Result of :func:`ransac_similarity`: the refit transform, the inlier mask ``(N,)``,
    residuals ``(N,)`` metres of every pair under the final transform, and the threshold."""

    sim: Similarity2D
    inliers: NDArray[np.bool_]
    residuals_m: NDArray[np.float64]
    threshold_m: float

    @property
    def rms_m(self) -> float:
        r = self.residuals_m[self.inliers]
        return float(np.sqrt(np.mean(r**2))) if len(r) else float("nan")


def _score(sim: Similarity2D, src: NDArray[np.float64], dst: NDArray[np.float64], thr: float):
    r = np.linalg.norm(sim.apply(src) - dst, axis=1)
    inl = r <= thr
    return inl, float(np.sum(np.minimum(r, thr) ** 2))


def ransac_similarity(
    src: NDArray[np.float64],
    dst: NDArray[np.float64],
    *,
    threshold_m: float,
    rng: np.random.Generator,
    max_pairs: int = 500,
    allow_reflection: bool = True,
) -> SimilarityFit:
    """RANSAC over point pairs (all pairs when there are at most ``max_pairs``, else a random
    sample), scored by inlier count then truncated squared residual (MSAC), then a
    least-squares refit on the inliers (iterated until the inlier set is stable). With
    ``allow_reflection`` both orientations are tried and the better kept.

    >>> rng = np.random.default_rng(0)
    >>> src = rng.uniform(-10, 10, (8, 2)); dst = src * 2.0 + [100.0, 50.0]
    >>> dst[0] += [40.0, 0.0]                            # one bad GPS tag
    >>> fit = ransac_similarity(src, dst, threshold_m=3.0, rng=rng)
    >>> fit.inliers.tolist()
    [False, True, True, True, True, True, True, True]
    >>> round(fit.sim.scale, 6), fit.sim.reflect
    (2.0, False)
    """
    src = np.asarray(src, dtype=np.float64).reshape(-1, 2)
    dst = np.asarray(dst, dtype=np.float64).reshape(-1, 2)
    n = len(src)
    if n < 2:
        raise InputError("a 2-D similarity needs at least two point pairs")
    ii, jj = np.triu_indices(n, k=1)
    if len(ii) > max_pairs:
        pick = rng.choice(len(ii), size=max_pairs, replace=False)
        ii, jj = ii[pick], jj[pick]
    best: tuple[int, float] | None = None
    best_inl: NDArray[np.bool_] | None = None
    best_reflect = False
    for reflect in (False, True) if allow_reflection else (False,):
        for i, j in zip(ii, jj, strict=True):
            if np.allclose(src[i], src[j]):
                continue
            sim = fit_similarity(src[[i, j]], dst[[i, j]], reflect=reflect)
            inl, cost = _score(sim, src, dst, threshold_m)
            key = (int(inl.sum()), -cost)
            if best is None or key > best:
                best, best_inl, best_reflect = key, inl, reflect
    if best_inl is None or best_inl.sum() < 2:
        raise InputError("no two distinct model points to fit a similarity")
    inl = best_inl
    sim = fit_similarity(src[inl], dst[inl], reflect=best_reflect)
    for _ in range(10):
        new, _cost = _score(sim, src, dst, threshold_m)
        if new.sum() < 2 or np.array_equal(new, inl):
            break
        inl = new
        sim = fit_similarity(src[inl], dst[inl], reflect=best_reflect)
    res = np.linalg.norm(sim.apply(src) - dst, axis=1)
    return SimilarityFit(sim, inl, res, float(threshold_m))


def collinearity(xy: NDArray[np.float64]) -> float:
    """Ratio of the minor to the major standard deviation of points ``(N, 2)`` (0 = on a line).

    >>> round(collinearity(np.array([[0.0, 0], [1, 1], [2, 2]])), 12) + 0.0
    0.0
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if len(xy) < 3:
        return 0.0
    s = np.linalg.svd(xy - xy.mean(axis=0), compute_uv=False)
    return float(s[1] / s[0]) if s[0] > 0 else 0.0


def heading_from_vector(d_en: NDArray[np.float64]) -> float:
    """Compass heading (degrees from north, clockwise, [0, 360)) of an ``[east, north]`` vector.

    >>> heading_from_vector(np.array([1.0, 0.0])), heading_from_vector(np.array([0.0, -1.0]))
    (90.0, 180.0)
    """
    h = float(np.degrees(np.arctan2(d_en[0], d_en[1]))) % 360.0
    return 0.0 if h >= 360.0 else h


@dataclass(frozen=True)
class SceneTags:
    """The cluster photos SfM placed, with their levelled model and GPS positions.

    ``names`` (N,), ``model_xy`` ``(N, 2)`` levelled model units, ``tags_xy`` ``(N, 2)``
    metres in the cluster's frame, ``accuracy_m`` ``(N,)``, ``collinearity`` of the tags
    (:func:`collinearity`).
    """

    names: tuple[str, ...]
    model_xy: NDArray[np.float64]
    tags_xy: NDArray[np.float64]
    accuracy_m: NDArray[np.float64]
    collinearity: float


def tags_in_scene(scene: SceneModel, cluster: Cluster) -> SceneTags:
    """The cluster's tagged photos that ``scene`` registered, paired model <-> tag."""
    registered = set(scene.registered)
    names = [n for n in cluster.photos if n in registered]
    tags_xy = cluster.tags_of(names)
    return SceneTags(
        tuple(names),
        scene.camera_centres(names)[:, :2],
        tags_xy,
        cluster.accuracy_of(names),
        collinearity(tags_xy),
    )


def fit_to_tags(
    tags: SceneTags,
    *,
    rng: np.random.Generator,
    threshold_m: float | None = None,
    min_threshold_m: float = 2.0,
    allow_reflection: bool = True,
) -> SimilarityFit:
    """:func:`ransac_similarity` from the levelled model to the tags; the threshold defaults
    to 3x the median tag accuracy (at least ``min_threshold_m``). Two tags (AMIGO eq. 3, the
    minimal case) cannot tell a mirrored model: proper only."""
    thr = threshold_m or max(min_threshold_m, 3.0 * float(np.median(tags.accuracy_m)))
    return ransac_similarity(
        tags.model_xy,
        tags.tags_xy,
        threshold_m=thr,
        rng=rng,
        allow_reflection=allow_reflection and len(tags.names) >= 3,
    )


def credible_reach_m(tag_xy: NDArray[np.float64], cluster_radius_m: float) -> float:
    """How far from the centroid of the fitted tags ``(N, 2)`` (metres) a geo-registered
    position can credibly be: the tags' own spread plus twice the clustering radius. Beyond
    it, the similarity is extrapolating a degenerate model (cameras or points near infinity).

    >>> credible_reach_m(np.array([[0.0, 0.0], [20.0, 0.0]]), 500.0)
    1010.0
    """
    c = tag_xy.mean(axis=0)
    return float(np.max(np.linalg.norm(tag_xy - c, axis=1))) + 2.0 * cluster_radius_m


@dataclass(frozen=True)
class Placement:
    """A registered query mapped onto the ground (metres in the cluster's frame).

    ``user_xy`` (2,), ``heading_deg`` (``None`` for a camera looking straight up or down),
    ``scene_xy`` (2,) the median of the query's inlier 3-D points, ``far_m`` the larger of
    the user's and the scene's distance from the inlier tags' centroid and ``reach_m`` the
    credible limit of it (:func:`credible_reach_m`); ``refined`` the cluster photos'
    positions ``{name: (2,)}`` within reach and ``dropped`` those beyond it.
    """

    user_xy: NDArray[np.float64]
    heading_deg: float | None
    scene_xy: NDArray[np.float64]
    far_m: float
    reach_m: float
    refined: dict[str, NDArray[np.float64]]
    dropped: tuple[str, ...]

    @property
    def credible(self) -> bool:
        return bool(np.isfinite(self.far_m)) and self.far_m <= self.reach_m

    @property
    def distance_m(self) -> float:
        return float(np.linalg.norm(self.scene_xy - self.user_xy))


def place_query(
    scene: SceneModel,
    registration: Registration,
    fit: SimilarityFit,
    tags: SceneTags,
    photos: list[str],
    *,
    cluster_radius_m: float,
) -> Placement:
    """Map the query's camera centre, viewing direction and matched points, and the model's
    ``photos``, through the similarity ``fit``."""
    user_xy = fit.sim.apply(scene.level(registration.centre)[:2])
    vd = fit.sim.apply_vector(scene.level(registration.view_dir)[:2])
    heading = heading_from_vector(vd) if np.linalg.norm(vd) > 1e-6 else None
    # the median of the matched points: a few points near infinity in a weak model must not
    # drag the scene centre away
    pts = scene.level(registration.points3D).reshape(-1, 3)
    scene_xy = fit.sim.apply(np.median(pts, axis=0)[:2]) if len(pts) else np.full(2, np.nan)
    inlier_tags = tags.tags_xy[fit.inliers]
    reach = credible_reach_m(inlier_tags, cluster_radius_m)
    centre = inlier_tags.mean(axis=0)
    # np.max, not max(): a NaN (no matched points, a camera at infinity) must not be dropped
    far = float(np.max([np.linalg.norm(user_xy - centre), np.linalg.norm(scene_xy - centre)]))
    registered = set(scene.registered)
    placed = [n for n in photos if n in registered]
    rxy = fit.sim.apply(scene.camera_centres(placed)[:, :2]).reshape(-1, 2)
    keep = np.isfinite(rxy).all(axis=1) & (np.linalg.norm(rxy - centre, axis=1) <= reach)
    return Placement(
        user_xy=user_xy,
        heading_deg=heading,
        scene_xy=scene_xy,
        far_m=far,
        reach_m=reach,
        refined={n: rxy[k] for k, n in enumerate(placed) if keep[k]},
        dropped=tuple(n for n, k in zip(placed, keep, strict=True) if not k),
    )


@dataclass
class GeoContext:
    """What :func:`geosense.photos.locate.geotag_photo` found out about a query photo.

    ``lat``/``lon``: where the user stood; ``heading_deg``: viewing direction projected on the
    ground, degrees clockwise from north; ``scene_lat``/``scene_lon``: centre of the query's
    matched 3-D points; ``distance_m``: user-scene ground distance; ``cluster_photos``: photos
    in the accepted GPS cluster; ``inliers``: tags the similarity fit kept; ``candidates``:
    the retrieved photos; ``refined``: refined positions of the cluster photos SfM placed.
    ``status`` is ``"ok"`` or ``"unknown"`` (then ``reason`` says why and positions are None).
    """

    status: str
    reason: str | None = None
    lat: float | None = None
    lon: float | None = None
    heading_deg: float | None = None
    scene_lat: float | None = None
    scene_lon: float | None = None
    distance_m: float | None = None
    cluster_photos: int = 0
    inliers: int = 0
    candidates: list[dict[str, Any]] = field(default_factory=list)
    refined: list[dict[str, Any]] = field(default_factory=list)
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: status, reason, lat, lon, heading_deg, scene{lat, lon}, distance_m,
        cluster{photos, inliers}, candidates, refined, details (see docs/photos.md). A new
        document each call: changing it leaves this result as it is."""
        return copy.deepcopy({
            "status": self.status,
            "reason": self.reason,
            "lat": self.lat,
            "lon": self.lon,
            "heading_deg": self.heading_deg,
            "scene": {"lat": self.scene_lat, "lon": self.scene_lon},
            "distance_m": self.distance_m,
            "cluster": {"photos": self.cluster_photos, "inliers": self.inliers},
            "candidates": self.candidates,
            "refined": self.refined,
            "details": self.details,
        })  # fmt: skip

    def to_geojson(self) -> dict[str, Any]:
        """A GeoJSON ``FeatureCollection`` (coordinates ``[lon, lat]``, WGS84).

        Features, each with ``properties.kind``: ``"user"`` (a Point with ``heading_deg`` and
        ``distance_m``), ``"view"`` (a LineString from the user to the scene), ``"scene"``
        (a Point), ``"photo"`` (the GPS tag of each retrieved photo in the cluster, the ones
        the similarity was fitted to, with ``name``, ``rank`` and ``verified_matches``) and
        ``"refined"`` (each cluster photo's refined position). The collection's
        ``properties`` hold ``status``, ``reason``, ``cluster_photos`` and ``inliers``; an
        ``"unknown"`` result has only the photos.

        >>> g = GeoContext(status="ok", lat=46.5, lon=6.5, heading_deg=90.0, scene_lat=46.5,
        ...                scene_lon=6.5001, distance_m=7.7).to_geojson()
        >>> [f["properties"]["kind"] for f in g["features"]], g["features"][0]["geometry"]
        (['user', 'view', 'scene'], {'type': 'Point', 'coordinates': [6.5, 46.5]})
        """

        def point(lat: float, lon: float, **props: Any) -> dict[str, Any]:
            return {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": [lon, lat]},
                "properties": props,
            }

        features: list[dict[str, Any]] = []
        if self.lat is not None and self.lon is not None:
            features.append(
                point(self.lat, self.lon, kind="user", heading_deg=self.heading_deg,
                      distance_m=self.distance_m)
            )  # fmt: skip
            if self.scene_lat is not None and self.scene_lon is not None:
                features.append({
                    "type": "Feature",
                    "geometry": {
                        "type": "LineString",
                        "coordinates": [[self.lon, self.lat], [self.scene_lon, self.scene_lat]],
                    },
                    "properties": {"kind": "view"},
                })  # fmt: skip
        if self.scene_lat is not None and self.scene_lon is not None:
            features.append(point(self.scene_lat, self.scene_lon, kind="scene"))
        for c in self.candidates:
            if c.get("in_cluster") and c.get("lat") is not None and c.get("lon") is not None:
                features.append(
                    point(c["lat"], c["lon"], kind="photo", name=c["name"], rank=c.get("rank"),
                          verified_matches=c.get("verified_matches"))
                )  # fmt: skip
        for r in self.refined:
            features.append(point(r["lat"], r["lon"], kind="refined", name=r["name"]))
        return {
            "type": "FeatureCollection",
            "properties": {
                "status": self.status,
                "reason": self.reason,
                "cluster_photos": self.cluster_photos,
                "inliers": self.inliers,
            },
            "features": features,
        }

"""Anchoring: the levelled scene model registered to the map's building outlines and to the
photos' compass readings, with the AMIGO fit to the GPS tags as the initial guess.

AMIGO's similarity rests on the tags alone; with crowd tags (~45 m) over a 20-40 m scene its
rotation is a coin toss. This stage searches the 2-D similarity ``world = s R(theta) F (p -
ref) + c`` (``F`` the optional mirror, ``ref`` the model's camera centroid, ``c`` where it
lands) that minimises a negative log-likelihood (up to constants) of four independent terms:

* **facades** ``w_facade * mean rho(d_i)``: the levelled model's points more than
  ``facade_min_height_m`` above the ground (ground = cameras' median height minus
  ``camera_height_m``, both converted with the AMIGO scale), projected to the ground, and
  ``d_i`` their distance to the nearest map outline; ``rho(d) = min(d, t)^2 / t^2`` with
  ``t = facade_trunc_m`` (a truncated quadratic: facades the map lacks cost at most 1);
* **free space** ``w_free * mean min(depth_j / t, 1)``: cameras and ground points (under
  0.5 m) must not stand inside a building; ``depth_j`` is how deep inside (0 outside, so
  outlines offset by the usual 1-3 m cost little);
* **tags** ``0.5 * sum_k |x_k - tag_k|^2 / sigma_k^2`` over the AMIGO inlier tags
  (``sigma_k`` their stated accuracy);
* **compass** ``sum_j kappa (1 - cos(h_j - compass_j))`` over the photos (collection and
  query) whose EXIF has a ``GPSImgDirection`` (:mod:`geosense.photos.compass`);
* **signs** ``w_sign * sum_g min(min_k [rho(|x_g - L_gk|) - log p_gk], cap)``
  over the groups of words read in the scene's photos and lifted to the model
  (:mod:`geosense.photos.scene_words`, :mod:`geosense.photos.sign_anchors`): ``x_g`` where
  the hypothesis puts the word's model point, ``L_gk`` its candidate landmarks (the sign
  engine's association, ``p_gk`` its text probability), only candidates that face the
  camera which read the word under this hypothesis (the engine's visibility); ``rho`` the
  negative log of a 2-D two-Gaussian mixture (``sign_sigma_m``, ``sign_tail_sigma_m``,
  ``sign_tail_share``; 0 at distance 0), since a sign is not at the map's node;
  ``cap`` = ``sign_cap_nll`` (a word whose landmark is elsewhere or missing costs at most
  that).

The search: rotation over the full circle (``rotation_step_deg``), both mirror states, the
scale over ``[s0 / scale_range, s0 * scale_range]`` (``s0`` the AMIGO scale, ``scale_steps``
log-spaced values), and the translation over a grid within ``search_m`` of AMIGO's placement:
for each (rotation, mirror, scale) the facade and free-space terms over every translation are
one FFT cross-correlation of the points' histogram with a distance-transform raster of the
outlines (scipy.ndimage), the tags' term is a closed-form quadratic. The best few distinct
hypotheses are refined (Nelder-Mead on a finer raster). When the runner-up (a different
rotation, mirror or place) is within ``ambiguity_nll`` of the best, the scene fits two places:
status ``"ambiguous"`` and the caller keeps AMIGO's fit. Facades that do not meet the map
(fewer than ``min_support`` of the points within ``t`` of an outline) give ``"no_support"``.

Everything here is pure numpy/scipy on arrays; :func:`scene_geometry` reads a
:class:`~geosense.photos.sfm.SceneModel` and :func:`outlines_near` a map.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geosense.errors import InputError
from geosense.geo import LocalFrame
from geosense.photos.compass import kappa_of_sigma
from geosense.photos.georegister import Similarity2D, heading_from_vector
from geosense.photos.map_record import check_map_covers
from geosense.photos.scene_words import SceneWord
from geosense.photos.sfm import SceneModel
from geosense.photos.sign_anchors import SignPins, associate_words
from geosense.signs.association import visible

__all__ = [
    "AnchorSettings",
    "Anchoring",
    "Hypothesis",
    "OutlineRaster",
    "SceneGeometry",
    "anchor_on_map",
    "anchor_scene",
    "check_map_covers",
    "clear_of_facades",
    "height_scale",
    "outline_raster",
    "outlines_near",
    "scene_geometry",
    "sight_lines",
]


@dataclass(frozen=True)
class AnchorSettings:
    """Settings of :func:`anchor_scene` (see the module docstring for the model).

    ``facades`` / ``compass``: which anchors to use. ``facade_min_height_m`` (1.5) and
    ``camera_height_m`` (1.6): what counts as a facade point. ``facade_trunc_m`` (3.0): the
    robust cost's truncation. ``w_facade`` (40) and ``w_free`` (20): the weights of the
    facade and free-space terms (their means are in [0, 1]; the weights act as numbers of
    independent observations). ``compass_sigma_deg`` (15): a phone compass's error.
    ``rotation_step_deg`` (6), ``scale_range`` (2), ``scale_steps`` (9; was 7): the coarse
    grid.
    ``search_m`` (None: ``max(25, 3 * median accuracy / sqrt(n tags))``): how far from
    AMIGO's placement the translation is searched. ``coarse_res_m`` (2) / ``fine_res_m``
    (0.5): raster cells (the coarse raster truncates at ``max(facade_trunc_m, 2 *
    coarse_res_m)`` so its basins are wide enough for the grid's steps). ``refine`` (6):
    hypotheses refined. ``distinct_deg`` (20) / ``distinct_m`` (8): how different two
    hypotheses must be to count as two.
    ``ambiguity_nll`` (3): a runner-up within this of the best -> ambiguous.
    ``min_support`` (0.25): least share of facade points near an outline.
    ``allow_reflection``: search mirrored models too. ``max_points`` (2000): facade points
    kept (a seeded sample). ``height_scale`` (True): centre the scale search on the scale
    the camera height gives (:func:`height_scale`) when the model shows the ground, with
    ``height_scale_range`` (2; was 1.3, which cut the true scale out of the search: the
    camera height's scale was off by a factor 1.2-3.2 in 7 of the 9 located Munich scenes)
    instead of ``scale_range``.
    ``max_radius_m`` (60): model
    points farther than this from the cameras' centroid (at the search's centre scale) are
    left out (they would only widen the rasters). ``rotation_only`` (True): when every
    placement within ``ambiguity_nll`` shares the best one's rotation and mirror (a straight
    street), keep its rotation and scale and let the tags place it (status
    ``"rotation_only"``) instead of falling back to AMIGO.
    ``free_clear_m`` (0: off): ground points closer than this (metres, horizontally) to a
    facade point are left out of the free-space term (they are the foot of a wall).
    ``height_scale_sigma`` (0: off): a log-normal prior ``0.5 (ln(s / s_h) / sigma)^2`` on
    the scale around the camera height's ``s_h`` (:func:`height_scale`), when there is one.
    ``sight_samples`` (0: off): free space along the lines of sight: for every camera and
    3-D point it observes, this many points evenly spaced strictly between the two join the
    free-space term (a wall between a camera and what it sees is impossible). The simulated
    scenes' models hold almost no ground points (the paving repeats), so without them the
    free-space term sees only the cameras.
    ``fall_back_without_facades`` (True): when the facades do not meet the map
    (``no_support``) but compass readings or sign pins exist, solve without the facades
    (their report kept with ``"used": false``) instead of keeping AMIGO's fit.
    ``signs`` (True): use the sign pins of :attr:`SceneGeometry.signs` when there are any;
    ``sign_sigma_m`` (6; was 4), ``sign_tail_sigma_m`` (12), ``sign_tail_share`` (0.4): how
    far a pinned word's model point lands from its map node, a two-Gaussian mixture (the
    simulated signs stand a median 5 m, 90 % within 15 m, from it, and the word's point,
    lifted from the model's points inside its box through a scale found by the search, adds
    its own error; 6 was better than 4, 5 and 8 on the held-out Munich seed 7, Helsinki and
    Vancouver collections, issue #15's sixth session), ``sign_cap_nll`` (4.5), ``w_sign``
    (1 per sign),
    ``sign_view_limit_deg`` (110 = the sign engine's 90 deg plus twice its 10 deg compass
    sigma), ``sign_reach_m`` (40: landmarks this much beyond the search area are candidates).
    ``w_tags`` (1): the tags' term is multiplied by this (below 1: the tags pull less than
    their stated accuracies say, e.g. when their errors are correlated within a scene).
    """

    facades: bool = True
    compass: bool = True
    facade_min_height_m: float = 1.5
    camera_height_m: float = 1.6
    facade_trunc_m: float = 3.0
    w_facade: float = 40.0
    w_free: float = 20.0
    compass_sigma_deg: float = 15.0
    rotation_step_deg: float = 6.0
    scale_range: float = 2.0
    scale_steps: int = 9
    search_m: float | None = None
    coarse_res_m: float = 2.0
    fine_res_m: float = 0.5
    refine: int = 6
    distinct_deg: float = 20.0
    distinct_m: float = 8.0
    ambiguity_nll: float = 3.0
    min_support: float = 0.25
    allow_reflection: bool = True
    max_points: int = 2000
    height_scale: bool = True
    height_scale_range: float = 2.0
    rotation_only: bool = True
    max_radius_m: float = 60.0
    fall_back_without_facades: bool = True
    free_clear_m: float = 0.0
    height_scale_sigma: float = 0.0
    sight_samples: int = 0
    signs: bool = True
    sign_sigma_m: float = 6.0
    sign_tail_sigma_m: float = 12.0
    sign_tail_share: float = 0.4
    sign_cap_nll: float = 4.5
    w_sign: float = 1.0
    sign_view_limit_deg: float = 110.0
    sign_reach_m: float = 40.0
    w_tags: float = 1.0


# --------------------------------------------------------------------------------------------
# Inputs


@dataclass(frozen=True)
class SceneGeometry:
    """What anchoring needs of a levelled model (model units, horizontal projection).

    ``ref_xy`` (2,): the registered cameras' centroid; ``facade_xy`` (F, 2): points above
    the facade height; ``free_xy`` (G, 2): registered cameras and ground points;
    ``view_xy`` (V, 2): viewing directions of the photos that carry a compass reading
    (levelled, horizontal part), ``compass_deg`` (V,) those readings.
    """

    ref_xy: NDArray[np.float64]
    facade_xy: NDArray[np.float64]
    free_xy: NDArray[np.float64]
    view_xy: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    compass_deg: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    height_scale: float | None = None
    signs: SignPins | None = None
    """Words lifted to the model and their candidate landmarks (None: no sign anchors)."""


def height_scale(
    rel_below_m: NDArray[np.float64], camera_height_m: float, *, min_points: int = 30
) -> float | None:
    """Metres per model unit from the camera height: ``rel_below_m`` (P,) are how far (model
    units) the model's points lie below the cameras' median height. Points below eye level
    are facades down to the ground, which is the floor of that distribution: its 95th
    percentile / 0.95 (the end of a uniform spread) is the camera height in model units.
    ``None`` with fewer than ``min_points`` points below the cameras.

    >>> rel = np.linspace(0.0, 0.4, 101)             # ground 0.4 units below the cameras
    >>> round(height_scale(rel, 1.6), 3)
    4.0
    """
    r = np.asarray(rel_below_m, dtype=np.float64)
    r = r[np.isfinite(r) & (r > 0)]
    if len(r) < min_points:
        return None
    h = float(np.percentile(r, 95)) / 0.95
    return camera_height_m / h if h > 0 else None


def sight_lines(
    scene: SceneModel, points: Sequence[Any], levelled_xy: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Lines of sight ``(L, 2, 2)`` (levelled model units, horizontal): for each pycolmap
    point of ``points`` (its levelled position ``levelled_xy[k, :2]``), one line from every
    registered camera that observes it (its track) to the point: ``[:, 0]`` the camera,
    ``[:, 1]`` the point."""
    centre: dict[int, NDArray[np.float64]] = {}
    for iid, im in scene.rec.images.items():
        if im.has_pose:
            centre[int(iid)] = scene.level(np.asarray(im.projection_center()))[:2]
    out = []
    for p, xy in zip(points, np.asarray(levelled_xy)[:, :2], strict=True):
        for el in p.track.elements:
            c = centre.get(int(el.image_id))
            if c is not None:
                out.append((c, xy))
    return np.array(out, dtype=np.float64).reshape(-1, 2, 2)


def clear_of_facades(
    ground_xy: NDArray[np.float64], facade_xy: NDArray[np.float64], clear: float
) -> NDArray[np.float64]:
    """The ground points ``(G, 2)`` farther than ``clear`` (same units) from every facade
    point ``(F, 2)``: a low point under a facade point is the foot of that wall, not free
    space (the map's 1-3 m outline offset would put it inside the building). ``clear <= 0``
    keeps them all.

    >>> fac = np.array([[0.0, 0.0], [0.0, 1.0]])
    >>> clear_of_facades(np.array([[0.1, 0.4], [2.0, 0.5]]), fac, 0.5).tolist()
    [[2.0, 0.5]]
    """
    g = np.asarray(ground_xy, dtype=np.float64).reshape(-1, 2)
    if clear <= 0 or not len(g) or not len(facade_xy):
        return g
    from scipy.spatial import cKDTree

    d, _ = cKDTree(np.asarray(facade_xy, dtype=np.float64)).query(g, k=1)
    return g[d > clear]


def scene_geometry(
    scene: SceneModel,
    *,
    scale: float,
    rng: np.random.Generator,
    settings: AnchorSettings,
    views: list[tuple[NDArray[np.float64], float]] | None = None,
) -> SceneGeometry:
    """Facade points, free-space points and compass views of ``scene``.

    ``scale`` (metres per model unit, the AMIGO fit's) converts the height thresholds;
    ``views`` are ``(model view direction (3,), compass deg)`` pairs (not levelled yet).
    Points farther from the cameras' centroid than the 95th percentile are dropped (the
    far tail of a weak model), then at most ``settings.max_points`` facade points are kept.
    """
    names = scene.registered
    cams = scene.camera_centres(names)
    cams = cams[np.isfinite(cams).all(axis=1)]
    ref = cams[:, :2].mean(axis=0)
    p3d = list(scene.rec.points3D.values())
    pts = scene.level(np.array([p.xyz for p in p3d], dtype=np.float64).reshape(-1, 3))
    keep = np.isfinite(pts).all(axis=1)
    if keep.any():
        r = np.linalg.norm(pts[:, :2] - ref, axis=1)
        keep &= r <= np.percentile(r[keep], 95)
    sight = (
        sight_lines(scene, [p for p, k in zip(p3d, keep, strict=True) if k], pts[keep])
        if settings.sight_samples > 0
        else np.zeros((0, 2, 2))
    )
    pts = pts[keep]
    zc = float(np.median(cams[:, 2]))
    hs = height_scale(zc - pts[:, 2], settings.camera_height_m) if settings.height_scale else None
    scale = hs or scale
    if len(pts):
        r = np.linalg.norm(pts[:, :2] - ref, axis=1)
        pts = pts[r * scale <= settings.max_radius_m]
    height_m = (pts[:, 2] - zc) * scale + settings.camera_height_m
    facade = pts[height_m > settings.facade_min_height_m, :2]
    ground = pts[(height_m < 0.5) & (height_m > -1.5), :2]
    ground = clear_of_facades(ground, facade, settings.free_clear_m / scale)
    if len(facade) > settings.max_points:
        facade = facade[np.sort(rng.choice(len(facade), settings.max_points, replace=False))]
    if len(ground) > settings.max_points // 2:
        ground = ground[np.sort(rng.choice(len(ground), settings.max_points // 2, replace=False))]
    if len(sight):
        r = np.linalg.norm(sight[:, 1] - ref, axis=1)
        sight = sight[r * scale <= settings.max_radius_m]
    n_sight = settings.sight_samples
    if n_sight > 0 and len(sight):
        if len(sight) * n_sight > settings.max_points // 2:
            k = max(1, settings.max_points // 2 // n_sight)
            sight = sight[np.sort(rng.choice(len(sight), k, replace=False))]
        t = (np.arange(n_sight) + 1.0) / (n_sight + 1.0)
        a, b = sight[:, None, 0], sight[:, None, 1]
        ground = np.vstack([ground, (a + t[None, :, None] * (b - a)).reshape(-1, 2)])
    vx, vc = [], []
    for d, c in views or []:
        v = scene.level(np.asarray(d, dtype=np.float64))[:2]
        if np.linalg.norm(v) > 1e-6 and np.isfinite(c):
            vx.append(v / np.linalg.norm(v))
            vc.append(float(c))
    return SceneGeometry(
        ref_xy=ref,
        facade_xy=facade,
        free_xy=np.vstack([cams[:, :2], ground]),
        view_xy=np.array(vx, dtype=np.float64).reshape(-1, 2),
        compass_deg=np.array(vc, dtype=np.float64),
        height_scale=hs,
    )


def outlines_near(
    m: Any, frame: LocalFrame, centre_xy: NDArray[np.float64], radius_m: float
) -> list[NDArray[np.float64]]:
    """The map's building rings within ``radius_m`` of ``centre_xy`` (2,), metres in
    ``frame`` (the cluster's), each ``(K, 2)`` closed.

    Raises :class:`~geosense.errors.MapError` when ``centre_xy`` is outside the map's extent
    (the map does not cover the scene).
    """
    import shapely

    lat, lon = frame.to_latlon(centre_xy[0], centre_xy[1])
    check_map_covers(m, float(lat), float(lon))
    cx, cy = (float(v) for v in np.ravel(m.frame.xy(lat, lon)))
    if not len(m.buildings):
        return []
    box = shapely.box(cx - radius_m, cy - radius_m, cx + radius_m, cy + radius_m)
    out = []
    for i in sorted(int(k) for k in m.buildings.tree.query(box)):
        ring = m.buildings.rings[i]
        rlat, rlon = m.frame.to_latlon(ring[:, 0], ring[:, 1])
        out.append(frame.xy(rlat, rlon).astype(np.float64))
    return out


# --------------------------------------------------------------------------------------------
# Rasters


@dataclass(frozen=True)
class OutlineRaster:
    """Cost rasters of building outlines over a square around ``centre_xy`` (2,) metres.

    Cell ``[i, j]`` has its centre at ``centre_xy + res_m * (j - half, i - half)`` (row =
    y); ``facade`` (N, N) the truncated point-to-outline cost in [0, 1] and ``inside`` (N, N)
    the free-space cost in [0, 1] (0 outside buildings, rising to 1 at ``trunc_m`` inside).
    """

    centre_xy: NDArray[np.float64]
    res_m: float
    half: int
    facade: NDArray[np.float64]
    inside: NDArray[np.float64]

    def cells(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Fractional ``(row, col)`` ``(2, M)`` of world points ``(M, 2)``."""
        g = (np.asarray(xy) - self.centre_xy) / self.res_m + self.half
        return np.ascontiguousarray(g[:, ::-1].T)


def outline_raster(
    rings: list[NDArray[np.float64]],
    centre_xy: NDArray[np.float64],
    half_m: float,
    res_m: float,
    trunc_m: float,
) -> OutlineRaster:
    """Rasterize ``rings`` (closed ``(K, 2)`` metres) over ``centre_xy +- half_m``: outlines
    drawn by dense sampling of every edge, interiors filled with Pillow, then
    ``scipy.ndimage.distance_transform_edt`` for both costs.

    >>> sq = np.array([[-5.0, -5], [5, -5], [5, 5], [-5, 5], [-5, -5]])
    >>> r = outline_raster([sq], np.zeros(2), 20.0, 1.0, 3.0)
    >>> i = r.half
    >>> [float(v) for v in (r.facade[i, i + 5], r.facade[i, i + 15], r.inside[i, i])]
    [0.0, 1.0, 1.0]
    """
    from PIL import Image, ImageDraw
    from scipy import ndimage

    half = math.ceil(half_m / res_m)
    n = 2 * half + 1
    edge = np.zeros((n, n), dtype=bool)
    img = Image.new("L", (n, n), 0)
    draw = ImageDraw.Draw(img)
    c = np.asarray(centre_xy, dtype=np.float64)
    for ring in rings:
        g = (ring - c) / res_m + half
        if not np.isfinite(g).all() or len(g) < 3:
            continue
        draw.polygon([(float(x), float(y)) for x, y in g], fill=1)
        for a, b in itertools.pairwise(g):
            k = max(2, int(np.ceil(np.linalg.norm(b - a) * 2)) + 1)
            t = np.linspace(0.0, 1.0, k)[:, None]
            s = np.rint(a + t * (b - a)).astype(int)
            ok = (s >= 0).all(axis=1) & (s < n).all(axis=1)
            edge[s[ok, 1], s[ok, 0]] = True
    inside = np.asarray(img, dtype=bool) & ~edge
    if edge.any():
        d = ndimage.distance_transform_edt(~edge) * res_m
    else:
        d = np.full((n, n), np.inf)
    facade = np.minimum(d, trunc_m) ** 2 / trunc_m**2
    inside_cost = np.where(inside, np.minimum(d / trunc_m, 1.0), 0.0)
    return OutlineRaster(c, float(res_m), half, facade, inside_cost)


# --------------------------------------------------------------------------------------------
# Hypotheses


@dataclass(frozen=True)
class Hypothesis:
    """One similarity ``world = scale R(theta) F (p - ref) + centre`` and its cost terms
    (``terms``: facade, free, tags, compass; ``cost`` their sum, NLL units)."""

    theta_deg: float
    scale: float
    reflect: bool
    centre_xy: NDArray[np.float64]
    cost: float
    terms: dict[str, float]

    def linear(self) -> NDArray[np.float64]:
        return _linear(math.radians(self.theta_deg), self.scale, self.reflect)

    def similarity(self, ref_xy: NDArray[np.float64]) -> Similarity2D:
        """The :class:`Similarity2D` of this hypothesis for a model reference ``ref_xy``."""
        t = math.radians(self.theta_deg)
        A = self.linear()
        tx, ty = np.asarray(self.centre_xy) - A @ np.asarray(ref_xy)
        u, v = self.scale * math.cos(t), self.scale * math.sin(t)
        return Similarity2D(float(u), float(v), float(tx), float(ty), self.reflect)

    def distinct_from(self, other: Hypothesis, deg: float, metres: float) -> bool:
        dth = abs((self.theta_deg - other.theta_deg + 180.0) % 360.0 - 180.0)
        dc = float(np.linalg.norm(np.asarray(self.centre_xy) - other.centre_xy))
        return self.reflect != other.reflect or dth > deg or dc > metres


def _linear(theta: float, scale: float, reflect: bool) -> NDArray[np.float64]:
    c, s = math.cos(theta), math.sin(theta)
    A = scale * np.array([[c, -s], [s, c]])
    return A @ np.diag([1.0, -1.0]) if reflect else A


@dataclass(frozen=True)
class Anchoring:
    """:func:`anchor_scene`'s answer: ``status`` (``"anchored"``, ``"rotation_only"``,
    ``"ambiguous"``, ``"no_support"``, ``"no_readings"``), ``reason`` (None when anchored),
    ``sim`` the anchored similarity (None unless anchored or rotation_only),
    ``best``/``second`` hypotheses and ``anchors`` the per-kind report
    (``details.anchors``)."""

    status: str
    reason: str | None
    sim: Similarity2D | None
    best: Hypothesis | None
    second: Hypothesis | None
    anchors: list[dict[str, Any]]

    @property
    def ok(self) -> bool:
        """A similarity to use: anchored, or its rotation anchored (``rotation_only``)."""
        return self.status in ("anchored", "rotation_only") and self.sim is not None

    def to_dict(self) -> dict[str, Any]:
        def h(x: Hypothesis | None) -> dict[str, Any] | None:
            if x is None:
                return None
            return {
                "rotation_deg": round(x.theta_deg, 3),
                "scale": x.scale,
                "reflect": x.reflect,
                "cost": round(x.cost, 4),
                "terms": {k: round(v, 4) for k, v in x.terms.items()},
            }

        return {
            "status": self.status,
            "reason": self.reason,
            "best": h(self.best),
            "second": h(self.second),
        }


def sign_offset_nll(d2_m2: NDArray[np.float64], s: AnchorSettings) -> NDArray[np.float64]:
    """``-log`` of the sign-to-node offset density at squared distances ``d2_m2`` (any
    shape, m^2), relative to distance 0: a 2-D mixture ``(1 - q) N(0, s1) + q N(0, s2)``
    (``s1 = sign_sigma_m``, ``s2 = sign_tail_sigma_m``, ``q = sign_tail_share``).

    >>> s = AnchorSettings(sign_sigma_m=4.0)
    >>> d2 = np.array([0.0, 121.0])  # 0 and 11 m
    >>> sign_offset_nll(d2, s).round(2).tolist()
    [0.0, 2.7]
    """
    a = (1.0 - s.sign_tail_share) / s.sign_sigma_m**2
    b = s.sign_tail_share / s.sign_tail_sigma_m**2
    d2 = np.asarray(d2_m2, dtype=np.float64)
    mix = a * np.exp(-d2 / (2.0 * s.sign_sigma_m**2)) + b * np.exp(
        -d2 / (2.0 * s.sign_tail_sigma_m**2)
    )
    return -np.log(np.maximum(mix / (a + b), 1e-300))


class _Problem:
    """The cost of a hypothesis, vectorised over translations on a raster (coarse search) or
    exact with bilinear sampling (refinement)."""

    def __init__(
        self,
        geom: SceneGeometry,
        tag_model_xy: NDArray[np.float64],
        tag_xy: NDArray[np.float64],
        tag_sigma_m: NDArray[np.float64],
        s: AnchorSettings,
    ) -> None:
        self.g, self.s = geom, s
        self.ref = geom.ref_xy
        self.fac = geom.facade_xy - self.ref
        self.free = geom.free_xy - self.ref
        self.tm = np.asarray(tag_model_xy, dtype=np.float64) - self.ref
        self.tags = np.asarray(tag_xy, dtype=np.float64)
        self.w = s.w_tags / np.maximum(np.asarray(tag_sigma_m, dtype=np.float64), 1.0) ** 2
        self.w_col, self.w_sum = self.w[:, None], self.w.sum()  # (N, 1), the tags' weights
        self.kappa = kappa_of_sigma(s.compass_sigma_deg)
        self.use_facades = s.facades and len(self.fac) > 0
        self.use_compass = s.compass and len(geom.compass_deg) > 0
        self.view_phi = {  # the views' model angles (deg), as they are and mirrored
            f: np.degrees(np.arctan2(v[:, 1], v[:, 0]))
            for f, v in ((False, geom.view_xy), (True, geom.view_xy * np.array([1.0, -1.0])))
        }
        self.hs = geom.height_scale if s.height_scale and s.height_scale_sigma > 0 else None
        pins = geom.signs
        self.use_signs = bool(s.signs and pins is not None and len(pins) > 0)
        if self.use_signs:
            assert pins is not None
            self.pin_xy = pins.model_xy - self.ref  # (G, 2)
            self.pin_dir = pins.model_xy - pins.cam_xy  # camera -> word, model units
            k = np.array([len(c) for c in pins.cand_xy])
            self.pin_group = np.repeat(np.arange(len(k)), k)  # (N,) contiguous groups
            self.pin_start = np.concatenate([[0], np.cumsum(k)[:-1]]).astype(np.intp)
            self.cand_xy = np.vstack(pins.cand_xy)  # (N, 2)
            self.cand_nll = np.concatenate(pins.cand_nll)
            self.cand_facing = np.concatenate(pins.cand_facing)
            # a candidate whose text alone costs the cap can never lower its group's term
            # (the offset's NLL is >= 0), so it is left out of every evaluation
            self.cand_useful = self.cand_nll < s.sign_cap_nll
            self.cand_unknown = np.isnan(self.cand_facing)  # readable from everywhere

    def scale_nll(self, scale: float) -> float:
        """The camera height's prior on the scale (0 without one)."""
        if self.hs is None:
            return 0.0
        return 0.5 * (math.log(scale / self.hs) / self.s.height_scale_sigma) ** 2

    # compass: heading of A v = 90 - (phi_m + theta) in degrees (F flips phi_m)
    def compass_nll(self, theta_deg: float, reflect: bool) -> float:
        if not self.use_compass:
            return 0.0
        phi = self.view_phi[bool(reflect)] + theta_deg
        heading = 90.0 - phi
        d = np.radians(heading - self.g.compass_deg)
        return float(self.kappa * np.sum(1.0 - np.cos(d)))

    def signs_nll(self, A: NDArray[np.float64], c: NDArray[np.float64]) -> NDArray[np.float64]:
        """Signs' NLL at centres ``c`` (..., 2) for the linear part ``A`` (2, 2)."""
        if not self.use_signs:
            return np.zeros(np.shape(c)[:-1])
        c = np.asarray(c, dtype=np.float64)
        return self._signs(A, lambda base: ((c[..., None, :] - base) ** 2).sum(axis=-1),
                           np.shape(c)[:-1])  # fmt: skip

    def signs_grid(
        self, A: NDArray[np.float64], off: NDArray[np.float64], c0: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """:meth:`signs_nll` at the grid of centres ``c0 + (off[j], off[i])`` ``(I, J)`` (the
        same numbers, the squared distances from their separable parts: (off,) metres)."""
        if not self.use_signs:
            return np.zeros((len(off), len(off)))
        x, y = off + c0[0], off + c0[1]

        def d2(base: NDArray[np.float64]) -> NDArray[np.float64]:
            dx2 = (x[:, None] - base[:, 0]) ** 2  # (J, N)
            dy2 = (y[:, None] - base[:, 1]) ** 2  # (I, N)
            return dy2[:, None, :] + dx2[None, :, :]

        return self._signs(A, d2, (len(off), len(off)))

    def _signs(
        self,
        A: NDArray[np.float64],
        d2_of: Any,
        shape: tuple[int, ...],
    ) -> NDArray[np.float64]:
        """The signs' term over centres of ``shape``: ``d2_of(base)`` gives the squared
        distances ``(*shape, N')`` from those centres to ``base`` (N', 2), the centres that
        pin each kept candidate exactly. Only the candidates that face the reading camera
        and whose text costs less than the cap are evaluated: the others cost at least the
        cap, which is the most a group costs."""
        s = self.s
        d = self.pin_dir @ A.T
        bearing = np.degrees(np.arctan2(d[:, 0], d[:, 1])) % 360.0  # (G,)
        # visible(cand_facing - bearing, 0, limit) written out: the sign must face back
        # along the bearing (angle_diff_deg's arithmetic, the NaN facings precomputed)
        face = self.cand_facing - bearing[self.pin_group]
        vis = np.abs(np.mod((face - 180.0) + 180.0, 360.0) - 180.0) <= s.sign_view_limit_deg
        per = np.full((*shape, len(self.pin_start)), s.sign_cap_nll)
        idx = np.flatnonzero((self.cand_unknown | vis) & self.cand_useful)
        if len(idx):
            grp = self.pin_group[idx]
            base = self.cand_xy[idx] - (self.pin_xy @ A.T)[grp]  # (N', 2): c that pins it
            nll = sign_offset_nll(d2_of(base), s) + self.cand_nll[idx]  # (..., N')
            new = np.empty(len(grp), dtype=bool)  # where each kept group begins
            new[0] = True
            np.not_equal(grp[1:], grp[:-1], out=new[1:])
            first = np.flatnonzero(new)
            per[..., grp[first]] = np.minimum(
                np.minimum.reduceat(nll, first, axis=-1), s.sign_cap_nll
            )
        return s.w_sign * per.sum(axis=-1)

    def tags_signs_centre(
        self, A: NDArray[np.float64], c0: NDArray[np.float64], search: float, res_m: float = 0.5
    ) -> NDArray[np.float64]:
        """The centre (2,) within ``search`` of ``c0`` that the tags and the signs together
        prefer for the linear part ``A`` (a grid of ``res_m``)."""
        S = max(1, math.floor(search / res_m))
        off = (np.arange(2 * S + 1) - S) * res_m
        oy, ox = np.meshgrid(off, off, indexing="ij")
        keep = (ox**2 + oy**2) <= search**2
        grid = np.stack([ox[keep] + c0[0], oy[keep] + c0[1]], axis=-1)
        cost = self.tags_nll(A, grid) + self.signs_nll(A, grid)
        return grid[int(np.argmin(cost))].copy()

    def tags_nll(self, A: NDArray[np.float64], c: NDArray[np.float64]) -> NDArray[np.float64]:
        """Tags' NLL at centres ``c`` (..., 2)."""
        b = self.tags - self.tm @ A.T  # (N, 2): where c would put each tag exactly
        W = self.w_sum
        bbar = (self.w_col * b).sum(axis=0) / W
        spread = float((self.w * ((b - bbar) ** 2).sum(axis=1)).sum())
        return 0.5 * (W * ((np.asarray(c) - bbar) ** 2).sum(axis=-1) + spread)

    def tags_grid(
        self, A: NDArray[np.float64], off: NDArray[np.float64], c0: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """:meth:`tags_nll` at the grid of centres ``c0 + (off[j], off[i])`` ``(I, J)``
        (the same numbers, from the separable squares: (off,) metres)."""
        b = self.tags - self.tm @ A.T
        W = self.w_sum
        bbar = (self.w_col * b).sum(axis=0) / W
        spread = float((self.w * ((b - bbar) ** 2).sum(axis=1)).sum())
        dx2 = ((off + c0[0]) - bbar[0]) ** 2
        dy2 = ((off + c0[1]) - bbar[1]) ** 2
        return 0.5 * (W * (dx2[None, :] + dy2[:, None]) + spread)

    def tags_floor(self, A: NDArray[np.float64]) -> float:
        """The least :meth:`tags_nll` over all centres for the linear part ``A``."""
        b = self.tags - self.tm @ A.T
        W = self.w_sum
        bbar = (self.w_col * b).sum(axis=0) / W
        return 0.5 * float((self.w * ((b - bbar) ** 2).sum(axis=1)).sum())

    def best_centre(self, A: NDArray[np.float64]) -> NDArray[np.float64]:
        b = self.tags - self.tm @ A.T
        return (self.w_col * b).sum(axis=0) / self.w_sum

    def exact(self, theta_deg: float, scale: float, reflect: bool, c: NDArray[np.float64],
              fine: OutlineRaster | None) -> Hypothesis:  # fmt: skip
        from scipy import ndimage

        A = _linear(math.radians(theta_deg), scale, reflect)
        terms = {
            "tags": float(self.tags_nll(A, c)),
            "compass": self.compass_nll(theta_deg, reflect),
        }
        if self.hs is not None:
            terms["scale"] = self.scale_nll(scale)
        if self.use_signs:
            terms["signs"] = float(self.signs_nll(A, c))
        if self.use_facades and fine is not None:
            pf = self.fac @ A.T + c
            pg = self.free @ A.T + c
            df = ndimage.map_coordinates(fine.facade, fine.cells(pf), order=1, mode="nearest")
            dg = ndimage.map_coordinates(fine.inside, fine.cells(pg), order=1, mode="nearest")
            terms["facade"] = self.s.w_facade * float(df.mean())
            terms["free"] = self.s.w_free * float(dg.mean()) if len(pg) else 0.0
        return Hypothesis(
            float(theta_deg % 360.0), float(scale), bool(reflect), np.asarray(c, dtype=np.float64),
            float(sum(terms.values())), terms,
        )  # fmt: skip


def anchor_scene(
    geom: SceneGeometry,
    *,
    tag_model_xy: NDArray[np.float64],
    tag_xy: NDArray[np.float64],
    tag_sigma_m: NDArray[np.float64],
    amigo: Similarity2D,
    rings: list[NDArray[np.float64]] | None,
    settings: AnchorSettings,
) -> Anchoring:
    """Search the similarity that best explains facades, free space, tags and compass.

    ``tag_model_xy`` (N, 2) levelled model positions of the tagged photos (AMIGO's inliers),
    ``tag_xy`` (N, 2) their tags in metres, ``tag_sigma_m`` (N,) accuracies; ``amigo`` the
    AMIGO fit (its scale and placement seed the search); ``rings`` the map's outlines near
    the scene in the same frame (``None`` or empty: no facade term). See the module
    docstring for the cost and the statuses.
    """
    s = settings
    pb = _Problem(geom, tag_model_xy, tag_xy, tag_sigma_m, s)
    use_fac = pb.use_facades and bool(rings)
    pb.use_facades = use_fac
    if not use_fac and not pb.use_compass and not pb.use_signs:
        why = "no compass readings" if s.compass else "no anchors enabled"
        if s.facades:
            why = (
                "no building outlines near the scene"
                if not rings
                else "no facade points in the model"
            ) + (" and " + why if s.compass else "")
        return Anchoring("no_readings", why, None, None, None, [])
    s0, s_range = amigo.scale, s.scale_range
    if s.height_scale and geom.height_scale is not None:
        s0, s_range = geom.height_scale, s.height_scale_range
    c0 = amigo.apply(geom.ref_xy)
    n_tags = len(pb.tags)
    search = s.search_m or max(25.0, 3.0 * float(np.median(tag_sigma_m)) / math.sqrt(n_tags))
    scales = s0 * s_range ** np.linspace(-1.0, 1.0, s.scale_steps)
    thetas = np.arange(0.0, 360.0, s.rotation_step_deg)
    mirrors = (False, True) if s.allow_reflection else (False,)
    extent = max(
        float(np.max(np.linalg.norm(pb.fac, axis=1), initial=0.0)),
        float(np.max(np.linalg.norm(pb.free, axis=1), initial=0.0)),
    ) * float(scales[-1])

    coarse = fine = None
    if use_fac:
        half_m = search + extent + s.facade_trunc_m
        trunc = max(s.facade_trunc_m, 2.0 * s.coarse_res_m)
        coarse = outline_raster(rings or [], c0, half_m, s.coarse_res_m, trunc)
        fine = outline_raster(rings or [], c0, half_m, s.fine_res_m, s.facade_trunc_m)
    cands = _coarse_search(pb, coarse, thetas, scales, mirrors, c0, search, s.refine)
    cands.sort(key=lambda h: h.cost)
    seeds = _distinct(cands, s, s.refine)
    refined = [_refine(pb, h, fine, scales[0], scales[-1], c0, search) for h in seeds]
    refined.sort(key=lambda h: h.cost)
    top = _distinct(refined, s, 2)
    best = top[0]
    second = top[1] if len(top) > 1 else None
    anchors = _report(pb, best, fine, geom)
    if use_fac:
        support = next(a for a in anchors if a["kind"] == "facades")["support"]
        if support < s.min_support:
            why = (
                f"the model's facades do not meet the map's outlines ({support:.2f} of the "
                f"points within {s.facade_trunc_m:g} m, need {s.min_support:g})"
            )
            if s.fall_back_without_facades and (pb.use_compass or pb.use_signs):
                # the map's outlines cannot anchor it; the compass and signs still can
                sub = anchor_scene(
                    geom, tag_model_xy=tag_model_xy, tag_xy=tag_xy, tag_sigma_m=tag_sigma_m,
                    amigo=amigo, rings=None, settings=replace(s, facades=False),
                )  # fmt: skip
                fac = next(a for a in anchors if a["kind"] == "facades")
                reason = why + "; anchored without them" + (
                    f" ({sub.reason})" if sub.reason else "")  # fmt: skip
                return replace(sub, reason=reason,
                               anchors=[{**fac, "used": False}, *sub.anchors])  # fmt: skip
            return Anchoring("no_support", why, None, best, second, anchors)
    if second is not None and second.cost - best.cost < s.ambiguity_nll:
        close = [h for h in refined if h.cost - best.cost < s.ambiguity_nll]
        same_turn = all(
            h.reflect == best.reflect
            and abs((h.theta_deg - best.theta_deg + 180.0) % 360.0 - 180.0) <= s.distinct_deg
            for h in close
        )
        if same_turn and s.rotation_only:
            # e.g. a straight street: every good placement agrees on the rotation, not on
            # the place along the street. Keep the rotation and scale; the tags place it.
            A = best.linear()
            c = pb.best_centre(A) if not pb.use_signs else pb.tags_signs_centre(A, c0, search)
            h = pb.exact(best.theta_deg, best.scale, best.reflect, c, fine)
            return Anchoring(
                "rotation_only",
                f"the placements that fit agree on the rotation ({best.theta_deg:.0f} deg) but "
                f"not on the place ({np.linalg.norm(best.centre_xy - second.centre_xy):.0f} m "
                "apart): rotation and scale from the map, position from the tags"
                + (" and signs" if pb.use_signs else ""),
                h.similarity(geom.ref_xy), h, second, anchors,
            )  # fmt: skip
        return Anchoring(
            "ambiguous",
            f"two placements fit nearly as well (rotations {best.theta_deg:.0f} and "
            f"{second.theta_deg:.0f} deg, {np.linalg.norm(best.centre_xy - second.centre_xy):.0f}"
            f" m apart; cost gap {second.cost - best.cost:.2f} < {s.ambiguity_nll:g})",
            None, best, second, anchors,
        )  # fmt: skip
    return Anchoring("anchored", None, best.similarity(geom.ref_xy), best, second, anchors)


def _coarse_search(
    pb: _Problem,
    raster: OutlineRaster | None,
    thetas: NDArray[np.float64],
    scales: NDArray[np.float64],
    mirrors: tuple[bool, ...],
    c0: NDArray[np.float64],
    search: float,
    keep: int = 0,
) -> list[Hypothesis]:
    """The best translation of every (rotation, mirror, scale): FFT cross-correlation of the
    points' histograms with the rasters (circular, but the valid window never wraps).
    ``keep`` > 0 (the number of seeds :func:`_distinct` will take): only the (mirror,
    rotation) pairs that can hold one of them are searched (the others are left out of the
    list); 0: all."""
    out: list[Hypothesis] = []
    if raster is None and pb.use_signs:  # tags + signs (+ compass) over a grid of centres
        res = pb.s.coarse_res_m
        S = max(1, math.floor(search / res))
        off = (np.arange(2 * S + 1) - S) * res
        oy, ox = np.meshgrid(off, off, indexing="ij")
        keep = (ox**2 + oy**2) <= search**2
        grid = np.stack([ox[keep] + c0[0], oy[keep] + c0[1]], axis=-1)  # (C, 2)
        for f in mirrors:
            for th in thetas:
                comp = pb.compass_nll(float(th), f)
                for sc in scales:
                    A = _linear(math.radians(th), float(sc), f)
                    tg = pb.tags_nll(A, grid)
                    sg = pb.signs_nll(A, grid)
                    i = int(np.argmin(tg + sg))
                    sn = pb.scale_nll(float(sc))
                    out.append(Hypothesis(float(th), float(sc), f, grid[i].copy(),
                                          float(tg[i] + sg[i]) + comp + sn,
                                          {"tags": float(tg[i]), "compass": comp,
                                           "signs": float(sg[i]), "scale": sn}))  # fmt: skip
        return out
    if raster is None:
        for f in mirrors:
            for th in thetas:
                comp = pb.compass_nll(float(th), f)
                for sc in scales:
                    A = _linear(math.radians(th), float(sc), f)
                    c = pb.best_centre(A)
                    if np.linalg.norm(c - c0) > search:  # keep the search window's promise
                        c = c0 + (c - c0) * search / np.linalg.norm(c - c0)
                    tg = float(pb.tags_nll(A, c))
                    sn = pb.scale_nll(float(sc))
                    out.append(Hypothesis(float(th), float(sc), f, c, tg + comp + sn,
                                          {"tags": tg, "compass": comp, "scale": sn}))  # fmt: skip
        return out
    from scipy import fft

    res, half = raster.res_m, raster.half
    n = 2 * half + 1
    S = math.floor(search / res)
    K = half - S
    wf_ = pb.s.w_facade / max(len(pb.fac), 1)
    wg_ = pb.s.w_free / max(len(pb.free), 1)
    off = (np.arange(2 * S + 1) - S) * res
    cy, cx = np.meshgrid(off, off, indexing="ij")
    centres = np.stack([cx + c0[0], cy + c0[1]], axis=-1)  # (2S+1, 2S+1, 2)
    disc = (cx**2 + cy**2) <= search**2
    # Per scale, the points' cells lie within e cells of the model's reference (rotation and
    # mirror keep lengths), so only the raster's central square of 2 (S + e) + 1 cells is
    # read; each scale correlates over that square alone, zero-padded to a fast FFT length
    # (the valid window reads cells < L only, so the circular correlation never wraps;
    # outside the raster a facade point costs the truncation (1), free space is free (0)).
    r_pts = max(
        float(np.max(np.linalg.norm(pb.fac, axis=1), initial=0.0)),
        float(np.max(np.linalg.norm(pb.free, axis=1), initial=0.0)),
    )
    per_scale = []
    for sc in scales:
        e = min(K, math.ceil(r_pts * float(sc) / res) + 1)
        lo, L = K - e, 2 * (S + e) + 1
        M = fft.next_fast_len(L, real=True)
        D = np.ones((M, M), dtype=np.float32)
        D[:L, :L] = raster.facade[lo : lo + L, lo : lo + L]
        Ins = np.zeros((M, M), dtype=np.float32)
        Ins[:L, :L] = raster.inside[lo : lo + L, lo : lo + L]
        FDI = np.stack([fft.rfft2(D) * np.float32(wf_), fft.rfft2(Ins) * np.float32(wg_)])
        per_scale.append((e, L, M, FDI, np.zeros((2, M, M), dtype=np.float32)))
    # the facade and the free-space points in one histogram of two planes
    pts = np.vstack([pb.fac, pb.free])
    plane = np.repeat(np.arange(2, dtype=np.int64), [len(pb.fac), len(pb.free)])
    outside = np.where(disc, 0.0, np.inf)  # centres beyond the search radius

    def one(f: bool, th: float) -> list[Hypothesis]:
        comp = pb.compass_nll(th, f)
        hyps = []
        for k, sc in enumerate(scales):
            A = _linear(math.radians(th), float(sc), f)
            e, L, M, FDI, H = per_scale[k]
            q = np.rint((pts @ A.T) / res).astype(np.int64) + e
            ok = (q >= 0).all(axis=1) & (q < L).all(axis=1)
            flat = (plane[ok] * L + q[ok, 1]) * L + q[ok, 0]
            H[:, :L, :L] = np.bincount(flat, minlength=2 * L * L).reshape(2, L, L)
            FH = fft.rfft2(H, axes=(-2, -1))
            np.conjugate(FH, out=FH)
            FH *= FDI
            corr = fft.irfft2(FH[0] + FH[1], s=(M, M))[: 2 * S + 1, : 2 * S + 1]
            total = corr + pb.tags_grid(A, off, c0)
            sg = pb.signs_grid(A, off, c0) if pb.use_signs else None
            if sg is not None:
                total += sg
            total += outside
            i, j = np.unravel_index(int(np.argmin(total)), total.shape)
            tg = float(pb.tags_nll(A, centres[i, j]))
            sn = pb.scale_nll(float(sc))
            terms = {"tags": tg, "compass": comp, "map": float(corr[i, j]), "scale": sn}
            if sg is not None:
                terms["signs"] = float(sg[i, j])
            hyps.append(Hypothesis(
                th, float(sc), f, centres[i, j].copy(), float(total[i, j]) + comp + sn, terms,
            ))  # fmt: skip
        return hyps

    combos = [(f, float(th)) for f in mirrors for th in thetas]
    done: dict[int, list[Hypothesis]] = {}
    if keep <= 0:
        for c, (f, th) in enumerate(combos):
            done[c] = one(f, th)
        return [h for c in sorted(done) for h in done[c]]
    # Pruning that cannot change the answer: every term is >= 0 (the map's rasters, the
    # signs), the tags' term is at least its value at the best centre, so a (mirror,
    # rotation) costs at least its compass term plus that floor (minus a margin for the
    # float32 correlation's rounding). Rotations are visited from the lowest bound up; once
    # ``keep`` distinct hypotheses (the refinement's seeds, :func:`_distinct`) cost less than
    # every unvisited bound, the unvisited ones cannot be seeds nor suppress one.
    lbs = np.array([
        pb.compass_nll(th, f) - 0.05 + min(
            pb.tags_floor(_linear(math.radians(th), float(sc), f)) + pb.scale_nll(float(sc))
            for sc in scales
        )
        for f, th in combos
    ])  # fmt: skip
    bound = math.inf
    for n, c in enumerate(np.argsort(lbs, kind="stable").tolist()):
        if lbs[c] > bound or n % 16 == 15:
            bound = _kth_cost([h for c2 in sorted(done) for h in done[c2]], pb.s, keep)
            if lbs[c] > bound:
                break
        done[c] = one(*combos[c])
    return [h for c in sorted(done) for h in done[c]]


def _kth_cost(hs: list[Hypothesis], s: AnchorSettings, k: int) -> float:
    """The cost of the ``k``-th hypothesis :func:`_distinct` keeps of ``hs`` sorted by cost
    (``inf`` when fewer than ``k`` are distinct)."""
    kept = _distinct(sorted(hs, key=lambda h: h.cost), s, k)
    return kept[-1].cost if len(kept) == k else math.inf


def _distinct(hs: list[Hypothesis], s: AnchorSettings, k: int) -> list[Hypothesis]:
    """Greedy non-maximum suppression of cost-sorted hypotheses: the first ``k`` that differ
    from every one kept (rotation, mirror or place)."""
    kept: list[Hypothesis] = []
    for h in hs:
        if all(h.distinct_from(o, s.distinct_deg, s.distinct_m) for o in kept):
            kept.append(h)
            if len(kept) == k:
                break
    return kept


def _refine(
    pb: _Problem,
    h: Hypothesis,
    fine: OutlineRaster | None,
    s_lo: float,
    s_hi: float,
    c0: NDArray[np.float64],
    search: float,
) -> Hypothesis:
    """Nelder-Mead on (rotation, log scale, centre) from a coarse hypothesis, the scale and
    centre kept inside the search box."""
    from scipy.optimize import minimize

    def clamp(x: NDArray[np.float64]) -> tuple[float, float, NDArray[np.float64]]:
        sc = float(np.clip(math.exp(x[1]), s_lo, s_hi))
        c = np.asarray(x[2:4], dtype=np.float64)
        d = np.linalg.norm(c - c0)
        if d > search:
            c = c0 + (c - c0) * search / d
        return float(x[0]), sc, c

    def f(x: NDArray[np.float64]) -> float:
        th, sc, c = clamp(x)
        return pb.exact(th, sc, h.reflect, c, fine).cost

    x0 = np.array([h.theta_deg, math.log(h.scale), h.centre_xy[0], h.centre_xy[1]])
    step = np.array([3.0, 0.05, 1.5, 1.5])
    simplex = np.vstack([x0, x0 + np.diag(step)])
    r = minimize(f, x0, method="Nelder-Mead",
                 options={"initial_simplex": simplex, "maxiter": 160, "xatol": 0.05,
                          "fatol": 1e-3})  # fmt: skip
    th, sc, c = clamp(r.x)
    out = pb.exact(th, sc, h.reflect, c, fine)
    start = pb.exact(h.theta_deg, h.scale, h.reflect, h.centre_xy, fine)
    return out if out.cost <= start.cost else start


def _report(
    pb: _Problem, best: Hypothesis, fine: OutlineRaster | None, geom: SceneGeometry
) -> list[dict[str, Any]]:
    """``details.anchors``: per kind, how many, their residuals and the rotation each
    implies on its own."""
    from scipy import ndimage

    A = best.linear()
    out: list[dict[str, Any]] = []
    if pb.use_facades and fine is not None:
        pf = pb.fac @ A.T + best.centre_xy
        cost = ndimage.map_coordinates(fine.facade, fine.cells(pf), order=1, mode="nearest")
        d = np.sqrt(cost) * pb.s.facade_trunc_m  # below the truncation this is the distance
        near = d < pb.s.facade_trunc_m * 0.999
        pg = pb.free @ A.T + best.centre_xy
        ins = ndimage.map_coordinates(fine.inside, fine.cells(pg), order=1, mode="nearest")
        out.append({
            "kind": "facades",
            "count": len(pf),
            "support": round(float(near.mean()), 4) if len(pf) else 0.0,
            "residual_m_median": round(float(np.median(d[near])), 3) if near.any() else None,
            "free_space_violations": int((ins > 0.5).sum()),
            "rotation_deg": round(best.theta_deg, 3),
        })  # fmt: skip
    if pb.use_compass:
        v = geom.view_xy * (np.array([1.0, -1.0]) if best.reflect else 1.0)
        phi_m = np.degrees(np.arctan2(v[:, 1], v[:, 0]))
        implied = (90.0 - geom.compass_deg) - phi_m  # theta that makes each view its reading
        mean = math.degrees(math.atan2(np.sin(np.radians(implied)).mean(),
                                       np.cos(np.radians(implied)).mean()))  # fmt: skip
        heading = np.array([heading_from_vector(A @ vv) for vv in geom.view_xy])
        res = np.abs((heading - geom.compass_deg + 180.0) % 360.0 - 180.0)
        out.append({
            "kind": "compass",
            "count": len(geom.compass_deg),
            "residual_deg_median": round(float(np.median(res)), 3),
            "rotation_deg": round(mean % 360.0, 3),
        })  # fmt: skip
    if pb.use_signs:
        out.append(_sign_report(pb, best, geom))
    r = np.linalg.norm(pb.tm @ A.T + best.centre_xy - pb.tags, axis=1)
    out.append({
        "kind": "tags",
        "count": len(pb.tags),
        "residual_m_median": round(float(np.median(r)), 3),
        "rotation_deg": round(best.theta_deg, 3),
    })  # fmt: skip
    return out


def _sign_report(pb: _Problem, best: Hypothesis, geom: SceneGeometry) -> dict[str, Any]:
    """``details.anchors`` entry of kind ``"signs"``: the groups pinned at the best hypothesis
    (their best visible candidate within the cap), residuals, and the rotation the pins imply
    on their own (a least-squares similarity of the pinned model points to their landmarks,
    with two or more pins)."""
    from geosense.photos.georegister import fit_similarity

    pins = geom.signs
    assert pins is not None
    A = best.linear()
    d = pb.pin_dir @ A.T
    bearing = np.degrees(np.arctan2(d[:, 0], d[:, 1])) % 360.0
    vis = visible(pb.cand_facing - bearing[pb.pin_group], 0.0, pb.s.sign_view_limit_deg)
    world = pb.pin_xy @ A.T + best.centre_xy  # (G, 2)
    d2 = ((world[pb.pin_group] - pb.cand_xy) ** 2).sum(axis=1)
    nll = np.where(vis, sign_offset_nll(d2, pb.s) + pb.cand_nll, np.inf)
    rows, src, dst = [], [], []
    for g in range(len(pins)):
        lo = int(pb.pin_start[g])
        hi = lo + len(pins.cand_xy[g])
        k = lo + int(np.argmin(nll[lo:hi]))
        if not nll[k] < pb.s.sign_cap_nll:
            continue
        j = k - lo
        rows.append({
            "text": pins.texts[g], "landmark_id": pins.cand_ids[g][j],
            "name": pins.cand_names[g][j], "readings": int(pins.n_readings[g]),
            "residual_m": round(float(np.sqrt(d2[k])), 3),
        })  # fmt: skip
        src.append(pb.pin_xy[g])
        dst.append(pb.cand_xy[k])
    rot = None
    if len(src) >= 2:
        try:
            sim = fit_similarity(np.array(src), np.array(dst), reflect=best.reflect)
            rot = round(float(sim.rotation_deg) % 360.0, 3)
        except InputError:
            rot = None
    res = [r["residual_m"] for r in rows]
    return {
        "kind": "signs",
        "count": len(rows),
        "groups": len(pins),
        "words": pins.n_words,
        "residual_m_median": round(float(np.median(res)), 3) if res else None,
        "rotation_deg": rot,
        "pins": rows,
    }


# --------------------------------------------------------------------------------------------
# The stage: what geotag_photo calls


def camera_view_dir(rec: Any, name: str) -> NDArray[np.float64] | None:
    """Viewing direction (3,) of a registered image in model coordinates (camera +z)."""
    im = rec.find_image_with_name(name)
    if im is None or not im.has_pose:
        return None
    R = np.asarray(im.cam_from_world().rotation.matrix())
    return R[2].astype(np.float64)


def anchor_on_map(
    scene: SceneModel,
    *,
    query_view_dir: NDArray[np.float64],
    query_compass_deg: float | None,
    photo_compass_deg: dict[str, float],
    tag_model_xy: NDArray[np.float64],
    tag_xy: NDArray[np.float64],
    tag_sigma_m: NDArray[np.float64],
    amigo: Similarity2D,
    lmap: Any,
    frame: LocalFrame,
    settings: AnchorSettings,
    rng: np.random.Generator,
    words: Sequence[SceneWord] = (),
    sign_config: Any = None,
) -> Anchoring:
    """The anchoring stage: the scene's geometry, the map's outlines around AMIGO's
    placement (``lmap`` a :class:`~geosense.maps.LandmarkMap`, ``None``: no facades, no
    signs), the compass readings (``photo_compass_deg`` of collection photos by name, the
    query's) and the words read in the scene's photos (``words``, lifted to the model;
    associated with ``lmap``'s landmarks with ``sign_config``, a
    :class:`~geosense.signs.config.SignConfig`), then :func:`anchor_scene`. Raises
    :class:`~geosense.errors.MapError` when the map does not cover the scene."""
    views = [(query_view_dir, float(query_compass_deg))] if query_compass_deg is not None else []
    for name, deg in sorted(photo_compass_deg.items()):
        d = camera_view_dir(scene.rec, name)
        if d is not None:
            views.append((d, deg))
    geom = scene_geometry(scene, scale=amigo.scale, rng=rng, settings=settings, views=views)
    rings = None
    use_signs = lmap is not None and settings.signs and len(words) > 0
    if lmap is not None and (settings.facades or use_signs):
        c0 = amigo.apply(geom.ref_xy)
        lat, lon = frame.to_latlon(c0[0], c0[1])
        check_map_covers(lmap, float(lat), float(lon))
        n_tags = len(tag_xy)
        search = settings.search_m or max(
            25.0, 3.0 * float(np.median(tag_sigma_m)) / math.sqrt(n_tags)
        )
        extent = float(np.max(np.linalg.norm(geom.facade_xy - geom.ref_xy, axis=1), initial=0.0))
        if settings.height_scale and geom.height_scale is not None:
            s_hi = geom.height_scale * settings.height_scale_range
        else:
            s_hi = amigo.scale * settings.scale_range
        reach = search + extent * s_hi + 2 * settings.facade_trunc_m
        if settings.facades:
            rings = outlines_near(lmap, frame, c0, reach)
        if use_signs:
            pins = associate_words(words, lmap, frame, c0, reach + settings.sign_reach_m,
                                   config=sign_config)  # fmt: skip
            geom = replace(geom, signs=pins)
    return anchor_scene(
        geom, tag_model_xy=tag_model_xy, tag_xy=tag_xy, tag_sigma_m=tag_sigma_m, amigo=amigo,
        rings=rings, settings=settings,
    )  # fmt: skip

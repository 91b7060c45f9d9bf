"""Settings of photo geotagging: :class:`IndexConfig` (how an index is built, stored in it) and
:class:`PhotoConfig` (how a query is located). Both load through :func:`geosense.config.load`
(keys, types and ranges checked, named presets), so ``{"top_k": "20"}`` is one clear error.

>>> from geosense.config import load
>>> load(PhotoConfig, {"preset": "amigo"}).use_cache
False
>>> load(PhotoConfig, {"top_k": "20"})
Traceback (most recent call last):
...
geosense.errors.InputError: PhotoConfig: top_k must be an integer, got '20'
>>> PhotoConfig(seed=-1)
Traceback (most recent call last):
...
geosense.errors.InputError: PhotoConfig: seed must be in [0, 2147483647], got -1
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass
from typing import Any

from geosense.config import load
from geosense.errors import InputError

_MAX_SEED = 2**31 - 1  # COLMAP's seeds are C ints (photos.colmap.MAX_SEED; no pycolmap import)


def _check_types(obj: Any) -> None:
    """The fields' type hints checked on a directly constructed config (``config.load``
    converts user input; this catches ``PhotoConfig(top_k="20")`` written in code)."""
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        hint, value = hints[f.name], getattr(obj, f.name)
        union = typing.get_origin(hint) in (typing.Union, types.UnionType)
        options = typing.get_args(hint) if union else (hint,)
        if value is None and type(None) in options:
            continue
        if any(_is_a(value, t) for t in options if t is not type(None)):
            continue
        kind = (
            "an integer" if int in options else "a number" if float in options else "true or false"
        )
        raise InputError(f"{type(obj).__name__}: {f.name} must be {kind}, got {value!r}")


def _is_a(value: Any, t: Any) -> bool:
    if t is bool:
        return isinstance(value, bool)
    if t is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if t is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    return True


def _check_seed(obj: Any) -> None:
    if not 0 <= obj.seed <= _MAX_SEED:
        raise InputError(f"{type(obj).__name__}: seed must be in [0, {_MAX_SEED}], got {obj.seed}")


@dataclass(frozen=True)
class IndexConfig:
    """How features and the visual index are built (stored in the manifest).

    Attributes
    ----------
    max_image_size:
        Longer image side (pixels) SIFT runs at. Default 1600.
    max_num_features:
        SIFT features kept per photo (largest scales first). Default 4096.
    first_octave:
        SIFT's first octave: -1 (COLMAP's default) upsamples the image once, 0 does not
        (about 5x less SIFT time at 1024 px, losing only the finest-scale features).
    num_visual_words:
        Vocabulary size; ``0`` picks ``~n_descriptors / 100`` rounded down to a power of two
        in [64, 65536]; it is trained on ``40 x`` as many descriptors (faiss wants >= 39 per
        word), so k-means stays cheap for small collections.
    train_descriptors:
        Largest number of descriptors sampled (seeded) to train the vocabulary. Default 200000.
    vocab_photos:
        Photos (a seeded subset, extracted first) whose descriptors the vocabulary is trained
        on, so training overlaps the extraction of the others; ``0`` (default): a quarter of
        the collection, at least 64 and at most 512 (all of a collection of <= 64 photos).
    kmeans_iterations:
        k-means iterations for the vocabulary. Default 15.
    num_threads:
        Threads for pycolmap's feature extraction and retrieval (-1: all cores). The
        vocabulary's k-means and the visual index are built on one thread, which makes them
        reproducible.
    seed:
        Seed of the descriptor sample and of COLMAP's generator while indexing.

    Presets: ``"fast"`` (``first_octave=0``).
    """

    max_image_size: int = 1600
    max_num_features: int = 4096
    first_octave: int = -1
    num_visual_words: int = 0
    train_descriptors: int = 200_000
    vocab_photos: int = 0
    kmeans_iterations: int = 15
    num_threads: int = -1
    seed: int = 0

    def __post_init__(self) -> None:
        _check_types(self)
        if self.max_image_size < 64:
            raise InputError(
                f"IndexConfig: max_image_size must be >= 64 px, got {self.max_image_size}"
            )
        if self.max_num_features < 64:
            raise InputError(
                f"IndexConfig: max_num_features must be >= 64, got {self.max_num_features}"
            )
        if self.first_octave not in (-1, 0, 1):
            raise InputError(
                f"IndexConfig: first_octave must be -1, 0 or 1, got {self.first_octave}"
            )
        if self.num_visual_words < 0:
            raise InputError("IndexConfig: num_visual_words must be >= 0 (0 = automatic)")
        if self.train_descriptors < 1:
            raise InputError(
                f"IndexConfig: train_descriptors must be >= 1, got {self.train_descriptors}"
            )
        if self.vocab_photos < 0:
            raise InputError("IndexConfig: vocab_photos must be >= 0 (0 = automatic)")
        if self.kmeans_iterations < 1:
            raise InputError(
                f"IndexConfig: kmeans_iterations must be >= 1, got {self.kmeans_iterations}"
            )
        if self.num_threads < -1 or self.num_threads == 0:
            raise InputError(
                f"IndexConfig: num_threads must be -1 (all cores) or >= 1, got {self.num_threads}"
            )
        _check_seed(self)

    @classmethod
    def presets(cls) -> dict[str, IndexConfig]:
        return {"fast": cls(first_octave=0)}

    @property
    def threads(self) -> int:
        """Threads pycolmap is given: ``num_threads``, or for -1 ("all cores") the CPUs this
        process may run on (:func:`geosense.parallel.default_threads`: its task's CPUs inside
        a Ray worker, the affinity mask under ``taskset``), not COLMAP's count of the
        machine's cores, so N workers on N cores do not each start N threads."""
        if self.num_threads > 0:
            return self.num_threads
        from geosense.parallel import default_threads

        return default_threads()

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> IndexConfig:
        """:func:`geosense.config.load` of ``d`` (unknown keys and bad values are errors)."""
        return load(cls, d)

    def extraction_options(self) -> Any:
        """pycolmap ``FeatureExtractionOptions`` (SIFT on the CPU) of these settings."""
        import pycolmap

        eo = pycolmap.FeatureExtractionOptions()
        eo.max_image_size = self.max_image_size
        eo.sift.max_num_features = self.max_num_features
        eo.sift.first_octave = self.first_octave
        eo.num_threads = self.threads
        eo.use_gpu = False
        return eo


@dataclass(frozen=True)
class PhotoConfig:
    """Settings of :func:`~geosense.photos.locate.geotag_photo` (defaults from AMIGO where it
    gives them).

    Attributes
    ----------
    top_k:
        Photos retrieved (AMIGO: top 20 after spatial verification).
    verify:
        Spatially verify every retrieved photo (seeded two-view geometry) and re-rank them by
        verified matches. Default True; False keeps the visual-word order and verifies only
        the best ``register_images``.
    cluster_radius_m:
        GPS single-linkage radius (AMIGO: 500 m).
    min_cluster_photos:
        Smallest accepted cluster (AMIGO: "more than five", so 6).
    cluster_by_verified:
        Take the GPS cluster holding the most geometrically verified photos (ties: the
        larger), not simply the largest. Default True (our addition: in a small collection
        the top 20 are half false positives, and single linkage chained them into a larger
        cluster than the query's own scene; AMIGO's largest cluster then held none of the
        verified photos, and the query could not register into its model).
    expand_top_k:
        When the chosen cluster holds verified photos but fewer than ``min_cluster_photos``,
        retrieve this many instead of ``top_k`` (same query features) and cluster again;
        0 (or <= ``top_k``) turns it off. Default 40 (our addition).
    include_untagged:
        Reconstruct retrieved photos without GPS along with the cluster (they never enter
        the similarity fit). Default True.
    use_cache:
        Reuse and store scene models in ``INDEX/scenes``; False reconstructs for every query
        (AMIGO's way) and writes no scene.
    cache_min_overlap:
        A cached scene is reused when it registered at least this fraction of the retrieved
        photos the query was verified against (see
        :func:`~geosense.photos.cache.find_cached_scene`).
    exclude_query_photo:
        A query whose file is itself in the collection is located from the other photos
        (its own tag is not used). Default True.
    register_images:
        Best-ranked retrieved photos the query is matched to (pycolmap matching + two-view
        geometric verification); their inliers give the 2D-3D correspondences. Default 3.
    verify_depth:
        With ``verify=False`` (with ``verify`` every retrieved photo is verified and re-ranked
        already): when none of the best ``register_images`` verifies (also after the retry with the
        index's features), the next ranks are verified, ``register_images`` at a time, down
        to rank ``verify_depth``; 0 (or <= ``register_images``) turns it off. Default 12 (our
        addition: a query 40 m from its scene ranked its own scene's photos 6th-14th).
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
    anchor:
        With a map given (``geotag_photo(..., lmap=MAP)``, ``photos locate --map``), anchor
        the AMIGO fit on it (:mod:`geosense.photos.anchor`). Default True. Without a map
        nothing changes: AMIGO's fit as it is.
    anchor_facades:
        Register the model's facades to the map's building outlines. Default True.
    anchor_compass:
        Use the photos' EXIF ``GPSImgDirection`` (query and collection) as a prior on the
        rotation. Default True.
    anchor_signs:
        Sign anchors: read the words in the scene's photos (text spotting, cached per scene
        in ``INDEX/words/``), lift them to the model and pin them to the map's landmarks of
        that name (:mod:`geosense.photos.sign_anchors`). Default True (was False until issue
        #15's eighth session: with ``sign_sigma_m`` 6 it beat facades + compass on every
        collection measured, docs/photos.md). Acts only with a map. The first query of a
        scene runs OCR on its photos not read before (0.6-0.75 s each); the ``"amigo"``
        preset turns it off (AMIGO's way caches nothing, and the words are a cache).
    sign_sigma_m:
        How far a pinned word lands from its landmark's map position (m, the core sigma of
        :class:`~geosense.photos.anchor.AnchorSettings`' mixture; its tail 12 m) [6; was 4,
        6 measured better on the held-out collections, see docs/photos.md].
    compass_sigma_deg:
        A phone compass's error (von Mises sigma). Default 15 deg (phones are off by 10-20).
    anchor_ambiguity_nll:
        A runner-up placement within this negative log-likelihood of the best makes the
        scene "ambiguous" and AMIGO's fit is kept. Default 3 (a likelihood ratio of ~20).
    anchor_scale_range:
        Scales searched around the AMIGO fit's: ``[s / r, s * r]``. Default 2.
    anchor_height_scale_range:
        Scales searched around the camera height's (when the model shows the ground):
        ``[s_h / r, s_h * r]``. Default 2 (was 1.3: the camera height's scale was off by a factor
        1.2-3.2 in 7 of the 9 located Munich scenes measured, and 1.3 cut the true scale out
        of the search).
    anchor_scale_steps:
        Log-spaced scales of the coarse search. Default 9 (was 7).
    anchor_query_gps:
        The query's own GPS fix (its EXIF tag, or ``geotag_photo(..., query_gps=...)``) as
        one more tag in the anchored fit, weighed by its stated accuracy (a phone has one).
        Default False.
    anchor_free_clear_m:
        Ground points this close (m, horizontally) to a facade point are the foot of a wall
        and left out of the free-space term (``AnchorSettings.free_clear_m``). Default 0
        (off).
    anchor_height_scale_sigma:
        A log-normal prior on the scale around the camera height's (``AnchorSettings.
        height_scale_sigma``). Default 0 (off).
    anchor_sight_samples:
        Free space along the lines of sight: this many points between every camera and each
        3-D point it observes must lie outside buildings (``AnchorSettings.sight_samples``).
        Default 0 (off).
    anchor_tags_weight:
        The GPS tags' term in the anchored fit is multiplied by this
        (``AnchorSettings.w_tags``; 2 = the tags count as if their stated accuracies were
        1.4x better). Default 1.
    anchor_facade_trunc_m:
        Where the facade term's robust kernel (a quadratic in the point-to-outline distance)
        stops rising (m; ``AnchorSettings.facade_trunc_m``). Default 3.
    query_first_octave:
        SIFT first octave for the query photo; ``None`` extracts it exactly like the
        collection. Default 0: no upsampling, about 4x less SIFT time on a 1024-px query,
        while the collection (and so every scene model) keeps its own setting, COLMAP's -1.
        SIFT is scale-invariant, so the query's coarser features still match the
        collection's; only its finest-scale ones are lost. A query these features verify
        against no retrieved photo is tried once more with the collection's setting.
    mapper_threads:
        Threads of COLMAP's incremental mapping and bundle adjustment. Default 1: one thread
        makes the reconstruction deterministic (with several, the order of floating-point
        sums varies and so do the last digits, which RANSAC and the next image choices can
        amplify); -1 uses all cores.
    seed:
        Seed of every random choice (COLMAP's RANSACs and mapper, the similarity RANSAC), in
        [0, 2**31 - 1].
    query_expansion:
        When the query's cluster gives no scene it registers into (too few photos, SfM
        failed, or the query not registered), retrieve again from the photos it verified
        against, keep their neighbours that verify with them by two-view geometry, and try
        once more with that cluster (:mod:`geosense.photos.expansion`; AMIGO-style
        retrieval + verification). Only queries that would be "unknown" change. Default
        False.
    expansion_top_k:
        Neighbours retrieved per expanded photo. Default 20.
    expansion_rounds:
        Expansion rounds (each from the photos the last one verified). Default 2.
    expansion_max_photos:
        Most photos (the query's verified ones included) the expansion keeps. Default 20.
    sfm_narrow_retry:
        When the cluster's reconstruction gives no model the query registers into, map it
        once more with narrow-baseline settings (``geosense.photos.sfm.NARROW_BASELINE``: a
        1 deg initial pair, images registered on 15 inliers at a 0.1 ratio) for photos that
        all look along one direction. Only queries that would be "unknown" change. Default
        False.

    Presets: ``"amigo"`` (``use_cache=False``: reconstruct for every query, as the paper;
    ``anchor_signs=False``: no words read or cached, so the preset does what it did before the
    signs were on by default).
    """

    top_k: int = 20
    verify: bool = True
    cluster_radius_m: float = 500.0
    min_cluster_photos: int = 6
    cluster_by_verified: bool = True
    expand_top_k: int = 40
    include_untagged: bool = True
    use_cache: bool = True
    cache_min_overlap: float = 0.5
    exclude_query_photo: bool = True
    register_images: int = 3
    verify_depth: int = 12
    min_verified_matches: int = 30
    min_pose_inliers: int = 30
    pose_max_error_px: float = 12.0
    ransac_threshold_m: float | None = None
    min_threshold_m: float = 2.0
    collinear_ratio: float = 0.02
    allow_reflection: bool = True
    anchor: bool = True
    anchor_facades: bool = True
    anchor_compass: bool = True
    anchor_signs: bool = True
    sign_sigma_m: float = 6.0
    compass_sigma_deg: float = 15.0
    anchor_ambiguity_nll: float = 3.0
    anchor_scale_range: float = 2.0
    anchor_height_scale_range: float = 2.0
    anchor_scale_steps: int = 9
    anchor_query_gps: bool = False
    anchor_free_clear_m: float = 0.0
    anchor_height_scale_sigma: float = 0.0
    anchor_sight_samples: int = 0
    anchor_tags_weight: float = 1.0
    anchor_facade_trunc_m: float = 3.0
    query_first_octave: int | None = 0
    mapper_threads: int = 1
    seed: int = 0
    query_expansion: bool = False
    expansion_top_k: int = 20
    expansion_rounds: int = 2
    expansion_max_photos: int = 20
    sfm_narrow_retry: bool = False

    def __post_init__(self) -> None:
        _check_types(self)
        name = "PhotoConfig"
        if self.top_k < 1:
            raise InputError(f"{name}: top_k must be >= 1")
        if self.cluster_radius_m <= 0:
            raise InputError(f"{name}: cluster_radius_m must be positive")
        if self.min_cluster_photos < 2:
            raise InputError(
                f"{name}: min_cluster_photos must be >= 2 (a similarity needs two tags)"
            )
        if not 0.0 <= self.cache_min_overlap <= 1.0:
            raise InputError(f"{name}: cache_min_overlap must be in [0, 1]")
        if self.verify_depth < 0:
            raise InputError(f"{name}: verify_depth must be >= 0")
        if self.expand_top_k < 0:
            raise InputError(f"{name}: expand_top_k must be >= 0")
        if self.register_images < 1:
            raise InputError(f"{name}: register_images must be >= 1")
        if self.min_verified_matches < 1:
            raise InputError(f"{name}: min_verified_matches must be >= 1")
        if self.min_pose_inliers < 4:
            raise InputError(f"{name}: min_pose_inliers must be >= 4 (a pose needs four points)")
        if self.pose_max_error_px <= 0:
            raise InputError(f"{name}: pose_max_error_px must be positive")
        if self.ransac_threshold_m is not None and self.ransac_threshold_m <= 0:
            raise InputError(f"{name}: ransac_threshold_m must be positive")
        if self.min_threshold_m <= 0:
            raise InputError(f"{name}: min_threshold_m must be positive")
        if not 0.0 <= self.collinear_ratio < 1.0:
            raise InputError(f"{name}: collinear_ratio must be in [0, 1)")
        if not 0.0 < self.compass_sigma_deg <= 90.0:
            raise InputError(f"{name}: compass_sigma_deg must be in (0, 90]")
        if not 0.5 <= self.sign_sigma_m <= 100.0:
            raise InputError(f"{name}: sign_sigma_m must be in [0.5, 100]")
        if self.anchor_ambiguity_nll < 0:
            raise InputError(f"{name}: anchor_ambiguity_nll must be >= 0")
        if self.anchor_scale_range < 1.0:
            raise InputError(f"{name}: anchor_scale_range must be >= 1")
        if self.anchor_height_scale_range < 1.0:
            raise InputError(f"{name}: anchor_height_scale_range must be >= 1")
        if not 1 <= self.anchor_scale_steps <= 41:
            raise InputError(f"{name}: anchor_scale_steps must be in [1, 41]")
        if not 0.0 <= self.anchor_free_clear_m <= 20.0:
            raise InputError(f"{name}: anchor_free_clear_m must be in [0, 20]")
        if not 0.0 <= self.anchor_height_scale_sigma <= 2.0:
            raise InputError(f"{name}: anchor_height_scale_sigma must be in [0, 2]")
        if not 0 <= self.anchor_sight_samples <= 10:
            raise InputError(f"{name}: anchor_sight_samples must be in [0, 10]")
        if not 0.05 <= self.anchor_tags_weight <= 20.0:
            raise InputError(f"{name}: anchor_tags_weight must be in [0.05, 20]")
        if not 0.5 <= self.anchor_facade_trunc_m <= 20.0:
            raise InputError(f"{name}: anchor_facade_trunc_m must be in [0.5, 20]")
        if self.query_first_octave not in (None, -1, 0, 1):
            raise InputError(
                f"{name}: query_first_octave must be -1, 0, 1 or None, "
                f"got {self.query_first_octave}"
            )
        if self.mapper_threads < -1 or self.mapper_threads == 0:
            raise InputError(f"{name}: mapper_threads must be -1 (all cores) or >= 1")
        if not 1 <= self.expansion_top_k <= 200:
            raise InputError(f"{name}: expansion_top_k must be in [1, 200]")
        if not 1 <= self.expansion_rounds <= 5:
            raise InputError(f"{name}: expansion_rounds must be in [1, 5]")
        if not 2 <= self.expansion_max_photos <= 200:
            raise InputError(f"{name}: expansion_max_photos must be in [2, 200]")
        _check_seed(self)

    @classmethod
    def presets(cls) -> dict[str, PhotoConfig]:
        return {"amigo": cls(use_cache=False, anchor_signs=False)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PhotoConfig:
        """:func:`geosense.config.load` of ``d`` (unknown keys and bad values are errors)."""
        return load(cls, d)

"""Retrieve and verify (AMIGO 3.1): which collection photos show the query's scene.

SIFT on the query (the index's settings, with a cheaper first octave by default), retrieval of
the top-k photos from the visual index (visual words with Hamming embedding), then spatial
verification of every one by two-view geometry (pycolmap matching + seeded RANSAC), re-ranked
by verified matches (:func:`_verify_and_rerank`; COLMAP's own re-ranking is not reproducible).
The inlier matches of the best-ranked few are what the query is later registered with.
"""

from __future__ import annotations

import logging
import os
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from geosense.atomic import sha256_file
from geosense.photos.colmap import (
    QUERY_IMAGE_ID,
    copy_image,
    database,
    index_lock,
    match_pairs,
    scratch_name,
    write_query,
)
from geosense.photos.config import PhotoConfig
from geosense.photos.index import Features, PhotoIndex, extract_query_features, retrieve
from geosense.photos.timing import StageTimer

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Retrieval:
    """What the query retrieved.

    Attributes
    ----------
    query : the query's SIFT features (those the verification succeeded with).
    query_sha256 : hash of the query file.
    excluded : collection photos that are the query file itself (never used).
    names : retrieved photos, best first (at most ``top_k``).
    matches : verified matches ``{name: (M, 2) [query keypoint, photo keypoint]}`` of the
        best-ranked ``register_images`` photos.
    min_verified_matches : matches a photo needs to count as verified.
    """

    query: Features
    query_sha256: str
    excluded: tuple[str, ...]
    names: tuple[str, ...]
    matches: dict[str, NDArray[np.int64]]
    min_verified_matches: int

    @property
    def verified(self) -> dict[str, int]:
        """``{name: number of verified matches}`` of the photos with enough of them."""
        return {n: len(m) for n, m in self.matches.items() if len(m) >= self.min_verified_matches}


def match_query(
    idx: PhotoIndex, query: Features, names: list[str], *, seed: int = 0
) -> list[NDArray[np.int64]]:
    """Geometrically verified SIFT matches ``(M, 2)`` [query keypoint, photo keypoint] between
    the query and each photo in ``names``, computed by pycolmap ``match_image_pairs`` (seeded
    RANSAC) in a scratch database holding only these photos' features (the index database is
    only read)."""
    if not names:
        return []
    with tempfile.TemporaryDirectory(prefix="geosense-reg-") as tmp:
        db_path = Path(tmp) / "register.db"
        ids = [idx.image_ids[n] for n in names]
        with index_lock(idx.root), database(idx.db_path) as src, database(db_path) as db:
            for iid in ids:
                copy_image(src, db, iid, keep_id=True, name=scratch_name(iid))
            write_query(db, query, "__query__")
        match_pairs(
            db_path, [("__query__", scratch_name(i)) for i in ids], Path(tmp),
            num_threads=idx.config.threads, seed=seed,
        )  # fmt: skip
        out = []
        with database(db_path) as db:
            for n in names:
                iid = idx.image_ids[n]
                if not db.exists_two_view_geometry(QUERY_IMAGE_ID, iid):
                    out.append(np.zeros((0, 2), dtype=np.int64))
                    continue
                tvg = db.read_two_view_geometry(QUERY_IMAGE_ID, iid)
                out.append(np.asarray(tvg.inlier_matches, dtype=np.int64).reshape(-1, 2))
    return out


def _verify_deeper(
    idx: PhotoIndex, found: Retrieval, config: PhotoConfig, timer: StageTimer
) -> Retrieval:
    """None of the best ``register_images`` verified: the next ranks, ``register_images`` at
    a time, down to ``config.verify_depth``; the first group with a verified photo is kept
    (its matches are the ones registration uses). Lap ``verification_deeper_s``."""
    step = config.register_images
    for start in range(step, min(config.verify_depth, len(found.names)), step):
        top = list(found.names[start : min(start + step, config.verify_depth)])
        got = dict(zip(top, match_query(idx, found.query, top, seed=config.seed), strict=True))
        res = replace(found, matches=got)
        if res.verified:
            timer.lap("verification_deeper_s")
            log.info("verified at ranks %d-%d", start + 1, start + len(top))
            return res
    timer.lap("verification_deeper_s")
    return found


def retrieve_more(
    idx: PhotoIndex, found: Retrieval, config: PhotoConfig, top_k: int, timer: StageTimer
) -> Retrieval:
    """``found`` with the top ``top_k`` retrieved (same query features, same verified
    matches; lap ``retrieval_more_s``)."""
    # visual-word order (COLMAP's verified re-ranking is not reproducible, see
    # _verify_and_rerank); the same photos either way, and their clusters do not depend on it
    ranked = retrieve(idx, found.query, top_k=top_k + len(found.excluded), verify=False)
    names = tuple(n for n in ranked if n not in found.excluded)[:top_k]
    timer.lap("retrieval_more_s")
    return replace(found, names=names)


def _verify_and_rerank(
    idx: PhotoIndex, query: Features, names: tuple[str, ...], config: PhotoConfig
) -> tuple[tuple[str, ...], dict[str, NDArray[np.int64]]]:
    """Spatial verification of every retrieved photo by :func:`match_query` (seeded two-view
    geometry), re-ranked by verified matches (ties: the visual-word rank); the matches of the
    best ``register_images``.

    Our replacement for COLMAP's own re-ranking (``VocabTreePairGenerator`` with
    ``num_images_after_verification``), which is not reproducible: on identical query features
    its order of near-tied photos changed between processes (3 of 8 runs on the fountain
    photos, with 1 thread or all; measured while fixing a flaky same-seed test), and with it
    the photos registered against. It re-ranks the same candidates (the visual-word top-k),
    so only their order differs; costs about the same (fountain, 10 candidates: 0.26 + 1.37 s
    instead of 1.39 + 0.66 s, load 10).
    """
    found = match_query(idx, query, list(names), seed=config.seed)
    order = sorted(range(len(names)), key=lambda i: (-len(found[i]), i))
    ranked = tuple(names[i] for i in order)
    top = order[: config.register_images]
    return ranked, {names[i]: found[i] for i in top}


def retrieve_and_verify(
    idx: PhotoIndex,
    image: str | os.PathLike[str],
    config: PhotoConfig,
    timer: StageTimer,
) -> Retrieval:
    """Query features -> top-k retrieval -> verification of the best ``register_images``.

    With ``query_first_octave`` set, the query is first extracted at that octave; when those
    features verify against none of the retrieved photos, features, retrieval and
    verification run once more with the index's own setting (lap ``features_retry_s``).
    Laps ``features_s``, ``retrieval_s``, ``verification_s``. Raises
    :class:`~geosense.errors.InputError` for a missing or unusable query photo.
    """
    fast = idx.config
    if config.query_first_octave is not None:
        fast = replace(idx.config, first_octave=config.query_first_octave)
    q = extract_query_features(image, fast)  # also checks the file
    timer.lap("features_s")
    q_sha = sha256_file(image)
    excluded: tuple[str, ...] = ()
    if config.exclude_query_photo:
        excluded = tuple(sorted(p.name for p in idx.photos if p.sha256 == q_sha))
    q_cfg = fast
    while True:
        ranked = retrieve(idx, q, top_k=config.top_k + len(excluded), verify=False)
        names = tuple(n for n in ranked if n not in excluded)[: config.top_k]
        timer.lap("retrieval_s")
        if config.verify:
            names, matches = _verify_and_rerank(idx, q, names, config)
        else:
            top = list(names[: config.register_images])
            matches = dict(zip(top, match_query(idx, q, top, seed=config.seed), strict=True))
        timer.lap("verification_s")
        result = Retrieval(q, q_sha, excluded, names, matches, config.min_verified_matches)
        if result.verified:
            return result
        if q_cfg == idx.config:
            # with ``verify`` every retrieved photo was verified already (and re-ranked);
            # without it, the ranks below the first ``register_images`` are tried
            return result if config.verify else _verify_deeper(idx, result, config, timer)
        # the fast query features matched nothing: once more with the collection's own
        # setting (finer features retrieve small or distant scenes better)
        log.info("no verified match with the fast query features; retrying at the index's")
        q_cfg = idx.config
        q = extract_query_features(image, q_cfg)
        timer.lap("features_retry_s")

"""Sign anchors: words lifted onto the scene model, associated with the map's named landmarks.

The words of :mod:`geosense.photos.scene_words` go through the sign engine's own clean-up and
association (:func:`geosense.signs.words.clean_readings`, :func:`geosense.signs.association.
associate`: the same Levenshtein model, spell correction against the map's vocabulary and
``min_match_prob`` / ``top_n`` cuts as ``signs locate``). The bearing a word was seen at
depends on the similarity being searched, so visibility (a sign must face the camera that
read it, within the engine's ``view_limit_deg`` plus its compass noise) is applied per
hypothesis by :mod:`geosense.photos.anchor` with :func:`~geosense.signs.association.visible`;
here every candidate is kept (``view_limit_deg=180``) and only those within ``reach_m`` of
the scene's placement survive.

Readings of the same cleaned text (one sign read in several photos) form one group: its model
point is the median of the members' points (one sign, one pin), its camera the members' mean.
Each group pins that model point to one of its candidates' positions
(:class:`SignPins`; the cost is in :mod:`geosense.photos.anchor`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geosense.geo import LocalFrame
from geosense.photos.scene_words import SceneWord
from geosense.signs.association import MatchIndex, associate
from geosense.signs.config import SignConfig
from geosense.signs.words import Reading, clean_readings

__all__ = ["SignPins", "associate_words", "sign_view_limit_deg"]


def sign_view_limit_deg(config: SignConfig | None = None) -> float:
    """The sign engine's visibility limit (degrees): ``view_limit_deg`` plus
    ``view_noise_sigmas`` compass sigmas, at most 180 (as :func:`associate` uses it)."""
    cfg = config or SignConfig()
    return min(180.0, cfg.view_limit_deg + cfg.view_noise_sigmas * cfg.compass_sigma_deg)


@dataclass(frozen=True)
class SignPins:
    """Groups of readings and their candidate landmarks (``G`` groups).

    ``texts`` (G,) cleaned texts; ``model_xy`` (G, 2) levelled horizontal model points (model
    units); ``cam_xy`` (G, 2) the reading cameras' mean (model units); ``n_readings`` (G,);
    per group ``cand_xy[g]`` (K, 2) candidate positions in the cluster's local frame (metres),
    ``cand_nll[g]`` (K,) ``-log p(text | landmark)``, ``cand_facing[g]`` (K,) degrees (NaN:
    unknown), ``cand_ids[g]`` / ``cand_names[g]`` their OSM ids and names.
    """

    texts: tuple[str, ...]
    model_xy: NDArray[np.float64]
    cam_xy: NDArray[np.float64]
    n_readings: NDArray[np.intp]
    cand_xy: tuple[NDArray[np.float64], ...] = ()
    cand_nll: tuple[NDArray[np.float64], ...] = ()
    cand_facing: tuple[NDArray[np.float64], ...] = ()
    cand_ids: tuple[tuple[str, ...], ...] = ()
    cand_names: tuple[tuple[str, ...], ...] = ()
    n_words: int = 0
    dropped: dict[str, int] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.texts)


def _empty(n_words: int, dropped: dict[str, int]) -> SignPins:
    z = np.zeros((0, 2))
    return SignPins((), z, z.copy(), np.zeros(0, np.intp), n_words=n_words, dropped=dropped)


def associate_words(
    words: Sequence[SceneWord],
    lmap: Any,
    frame: LocalFrame,
    centre_xy: NDArray[np.float64],
    reach_m: float,
    *,
    config: SignConfig | None = None,
) -> SignPins:
    """Clean, group and associate ``words`` with ``lmap``'s landmarks within ``reach_m`` of
    ``centre_xy`` (2,) (the AMIGO placement, metres in ``frame``, the cluster's frame). Groups
    with no candidate in reach are dropped (counted in ``dropped``)."""
    cfg = config or SignConfig()
    assoc_cfg = replace(cfg, view_limit_deg=180.0, view_noise_sigmas=0.0)
    dropped = {"unreadable": 0, "no_candidate_near": 0}
    if not len(words) or not len(lmap):
        return _empty(len(words), dropped)
    index = MatchIndex.for_map(lmap)
    clean = clean_readings(
        [Reading(w.text, 0.0, confidence=w.confidence) for w in words], index.vocab, cfg
    )
    groups: dict[str, list[int]] = {}
    for k, c in enumerate(clean):
        if c.dropped or not c.tokens:
            dropped["unreadable"] += 1
            continue
        groups.setdefault(c.text, []).append(k)
    lat, lon = frame.to_latlon(float(centre_xy[0]), float(centre_xy[1]))
    cm = np.ravel(lmap.frame.xy(lat, lon)).astype(np.float64)
    texts, mxy, cxy, nr = [], [], [], []
    cands: list[NDArray[np.float64]] = []
    nlls, facings, ids, names = [], [], [], []
    for text, members in sorted(groups.items()):
        obs = associate(clean[members[0]], lmap, assoc_cfg, index=index)
        if not len(obs):
            dropped["no_candidate_near"] += 1
            continue
        lm = np.asarray(obs.candidates, dtype=np.intp)
        near = np.hypot(*(lmap.xy[lm] - cm).T) <= reach_m
        lm, p = lm[near][: cfg.top_n], np.asarray(obs.probs)[near][: cfg.top_n]
        if not len(lm):
            dropped["no_candidate_near"] += 1
            continue
        llat, llon = lmap.frame.to_latlon(lmap.xy[lm, 0], lmap.xy[lm, 1])
        texts.append(text)
        pts = np.array([words[k].xyz for k in members])
        mxy.append(np.median(pts, axis=0)[:2])
        cxy.append(np.mean([words[k].camera_xyz[:2] for k in members], axis=0))
        nr.append(len(members))
        cands.append(np.atleast_2d(frame.xy(llat, llon)).reshape(-1, 2).astype(np.float64))
        nlls.append(-np.log(np.maximum(p, 1e-12)))
        facings.append(np.asarray(lmap.facing_deg[lm], dtype=np.float64))
        ids.append(tuple(str(v) for v in lmap.ids[lm]))
        names.append(tuple(str(v) for v in lmap.names[lm]))
    if not texts:
        return _empty(len(words), dropped)
    return SignPins(
        tuple(texts), np.array(mxy), np.array(cxy), np.array(nr, dtype=np.intp), tuple(cands),
        tuple(nlls), tuple(facings), tuple(ids), tuple(names), n_words=len(words),
        dropped=dropped,
    )  # fmt: skip

"""The sign localization pipeline: words and bearings -> :class:`Estimate`.

``readings`` (text + compass bearing + confidence, e.g. from ``OBS.json``, the paper's
low-bandwidth mode where a phone runs OCR itself and sends only words; parsed and bounded by
:mod:`~geosense.signs.observations`)
-> :mod:`~geosense.signs.words` (filters, map-dictionary spell correction)
-> :mod:`~geosense.signs.association` (candidates per word, co-occurrence, top n)
-> :mod:`~geosense.signs.particles` (importance sampling, modes)
-> :class:`~geosense.signs.results.Estimate`.

"unknown" with reason ``"not enough data"`` when fewer than ``min_observations`` (2) observations
keep a candidate, or when ``n_images`` is given and text survived in fewer than half of them;
with reason ``"gps outside the map"`` when the GPS prior lies outside the map's frame.
``"ambiguous"`` (with the estimate, the hypotheses and a radius covering them) when the answer
is not a confident one (:func:`doubt`): its mode rests on one sign, it is far outside the GPS
fix's accuracy, or (``flag_ambiguous``) the best mode does not dominate (:func:`ambiguity`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from geosense.errors import InputError
from geosense.geo import angle_diff_deg, bearing_deg, unit_vector
from geosense.signs._deprecated import moved
from geosense.signs.association import (
    MatchIndex,
    Observation,
    associate,
    prune_cooccurrence,
    reading_reach_m,
)
from geosense.signs.config import SignConfig
from geosense.signs.misfit import (
    bearing_residuals_deg,
    misfit_radius_m,
    photo_design_factor,
    variance_factor,
)
from geosense.signs.observations import (
    GpsFix,
    ObservationSet,
    load_observations,
    parse_gps,
    parse_observations,
)
from geosense.signs.particles import FilterResult, estimate_pose, weighted_quantile
from geosense.signs.results import AMBIGUOUS, Association, Estimate, Hypothesis
from geosense.signs.words import CleanReading, Reading, clean_readings

if TYPE_CHECKING:
    from geosense.maps import LandmarkMap

__all__ = [
    "DOUBTS",
    "NOT_ENOUGH",
    "Doubt",
    "GpsFix",
    "ObservationSet",
    "as_generator",
    "doubt",
    "load_observations",
    "locate_signs",
    "parse_observations",
]

__getattr__ = moved(__name__, {"locate_images": "geosense.signs.from_photos"})

NOT_ENOUGH = "not enough data"


def as_generator(rng: np.random.Generator | int | None) -> np.random.Generator:
    """``rng`` itself, a generator seeded with a non-negative integer, or fresh entropy
    (``None``).

    >>> as_generator(-1)
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: seed must be a non-negative integer, got -1
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is not None and (isinstance(rng, bool) or not isinstance(rng, int | np.integer)):
        raise InputError(f"seed must be a non-negative integer, got {rng!r}")
    if rng is not None and rng < 0:
        raise InputError(f"seed must be a non-negative integer, got {rng}")
    return np.random.default_rng(rng)


def locate_signs(
    landmarks: LandmarkMap,
    observations: ObservationSet | Iterable[Reading | Mapping[str, Any]],
    *,
    rng: np.random.Generator | int | None = None,
    config: SignConfig | None = None,
    gps: GpsFix | Mapping[str, Any] | None = None,
    n_images: int | None = None,
) -> Estimate:
    """Estimate where the observer stands from words read on signs and their bearings.

    Parameters
    ----------
    landmarks:
        The landmark map.
    observations:
        An :class:`ObservationSet`, or readings (:class:`~geosense.signs.words.Reading` or
        dicts with ``text``, ``bearing_deg`` and optional ``confidence``, ``image``), checked
        and merged like an observation file (:func:`parse_observations`).
    rng:
        Random generator or a non-negative seed (None: fresh entropy).
    config:
        Engine settings (default :class:`~geosense.signs.config.SignConfig`).
    gps, n_images:
        Optional GPS prior and number of images taken (override the set's own).

    Raises
    ------
    InputError
        Malformed observations (missing fields, NaN or out-of-range bearings, empty list, more
        than :data:`~geosense.signs.observations.MAX_OBSERVATIONS`), a bad GPS fix or seed.
    """
    cfg = config or SignConfig()
    if isinstance(observations, ObservationSet):
        obs_set = observations
    else:
        items = list(observations)
        if not items:
            raise InputError("observation list is empty: nothing to localize from")
        obs_set = parse_observations({"observations": items, "n_images": n_images})
    gps_fix = parse_gps(gps) if gps is not None else obs_set.gps
    n_img = n_images if n_images is not None else obs_set.n_images
    return _run(landmarks, obs_set.readings, as_generator(rng), cfg, gps_fix, n_img)


# ---------------------------------------------------------------------------- stages
@dataclass(frozen=True)
class _Evidence:
    """The words stage's output: one cleaned reading and one observation per reading."""

    clean: list[CleanReading]
    observations: list[Observation]


def _associate(
    m: LandmarkMap,
    readings: Sequence[Reading],
    cfg: SignConfig,
    gps_xy: NDArray[np.float64] | None,
    gps_acc: float | None,
) -> _Evidence:
    """Clean the words, find their candidate landmarks, keep those that co-occur."""
    index = MatchIndex.for_map(m)
    clean = clean_readings(readings, index.vocab, cfg)
    obs = [associate(c, m, cfg, index=index, gps_xy=gps_xy, gps_accuracy_m=gps_acc) for c in clean]
    return _Evidence(clean, prune_cooccurrence(obs, m, cfg))


def _not_enough(ev: _Evidence, cfg: SignConfig, n_images: int | None) -> str | None:
    """Why the evidence cannot locate (the ``detail`` of a "not enough data" answer), or
    ``None`` when it can."""
    if n_images is not None:
        with_text = {c.reading.image for c in ev.clean if not c.dropped}
        if len(with_text) < cfg.min_text_image_fraction * n_images:
            return f"text found in {len(with_text)} of {n_images} images"
    live = sum(1 for o in ev.observations if len(o))
    if live < cfg.min_observations:
        return f"{live} observation(s) matched the map, {cfg.min_observations} needed"
    return None


def _soft_retry(ev: _Evidence, cfg: SignConfig, n_images: int | None) -> bool:
    """Whether a pose the facing veto left with too few observations is solved again with the
    ``"mixture"`` visibility model (``veto_fallback``): only when the words themselves were
    enough (text in enough of the images), i.e. the veto, not the reading, took them away."""
    if not cfg.veto_fallback or cfg.visibility != "veto":
        return False
    if n_images is not None:
        with_text = {c.reading.image for c in ev.clean if not c.dropped}
        if len(with_text) < cfg.min_text_image_fraction * n_images:
            return False
    return True


def _filter(
    m: LandmarkMap,
    live: Sequence[Observation],
    rng: np.random.Generator,
    cfg: SignConfig,
    gps_xy: NDArray[np.float64] | None,
    gps_acc: float | None,
) -> FilterResult:
    """The particle filter over the observations with candidates, with the map's buildings
    (:mod:`geosense.signs.sight`) when the config asks for them."""
    sight = None
    if cfg.line_of_sight or cfg.avoid_buildings:
        from geosense.signs.sight import Sight, SightView

        full = Sight.for_map(m, cfg.sight_cell_m)
        sight = SightView(full, check_views=cfg.line_of_sight) if full is not None else None
    ranges = (
        np.full(len(m), float(cfg.range_m)) if cfg.range_m is not None else np.asarray(m.range_m)
    )
    if cfg.visibility == "geometry":
        ranges = np.maximum(ranges, cfg.outline_min_range_m)
    pos_sd = tail = off = spans = outlines = share = nearest = None
    if cfg.visibility == "geometry":
        from geosense.signs.outlines import HOST, OWN, STREET, outlines_for_map, per_class

        ol = outlines_for_map(m)
        outlines = ol.vertices
        shares = (cfg.outline_share, cfg.host_outline_share, cfg.street_outline_share)
        share = per_class(ol.source, dict(zip((OWN, HOST, STREET), shares, strict=True)))
        tail = np.full(len(m), float(cfg.outline_range_tail_m))
        nearest = per_class(
            ol.source, {OWN: cfg.outline_nearest_share, STREET: cfg.street_nearest_share}
        )
    if cfg.visibility == "mixture":
        street_off, street_tail = cfg.street_off_point_share, cfg.street_range_tail_m
        if cfg.street_spans:
            from geosense.signs.spans import spans_for_map

            spans = spans_for_map(m)
            street_off, street_tail = cfg.span_off_point_share, cfg.span_range_tail_m
        off = np.where(m.is_street, street_off, cfg.off_point_share)
        pos_sd = np.where(m.is_street, cfg.street_position_sigma_m, cfg.position_sigma_m)
        tail = np.where(m.is_street, street_tail, cfg.range_tail_m)
    frontage = None
    if _frontage_on(cfg):
        from geosense.signs.outlines import frontage_model

        frontage = frontage_model(m, cfg)
    plates = None
    if cfg.visibility == "veto" and cfg.plate_span_share > 0:
        from geosense.signs.spans import spans_for_map

        plates = (spans_for_map(m), np.where(m.is_street, cfg.plate_span_share, 0.0))
    standing = None
    if cfg.street_prior:
        from geosense.signs.standing import Walkways, log_standing_prior

        walk = Walkways.for_map(m)
        if walk is not None:

            def standing(x: NDArray[np.float64]) -> NDArray[np.float64]:
                return log_standing_prior(
                    walk.beyond_m(x),
                    cfg.street_prior_margin_m,
                    cfg.street_prior_scale_m,
                    cfg.street_prior_floor,
                )

    return estimate_pose(
        live,
        m.xy,
        ranges,
        rng,
        cfg,
        gps_xy=gps_xy,
        gps_accuracy_m=gps_acc,
        sight=sight,
        position_sd=pos_sd,
        range_tail=tail,
        off_point=off,
        spans=spans,
        outlines=outlines,
        outline_share=share,
        facing_deg=m.facing_deg if outlines is not None and cfg.outline_point_facing else None,
        standing=standing,
        outline_nearest=nearest,
        frontage=frontage,
        plate_spans=plates,
    )


def _run(
    m: LandmarkMap,
    readings: Sequence[Reading],
    rng: np.random.Generator,
    cfg: SignConfig,
    gps: GpsFix | None,
    n_images: int | None,
) -> Estimate:
    gps_xy = gps_acc = None
    if gps is not None and cfg.use_gps:
        try:
            gps_xy = m.frame.xy(gps.lat, gps.lon)
        except InputError:
            clean = clean_readings(readings, MatchIndex.for_map(m).vocab, cfg)
            ev = _Evidence(clean, [])
            return _unknown(ev, "gps outside the map", "the GPS fix is outside the map")
        gps_acc = gps.accuracy_m
    ev = _associate(m, readings, cfg, gps_xy, gps_acc)
    detail = _not_enough(ev, cfg, n_images)
    vetoed = None
    if detail is not None and _soft_retry(ev, cfg, n_images):
        soft = replace(cfg, visibility="mixture")
        ev_soft = _associate(m, readings, soft, gps_xy, gps_acc)
        if _not_enough(ev_soft, soft, n_images) is None:
            ev, cfg, vetoed, detail = ev_soft, soft, detail, None
    if detail is not None:
        return _unknown(ev, NOT_ENOUGH, detail)
    live = [i for i, o in enumerate(ev.observations) if len(o)]
    res = _filter(m, [ev.observations[i] for i in live], rng, cfg, gps_xy, gps_acc)
    est = _estimate(m, ev, live, res, cfg, gps_xy, gps_acc)
    if vetoed is not None and est.ok and not _gps_agrees(res, cfg, gps_xy, gps_acc):
        est = replace(
            est,
            status=AMBIGUOUS,
            reason=SOFT_ONLY,
            detail=f"with the facing veto {vetoed}; located with signs that face away",
        )
    return est


def _gps_agrees(
    res: FilterResult,
    cfg: SignConfig,
    gps_xy: NDArray[np.float64] | None,
    gps_acc: float | None,
) -> bool:
    """Whether a GPS fix was given and the answer lies within ``cfg.gps_limit_m`` of it."""
    if gps_xy is None or gps_acc is None:
        return False
    return float(np.hypot(*(res.xy - np.asarray(gps_xy, np.float64)))) <= cfg.gps_limit_m(gps_acc)


# ---------------------------------------------------------------------------- results
def ambiguity(res: FilterResult, cfg: SignConfig) -> str | None:
    """Why the best mode does not dominate (the ``detail`` of an ``"ambiguous"`` answer), or
    ``None`` when it does (see ``SignConfig.flag_ambiguous``).

    Dominance is spatial: the hypotheses within ``max(2 radius, ambiguous_separation_m)`` of
    the estimate are the same answer (other plates of the same streets, say) and their
    probabilities add up; the answer is ambiguous when that near mass is below
    ``ambiguous_below``, or a hypothesis farther away holds at least ``ambiguous_ratio`` of
    it."""
    if not cfg.flag_ambiguous or not res.modes:
        return None
    best = res.modes[0]
    apart = max(2.0 * res.radius_m, cfg.ambiguous_separation_m)
    seps = [float(np.hypot(*(md.xy - best.xy))) for md in res.modes]
    near = sum(md.probability for md, d in zip(res.modes, seps, strict=True) if d <= apart)
    if near < cfg.ambiguous_below:
        return f"the best hypothesis and those near it hold {near:.2f} of the posterior"
    for rank, (md, sep) in enumerate(zip(res.modes, seps, strict=True), start=1):
        if sep > apart and md.probability >= cfg.ambiguous_ratio * near:
            return (
                f"hypothesis {rank} ({md.probability:.2f}) is {sep:.0f} m from the best "
                f"({near:.2f} with those near it)"
            )
    return None


@dataclass(frozen=True)
class Doubt:
    """Why a located answer is ``"ambiguous"``: ``reason`` (one of :data:`DOUBTS`),
    ``detail`` (the numbers) and the ``radius_m`` it answers with."""

    reason: str
    detail: str
    radius_m: float


WEAK_SUPPORT = "rests on one sign"
FAR_FROM_GPS = "far from the GPS fix"
NOT_DOMINANT = "best hypothesis does not dominate"
SOFT_ONLY = "only with signs facing away"
WORDS_DISAGREE = "a word is explained elsewhere"
DOUBTS = (WEAK_SUPPORT, FAR_FROM_GPS, NOT_DOMINANT, WORDS_DISAGREE, SOFT_ONLY)
"""The reasons of an ``"ambiguous"`` answer, in the order they are checked."""


def doubt(
    res: FilterResult,
    cfg: SignConfig,
    gps_xy: NDArray[np.float64] | None = None,
    gps_accuracy_m: float | None = None,
    live: Sequence[Observation] | None = None,
    names: Sequence[str] | None = None,
    landmarks_xy: NDArray[np.float64] | None = None,
    reach_m: NDArray[np.float64] | None = None,
) -> Doubt | None:
    """Why the filter's answer is not a confident one, or ``None`` when it is (issue 14).

    * the best mode rests on fewer than ``min_mode_support`` independent signs (no mode had
      enough: :func:`~geosense.signs.particles.mode_support`), a GPS fix it agrees with
      counting as one; radius: covering the reported hypotheses;
    * with a GPS fix: the answer is farther than ``gps_consistency_sigmas * accuracy +
      gps_consistency_margin_m`` from it; radius: at least the distance to the fix;
    * with ``flag_ambiguous``: the best hypothesis does not dominate (:func:`ambiguity`);
    * with ``flag_unexplained`` and the observations the filter saw (``live``, in order): a
      word the best mode leaves unexplained is explained by a distant hypothesis
      (:func:`disagreement`);
    * with ``flag_alternative`` and the map's ``landmarks_xy`` and ``reach_m``: the words it
      explains fit a second place as well (:func:`alternative_place`).

    With ``support_by_name`` (and the map's ``names``, one per landmark) or
    ``support_relative_match``, the best mode's support counts only strong associations and
    distinct names (:func:`strong_support`).
    """
    q = cfg.radius_quantile
    d_gps = limit = None
    if gps_xy is not None and gps_accuracy_m is not None:
        d_gps = float(np.hypot(*(res.xy - np.asarray(gps_xy, np.float64))))
        limit = cfg.gps_limit_m(gps_accuracy_m)
    n = best_support(res, cfg, live, names)
    agrees = _gps_agrees(res, cfg, gps_xy, gps_accuracy_m)
    if cfg.min_mode_support > 1 and n + int(agrees) < cfg.min_mode_support:
        return Doubt(
            WEAK_SUPPORT,
            f"the best hypothesis rests on {n} independent sign(s)"
            f"{'' if d_gps is None else ' and a GPS fix it does not agree with'}, "
            f"{cfg.min_mode_support} needed; no hypothesis has more",
            _covering_radius(res, q, cfg.ambiguous_cover_min),
        )
    if d_gps is not None and limit is not None and d_gps > limit:
        return Doubt(
            FAR_FROM_GPS,
            f"the answer is {d_gps:.0f} m from the GPS fix (accuracy {gps_accuracy_m:g} m; "
            f"consistent within {limit:.0f} m)",
            max(_covering_radius(res, q, cfg.ambiguous_cover_min), d_gps),
        )
    why = ambiguity(res, cfg)
    if why is not None:
        return Doubt(NOT_DOMINANT, why, _covering_radius(res, q, cfg.ambiguous_cover_min))
    why = disagreement(res, live, cfg) if live is not None else None
    if why is None and live is not None and landmarks_xy is not None and reach_m is not None:
        why = alternative_place(res, live, landmarks_xy, reach_m, cfg)
    if why is not None:
        return Doubt(WORDS_DISAGREE, why, _covering_radius(res, q, cfg.ambiguous_cover_min))
    return None


def best_support(
    res: FilterResult,
    cfg: SignConfig,
    live: Sequence[Observation] | None = None,
    names: Sequence[str] | None = None,
) -> int:
    """Independent signs the best mode rests on: its :attr:`~geosense.signs.particles.Mode.
    support`, and with ``live`` (the observations the filter saw) at most their
    :func:`strong_support` under ``support_relative_match`` / ``support_by_name``."""
    n = res.modes[0].support if res.modes else 0
    if (cfg.support_by_name or cfg.support_relative_match > 0) and live is not None and res.modes:
        by = names if cfg.support_by_name else None
        n = min(n, strong_support(res.modes[0].landmarks, live, cfg, by))
    return n


def _match_of(o: Observation, landmark: int) -> float:
    """The text match ``p(t | l)`` of observation ``o`` for its candidate ``landmark`` (0 if
    it is none of them)."""
    hit = np.flatnonzero(o.candidates == landmark)
    if not len(hit):
        return 0.0
    probs = o.probs if o.match is None else o.match
    return float(probs[hit[0]])


def strong_support(
    landmarks: Sequence[int],
    live: Sequence[Observation],
    cfg: SignConfig,
    names: Sequence[str] | None = None,
) -> int:
    """Independent signs a mode rests on (``landmarks``: one map index per observation of
    ``live``, ``-1`` unexplained), like :func:`~geosense.signs.particles.mode_support` but
    counting an association only when its text match is at least ``support_min_match`` and
    at least ``support_relative_match`` times the reading's best match (among its candidates,
    or over the whole map before the filters cut them: ``Observation.best_match``), and with
    ``names`` (one per landmark) counting distinct names, not landmarks (our additions,
    ``SignConfig.support_relative_match`` and ``support_by_name``).

    * Relative: "West 16th Avenue" read exactly while the map has West 16th Avenue and the
      mode explains it by "West 18th Avenue" (a partial match, 0.5) is a misreading the
      mode needs, not evidence for the place.
    * By name: two plates of one street (or a park read as the street named after it) say
      "near that street", which runs hundreds of metres; every pair of its plates is two
      distinct landmarks."""
    keys: set[object] = set()
    texts: set[str] = set()
    for o, li in zip(live, landmarks, strict=True):
        if li < 0 or not len(o):
            continue
        probs = o.probs if o.match is None else o.match
        got = _match_of(o, li)
        top = max(float(probs.max()), o.best_match)
        if got < cfg.support_min_match or got < cfg.support_relative_match * top:
            continue
        keys.add(str(names[li]) if names is not None else int(li))
        texts.add(o.text)
    return min(len(keys), len(texts))


def disagreement(res: FilterResult, live: Sequence[Observation], cfg: SignConfig) -> str | None:
    """Why the best mode's associations are not jointly plausible (the ``detail`` of an
    ``"ambiguous"`` answer, reason :data:`WORDS_DISAGREE`), or ``None`` (see
    ``SignConfig.flag_unexplained``; our addition).

    A text read on a sign (``live``: the observations the filter saw, in order) that matches
    one of its candidates with at least ``unexplained_min_match`` is evidence the best mode
    must explain. When the best mode explains no observation of that text while a hypothesis
    farther than ``max(2 radius, ambiguous_separation_m)`` explains it with such a match and
    holds at least ``unexplained_ratio`` of the best mode's near mass, the words disagree on
    the place: two street names meeting at one corner against a shop name read exactly at
    another, 100 m away. Only for a distinctive text: at most ``unexplained_max_places``
    candidates match it strongly (:func:`_strong`) and at most that many of the map's
    landmarks carry its best match (``Observation.n_named``); a chain's name is read
    anywhere."""
    if not cfg.flag_unexplained or len(res.modes) < 2:
        return None
    best = res.modes[0]
    apart = max(2.0 * res.radius_m, cfg.ambiguous_separation_m)
    seps = [float(np.hypot(*(md.xy - best.xy))) for md in res.modes]
    near = sum(md.probability for md, d in zip(res.modes, seps, strict=True) if d <= apart)
    explained = {live[j].text for j, li in enumerate(best.landmarks) if li >= 0}
    thr = cfg.unexplained_min_match
    for j, o in enumerate(live):
        if o.text in explained or best.landmarks[j] >= 0:
            continue
        if max(int(np.sum(_strong(o, cfg))), o.n_named) > cfg.unexplained_max_places:
            continue  # a chain's name ("Starbucks") is read in many places: no evidence
        for rank, (md, sep) in enumerate(zip(res.modes, seps, strict=True), start=1):
            li = md.landmarks[j]
            if rank == 1 or li < 0 or sep <= apart:
                continue
            if md.probability >= cfg.unexplained_ratio * near and _match_of(o, li) >= thr:
                return (
                    f"{o.text!r} is not explained by the best hypothesis; hypothesis {rank} "
                    f"({md.probability:.2f}), {sep:.0f} m away, explains it "
                    f"({near:.2f} with those near the best)"
                )
    return None


def _frontage_on(cfg: SignConfig) -> bool:
    """Whether the filter uses the frontage sign-position model (``frontage_share`` and its
    siblings; with the point model of ``visibility = "veto"`` only)."""
    shares = (cfg.frontage_share, cfg.own_frontage_share, cfg.near_frontage_share)
    return cfg.visibility == "veto" and max(shares) > 0


def radius_factor(
    m: LandmarkMap,
    live: Sequence[Observation],
    res: FilterResult,
    cfg: SignConfig,
    gps_xy: NDArray[np.float64] | None = None,
    gps_accuracy_m: float | None = None,
) -> float:
    """The answer's *a posteriori* variance factor ``F`` with ``radius_model = "misfit"`` (1
    with ``"floor"``): the factor (:func:`~geosense.signs.misfit.
    variance_factor`) of the best mode's bearing residuals at the estimate, to the map points
    of the landmarks it associates (``live``: the observations the filter saw, in order), and,
    with ``radius_counts_gps``, of the GPS fix the filter used (``gps_xy`` local metres,
    ``gps_accuracy_m``): its distance in accuracies, at most ``gps_gate_sigmas``."""
    if cfg.radius_model != "misfit" or not res.modes:
        return 1.0
    z = None
    if cfg.radius_counts_gps and gps_xy is not None and gps_accuracy_m:
        d = float(np.hypot(*(res.xy - np.asarray(gps_xy, np.float64))))
        z = min(d / float(gps_accuracy_m), float(cfg.gps_gate_sigmas))
    best = res.modes[0].landmarks
    pairs = [(o.bearing_deg, li) for o, li in zip(live, best, strict=True) if li >= 0]
    if not pairs and z is None:
        return float(cfg.radius_prior_factor)
    bearings = np.asarray([b for b, _ in pairs], np.float64)
    lm_xy = np.asarray(m.xy, np.float64)[[li for _, li in pairs]]
    resid = bearing_residuals_deg(res.xy, lm_xy, bearings) if pairs else np.zeros(0)
    if pairs and cfg.frontage_misfit and _frontage_on(cfg):  # to where the model hangs a sign
        from geosense.signs.outlines import frontage_model, frontage_residuals_deg

        ids = np.asarray([li for _, li in pairs], np.intp)
        fr = frontage_model(m, cfg)
        resid = frontage_residuals_deg(res.xy, bearings, ids, m.xy, fr, cfg.compass_sigma_deg)
    return variance_factor(
        resid, cfg.compass_sigma_deg, cfg.radius_prior_factor, cfg.radius_prior_dof, z
    )


def _covering_radius(res: FilterResult, q: float, cover_min: float = 0.0) -> float:
    """The ``q`` weighted quantile of the distances of every reported hypothesis' particles
    from the estimate (metres): a radius that covers the hypotheses, for ambiguous answers;
    with ``cover_min > 0`` (``SignConfig.ambiguous_cover_min``) at least reaching, with its own
    radius, every hypothesis holding that share of the posterior."""
    sel = res.labels >= 0
    if not sel.any():
        return float(res.radius_m)
    d = np.hypot(*(res.particles[sel] - res.xy).T)
    out = max(float(res.radius_m), weighted_quantile(d, res.weights[sel], q))
    if cover_min > 0:
        reach = [
            float(np.hypot(*(md.xy - res.xy))) + float(md.radius_m)
            for md in res.modes
            if md.probability >= cover_min
        ]
        out = max([out, *reach])
    return out


def _estimate(
    m: LandmarkMap,
    ev: _Evidence,
    live: Sequence[int],
    res: FilterResult,
    cfg: SignConfig,
    gps_xy: NDArray[np.float64] | None = None,
    gps_acc: float | None = None,
) -> Estimate:
    """The filter's result in the user's terms: WGS84, OSM ids, one association per reading."""
    pts = np.asarray([res.xy, *(md.xy for md in res.modes)], dtype=np.float64)
    lats, lons = m.frame.to_latlon(pts[:, 0], pts[:, 1])
    hyps = tuple(
        Hypothesis(
            lat=float(lats[h]),
            lon=float(lons[h]),
            probability=float(md.probability),
            radius_m=float(md.radius_m),
            landmarks=tuple(str(m.ids[i]) if i >= 0 else None for i in md.landmarks),
            names=tuple(str(m.names[i]) if i >= 0 else None for i in md.landmarks),
            mean_weight=float(md.mean_weight),
            n_particles=int(md.n_particles),
        )
        for h, md in enumerate(res.modes, start=1)
    )
    best = res.modes[0].landmarks
    assoc_of = {i: (best[j], float(res.assoc_prob[j])) for j, i in enumerate(live)}
    assocs = []
    for i, c in enumerate(ev.clean):
        o = ev.observations[i]
        if i in assoc_of and assoc_of[i][0] >= 0:
            li, p = assoc_of[i]
            assocs.append(
                Association(
                    text=c.reading.text,
                    cleaned=c.text,
                    bearing_deg=c.reading.bearing_deg,
                    status="matched",
                    landmark_id=str(m.ids[li]),
                    name=str(m.names[li]),
                    probability=p,
                    lat=float(m.lat[li]),
                    lon=float(m.lon[li]),
                    n_candidates=len(o),
                    count=c.reading.count,
                )
            )
        else:
            assocs.append(_unmatched(c, o))
    seen = [ev.observations[i] for i in live]
    reach = reading_reach_m(m, cfg) if cfg.flag_alternative else None
    why = doubt(res, cfg, gps_xy, gps_acc, seen, m.names, np.asarray(m.xy), reach)
    base = res.radius_m
    if cfg.radius_per_photo:  # words of one photo share its compass error
        base = base * photo_design_factor(_photos(ev, live, res))
    if cfg.radius_model == "misfit":  # the mode's own radius, widened by its misfit
        f = radius_factor(m, [ev.observations[i] for i in live], res, cfg, gps_xy, gps_acc)
        base = misfit_radius_m(base, f, cfg.radius_misfit_m)
    if why is not None:  # a doubt's radius (covering the hypotheses, reaching the fix) stays
        base = max(base, why.radius_m)
    xy, lat, lon, detail = res.xy, float(lats[0]), float(lons[0]), why.detail if why else None
    fallback = weak_gps_answer(res, cfg, why, gps_xy, gps_acc)
    if fallback is not None and why is not None:
        xy, base = fallback
        la, lo = m.frame.to_latlon(xy[0], xy[1])
        lat, lon = float(la), float(lo)
        detail = f"{why.detail}; answered where the GPS fix and the signs agree best"
    return Estimate(
        status="ok" if why is None else AMBIGUOUS,
        reason=None if why is None else why.reason,
        detail=detail,
        lat=lat,
        lon=lon,
        radius_m=float(np.hypot(base, cfg.radius_floor_m)),
        xy=xy,
        hypotheses=hyps,
        associations=tuple(assocs),
        observations=tuple(ev.observations),
        result=res,
    )


def weak_gps_answer(
    res: FilterResult,
    cfg: SignConfig,
    why: Doubt | None,
    gps_xy: NDArray[np.float64] | None,
    gps_accuracy_m: float | None,
) -> tuple[NDArray[np.float64], float] | None:
    """Where a weak answer stands when a GPS fix contradicts it (``weak_gps_fallback``; our
    addition): ``(xy, radius_m)`` local metres, or ``None`` to keep the filter's estimate.

    When the best mode rests on one sign (:data:`WEAK_SUPPORT`) and lies beyond
    :meth:`~geosense.signs.config.SignConfig.gps_limit_m` of the fix, one association of one
    word (a street name with plates all over the city, a chain's branch) stands against a
    fix that is within its accuracy nine times in ten: the answer is the most probable
    hypothesis within that limit of the fix (one sign and an agreeing fix), else the fix
    itself; the radius reaches the fix, is at least the fix's own 68 % circle (``1.51
    accuracy``, a 2-D Gaussian's ``radius_quantile``) and reaches the signs' answer it sets
    aside (an outlier fix claims a small accuracy). With ``far_gps_fallback``
    the same for an answer of two or more signs beyond that limit (:data:`FAR_FROM_GPS`)."""
    reasons = {WEAK_SUPPORT: cfg.weak_gps_fallback, FAR_FROM_GPS: cfg.far_gps_fallback}
    if why is None or not reasons.get(why.reason, False):
        return None
    if gps_xy is None or gps_accuracy_m is None or _gps_agrees(res, cfg, gps_xy, gps_accuracy_m):
        return None
    fix = np.asarray(gps_xy, np.float64)
    limit = cfg.gps_limit_m(gps_accuracy_m)
    near = [md for md in res.modes if float(np.hypot(*(md.xy - fix))) <= limit]
    own = float(gps_accuracy_m) * math.sqrt(-2.0 * math.log(1.0 - cfg.radius_quantile))
    xy, reach = fix, own
    if near:
        best = max(near, key=lambda md: md.probability)
        xy = np.asarray(best.xy, np.float64)
        reach = max(own, float(np.hypot(*(xy - fix))) + float(best.radius_m))
    # still ambiguous: the radius also reaches the signs' own answer it sets aside
    return xy, max(reach, float(np.hypot(*(xy - res.xy))))


def _strong(o: Observation, cfg: SignConfig) -> NDArray[np.bool_]:
    """``(K,)`` which candidates of ``o`` match its text strongly enough to count towards a
    mode's support (:func:`strong_support`'s rule)."""
    probs = o.probs if o.match is None else o.match
    top = max(float(probs.max()), o.best_match) if len(o) else 0.0
    return (probs >= cfg.support_min_match) & (probs >= cfg.support_relative_match * top)


def _ray_meet(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    bearing_a: float,
    bearing_b: float,
    reach_a: float,
    reach_b: float,
    tol_deg: float,
) -> NDArray[np.float64] | None:
    """A standing point ``(2,)`` (local metres) from which landmark ``a`` is seen at
    ``bearing_a`` and ``b`` at ``bearing_b`` (degrees, each within ``tol_deg``), within
    ``reach_a`` / ``reach_b`` metres of them; ``None`` when there is none. The observer is
    ``a - t u(bearing_a) = b - s u(bearing_b)`` with ``0 < t <= reach_a``, ``0 < s <= reach_b``
    (``u`` the unit vector of a bearing), tried at the bearings and ``tol_deg`` either side."""
    for da in (0.0, -tol_deg, tol_deg):
        for db in (0.0, -tol_deg, tol_deg):
            ua, ub = unit_vector(bearing_a + da), unit_vector(bearing_b + db)
            mat = np.column_stack([ua, -ub])
            if abs(float(np.linalg.det(mat))) < 1e-6:
                continue
            t, s_ = np.linalg.solve(mat, a - b)
            if 0.0 < t <= reach_a and 0.0 < s_ <= reach_b:
                return a - t * ua
    return None


def alternative_place(
    res: FilterResult,
    live: Sequence[Observation],
    landmarks_xy: NDArray[np.float64],
    reach_m: NDArray[np.float64],
    cfg: SignConfig,
) -> str | None:
    """Whether the words the best mode explains would be explained as well somewhere else
    (``flag_alternative``; the ``detail`` of an ``"ambiguous"`` answer, reason
    :data:`WORDS_DISAGREE`, or ``None``; our addition).

    The sampler proposes from the candidates and may never visit a second place where the
    same names meet: two long streets of a park crossing twice, numbered avenues. For the
    two explained observations of different texts whose candidates are fewest, every pair
    of strong candidates (:func:`strong_support`'s match rule; ``landmarks_xy`` ``(N, 2)``
    local metres, ``reach_m`` ``(N,)`` their farthest reading distance) is triangulated
    (:func:`_ray_meet`, bearings within two compass sigmas); a standing point farther than
    ``max(2 radius, ambiguous_separation_m)`` from the estimate from which every other
    explained text has a strong candidate within reach, seen within two compass sigmas,
    is a second place the words fit."""
    if not cfg.flag_alternative or not res.modes:
        return None
    best = res.modes[0]
    apart = max(2.0 * res.radius_m, cfg.ambiguous_separation_m)
    by_text: dict[str, int] = {}
    for j, li in enumerate(best.landmarks):
        o = live[j]
        if li >= 0 and _match_of(o, li) >= cfg.support_min_match and o.text not in by_text:
            by_text[o.text] = j
    if len(by_text) < 2:
        return None
    strong = {j: live[j].candidates[_strong(live[j], cfg)] for j in by_text.values()}
    order = sorted(by_text.values(), key=lambda j: len(strong[j]))
    j0, j1, rest = order[0], order[1], order[2:]
    tol = 2.0 * cfg.compass_sigma_deg
    xy = np.asarray(landmarks_xy, np.float64)
    for ca in strong[j0]:
        for cb in strong[j1]:
            x = _ray_meet(
                xy[ca],
                xy[cb],
                live[j0].bearing_deg,
                live[j1].bearing_deg,
                float(reach_m[ca]),
                float(reach_m[cb]),
                tol,
            )
            if x is None or float(np.hypot(*(x - best.xy))) <= apart:
                continue
            if all(_seen_from(x, strong[j], live[j].bearing_deg, xy, reach_m, tol) for j in rest):
                return (
                    f"{live[j0].text!r} and {live[j1].text!r} also meet "
                    f"{float(np.hypot(*(x - best.xy))):.0f} m from the estimate"
                )
    return None


def _seen_from(
    x: NDArray[np.float64],
    cands: NDArray[np.intp],
    bearing: float,
    xy: NDArray[np.float64],
    reach_m: NDArray[np.float64],
    tol_deg: float,
) -> bool:
    """Whether one of ``cands`` lies within its reach of ``x`` at ``bearing`` +- ``tol_deg``."""
    if not len(cands):
        return False
    d = np.hypot(*(xy[cands] - x).T)
    off = np.abs(angle_diff_deg(np.full(len(cands), bearing), bearing_deg(x, xy[cands])))
    return bool(np.any((d <= reach_m[cands]) & (off <= tol_deg)))


def _photos(ev: _Evidence, live: Sequence[int], res: FilterResult) -> list[int | None]:
    """The photo index of each reading the best mode explains (None: not known)."""
    best = res.modes[0].landmarks if res.modes else ()
    return [
        ev.observations[i].reading.reading.image
        for i, li in zip(live, best, strict=True)
        if li >= 0
    ]


def _unmatched(c: CleanReading, o: Observation | None) -> Association:
    if c.dropped:
        status = c.dropped
    elif o is None or not len(o):
        status = "no candidate"
    else:
        status = "unexplained"
    return Association(
        text=c.reading.text,
        cleaned=c.text,
        bearing_deg=c.reading.bearing_deg,
        status=status,
        n_candidates=0 if o is None else len(o),
        count=c.reading.count,
    )


def _unknown(ev: _Evidence, reason: str, detail: str) -> Estimate:
    obs = ev.observations
    assocs = tuple(_unmatched(c, obs[i] if i < len(obs) else None) for i, c in enumerate(ev.clean))
    return Estimate(
        status="unknown",
        reason=reason,
        detail=detail,
        associations=assocs,
        observations=tuple(obs),
    )

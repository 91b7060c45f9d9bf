"""Importance-sampling pose estimation (paper 1, section III-B, eq. 1-5): the filter only.

Given observations ``z_1..z_n`` (a bearing ``beta_i`` and a set of candidate landmarks ``a_i``
each), the belief ``p(x | z_1:n, m) ~ prod_i p(z_i | x, m)`` (eq. 1) is multi-modal, one mode per
combination of data associations. It is approximated by weighted samples:

* **Proposal** (eq. 3): for each particle, an observation ``z_i`` chosen uniformly at random, a
  landmark ``l`` from its association set (by the mixture weights), a distance
  ``d ~ U(0, range_l)`` and the bearing with compass noise ``b ~ N(beta_i, sigma)``; the particle
  stands at ``x = l - d * (sin b, cos b)``.
* **Weight** (eq. 4-5): the product over the *other* observations of their mixture likelihood
  ``p(z_j | x) = sum_a w_a U(|l_a - x|; 0, range_a) N(beta_j; bearing(x -> l_a), sigma^2)``,
  in log space, vectorized over particles x observations x candidates (in chunks of at most
  :data:`CHUNK_CELLS` such cells, so memory stays bounded for any number of particles). The
  paper's mixture weights are uniform, ``w_a = 1 / |a_j|``; ``mixture="probability"`` uses
  ``p(t | l)``.
* **Trimmed estimator**: for each observation, likelihood values below the ``trim_percentile``
  percentile of its positive values are raised to that percentile, so one false association
  (or one misread word) lowers a particle's weight but cannot zero it.
* **Modes**: a particle's data association is the landmark it was proposed from plus, for each
  other observation, the candidate that explains it best (``-1``: none above the floor). The
  estimate is the weighted mean of the mode with the highest average weight (the paper's
  choice, ``mode_score="mean"``); the radius is a weighted quantile of the particles' distance
  from it.

Our additions, each switchable in :class:`~geosense.signs.config.SignConfig`: confidence-weighted
outlier mixing, a GPS prior, a building line-of-sight test (:mod:`geosense.signs.sight`), and a
refinement round that re-samples the chosen mode from a Gaussian fit and weighs the samples with
*all* observations.

The result types a user sees (:class:`~geosense.signs.results.Estimate` and its parts) live in
:mod:`geosense.signs.results`; this module returns the filter's own :class:`FilterResult`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from geosense.signs._deprecated import moved
from geosense.signs.association import Observation, visible
from geosense.signs.config import SignConfig
from geosense.signs.outlines import (
    FrontageModel,
    facade_bearing,
    nearest_bearing,
    outline_bearing,
)
from geosense.signs.spans import span_residual

__all__ = [
    "CHUNK_CELLS",
    "FilterResult",
    "FrontageModel",
    "GpsPrior",
    "Mode",
    "SightModel",
    "estimate_pose",
    "mean_shift",
    "mode_support",
    "observation_log_likelihood",
    "propose_particles",
    "weighted_quantile",
]

__getattr__ = moved(
    __name__, {n: "geosense.signs.results" for n in ("Association", "Estimate", "Hypothesis")}
)

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)

CHUNK_CELLS = 1 << 20
"""Particles are weighed in chunks of at most this many particle x observation x candidate
cells (each intermediate array is then at most ~16 MB); a default pose (1000 particles, a few
observations of up to 20 candidates) is one chunk."""

_IMPORTANT_LOG = 14.0
"""Particles whose log weight is more than this below the best are negligible (e^-14 ~ 1e-6)
and skip the line-of-sight test (a penalty could only lower them further)."""

_BLOCKED_FACTOR = 0.02
"""Likelihood factor of an association whose line of sight crosses a building (not 0: the map's
footprints and sign positions are approximate)."""
_INSIDE_FACTOR = 0.02
"""Weight factor of a particle that stands inside a building."""


class SightModel(Protocol):
    """What the filter needs from a building model (see :mod:`geosense.signs.sight`):
    ``check_views`` False keeps only the inside-a-building test."""

    check_views: bool

    def inside(self, xy: NDArray[np.float64]) -> NDArray[np.bool_]: ...

    def blocked(
        self, a: NDArray[np.float64], b: NDArray[np.float64], landmarks: NDArray[np.intp]
    ) -> NDArray[np.bool_]: ...


@dataclass(frozen=True)
class GpsPrior:
    """A GPS fix in the map's local frame: ``xy`` ``(2,)`` metres, 1-sigma ``accuracy_m``.

    With ``outlier_prob > 0`` the prior is robust: ``(1 - p) N(x; gps, accuracy) +
    p N(x; gps, outlier_sigma_m)``, because a phone's reported accuracy is over-confident for
    multipath and outlier fixes (a fix 100 m off that claims 15 m must not pull the answer
    there, nor veto the true position)."""

    xy: NDArray[np.float64]
    accuracy_m: float
    outlier_prob: float = 0.0
    outlier_sigma_m: float = 100.0

    def log_density(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(P,)`` log density (up to a constant) at particles ``x`` ``(P, 2)`` (the accuracy is
        taken as at least 1 m).

        >>> g = GpsPrior(np.zeros(2), 10.0, outlier_prob=0.1)
        >>> bool(g.log_density(np.array([[0.0, 0.0]]))[0] > g.log_density(np.array([[90.0, 0]]))[0])
        True
        """
        d2 = ((x - self.xy) ** 2).sum(axis=1)
        s = max(self.accuracy_m, 1.0)
        core = -0.5 * d2 / s**2
        if self.outlier_prob <= 0:
            return core
        w = max(self.outlier_sigma_m, s)
        return np.logaddexp(
            math.log1p(-self.outlier_prob) + core - 2.0 * math.log(s),
            math.log(self.outlier_prob) - 0.5 * d2 / w**2 - 2.0 * math.log(w),
        )


# --------------------------------------------------------------------------------- results
@dataclass(frozen=True)
class Mode:
    """One data-association mode of the particle set (local metres)."""

    landmarks: tuple[int, ...]
    """Landmark index per observation (``-1``: that observation is not explained)."""
    xy: NDArray[np.float64]
    probability: float
    """Posterior mass: the mode's share of the normalized weights."""
    mean_weight: float
    """Average normalized weight of its particles (times the particle count)."""
    n_particles: int
    radius_m: float
    support: int = 0
    """Independent signs it rests on (:func:`mode_support`): distinct landmarks explained,
    readings of one text counting once."""

    def to_dict(self) -> dict[str, Any]:
        return {
            "landmarks": list(self.landmarks),
            "xy": [float(v) for v in self.xy],
            "probability": self.probability,
            "mean_weight": self.mean_weight,
            "n_particles": self.n_particles,
            "radius_m": self.radius_m,
            "support": self.support,
        }


@dataclass(frozen=True)
class FilterResult:
    """Output of :func:`estimate_pose` in the local frame."""

    xy: NDArray[np.float64]
    radius_m: float
    modes: tuple[Mode, ...]
    """Ranked by ``mode_score``; ``modes[0]`` is the estimate's mode."""
    assoc_prob: NDArray[np.float64]
    """``(n,)`` posterior probability that observation ``i`` is ``modes[0].landmarks[i]``."""
    particles: NDArray[np.float64] = field(repr=False)
    weights: NDArray[np.float64] = field(repr=False)
    labels: NDArray[np.intp] = field(repr=False)
    """``(P,)`` index of each particle's mode in ``modes`` (-1: not a reported mode)."""

    def to_dict(self) -> dict[str, Any]:
        """The estimate, its modes and association probabilities (not the particles)."""
        return {
            "xy": [float(v) for v in self.xy],
            "radius_m": self.radius_m,
            "modes": [md.to_dict() for md in self.modes],
            "assoc_prob": [float(v) for v in self.assoc_prob],
            "n_particles": len(self.particles),
        }


# ---------------------------------------------------------------------------------- maths
def weighted_quantile(values: NDArray[np.float64], weights: NDArray[np.float64], q: float) -> float:
    """The ``q`` quantile of ``values`` under ``weights`` (inverse of the weighted CDF).

    >>> weighted_quantile(np.array([1.0, 2.0, 3.0, 4.0]), np.array([1.0, 1.0, 1.0, 1.0]), 0.5)
    2.0
    >>> weighted_quantile(np.array([1.0, 10.0]), np.array([0.9, 0.1]), 0.68)
    1.0
    """
    if not len(values):
        return float("nan")
    order = np.argsort(values)
    cw = np.cumsum(weights[order])
    if cw[-1] <= 0:
        return float(np.quantile(values, q))
    k = int(np.searchsorted(cw, q * cw[-1], side="left"))
    return float(values[order][min(k, len(values) - 1)])


def _logsumexp(a: NDArray[np.float64], axis: int) -> NDArray[np.float64]:
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        out = np.log(np.sum(np.exp(a - m), axis=axis)) + np.squeeze(m, axis=axis)
    return out


# ------------------------------------------------------------------------------- problem
@dataclass(frozen=True)
class _Problem:
    """Observations padded into ``(n, K)`` arrays."""

    cand: NDArray[np.intp]  # (n, K) landmark indices (0 where padded)
    valid: NDArray[np.bool_]  # (n, K)
    logw: NDArray[np.float64]  # (n, K) log mixture weights (-inf where padded)
    cum: NDArray[np.float64]  # (n, K) cumulative mixture weights
    lxy: NDArray[np.float64]  # (n, K, 2)
    rng_m: NDArray[np.float64]  # (n, K) reading ranges (1 where padded)
    beta: NDArray[np.float64]  # (n,) radians
    eps: NDArray[np.float64]  # (n,) outlier probability of each observation
    log_u0: NDArray[np.float64]  # (n,) log density of a random (outlier) observation
    pos_sd: NDArray[np.float64] | None = None  # (n, K) sign position spread, m (None: exact)
    tail: NDArray[np.float64] | None = None  # (n, K) soft-range tail scale, m (None: hard)
    off_q: NDArray[np.float64] | None = None  # (n, K) share of signs away from their point
    span_a: NDArray[np.float64] | None = None  # (n, K, 2) span start (None: points only)
    span_b: NDArray[np.float64] | None = None  # (n, K, 2) span end
    expo: NDArray[np.float64] | None = None  # (n,) tempering exponent (None: all 1)
    outline: NDArray[np.float64] | None = None  # (n, K, V, 2) outline vertices (None: points)
    outline_q: NDArray[np.float64] | None = None  # (n, K) share of signs on the outline
    point_ok: NDArray[np.bool_] | None = None  # (n, K) the point's facing test (None: all)
    nearest_q: NDArray[np.float64] | None = None  # (n, K) outline signs at its nearest point
    outline_power: int = 0  # the outline term's legibility weighting (0: flat)
    front_q: NDArray[np.float64] | None = None  # (n, K) share of signs on the frontage
    front_feet: NDArray[np.float64] | None = None  # (n, K, V, 2) the point's foot per edge
    front_normals: NDArray[np.float64] | None = None  # (n, K, V, 2) outward edge normals
    front_lp: NDArray[np.float64] | None = None  # (n, K, V) log share of the signs per edge
    front_sd: float = 0.0  # spread of a frontage sign around the foot, m
    front_pi0: float = 0.0  # prior of the pose-level "signs at the map points" world
    front_propose: float = 1.0  # the proposal's frontage share over the likelihood's
    plate_q: NDArray[np.float64] | None = None  # (n, K) share of a street's plates on its span
    plate_a: NDArray[np.float64] | None = None  # (n, K, 2) span start
    plate_b: NDArray[np.float64] | None = None  # (n, K, 2) span end

    @property
    def soft(self) -> bool:
        """Whether the visibility model is the soft one (position spread, range tail)."""
        return self.pos_sd is not None and self.tail is not None

    @property
    def shape(self) -> tuple[int, int]:
        """``(n, K)``: observations and (padded) candidates per observation."""
        return (int(self.cand.shape[0]), int(self.cand.shape[1]))


def _problem(
    obs: Sequence[Observation],
    xy: NDArray[np.float64],
    ranges: NDArray[np.float64],
    cfg: SignConfig,
    position_sd: NDArray[np.float64] | None = None,
    range_tail: NDArray[np.float64] | None = None,
    off_point: NDArray[np.float64] | None = None,
    spans: NDArray[np.float64] | None = None,
    outlines: NDArray[np.float64] | None = None,
    outline_share: NDArray[np.float64] | None = None,
    facing_deg: NDArray[np.float64] | None = None,
    outline_nearest: NDArray[np.float64] | None = None,
    frontage: FrontageModel | None = None,
    plate_spans: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> _Problem:
    n = len(obs)
    k = max(len(o) for o in obs)
    cand = np.zeros((n, k), dtype=np.intp)
    valid = np.zeros((n, k), dtype=bool)
    w = np.zeros((n, k))
    for i, o in enumerate(obs):
        cand[i, : len(o)] = o.candidates
        valid[i, : len(o)] = True
        w[i, : len(o)] = o.weights(cfg.mixture)
    with np.errstate(divide="ignore"):
        logw = np.where(valid, np.log(w), -np.inf)
    rng_m = np.where(valid, ranges[cand], 1.0)
    conf = np.asarray([o.confidence for o in obs], dtype=np.float64)
    conf = np.clip(conf, 0.0, 1.0) if cfg.use_confidence else np.ones(n)
    eps = 1.0 - (1.0 - cfg.outlier_prob) * conf
    typical_r = np.asarray([float(np.median(ranges[o.candidates])) for o in obs])
    soft = position_sd is not None and range_tail is not None and off_point is not None
    has_spans = (
        soft
        and spans is not None
        and bool(np.any(spans[cand, 0] != spans[cand, 1]))  # some candidate is a street span
    )
    return _Problem(
        cand=cand,
        valid=valid,
        logw=logw,
        cum=np.cumsum(w, axis=1),
        lxy=xy[cand],
        rng_m=rng_m,
        beta=np.radians([o.bearing_deg for o in obs]),
        eps=eps,
        log_u0=-np.log(typical_r * 2.0 * math.pi),
        pos_sd=None if not soft else position_sd[cand],
        tail=range_tail[cand]
        if soft or (outlines is not None and range_tail is not None)
        else None,
        off_q=None if not soft else off_point[cand],
        span_a=None if not has_spans else spans[cand, 0],
        span_b=None if not has_spans else spans[cand, 1],
        expo=_tempering(obs, cfg.temper_within_deg) if cfg.temper_same_text else None,
        outline=None if outlines is None or outline_share is None else outlines[cand],
        outline_q=None if outlines is None or outline_share is None else outline_share[cand],
        point_ok=None
        if facing_deg is None or outlines is None
        else _facing_ok(obs, cand, facing_deg, cfg),
        outline_power=cfg.outline_legibility,
        nearest_q=None
        if outlines is None or outline_nearest is None or not np.any(outline_nearest > 0)
        else outline_nearest[cand],
        **_frontage_problem(frontage, cand, valid, outlines is None and not soft),
        **_plate_problem(plate_spans, cand, valid, outlines is None and not soft),
    )


def _plate_problem(
    plates: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
    cand: NDArray[np.intp],
    valid: NDArray[np.bool_],
    plain: bool,
) -> dict[str, Any]:
    """The :class:`_Problem` fields of the street-plate span model (``plate_span_share``):
    ``plates`` is ``(spans (N, 2, 2), share (N,))``; none when off or not the point model."""
    if plates is None or not plain:
        return {}
    spans, share = plates
    q = np.where(valid, share[cand], 0.0)
    if not np.any(q > 0):
        return {}
    return {"plate_q": q, "plate_a": spans[cand, 0], "plate_b": spans[cand, 1]}


def _frontage_problem(
    fr: FrontageModel | None, cand: NDArray[np.intp], valid: NDArray[np.bool_], plain: bool
) -> dict[str, Any]:
    """The :class:`_Problem` fields of the frontage model for candidates ``cand`` ``(n, K)``
    (none when it is off, no candidate has a share, or the visibility model is not the plain
    point one)."""
    if fr is None or not plain:
        return {}
    q = np.where(valid, fr.share[cand], 0.0)
    if not np.any(q > 0):
        return {}
    lp = fr.log_prior[cand]
    # only the edges up to the last one with a share (frontage_for_map puts those first)
    fin = np.isfinite(lp[q > 0]).any(axis=0)
    nv = int(np.flatnonzero(fin).max()) + 1 if fin.any() else 1
    return {
        "front_q": q,
        "front_feet": fr.feet[cand][..., :nv, :],
        "front_normals": fr.normals[cand][..., :nv, :],
        "front_lp": lp[..., :nv],
        "front_sd": float(fr.sd_m),
        "front_pi0": float(fr.point_prior),
        "front_propose": float(fr.propose_scale),
    }


def _facing_ok(
    obs: Sequence[Observation],
    cand: NDArray[np.intp],
    facing_deg: NDArray[np.float64],
    cfg: SignConfig,
) -> NDArray[np.bool_]:
    """``(n, K)`` whether candidate ``cand[i, k]``'s map point faces observation ``i``'s
    bearing (the paper's facing test, :func:`~geosense.signs.association.visible`, with the
    association's limit)."""
    limit = min(180.0, cfg.view_limit_deg + cfg.view_noise_sigmas * cfg.compass_sigma_deg)
    return np.stack(
        [visible(facing_deg[cand[i]], float(o.bearing_deg), limit) for i, o in enumerate(obs)]
    )


def _tempering(obs: Sequence[Observation], within_deg: float) -> NDArray[np.float64] | None:
    """``(n,)`` exponent ``1 / k`` of each observation in a group of ``k`` that read the same
    cleaned text at bearings chained within ``within_deg`` of each other (one sign read in
    several photos is one piece of evidence, not ``k``; two plates of one street seen in
    different directions stay two); None when there is no such group.

    >>> from geosense.signs.words import CleanReading, Reading
    >>> def o(t, b):
    ...     r = CleanReading(Reading(t, b), (t,))
    ...     return Observation(r, b, np.array([0]), np.array([1.0]))
    >>> _tempering([o("eingang", 163.0), o("eingang", 156.6), o("eingang", 153.6),
    ...             o("mannerheimintie", 164.8), o("mannerheimintie", 314.3)], 20.0).round(3)
    array([0.333, 0.333, 0.333, 1.   , 1.   ])
    """
    n = len(obs)
    group = list(range(n))

    def root(i: int) -> int:
        while group[i] != i:
            group[i] = group[group[i]]
            i = group[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if obs[i].text == obs[j].text:
                d = abs((obs[i].bearing_deg - obs[j].bearing_deg + 180.0) % 360.0 - 180.0)
                if d <= within_deg:
                    group[root(j)] = root(i)
    roots = [root(i) for i in range(n)]
    sizes = {r: roots.count(r) for r in set(roots)}
    if all(v == 1 for v in sizes.values()):
        return None
    return np.asarray([1.0 / sizes[r] for r in roots], dtype=np.float64)


@dataclass(frozen=True)
class _Likelihood:
    """Everything a particle's weight depends on besides its position."""

    problem: _Problem
    sigma: float
    """Compass noise, radians."""
    floor: NDArray[np.float64]
    """``(n,)`` trim floor of each observation's log likelihood (:func:`_floors`)."""
    sight: SightModel | None
    gps: GpsPrior | None
    weighting: str = "leave_out"
    """How the proposing observation enters a particle's weight (``SignConfig.weighting``)."""
    standing: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None
    """Log prior ``(P,)`` of where the observer stands (``SignConfig.street_prior``), or None."""


@dataclass(frozen=True)
class _Proposal:
    """Particles drawn by eq. 3: positions ``x`` ``(P, 2)``, the observation ``own`` ``(P,)``
    each was proposed from, and the candidate slot ``slot`` ``(P,)`` of its landmark."""

    x: NDArray[np.float64]
    own: NDArray[np.intp]
    slot: NDArray[np.intp]


@dataclass(frozen=True)
class _Reduced:
    """Per particle and observation ``(P, n)``: the log mixture likelihood (before outliers
    and trimming), the best candidate slot and its log term."""

    raw: NDArray[np.float64]
    best_k: NDArray[np.intp]
    best_t: NDArray[np.float64]
    raw_point: NDArray[np.float64] | None = None  # (P, n) ``raw`` with no frontage term

    def take(self, rows: NDArray[np.intp]) -> _Reduced:
        rp = None if self.raw_point is None else self.raw_point[rows]
        return _Reduced(self.raw[rows], self.best_k[rows], self.best_t[rows], rp)


# --------------------------------------------------------------------------- likelihoods
def _terms(
    x: NDArray[np.float64], pb: _Problem, sigma: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(P, n, K)`` log of ``w_a U(d; 0, range_a) N(beta; predicted, sigma)`` per candidate,
    and the bearing residuals (radians)."""
    if pb.outline is not None:
        return _outline_terms(x, pb, sigma)
    if pb.soft:
        return _soft_terms(x, pb, sigma)
    v = pb.lxy[None, :, :, :] - x[:, None, None, :]
    dist = np.hypot(v[..., 0], v[..., 1])
    pred = np.arctan2(v[..., 0], v[..., 1])
    db = np.mod(pb.beta[None, :, None] - pred + math.pi, 2.0 * math.pi) - math.pi
    t = pb.logw[None] - np.log(pb.rng_m)[None] - 0.5 * (db / sigma) ** 2 - _LOG_SQRT_2PI
    t -= math.log(sigma)
    t = np.where(dist <= pb.rng_m[None], t, -np.inf)
    if pb.front_q is not None:
        _add_frontage(t, db, x, pb, sigma)
    if pb.plate_q is not None:
        _add_plates(t, db, x, pb, sigma)
    return t, db


def _add_plates(
    t: NDArray[np.float64],
    db: NDArray[np.float64],
    x: NDArray[np.float64],
    pb: _Problem,
    sigma: float,
) -> None:
    """Mix, in place, the street-plate span term into the point terms ``t`` ``(P, n, K)``
    of the street candidates with a share ``q`` (``plate_span_share``): ``(1 - q) [point
    term] + q w_a U(d; 0, range_a) exp(-r^2 / 2 sigma^2) / (W + sqrt(2 pi) sigma)``, a
    street's name read off a plate anywhere along its span (:mod:`geosense.signs.spans`): flat
    over the bearings ``W`` the span subtends, ``r`` the angle outside them, ``d`` the
    distance to where the sight line meets it (:func:`~geosense.signs.spans.span_residual`)."""
    assert pb.plate_q is not None and pb.plate_a is not None and pb.plate_b is not None
    ci, ck = np.nonzero(pb.plate_q > 0)
    a, b = pb.plate_a[ci, ck][None], pb.plate_b[ci, ck][None]
    r, dist = span_residual(x[:, None, :], a, b, pb.beta[ci][None, :])
    ang_a = np.arctan2(a[..., 0] - x[:, None, 0], a[..., 1] - x[:, None, 1])
    ang_b = np.arctan2(b[..., 0] - x[:, None, 0], b[..., 1] - x[:, None, 1])
    width = np.abs(np.mod(ang_b - ang_a + math.pi, 2.0 * math.pi) - math.pi)
    q = pb.plate_q[ci, ck]
    rng_m = pb.rng_m[ci, ck]
    with np.errstate(divide="ignore"):
        span = (np.log(q) + pb.logw[ci, ck] - np.log(rng_m))[None]
        span = span - np.log(width + math.sqrt(2.0 * math.pi) * sigma) - 0.5 * (r / sigma) ** 2
        span = np.where(dist <= rng_m[None], span, -np.inf)
    _mix_in(t, db, ci, ck, q, span, r)


def _add_frontage(
    t: NDArray[np.float64],
    db: NDArray[np.float64],
    x: NDArray[np.float64],
    pb: _Problem,
    sigma: float,
) -> None:
    """Mix, in place, the frontage term into the point terms ``t`` ``(P, n, K)`` (and the
    smaller residual into ``db``) of the cells whose landmark has a frontage share ``q``:
    ``(1 - q) [point term] + q w_a U(d_k; 0, range_a) sum_k prior_k seen_k(x)
    N(beta; bearing to foot_k, s(d_k))``, over the edges ``k`` of the landmark's building
    whose outer side faces the particle (``seen``: a sign on a facade is read from in front
    of it), ``s(d) = sqrt(sigma^2 + atan(sd / d)^2)`` (a sign spread by ``sd`` metres along the
    facade around the foot of the map's point). The prior is not renormalized over the seen
    edges: a particle that sees only a corner building's secondary facade explains the sign
    by that facade's share alone."""
    assert pb.front_q is not None and pb.front_feet is not None
    assert pb.front_normals is not None and pb.front_lp is not None
    ci, ck = np.nonzero(pb.front_q > 0)
    q = pb.front_q[ci, ck]  # (C,)
    feet = pb.front_feet[ci, ck]  # (C, V, 2)
    nrm = pb.front_normals[ci, ck]
    lp = pb.front_lp[ci, ck]  # (C, V)
    vx = feet[None, :, :, 0] - x[:, None, None, 0]  # (P, C, V): particle -> foot
    vy = feet[None, :, :, 1] - x[:, None, None, 1]
    seen = (vx * nrm[None, :, :, 0] + vy * nrm[None, :, :, 1] < 0.0) & np.isfinite(lp)[None]
    d = np.hypot(vx, vy)
    rng_m = pb.rng_m[ci, ck][None, :, None]
    beta = pb.beta[ci][None, :, None]
    r = np.mod(beta - np.arctan2(vx, vy) + math.pi, 2.0 * math.pi) - math.pi
    s2 = sigma * sigma + np.arctan(pb.front_sd / np.maximum(d, 1.0)) ** 2
    with np.errstate(divide="ignore"):
        lk = lp[None] - 0.5 * (r * r / s2 + np.log(s2)) - _LOG_SQRT_2PI
    lk = np.where(seen & (d <= rng_m), lk, -np.inf)
    front = _logsumexp(lk, axis=2)  # (P, C)
    with np.errstate(divide="ignore"):
        front += (np.log(q) + pb.logw[ci, ck] - np.log(pb.rng_m[ci, ck]))[None]
    _mix_in(t, db, ci, ck, q, front, np.where(seen, np.abs(r), np.inf).min(axis=2))


def _mix_in(
    t: NDArray[np.float64],
    db: NDArray[np.float64],
    ci: NDArray[np.intp],
    ck: NDArray[np.intp],
    q: NDArray[np.float64],
    term: NDArray[np.float64],
    resid: NDArray[np.float64],
) -> None:
    """Mix, in place, a second sign-position term into the point terms of the cells
    ``(ci, ck)`` ``(C,)``: ``t <- log((1 - q) exp(t) + exp(term))`` with ``term`` ``(P, C)``
    already weighted by its share ``q`` ``(C,)``, and the bearing residual ``db`` (radians)
    replaced by ``resid`` ``(P, C)`` where that is smaller in magnitude."""
    with np.errstate(divide="ignore"):
        point = t[:, ci, ck] + np.log1p(-q)[None]
    t[:, ci, ck] = np.logaddexp(point, term)
    db[:, ci, ck] = np.where(np.abs(resid) < np.abs(db[:, ci, ck]), resid, db[:, ci, ck])


def _soft_terms(
    x: NDArray[np.float64], pb: _Problem, sigma: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`_terms` of the ``"mixture"`` visibility model: ``(P, n, K)`` log of
    ``w_a D(d; range_a, tail_a) [(1 - q_a) N(beta; pred, sigma) + q_a N(beta; pred,
    wide(d))]`` with ``D`` flat to the range then a half-normal tail, ``wide`` from
    :func:`_bearing_sigma`; and the bearing residuals (radians). Computed on the valid
    (observation, candidate) cells only (``-inf`` and 0 in the padding), in place where it
    can: this is the filter's inner loop."""
    assert pb.pos_sd is not None and pb.tail is not None and pb.off_q is not None
    vi, vk = np.nonzero(pb.valid)
    spans = None
    if pb.span_a is not None and pb.span_b is not None:
        spans = (pb.span_a[vi, vk], pb.span_b[vi, vk])
    tc, dbc = _soft_cells(
        x,
        pb.beta[vi],
        pb.lxy[vi, vk],
        pb.pos_sd[vi, vk],
        pb.tail[vi, vk],
        pb.off_q[vi, vk],
        pb.rng_m[vi, vk],
        pb.logw[vi, vk],
        sigma,
        spans,
    )
    return _to_grid(tc, dbc, vi, vk, pb.shape)


def _to_grid(
    tc: NDArray[np.float64],
    dbc: NDArray[np.float64],
    vi: NDArray[np.intp],
    vk: NDArray[np.intp],
    shape: tuple[int, int],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Terms ``tc`` and residuals ``dbc`` ``(P, C)`` of the valid cells ``(vi, vk)`` put back
    on the ``(P, n, K)`` grid: ``-inf`` / 0 in the padding cells."""
    n, k = shape
    p = tc.shape[0]
    if len(vi) == n * k:  # no padding: the cells are the (n, K) grid in order
        return tc.reshape(p, n, k), dbc.reshape(p, n, k)
    t = np.full((p, n, k), -np.inf)
    db = np.zeros((p, n, k))
    t[:, vi, vk] = tc
    db[:, vi, vk] = dbc
    return t, db


def _outline_terms(
    x: NDArray[np.float64], pb: _Problem, sigma: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`_terms` of the ``"geometry"`` visibility model (issue 14): ``(P, n, K)`` log of
    ``w_a [(1 - q_a) D(d_point) N(beta; bearing to the point, sigma) + q_a D(d_outline)
    F(beta)]``, where ``F`` is the bearing density of a sign anywhere on the outline that
    faces the observer (:func:`_outline_cells`), ``D`` the soft range; and the bearing
    residuals (radians, the smaller of the two). Computed on the valid cells only."""
    assert pb.outline is not None and pb.outline_q is not None and pb.tail is not None
    vi, vk = np.nonzero(pb.valid)
    tc, dbc = _outline_cells(
        x,
        pb.beta[vi],
        pb.lxy[vi, vk],
        pb.outline[vi, vk],
        pb.outline_q[vi, vk],
        None if pb.point_ok is None else pb.point_ok[vi, vk],
        pb.tail[vi, vk],
        pb.rng_m[vi, vk],
        pb.logw[vi, vk],
        sigma,
        pb.outline_power,
        None if pb.nearest_q is None else pb.nearest_q[vi, vk],
    )
    return _to_grid(tc, dbc, vi, vk, pb.shape)


def _log_soft_range(
    dist: NDArray[np.float64], rng_m: NDArray[np.float64], tail: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``(P, C)`` log density of reading a sign at ``dist`` (m) with range ``rng_m`` and tail
    ``tail`` ``(C,)``: flat to the range, then a half-normal (a zero tail is the hard range)."""
    if not np.any(tail > 0):  # the hard range: -log R inside, -inf beyond
        return np.where(dist <= rng_m[None], -np.log(rng_m)[None], -np.inf)
    over = np.maximum(dist - rng_m[None], 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        pen = np.where(over > 0, np.where(tail[None] > 0, 0.5 * (over / tail) ** 2, np.inf), 0.0)
    return -_log_range_norm(rng_m, tail)[None] - pen


def _outline_cells(
    x: NDArray[np.float64],
    beta: NDArray[np.float64],
    lxy: NDArray[np.float64],
    outline: NDArray[np.float64],
    outline_q: NDArray[np.float64],
    point_ok: NDArray[np.bool_] | None,
    tail: NDArray[np.float64],
    rng_m: NDArray[np.float64],
    logw: NDArray[np.float64],
    sigma: float,
    power: int = 0,
    nearest_q: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`_outline_terms` on ``C`` flat cells: particles ``x`` ``(P, 2)``; per cell the
    observed bearing (rad), the landmark point ``(C, 2)``, its outline ``(C, V, 2)``, outline
    share, whether the point's own facing test passes (None: it does), tail, range and log
    mixture weight ``(C,)``. Returns ``(P, C)`` log terms and
    bearing residuals (radians).

    The outline term's bearing density is flat over the bearings the outline subtends from
    the particle (width ``W``; :func:`~geosense.signs.outlines.outline_bearing`) with
    Gaussian shoulders of the compass noise, ``exp(-r^2 / 2 sigma^2) / (W + sqrt(2 pi)
    sigma)`` (``r``: the angle outside that set): a small building constrains the bearing as
    much as a point does, a block seen from beside it little. With ``power`` > 0 (the
    ``outline_legibility`` setting) the density over that set follows how large a sign on
    each visible facade looks (:func:`~geosense.signs.outlines.facade_bearing`).

    ``nearest_q`` ``(C,)`` (the ``outline_nearest_share`` setting; None: 0): that share of
    the outline's signs is read at the outline's point nearest to the particle (an area's near
    edge, a cross street's near end; :func:`~geosense.signs.outlines.nearest_bearing`), a
    Gaussian of the compass noise around the bearing to it, the rest as above (flat term
    only: with ``power`` > 0 it is ignored)."""
    vx = lxy[None, :, 0] - x[:, 0, None]
    vy = lxy[None, :, 1] - x[:, 1, None]
    d_pt = np.hypot(vx, vy)
    db = np.mod(beta[None, :] - np.arctan2(vx, vy) + math.pi, 2.0 * math.pi) - math.pi
    with np.errstate(divide="ignore"):
        log_q = np.log(outline_q)[None]
        log_keep = np.log1p(-outline_q)
        if point_ok is not None:  # the map's point faces away: only the outline can be read
            log_keep = np.where(point_ok, log_keep, -np.inf)
    pt = log_keep[None] - math.log(sigma) - _LOG_SQRT_2PI - 0.5 * (db / sigma) ** 2
    pt += _log_soft_range(d_pt, rng_m, tail)
    has = outline_q > 0
    t = pt
    resid = np.abs(db)
    if has.any():
        cols = np.flatnonzero(has)
        ol_v = outline[cols]  # (C', V, 2): padded vertices repeat, read only the distinct ones
        nv = 1 + int((np.abs(np.diff(ol_v, axis=1)).sum(axis=2) > 0).sum(axis=1).max())
        if power:
            lp, r, d_ol = facade_bearing(
                x[:, None, :], ol_v[None], beta[cols][None, :], sigma, power, nv
            )
            ol = log_q[:, cols] + lp
        elif nearest_q is not None and np.any(nearest_q[cols] > 0):
            r, width, d_ol, near = nearest_bearing(
                x[:, None, :], ol_v[None], beta[cols][None, :], nv
            )
            nq = nearest_q[cols][None, :]
            with np.errstate(divide="ignore"):
                flat = np.log1p(-nq) - np.log(width + math.sqrt(2.0 * math.pi) * sigma)
                flat -= 0.5 * (r / sigma) ** 2
                at = np.log(nq) - math.log(sigma) - _LOG_SQRT_2PI - 0.5 * (near / sigma) ** 2
            ol = log_q[:, cols] + np.logaddexp(flat, at)
        else:
            r, width, d_ol = outline_bearing(x[:, None, :], ol_v[None], beta[cols][None, :], nv)
            ol = log_q[:, cols] - np.log(width + math.sqrt(2.0 * math.pi) * sigma)
            ol -= 0.5 * (r / sigma) ** 2
        ol += _log_soft_range(d_ol, rng_m[cols], tail[cols])
        t = pt.copy()
        t[:, cols] = np.logaddexp(pt[:, cols], ol)
        resid[:, cols] = np.minimum(resid[:, cols], r)
    t += logw[None]
    return t, resid


def _soft_cells(
    x: NDArray[np.float64],
    beta: NDArray[np.float64],
    lxy: NDArray[np.float64],
    pos_sd: NDArray[np.float64],
    tail: NDArray[np.float64],
    off_q: NDArray[np.float64],
    rng_m: NDArray[np.float64],
    logw: NDArray[np.float64],
    sigma: float,
    spans: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`_soft_terms` on ``C`` flat cells: particles ``x`` ``(P, 2)``; per cell the
    observed bearing (rad), the landmark point ``(C, 2)``, its position spread, tail, off-point
    share, range and log mixture weight ``(C,)``, optionally its span ends ``(C, 2)`` each.
    Returns ``(P, C)`` log terms and bearing residuals."""
    if spans is not None:  # street names: spans of street
        db, dist = span_residual(x[:, None, :], spans[0][None], spans[1][None], beta[None, :])
        vx, vy = np.empty_like(dist), np.empty_like(dist)
    else:
        vx = lxy[None, :, 0] - x[:, 0, None]
        vy = lxy[None, :, 1] - x[:, 1, None]
        dist = np.hypot(vx, vy)
        db = np.arctan2(vx, vy)
        np.subtract((beta + math.pi)[None, :], db, out=db)
        np.mod(db, 2.0 * math.pi, out=db)
        db -= math.pi
    db2 = db * db
    # wide variance sigma^2 + atan(pos_sd / max(d, 1))^2, in vx's buffer
    w2 = np.maximum(dist, 1.0, out=vx)
    np.divide(pos_sd[None], w2, out=w2)
    np.arctan(w2, out=w2)
    w2 *= w2
    w2 += sigma * sigma
    with np.errstate(divide="ignore"):
        log_q = np.log(off_q)[None]
        log_keep = np.log1p(-off_q)[None]
    # sharp and wide log terms (without the shared constants), in vy's and db2's buffers
    sharp = np.multiply(db2, -0.5 / (sigma * sigma), out=vy)
    sharp += log_keep - math.log(sigma)
    wide = np.divide(db2, w2, out=db2)
    wide *= -0.5
    wide += log_q
    np.log(w2, out=w2)
    w2 *= 0.5
    wide -= w2
    t = np.logaddexp(sharp, wide, out=sharp)
    t += (logw - _log_range_norm(rng_m, tail) - _LOG_SQRT_2PI)[None]
    over = np.subtract(dist, rng_m[None], out=w2)
    np.maximum(over, 0.0, out=over)
    if np.all(tail > 0):
        over /= tail[None]
        over *= over
        over *= 0.5
        t -= over
    else:  # a zero tail is the hard range
        with np.errstate(divide="ignore", invalid="ignore"):
            pen = np.where(
                over > 0, np.where(tail[None] > 0, 0.5 * (over / tail) ** 2, np.inf), 0.0
            )
        t -= pen
    return t, db


def _bearing_sigma(
    sigma: float, pos_sd: NDArray[np.float64], dist: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Bearing noise (radians, broadcast shape) of a sign whose position is uncertain by
    ``pos_sd`` metres, seen from ``dist`` metres (at least 1): ``sqrt(sigma^2 +
    atan(pos_sd / dist)^2)``.

    >>> float(_bearing_sigma(0.1, np.array(0.0), np.array(20.0)))
    0.1
    """
    return np.sqrt(sigma**2 + np.arctan(pos_sd / np.maximum(dist, 1.0)) ** 2)


def _log_range_norm(rng_m: NDArray[np.float64], tail: NDArray[np.float64]) -> NDArray[np.float64]:
    """Log normalizer of the soft distance density: flat to ``rng_m``, then a half-normal of
    scale ``tail`` (``R + tail sqrt(pi / 2)``)."""
    return np.log(rng_m + tail * math.sqrt(math.pi / 2.0))


def _penalize_blocked(
    t: NDArray[np.float64],
    db: NDArray[np.float64],
    x: NDArray[np.float64],
    pb: _Problem,
    sigma: float,
    sight: SightModel,
) -> None:
    """Multiply, in place, the terms whose line of sight crosses a building by
    :data:`_BLOCKED_FACTOR` (only terms that matter: finite, bearing within 3 sigma)."""
    active = np.isfinite(t) & (np.abs(db) < 3.0 * sigma)
    p_i, o_i, k_i = np.nonzero(active)
    if len(p_i):
        hit = sight.blocked(x[p_i], pb.lxy[o_i, k_i], pb.cand[o_i, k_i])
        t[p_i[hit], o_i[hit], k_i[hit]] += math.log(_BLOCKED_FACTOR)


def _reduce(
    x: NDArray[np.float64], pb: _Problem, sigma: float, sight: SightModel | None = None
) -> _Reduced:
    """:class:`_Reduced` of particles ``x`` ``(P, 2)``, computed in chunks of at most
    :data:`CHUNK_CELLS` particle x observation x candidate cells; with ``sight``, blocked
    lines of sight are penalized first (:func:`_penalize_blocked`)."""
    n, k = pb.shape
    p = len(x)
    per = n * k * (pb.front_feet.shape[2] if pb.front_feet is not None else 1)
    step = max(1, CHUNK_CELLS // max(1, per))
    raw = np.empty((p, n))
    best_k = np.empty((p, n), dtype=np.intp)
    best_t = np.empty((p, n))
    # the pose-level mixture (frontage_point_prior): the same terms without the frontage
    pb0 = replace(pb, front_q=None) if pb.front_q is not None and pb.front_pi0 > 0 else None
    raw0 = np.empty((p, n)) if pb0 is not None else None
    for lo in range(0, p, step):
        xc = x[lo : lo + step]
        t, db = _terms(xc, pb, sigma)
        if sight is not None:
            _penalize_blocked(t, db, xc, pb, sigma, sight)
        raw[lo : lo + step] = _logsumexp(t, axis=2)
        bk = np.argmax(t, axis=2)
        best_k[lo : lo + step] = bk
        best_t[lo : lo + step] = np.take_along_axis(t, bk[..., None], axis=2)[..., 0]
        if pb0 is not None and raw0 is not None:
            t0, db0 = _terms(xc, pb0, sigma)
            if sight is not None:
                _penalize_blocked(t0, db0, xc, pb0, sigma, sight)
            raw0[lo : lo + step] = _logsumexp(t0, axis=2)
    return _Reduced(raw, best_k, best_t, raw0)


def _factors(
    red: _Reduced, pb: _Problem, floor: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """Per-observation log likelihood factors ``(P, n)`` and the best-explaining candidate slot
    per observation (``-1`` when no candidate explains it better than an outlier would).

    ``p(z | x) = (1 - eps) * mixture + eps * u0`` (``u0``: density of a random observation;
    ``eps = 0`` in the paper), then raised to the trim floor."""
    eps = pb.eps[None, :]
    with np.errstate(divide="ignore"):
        log_keep = np.log1p(-np.minimum(eps, 1.0 - 1e-12))
        log_out = np.log(eps) + pb.log_u0[None, :]
    mixed = np.where(eps > 0, np.logaddexp(log_keep + red.raw, log_out), red.raw)
    lf = floor[None, :]
    fac = np.maximum(mixed, lf)
    explained = (red.best_t >= lf) & (log_keep + red.best_t >= log_out)
    slot = np.where(explained, red.best_k, -1)
    return fac, slot


def _balance(fac: NDArray[np.float64], pb: _Problem) -> NDArray[np.float64]:
    """``(P,)`` log of the mixture proposal's density at each particle, up to a constant: the
    balance heuristic of multiple importance sampling, ``log sum_i c_i p(z_i | x)``, with
    ``c_i`` each observation's share of the proposals and its likelihood factors ``fac``
    ``(P, n)`` standing for the density of the particles drawn from it (the premise of
    eq. 3's proposal)."""
    n = fac.shape[1]
    c = np.full(n, 1.0 / n) if pb.expo is None else pb.expo / pb.expo.sum()
    return _logsumexp(fac + np.log(c)[None, :], axis=1)


def _floors(
    raw: NDArray[np.float64],
    own: NDArray[np.intp] | None,
    pct: float,
    log_u0: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Trim floor per observation: the ``pct`` percentile of its positive likelihood values
    ``raw`` ``(P, n)`` over the particles it did not propose (``-inf``: no trimming)."""
    n = raw.shape[1]
    out = np.empty(n)
    for j in range(n):
        v = raw[:, j] if own is None else raw[own != j, j]
        v = v[np.isfinite(v)]
        if pct <= 0:
            out[j] = -np.inf  # no trimming
        elif not len(v):  # no particle explains it at all: the level of a random observation
            out[j] = float(log_u0[j])
        else:  # the lower-nearest order statistic (np.percentile "lower"), without the overhead
            kth = math.floor(pct / 100.0 * (len(v) - 1))
            out[j] = float(np.partition(v, kth)[kth])
    return out


def _prior(x: NDArray[np.float64], lik: _Likelihood) -> NDArray[np.float64]:
    """``(P,)`` log prior of particles ``x``: the GPS fix, standing inside a building, and
    where an observer stands (:mod:`geosense.signs.standing`)."""
    out = np.zeros(len(x))
    if lik.gps is not None:
        out += lik.gps.log_density(x)
    if lik.sight is not None:
        out += np.where(lik.sight.inside(x), math.log(_INSIDE_FACTOR), 0.0)
    if lik.standing is not None:
        out += lik.standing(x)
    return out


def _log_weights(
    red: _Reduced,
    x: NDArray[np.float64],
    own: NDArray[np.intp] | None,
    lik: _Likelihood,
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """Log weights ``(P,)`` (likelihood factors and prior) and best-candidate slots
    ``(P, n)``; ``own`` is each particle's proposing observation, left out of its weight."""
    fac, slot = _factors(red, lik.problem, lik.floor)
    pb = lik.problem
    fac0 = None
    if red.raw_point is not None:  # the pose-level "signs at the map points" world
        fac0, _ = _factors(_Reduced(red.raw_point, red.best_k, red.best_t), pb, lik.floor)
    balance = None
    if own is not None and lik.weighting == "balance":
        balance = _balance(fac, pb)
    elif own is not None and lik.weighting == "leave_out":
        fac[np.arange(len(x)), own] = 0.0  # the proposing observation is not in its own weight
        if fac0 is not None:
            fac0[np.arange(len(x)), own] = 0.0
    logw = fac.sum(axis=1) if pb.expo is None else fac @ pb.expo
    if fac0 is not None:  # pi0 prod(point terms) + (1 - pi0) prod(frontage mixtures)
        logw0 = fac0.sum(axis=1) if pb.expo is None else fac0 @ pb.expo
        pi0 = pb.front_pi0
        logw = np.logaddexp(math.log(pi0) + logw0, math.log1p(-pi0) + logw)
    if balance is not None:
        logw = logw - balance
    if lik.gps is not None or lik.sight is not None or lik.standing is not None:
        logw = logw + _prior(x, lik)
    return logw, slot


def _weigh(
    x: NDArray[np.float64],
    own: NDArray[np.intp] | None,
    lik: _Likelihood,
    red: _Reduced | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """Log weights ``(P,)`` and best-candidate slots ``(P, n)`` of particles ``x``: the
    likelihood of every observation but the proposing one (``own``; None: all), the prior,
    and, with a line-of-sight model, the blocked views of the particles that matter
    (within :data:`_IMPORTANT_LOG` of the best) weighed again. ``red``: :func:`_reduce` of
    ``x`` when already computed."""
    pb = lik.problem
    if red is None:
        red = _reduce(x, pb, lik.sigma)
    logw, slot = _log_weights(red, x, own, lik)
    if lik.sight is not None and lik.sight.check_views:
        rows = np.flatnonzero(logw >= np.max(logw) - _IMPORTANT_LOG)
        seen = _reduce(x[rows], pb, lik.sigma, lik.sight)
        logw[rows], slot[rows] = _log_weights(
            seen, x[rows], own[rows] if own is not None else None, lik
        )
    return logw, slot


def _normalize(logw: NDArray[np.float64]) -> NDArray[np.float64]:
    m = float(np.max(logw))
    if not math.isfinite(m):
        return np.full(len(logw), 1.0 / len(logw))
    w = np.exp(logw - m)
    return w / w.sum()


def _association_keys(slot: NDArray[np.intp], pb: _Problem) -> NDArray[np.intp]:
    """``(P, n)`` landmark index explaining each observation (``-1``: none) from the slots."""
    n = slot.shape[1]
    return np.where(slot >= 0, pb.cand[np.arange(n)[None, :], np.maximum(slot, 0)], -1)


# ------------------------------------------------------------------------------- proposal
def _propose(pb: _Problem, n_particles: int, sigma: float, rng: np.random.Generator) -> _Proposal:
    """Eq. 3: per particle an observation at random, a landmark of it by the mixture weights,
    a distance within its range, and the bearing with compass noise."""
    n, _ = pb.shape
    p = n_particles
    if pb.expo is None:
        own = rng.integers(0, n, size=p)
    else:  # observations of one text share one observation's share of the proposals
        own = rng.choice(n, size=p, p=pb.expo / pb.expo.sum())
    u = rng.random(p)
    k = np.minimum((u[:, None] > pb.cum[own]).sum(axis=1), pb.valid[own].sum(axis=1) - 1)
    lm_xy = pb.lxy[own, k]
    if pb.span_a is not None and pb.span_b is not None:  # a point of the street's span
        a, b = pb.span_a[own, k], pb.span_b[own, k]
        lm_xy = a + rng.random(p)[:, None] * (b - a)
    r_m = pb.rng_m[own, k]
    d = rng.random(p) * r_m
    if pb.outline is not None and pb.outline_q is not None and pb.tail is not None:
        # a sign on the outline (share q): a point of a random edge, else the map's point
        v = pb.outline[own, k]  # (P, V, 2)
        nv = v.shape[1]
        e = rng.integers(0, nv, size=p)
        s = rng.random(p)[:, None]
        ar = np.arange(p)
        on = v[ar, e] + s * (v[ar, (e + 1) % nv] - v[ar, e])
        use = rng.random(p) < pb.outline_q[own, k]
        if pb.point_ok is not None:
            use |= ~pb.point_ok[own, k]
        lm_xy = np.where(use[:, None], on, lm_xy)
        tail = pb.tail[own, k]
        beyond = rng.random(p) * (r_m + tail * math.sqrt(math.pi / 2.0)) > r_m
        d = np.where(beyond, r_m + np.abs(rng.normal(0.0, 1.0, size=p)) * tail, d)
        b = pb.beta[own] + rng.normal(0.0, sigma, size=p)
    elif pb.soft:  # the soft range: flat to R, then a half-normal tail; wider bearing noise
        assert pb.pos_sd is not None and pb.tail is not None
        tail = pb.tail[own, k]
        beyond = rng.random(p) * (r_m + tail * math.sqrt(math.pi / 2.0)) > r_m
        d = np.where(beyond, r_m + np.abs(rng.normal(0.0, 1.0, size=p)) * tail, d)
        assert pb.off_q is not None
        off = rng.random(p) < pb.off_q[own, k]
        sig = np.where(off, _bearing_sigma(sigma, pb.pos_sd[own, k], d), sigma)
        b = pb.beta[own] + rng.normal(0.0, 1.0, size=p) * sig
    else:
        b = pb.beta[own] + rng.normal(0.0, sigma, size=p)
        if pb.front_q is not None:
            lm_xy = _propose_frontage(pb, own, k, lm_xy, rng)
        if pb.plate_q is not None and pb.plate_a is not None and pb.plate_b is not None:
            on = rng.random(p) < pb.plate_q[own, k]  # a plate anywhere along the span
            s0, s1 = pb.plate_a[own, k], pb.plate_b[own, k]
            lm_xy = np.where(on[:, None], s0 + rng.random(p)[:, None] * (s1 - s0), lm_xy)
    x = lm_xy - d[:, None] * np.stack([np.sin(b), np.cos(b)], axis=1)
    return _Proposal(x=x, own=own, slot=k)


def _propose_frontage(
    pb: _Problem,
    own: NDArray[np.intp],
    k: NDArray[np.intp],
    lm_xy: NDArray[np.float64],
    rng: np.random.Generator,
) -> NDArray[np.float64]:
    """Where the sign of each proposal ``(P,)`` hangs under the frontage model: with the
    landmark's share, the foot of its point on an edge drawn by the edges' prior among those
    seen from in front along the observed bearing (a sign read along ``beta`` hangs on a
    facade whose outward normal points back at the observer), spread by ``front_sd`` metres;
    else (or when no edge qualifies) the map's point ``lm_xy`` ``(P, 2)``."""
    assert pb.front_q is not None and pb.front_feet is not None
    assert pb.front_normals is not None and pb.front_lp is not None
    p = len(own)
    use = rng.random(p) < pb.front_q[own, k] * pb.front_propose
    u = np.stack([np.sin(pb.beta[own]), np.cos(pb.beta[own])], axis=1)  # (P, 2) sight line
    nrm = pb.front_normals[own, k]  # (P, V, 2)
    facing = (nrm * u[:, None, :]).sum(axis=2) < 0.0
    with np.errstate(divide="ignore"):
        score = np.where(facing, pb.front_lp[own, k], -np.inf)
    score = score + rng.gumbel(size=score.shape)
    e = np.argmax(score, axis=1)
    ok = use & np.isfinite(score[np.arange(p), e])
    foot = pb.front_feet[own, k][np.arange(p), e] + rng.normal(0.0, pb.front_sd, size=(p, 2))
    return np.where(ok[:, None], foot, lm_xy)


# ---------------------------------------------------------------------------------- modes
@dataclass
class _Groups:
    """Particles grouped by data association (vectorized)."""

    inv: NDArray[np.intp]  # (P,) group of each particle
    keys: NDArray[np.intp]  # (G, n) association of each group
    sums: NDArray[np.float64]  # (G,)
    counts: NDArray[np.intp]  # (G,)
    xy: NDArray[np.float64]  # (G, 2) weighted mean position


def _modes(keys: NDArray[np.intp], xy: NDArray[np.float64], w: NDArray[np.float64]) -> _Groups:
    p, n = keys.shape
    code = np.zeros(p, dtype=np.int64)
    radix = 1
    for j in range(n):  # mixed-radix code of the per-column factorization
        _, cj = np.unique(keys[:, j], return_inverse=True)
        size = int(cj.max()) + 1
        if radix * size >= 2**62:  # too many combinations for one integer: exact fallback
            _, code = np.unique(keys, axis=0, return_inverse=True)
            break
        code = code + cj.reshape(-1).astype(np.int64) * radix
        radix *= size
    _, first, inv = np.unique(code, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    g = len(first)
    sums = np.bincount(inv, weights=w, minlength=g)
    counts = np.bincount(inv, minlength=g)
    mx = np.bincount(inv, weights=w * xy[:, 0], minlength=g)
    my = np.bincount(inv, weights=w * xy[:, 1], minlength=g)
    ux = np.bincount(inv, weights=xy[:, 0], minlength=g) / counts
    uy = np.bincount(inv, weights=xy[:, 1], minlength=g) / counts
    with np.errstate(invalid="ignore", divide="ignore"):
        gx = np.where(sums > 0, mx / sums, ux)
        gy = np.where(sums > 0, my / sums, uy)
    return _Groups(inv, keys[first], sums, counts, np.stack([gx, gy], axis=1))


def mode_support(keys: NDArray[np.intp], text_ids: NDArray[np.intp]) -> NDArray[np.intp]:
    """``(G,)`` independent signs each association row of ``keys`` ``(G, n)`` rests on: the
    distinct landmarks among its explained observations (``keys >= 0``), where observations
    of one text (``text_ids`` ``(n,)``) count once, i.e. ``min(distinct landmarks, distinct
    texts)``. "CUPIDO" read in two photos plus one street plate is 2; one word matched to a
    far landmark while the other words stay unexplained is 1.

    >>> keys = np.array([[5, 5, 7, -1], [5, -1, -1, -1], [5, 6, -1, -1]])
    >>> mode_support(keys, np.array([0, 0, 1, 2])).tolist()
    [2, 1, 1]
    """
    keys = np.asarray(keys)
    if keys.ndim != 2 or keys.shape[1] == 0:
        return np.zeros(len(keys), dtype=np.intp)

    def distinct(a: NDArray[np.intp]) -> NDArray[np.intp]:
        a = np.sort(a, axis=1)
        new = (np.diff(a, axis=1) != 0) & (a[:, 1:] >= 0)
        return (new.sum(axis=1) + (a[:, 0] >= 0)).astype(np.intp)

    texts = np.where(keys >= 0, np.asarray(text_ids)[None, :], -1)
    return np.minimum(distinct(keys), distinct(texts))


def _group_support(
    obs: Sequence[Observation],
    slot: NDArray[np.intp],
    prop: _Proposal,
    keys: NDArray[np.intp],
    gr: _Groups,
    cfg: SignConfig,
) -> NDArray[np.intp]:
    """``(G,)`` :func:`mode_support` of each group, counting only associations whose text
    match ``p(t | l)`` (before any facing factor) is at least ``support_min_match`` (a
    generic word shared with the name, "Street" of "Ross Street" matched to "Ash Street", is
    no evidence of *which* landmark was read). ``slot`` ``(P, n)``: best candidate slot per
    particle and observation (``-1``: unexplained); the proposing observation's slot comes
    from ``prop``."""
    p, n = keys.shape
    first = np.empty(len(gr.sums), dtype=np.intp)  # one particle per group (all share keys)
    first[gr.inv[::-1]] = np.arange(p - 1, -1, -1, dtype=np.intp)
    s = slot[first].copy()
    mine = prop.own[first]
    s[np.arange(len(first)), mine] = prop.slot[first]
    k = max(len(o) for o in obs)
    probs = np.zeros((n, k))
    for j, o in enumerate(obs):
        probs[j, : len(o)] = o.probs if o.match is None else o.match
    strong = (s >= 0) & (probs[np.arange(n)[None, :], np.maximum(s, 0)] >= cfg.support_min_match)
    texts = {o.text: j for j, o in enumerate(obs)}
    ids = np.asarray([texts[o.text] for o in obs], dtype=np.intp)
    return mode_support(np.where(strong, gr.keys, -1), ids)


def _rank(
    gr: _Groups, p: int, cfg: SignConfig, support: NDArray[np.intp] | None = None
) -> NDArray[np.intp]:
    """Group indices, best first: eligible modes (enough particles, positive weight and, when
    any has them, at least ``min_mode_support`` independent signs: ``support`` ``(G,)``) by
    ``mode_score``, then the rest by weight."""
    min_count = max(2, math.ceil(cfg.min_mode_fraction * p))
    ok = (gr.counts >= min_count) & (gr.sums > 0)
    if support is not None and cfg.min_mode_support > 1:
        strong = ok & (support >= cfg.min_mode_support)
        if strong.any():  # else the weak ones compete (the answer is then "ambiguous")
            ok = strong
    score = gr.sums / gr.counts if cfg.mode_score == "mean" else gr.sums
    # lexsort: last key is primary
    return np.lexsort((-gr.sums, -np.where(ok, score, -1.0), ~ok)).astype(np.intp)


def mean_shift(
    x: NDArray[np.float64],
    w: NDArray[np.float64],
    start: NDArray[np.float64],
    bandwidth_m: float,
    steps: int = 8,
) -> NDArray[np.float64]:
    """The local mode ``(2,)`` of the weighted particle density near ``start`` (metres):
    ``steps`` mean-shift iterations with a Gaussian kernel of ``bandwidth_m``, particles ``x``
    ``(P, 2)`` with weights ``w`` ``(P,)``. A posterior whose likelihood has wide components
    (signs off their map point) has a mean pulled towards them; its mode stays where the
    sharp terms agree.

    >>> x = np.array([[0.0, 0.0], [0.2, 0.0], [30.0, 0.0]])
    >>> mean_shift(x, np.array([1.0, 1.0, 1.0]), np.array([10.0, 0.0]), 5.0).round(1).tolist()
    [0.1, 0.0]
    """
    c = np.asarray(start, np.float64)
    if not len(x) or bandwidth_m <= 0:
        return c
    for _ in range(steps):
        d2 = ((x - c) ** 2).sum(axis=1)
        k = w * np.exp(-0.5 * d2 / bandwidth_m**2)
        s = k.sum()
        if not s > 0:
            break
        c = (x * k[:, None]).sum(axis=0) / s
    return c


def _radius(
    x: NDArray[np.float64], w: NDArray[np.float64], center: NDArray[np.float64], cfg: SignConfig
) -> float:
    if not len(x):
        return float("nan")
    d = np.hypot(*(x - center).T)
    return weighted_quantile(d, w, cfg.radius_quantile)


def _fold_modes(
    gr: _Groups, order: NDArray[np.intp], max_hypotheses: int
) -> tuple[list[int], NDArray[np.intp]]:
    """The hypotheses among the ranked groups, and the hypothesis group each group folds into.

    Walking down the ranking, a group becomes a hypothesis unless it is the same association
    as a kept one with fewer observations explained (``-1`` where the kept one has a
    landmark); then it folds into that one. After ``max_hypotheses`` are kept, the remaining
    groups only fold (``-1``: into none). Returns ``(kept groups, home group per group)``."""
    kept: list[int] = []
    home_of = np.full(len(gr.sums), -1, dtype=np.intp)
    pos = 0
    while pos < len(order) and len(kept) < max_hypotheses:
        g = int(order[pos])
        pos += 1
        kg = gr.keys[g]
        home = next((h for h in kept if np.all((kg == -1) | (kg == gr.keys[h]))), None)
        if home is None:
            kept.append(g)
            home = g
        home_of[g] = home
    if pos < len(order):  # the rest only fold into the kept hypotheses (vectorized)
        rest = np.asarray(order[pos:], dtype=np.intp)
        kk = gr.keys[kept]  # (H, n)
        kr = gr.keys[rest]  # (R, n)
        fits = ((kr[:, None, :] == -1) | (kr[:, None, :] == kk[None, :, :])).all(axis=2)
        has = fits.any(axis=1)
        home_of[rest[has]] = np.asarray(kept, dtype=np.intp)[fits[has].argmax(axis=1)]
    return kept, home_of


@dataclass(frozen=True)
class _Chosen:
    """The estimate's mode: its position, and the particles and weights its radius uses."""

    xy: NDArray[np.float64]
    x: NDArray[np.float64]
    w: NDArray[np.float64]


def _ranked_modes(
    gr: _Groups,
    kept: list[int],
    home_of: NDArray[np.intp],
    x: NDArray[np.float64],
    w: NDArray[np.float64],
    best: _Chosen,
    radius_m: float,
    cfg: SignConfig,
    support: NDArray[np.intp],
) -> tuple[tuple[Mode, ...], NDArray[np.intp]]:
    """The :class:`Mode` of every hypothesis (the first at the estimate, with its radius) and
    each particle's hypothesis rank (``-1``: none)."""
    p = len(x)
    rank_of = {h: r for r, h in enumerate(kept)}
    grp_rank = np.asarray([rank_of.get(int(h), -1) for h in home_of], dtype=np.intp)
    labels = grp_rank[gr.inv]
    modes = []
    for rank, g in enumerate(kept):
        gsel = gr.inv == g
        m_xy = best.xy if rank == 0 else gr.xy[g]
        r = radius_m if rank == 0 else _radius(x[gsel], w[gsel], m_xy, cfg)
        modes.append(
            Mode(
                landmarks=tuple(int(v) for v in gr.keys[g]),
                xy=np.asarray(m_xy, np.float64),
                probability=float(gr.sums[home_of == g].sum()),
                mean_weight=float(gr.sums[g] / gr.counts[g] * p),
                n_particles=int(gr.counts[g]),
                radius_m=r,
                support=int(support[g]),
            )
        )
    return tuple(modes), labels


# ---------------------------------------------------------------------------------- refine
def _refine(
    key: NDArray[np.intp],
    mode: _Chosen,
    lik: _Likelihood,
    rng: np.random.Generator,
    n_particles: int,
) -> _Chosen:
    """One more importance-sampling round inside the chosen mode: Gaussian proposal fitted to
    the mode's particles (inflated), weights = all observations' likelihoods / proposal."""
    mode_x, mode_w = mode.x, mode.w
    s = mode_w.sum()
    wn = mode_w / s if s > 0 else np.full(len(mode_w), 1.0 / len(mode_w))
    mu = (mode_x * wn[:, None]).sum(0)
    dx = mode_x - mu
    cov = (dx * wn[:, None]).T @ dx
    cov = 4.0 * cov + np.eye(2) * 1.0  # inflate x2 in std, at least 1 m
    m = max(200, n_particles // 2)
    try:
        chol = np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        return _Chosen(mu, mode_x, mode_w)
    z = rng.standard_normal((m, 2))
    x = mu + z @ chol.T
    log_q = -0.5 * (z**2).sum(1) - math.log(2 * math.pi) - math.log(np.linalg.det(chol))
    logw, slot = _weigh(x, None, lik)
    lab = _association_keys(slot, lik.problem)
    logw = logw - log_q
    same = np.all(lab == key[None, :], axis=1)
    if same.sum() < 10:
        return _Chosen(mu, mode_x, mode_w)
    w = _normalize(np.where(same, logw, -np.inf))
    est = (x * w[:, None]).sum(0)
    return _Chosen(est, x[same], w[same])


# --------------------------------------------------------------------------------- filter
def estimate_pose(
    observations: Sequence[Observation],
    xy: NDArray[np.float64],
    ranges: NDArray[np.float64],
    rng: np.random.Generator,
    config: SignConfig | None = None,
    *,
    gps_xy: NDArray[np.float64] | None = None,
    gps_accuracy_m: float | None = None,
    sight: SightModel | None = None,
    position_sd: NDArray[np.float64] | None = None,
    range_tail: NDArray[np.float64] | None = None,
    off_point: NDArray[np.float64] | None = None,
    spans: NDArray[np.float64] | None = None,
    outlines: NDArray[np.float64] | None = None,
    outline_share: NDArray[np.float64] | None = None,
    facing_deg: NDArray[np.float64] | None = None,
    standing: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None,
    outline_nearest: NDArray[np.float64] | None = None,
    frontage: FrontageModel | None = None,
    plate_spans: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> FilterResult:
    """Run the importance-sampling filter on non-empty observations (at least one).

    Parameters
    ----------
    observations:
        Observations with candidates (:func:`geosense.signs.association.associate`).
    xy, ranges:
        ``(N, 2)`` landmark positions (local metres) and ``(N,)`` reading ranges of the map.
    rng:
        The random generator (seed it for reproducible runs).
    config:
        Filter settings (default :class:`~geosense.signs.config.SignConfig`).
    gps_xy, gps_accuracy_m:
        Optional GPS prior: ``(2,)`` local metres and its 1-sigma accuracy (used when
        ``config.use_gps``).
    sight:
        Optional building model (used when ``config.avoid_buildings`` or
        ``config.line_of_sight``).
    position_sd, range_tail, off_point:
        Optional ``(N,)`` per landmark: sign position spread and soft-range tail scale
        (metres), and the share of signs away from the map's point (the ``"mixture"``
        visibility model, :class:`~geosense.signs.config.SignConfig`): the bearing likelihood
        is ``(1 - q) N(sigma) + q N(sqrt(sigma^2 + atan(position_sd / d)^2))`` and the distance
        likelihood has a half-normal tail beyond the range. All three None (default): exact
        positions, hard range.
    spans:
        Optional ``(N, 2, 2)`` span ``[A, B]`` per landmark (:mod:`geosense.signs.spans`; with
        the three above): a street name is read anywhere along its span, so its bearing
        residual and distance are to the span (:func:`~geosense.signs.spans.span_residual`).
    outlines, outline_share:
        Optional ``(N, V, 2)`` convex outline per landmark (:mod:`geosense.signs.outlines`)
        and ``(N,)`` share of its signs anywhere on it (the ``"geometry"`` visibility model;
        needs ``range_tail``): the bearing likelihood is a mixture of the map point's and the
        outline's (:func:`_outline_cells`). ``facing_deg`` ``(N,)`` (degrees): the map point's
        term counts only where its facing test passes. ``outline_nearest`` ``(N,)``: the
        share of a landmark's outline signs read at the outline's point nearest to the
        particle (:func:`_outline_cells`; None: none).
    standing:
        Optional log prior ``(P,)`` of where the observer stands, of particle positions
        ``(P, 2)`` (``street_prior``: :mod:`geosense.signs.standing`).
    frontage:
        Optional sign-position model (:class:`FrontageModel`, the ``frontage_share``
        settings; with the plain point model only): a share of a landmark's signs hangs on
        its building's frontage seen from the particle (:func:`_add_frontage`), and the
        proposal draws that share's sign positions there (:func:`_propose_frontage`).
    plate_spans:
        Optional ``(spans (N, 2, 2), share (N,))``: a share of a street name's plates is read
        anywhere along its span (:func:`_add_plates`; ``plate_span_share``, point model only).

    Steps: propose (eq. 3), weigh (eq. 4-5, trimmed), group the particles by data
    association and rank the groups, optionally refine the best, then fold the ranked groups
    into at most ``max_hypotheses`` hypotheses.
    """
    cfg = config or SignConfig()
    obs = [o for o in observations if len(o)]
    if not obs:
        raise ValueError("estimate_pose needs at least one observation with candidates")
    pb = _problem(
        obs,
        np.asarray(xy, np.float64),
        np.asarray(ranges, np.float64),
        cfg,
        None if position_sd is None else np.asarray(position_sd, np.float64),
        None if range_tail is None else np.asarray(range_tail, np.float64),
        None if off_point is None else np.asarray(off_point, np.float64),
        None if spans is None else np.asarray(spans, np.float64),
        None if outlines is None else np.asarray(outlines, np.float64),
        None if outline_share is None else np.asarray(outline_share, np.float64),
        None if facing_deg is None else np.asarray(facing_deg, np.float64),
        None if outline_nearest is None else np.asarray(outline_nearest, np.float64),
        frontage,
        plate_spans,
    )
    sigma = math.radians(cfg.compass_sigma_deg)
    p = cfg.n_particles

    prop = _propose(pb, p, sigma, rng)
    red = _reduce(prop.x, pb, sigma)
    use_gps = cfg.use_gps and gps_xy is not None and gps_accuracy_m is not None
    lik = _Likelihood(
        problem=pb,
        sigma=sigma,
        floor=_floors(red.raw, prop.own, cfg.trim_percentile, pb.log_u0),
        sight=sight if (cfg.line_of_sight or cfg.avoid_buildings) else None,
        gps=GpsPrior(
            np.asarray(gps_xy, np.float64),
            float(gps_accuracy_m),
            cfg.gps_outlier_prob,
            cfg.gps_outlier_sigma_m,
        )
        if use_gps
        else None,
        weighting=cfg.weighting,
        standing=standing,
    )
    logw, slot = _weigh(prop.x, prop.own, lik, red)
    w = _normalize(logw)

    keys = _association_keys(slot, pb)
    keys[np.arange(p), prop.own] = pb.cand[prop.own, prop.slot]
    gr = _modes(keys, prop.x, w)
    support = _group_support(obs, slot, prop, keys, gr, cfg)
    order = _rank(gr, p, cfg, support)
    g0 = int(order[0])
    sel = gr.inv == g0
    best = _Chosen(gr.xy[g0], prop.x[sel], w[sel])
    if cfg.estimator == "mode":
        best = _Chosen(mean_shift(best.x, best.w, best.xy, cfg.mode_bandwidth_m), best.x, best.w)
    if cfg.refine:
        best = _refine(gr.keys[g0], best, lik, rng, cfg.n_particles)
    radius = _radius(best.x, best.w, best.xy, cfg)

    kept, home_of = _fold_modes(gr, order, cfg.max_hypotheses)
    modes, labels = _ranked_modes(gr, kept, home_of, prop.x, w, best, radius, cfg, support)
    # posterior probability of each observation's association in the best mode
    assoc = ((keys == gr.keys[g0][None, :]) * w[:, None]).sum(axis=0)
    return FilterResult(
        xy=np.asarray(best.xy, np.float64),
        radius_m=radius,
        modes=modes,
        assoc_prob=assoc,
        particles=prop.x,
        weights=w,
        labels=labels,
    )


# ------------------------------------------------------------- hooks for the tracker
def propose_particles(
    observations: Sequence[Observation],
    xy: NDArray[np.float64],
    ranges: NDArray[np.float64],
    n_particles: int,
    rng: np.random.Generator,
    config: SignConfig | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """Eq. 3's proposal alone, for a caller that keeps its own particle set (the tracker,
    :mod:`geosense.signs.track`): ``n_particles`` positions ``(P, 2)`` local metres drawn
    from non-empty ``observations`` (landmarks ``xy (N, 2)`` m, ``ranges (N,)`` m), and the
    index ``(P,)`` of the observation each was proposed from (pass it as ``own`` to
    :func:`observation_log_likelihood`)."""
    cfg = config or SignConfig()
    obs = [o for o in observations if len(o)]
    if not obs:
        raise ValueError("propose_particles needs at least one observation with candidates")
    pb = _problem(obs, np.asarray(xy, np.float64), np.asarray(ranges, np.float64), cfg)
    prop = _propose(pb, n_particles, math.radians(cfg.compass_sigma_deg), rng)
    return prop.x, prop.own


def observation_log_likelihood(
    observations: Sequence[Observation],
    xy: NDArray[np.float64],
    ranges: NDArray[np.float64],
    x: NDArray[np.float64],
    config: SignConfig | None = None,
    *,
    own: NDArray[np.intp] | None = None,
    sight: SightModel | None = None,
) -> NDArray[np.float64]:
    """``(P,)`` log likelihood of non-empty ``observations`` at given particles ``x (P, 2)``
    (local metres): the product of eq. 5's mixture terms with the outlier mixing (``eps``),
    **without** the trimmed estimator (the floor is relative to a freshly proposed set), plus
    the inside-a-building prior (and blocked views with ``config.line_of_sight``) when
    ``sight`` is given and the config asks for it. ``own (P,)``: leave each particle's
    proposing observation out (:func:`propose_particles`). No GPS prior: the caller adds it."""
    cfg = config or SignConfig()
    obs = [o for o in observations if len(o)]
    if not obs:
        raise ValueError("observation_log_likelihood needs an observation with candidates")
    pb = _problem(obs, np.asarray(xy, np.float64), np.asarray(ranges, np.float64), cfg)
    lik = _Likelihood(
        problem=pb,
        sigma=math.radians(cfg.compass_sigma_deg),
        floor=np.full(len(obs), -np.inf),
        sight=sight if (cfg.line_of_sight or cfg.avoid_buildings) else None,
        gps=None,
    )
    logw, _ = _weigh(np.asarray(x, np.float64), own, lik)
    return logw

"""Importance-sampling pose estimation (paper 1, section III-B, eq. 1-5).

Given observations ``z_1..z_n`` (a bearing ``beta_i`` and a set of candidate landmarks ``a_i``
each), the belief ``p(x | z_1:n, m) ~ prod_i p(z_i | x, m)`` (eq. 1) is multi-modal, one mode per
combination of data associations. It is approximated by weighted samples:

* **Proposal** (eq. 3): for each particle, an observation ``z_i`` chosen uniformly at random, a
  landmark ``l`` from its association set (by the mixture weights), a distance
  ``d ~ U(0, range_l)`` and the bearing with compass noise ``b ~ N(beta_i, sigma)``; the particle
  stands at ``x = l - d * (sin b, cos b)``.
* **Weight** (eq. 4-5): the product over the *other* observations of their mixture likelihood
  ``p(z_j | x) = sum_a w_a U(|l_a - x|; 0, range_a) N(beta_j; bearing(x -> l_a), sigma^2)``,
  in log space, vectorized over particles x observations x candidates. The paper's mixture
  weights are uniform, ``w_a = 1 / |a_j|``; ``mixture="probability"`` uses ``p(t | l)``.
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
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from geosense.signs.association import Observation
from geosense.signs.config import SignConfig

__all__ = [
    "Association",
    "Estimate",
    "FilterResult",
    "Hypothesis",
    "Mode",
    "estimate_pose",
    "weighted_quantile",
]

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


class SightModel(Protocol):
    """What the filter needs from a building model (see :mod:`geosense.signs.sight`)."""

    def inside(self, xy: NDArray[np.float64]) -> NDArray[np.bool_]: ...

    def blocked(
        self, a: NDArray[np.float64], b: NDArray[np.float64], landmarks: NDArray[np.intp]
    ) -> NDArray[np.bool_]: ...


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


@dataclass(frozen=True)
class Hypothesis:
    """A ranked location hypothesis (one data-association mode)."""

    lat: float
    lon: float
    probability: float
    radius_m: float
    landmarks: tuple[str | None, ...]
    """OSM id of the landmark each observation is associated with (None: unexplained)."""
    names: tuple[str | None, ...]
    mean_weight: float = 0.0
    n_particles: int = 0

    def to_json(self) -> dict[str, Any]:
        return {
            "lat": self.lat,
            "lon": self.lon,
            "probability": self.probability,
            "radius_m": self.radius_m,
            "landmarks": [x for x in self.landmarks if x is not None],
            "per_observation": list(self.landmarks),
            "mean_weight": self.mean_weight,
            "n_particles": self.n_particles,
        }


@dataclass(frozen=True)
class Association:
    """What one input reading became."""

    text: str
    cleaned: str
    bearing_deg: float
    status: str
    """``matched``, ``unexplained`` (candidates, but not in the estimate's mode), ``no candidate``
    or the reason it was dropped by the word filters."""
    landmark_id: str | None = None
    name: str | None = None
    probability: float = 0.0
    lat: float | None = None
    lon: float | None = None
    n_candidates: int = 0

    def to_json(self) -> dict[str, Any]:
        return {
            "text": self.text,
            "cleaned": self.cleaned,
            "bearing_deg": self.bearing_deg,
            "status": self.status,
            "landmark_id": self.landmark_id,
            "name": self.name,
            "probability": self.probability,
            "n_candidates": self.n_candidates,
        }


@dataclass(frozen=True)
class Estimate:
    """Where the observer stands: the result of :func:`geosense.locate_signs`.

    ``status`` is ``"ok"`` or ``"unknown"`` (then ``reason`` says why, e.g. ``"not enough
    data"``, ``detail`` gives the numbers, and ``lat``, ``lon``, ``radius_m`` are None).
    """

    status: str
    reason: str | None = None
    detail: str | None = None
    lat: float | None = None
    lon: float | None = None
    radius_m: float | None = None
    xy: NDArray[np.float64] | None = field(default=None, repr=False)
    hypotheses: tuple[Hypothesis, ...] = ()
    associations: tuple[Association, ...] = ()
    observations: tuple[Observation, ...] = field(default=(), repr=False)
    result: FilterResult | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def to_json(self) -> dict[str, Any]:
        """The ``--json`` document (see the issue / DESIGN.md section 4)."""
        return {
            "status": self.status,
            "reason": self.reason,
            "detail": self.detail,
            "lat": self.lat,
            "lon": self.lon,
            "radius_m": self.radius_m,
            "hypotheses": [h.to_json() for h in self.hypotheses],
            "associations": [a.to_json() for a in self.associations],
        }

    def to_geojson(self) -> dict[str, Any]:
        """A FeatureCollection: the estimate, the hypotheses and the matched landmarks."""
        feats: list[dict[str, Any]] = []
        if self.ok and self.lat is not None and self.lon is not None:
            feats.append(
                _point(
                    self.lon,
                    self.lat,
                    role="estimate",
                    status=self.status,
                    radius_m=self.radius_m,
                )
            )
        else:
            feats.append(
                {
                    "type": "Feature",
                    "geometry": None,
                    "properties": {
                        "role": "estimate",
                        "status": self.status,
                        "reason": self.reason,
                    },
                }
            )
        for rank, h in enumerate(self.hypotheses):
            feats.append(
                _point(
                    h.lon,
                    h.lat,
                    role="hypothesis",
                    rank=rank,
                    probability=h.probability,
                    radius_m=h.radius_m,
                    landmarks=[x for x in h.landmarks if x is not None],
                )
            )
        for a in self.associations:
            if a.status == "matched" and a.lat is not None and a.lon is not None:
                feats.append(
                    _point(
                        a.lon,
                        a.lat,
                        role="landmark",
                        id=a.landmark_id,
                        name=a.name,
                        text=a.text,
                        bearing_deg=a.bearing_deg,
                        probability=a.probability,
                    )
                )
        return {"type": "FeatureCollection", "features": feats}


def _point(lon: float, lat: float, **props: Any) -> dict[str, Any]:
    return {
        "type": "Feature",
        "geometry": {"type": "Point", "coordinates": [lon, lat]},
        "properties": props,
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


@dataclass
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


def _problem(
    obs: Sequence[Observation],
    xy: NDArray[np.float64],
    ranges: NDArray[np.float64],
    cfg: SignConfig,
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
    )


def _terms(
    x: NDArray[np.float64], pb: _Problem, sigma: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(P, n, K)`` log of ``w_a U(d; 0, range_a) N(beta; predicted, sigma)`` per candidate,
    and the bearing residuals (radians)."""
    v = pb.lxy[None, :, :, :] - x[:, None, None, :]
    dist = np.hypot(v[..., 0], v[..., 1])
    pred = np.arctan2(v[..., 0], v[..., 1])
    db = np.mod(pb.beta[None, :, None] - pred + math.pi, 2.0 * math.pi) - math.pi
    t = pb.logw[None] - np.log(pb.rng_m)[None] - 0.5 * (db / sigma) ** 2 - _LOG_SQRT_2PI
    t -= math.log(sigma)
    t = np.where(dist <= pb.rng_m[None], t, -np.inf)
    return t, db


def _apply_sight(
    t: NDArray[np.float64],
    db: NDArray[np.float64],
    x: NDArray[np.float64],
    rows: NDArray[np.intp],
    pb: _Problem,
    sigma: float,
    sight: SightModel,
) -> None:
    """Penalize, in place, the terms of particles ``rows`` whose line of sight is blocked."""
    sub = t[rows]
    active = np.isfinite(sub) & (np.abs(db[rows]) < 3.0 * sigma)
    p_i, o_i, k_i = np.nonzero(active)
    if len(p_i):
        hit = sight.blocked(x[rows[p_i]], pb.lxy[o_i, k_i], pb.cand[o_i, k_i])
        sub[p_i[hit], o_i[hit], k_i[hit]] += math.log(_BLOCKED_FACTOR)
        t[rows] = sub


_IMPORTANT_LOG = 14.0
"""Particles whose log weight is more than this below the best are negligible (e^-14 ~ 1e-6)
and skip the line-of-sight test (a penalty could only lower them further)."""


_BLOCKED_FACTOR = 0.02
"""Likelihood factor of an association whose line of sight crosses a building (not 0: the map's
footprints and sign positions are approximate)."""
_INSIDE_FACTOR = 0.02
"""Weight factor of a particle that stands inside a building."""


def _factors(
    t: NDArray[np.float64], pb: _Problem, floor: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """Per-observation log likelihood factors ``(P, n)`` and the best-explaining candidate slot
    per observation (``-1`` when no candidate explains it better than an outlier would).

    ``p(z | x) = (1 - eps) * mixture + eps * u0`` (``u0``: density of a random observation;
    ``eps = 0`` in the paper), then raised to the trim floor."""
    raw = _logsumexp(t, axis=2)
    best_k = np.argmax(t, axis=2)
    best_t = np.take_along_axis(t, best_k[..., None], axis=2)[..., 0]
    eps = pb.eps[None, :]
    with np.errstate(divide="ignore"):
        log_keep = np.log1p(-np.minimum(eps, 1.0 - 1e-12))
        log_out = np.log(eps) + pb.log_u0[None, :]
    mixed = np.where(eps > 0, np.logaddexp(log_keep + raw, log_out), raw)
    lf = floor[None, :]
    fac = np.maximum(mixed, lf)
    explained = (best_t >= lf) & (log_keep + best_t >= log_out)
    slot = np.where(explained, best_k, -1)
    return fac, slot


def _floors(
    t: NDArray[np.float64],
    own: NDArray[np.intp] | None,
    pct: float,
    log_u0: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Trim floor per observation: the ``pct`` percentile of its positive likelihood values over
    the particles it did not propose (``-inf``: no trimming)."""
    raw = _logsumexp(t, axis=2)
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
    gps_xy, gps_accuracy_m:
        Optional GPS prior (used when ``config.use_gps``).
    sight:
        Optional building model (used when ``config.line_of_sight``).
    """
    cfg = config or SignConfig()
    obs = [o for o in observations if len(o)]
    if not obs:
        raise ValueError("estimate_pose needs at least one observation with candidates")
    pb = _problem(obs, np.asarray(xy, np.float64), np.asarray(ranges, np.float64), cfg)
    sight = sight if (cfg.line_of_sight or cfg.avoid_buildings) else None
    use_gps = cfg.use_gps and gps_xy is not None and gps_accuracy_m is not None
    sigma = math.radians(cfg.compass_sigma_deg)
    n = len(obs)
    p = cfg.n_particles

    # ---- proposal (eq. 3): one observation at random, a landmark of it, distance, bearing
    own = rng.integers(0, n, size=p)
    u = rng.random(p)
    k = np.minimum((u[:, None] > pb.cum[own]).sum(axis=1), pb.valid[own].sum(axis=1) - 1)
    lm_xy = pb.lxy[own, k]
    d = rng.random(p) * pb.rng_m[own, k]
    b = pb.beta[own] + rng.normal(0.0, sigma, size=p)
    x = lm_xy - d[:, None] * np.stack([np.sin(b), np.cos(b)], axis=1)

    # ---- weights (eq. 4-5), trimmed, in log space
    t, db = _terms(x, pb, sigma)
    floor = _floors(t, own, cfg.trim_percentile, pb.log_u0)
    gps_use = gps_xy if use_gps else None
    logw, slot = _weigh(t, db, x, own, pb, sigma, floor, sight, gps_use, gps_accuracy_m)
    w = _normalize(logw)

    keys = np.where(slot >= 0, pb.cand[np.arange(n)[None, :], np.maximum(slot, 0)], -1)
    keys[np.arange(p), own] = pb.cand[own, k]
    gr = _modes(keys, x, w)
    order = _rank(gr, p, cfg)
    g0 = int(order[0])
    est_xy = gr.xy[g0]
    sel = gr.inv == g0
    mode_x, mode_w = x[sel], w[sel]
    if cfg.refine:
        est_xy, mode_x, mode_w = _refine(
            gr.keys[g0],
            mode_x,
            mode_w,
            pb,
            sigma,
            floor,
            sight,
            rng,
            cfg,
            gps_xy if use_gps else None,
            gps_accuracy_m,
        )
    radius = _radius(mode_x, mode_w, est_xy, cfg)

    # hypotheses: the ranked modes, each absorbing the lower-ranked modes that are the same
    # association with fewer observations explained (-1 where it has a landmark)
    kept: list[int] = []
    mass: dict[int, float] = {}
    labels = np.full(p, -1, dtype=np.intp)
    home_of = np.full(len(gr.sums), -1, dtype=np.intp)
    pos = 0
    while pos < len(order) and len(kept) < cfg.max_hypotheses:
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
    for h in kept:
        mass[h] = float(gr.sums[home_of == h].sum())
    rank_of = {h: r for r, h in enumerate(kept)}
    grp_rank = np.asarray([rank_of.get(int(h), -1) for h in home_of], dtype=np.intp)
    labels = grp_rank[gr.inv]
    modes = []
    for rank, g in enumerate(kept):
        gsel = gr.inv == g
        m_xy = est_xy if rank == 0 else gr.xy[g]
        r = radius if rank == 0 else _radius(x[gsel], w[gsel], m_xy, cfg)
        modes.append(
            Mode(
                landmarks=tuple(int(v) for v in gr.keys[g]),
                xy=np.asarray(m_xy, np.float64),
                probability=mass[g],
                mean_weight=float(gr.sums[g] / gr.counts[g] * p),
                n_particles=int(gr.counts[g]),
                radius_m=r,
            )
        )
    # posterior probability of each observation's association in the best mode
    best_key = gr.keys[g0]
    assoc = ((keys == best_key[None, :]) * w[:, None]).sum(axis=0)
    return FilterResult(
        xy=np.asarray(est_xy, np.float64),
        radius_m=radius,
        modes=tuple(modes),
        assoc_prob=assoc,
        particles=x,
        weights=w,
        labels=labels,
    )


def _weigh(
    t: NDArray[np.float64],
    db: NDArray[np.float64],
    x: NDArray[np.float64],
    own: NDArray[np.intp] | None,
    pb: _Problem,
    sigma: float,
    floor: NDArray[np.float64],
    sight: SightModel | None,
    gps_xy: NDArray[np.float64] | None,
    gps_accuracy_m: float | None,
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """Log weights ``(P,)`` and best-candidate slots ``(P, n)``; ``own`` is each particle's
    proposing observation (excluded from its weight), None to use all observations."""
    p = len(x)
    fac, slot = _factors(t, pb, floor)
    if own is not None:
        fac[np.arange(p), own] = 0.0  # the proposing observation is not in its own weight
    logw = fac.sum(axis=1)
    if gps_xy is not None or sight is not None:
        logw = logw + _prior(x, gps_xy, gps_accuracy_m, sight)
    if sight is not None and getattr(sight, "check_views", True):
        rows = np.flatnonzero(logw >= np.max(logw) - _IMPORTANT_LOG)
        _apply_sight(t, db, x, rows, pb, sigma, sight)
        f2, s2 = _factors(t[rows], pb, floor)
        if own is not None:
            f2[np.arange(len(rows)), own[rows]] = 0.0
        logw[rows] = f2.sum(axis=1) + _prior(x[rows], gps_xy, gps_accuracy_m, sight)
        slot[rows] = s2
    return logw, slot


def _normalize(logw: NDArray[np.float64]) -> NDArray[np.float64]:
    m = float(np.max(logw))
    if not math.isfinite(m):
        return np.full(len(logw), 1.0 / len(logw))
    w = np.exp(logw - m)
    return w / w.sum()


def _prior(
    x: NDArray[np.float64],
    gps_xy: NDArray[np.float64] | None,
    gps_accuracy_m: float | None,
    sight: SightModel | None,
) -> NDArray[np.float64]:
    out = np.zeros(len(x))
    if gps_xy is not None and gps_accuracy_m is not None:
        d2 = ((x - gps_xy) ** 2).sum(axis=1)
        out -= 0.5 * d2 / max(gps_accuracy_m, 1.0) ** 2
    if sight is not None:
        out += np.where(sight.inside(x), math.log(_INSIDE_FACTOR), 0.0)
    return out


def _rank(gr: _Groups, p: int, cfg: SignConfig) -> NDArray[np.intp]:
    """Group indices, best first: eligible modes (enough particles, positive weight) by
    ``mode_score``, then the rest by weight."""
    min_count = max(2, math.ceil(cfg.min_mode_fraction * p))
    ok = (gr.counts >= min_count) & (gr.sums > 0)
    score = gr.sums / gr.counts if cfg.mode_score == "mean" else gr.sums
    # lexsort: last key is primary
    return np.lexsort((-gr.sums, -np.where(ok, score, -1.0), ~ok)).astype(np.intp)


def _radius(
    x: NDArray[np.float64], w: NDArray[np.float64], center: NDArray[np.float64], cfg: SignConfig
) -> float:
    if not len(x):
        return float("nan")
    d = np.hypot(*(x - center).T)
    return weighted_quantile(d, w, cfg.radius_quantile)


def _refine(
    key: NDArray[np.intp],
    mode_x: NDArray[np.float64],
    mode_w: NDArray[np.float64],
    pb: _Problem,
    sigma: float,
    floor: NDArray[np.float64],
    sight: SightModel | None,
    rng: np.random.Generator,
    cfg: SignConfig,
    gps_xy: NDArray[np.float64] | None,
    gps_accuracy_m: float | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """One more importance-sampling round inside the chosen mode: Gaussian proposal fitted to
    the mode's particles (inflated), weights = all observations' likelihoods / proposal."""
    s = mode_w.sum()
    wn = mode_w / s if s > 0 else np.full(len(mode_w), 1.0 / len(mode_w))
    mu = (mode_x * wn[:, None]).sum(0)
    dx = mode_x - mu
    cov = (dx * wn[:, None]).T @ dx
    cov = 4.0 * cov + np.eye(2) * 1.0  # inflate x2 in std, at least 1 m
    m = max(200, cfg.n_particles // 2)
    try:
        chol = np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        return mu, mode_x, mode_w
    z = rng.standard_normal((m, 2))
    x = mu + z @ chol.T
    log_q = -0.5 * (z**2).sum(1) - math.log(2 * math.pi) - math.log(np.linalg.det(chol))
    t, db = _terms(x, pb, sigma)
    logw, slot = _weigh(t, db, x, None, pb, sigma, floor, sight, gps_xy, gps_accuracy_m)
    n = len(key)
    lab = np.where(slot >= 0, pb.cand[np.arange(n)[None, :], np.maximum(slot, 0)], -1)
    logw = logw - log_q
    same = np.all(lab == key[None, :], axis=1)
    if same.sum() < 10:
        return mu, mode_x, mode_w
    w = _normalize(np.where(same, logw, -np.inf))
    est = (x * w[:, None]).sum(0)
    return est, x[same], w[same]

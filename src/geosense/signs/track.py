"""Tracking across poses (paper 1's future work, section VII): a particle filter over a walk.

The single-pose filter (:mod:`geosense.signs.particles`) forgets everything between poses; a
walker's phone also measures how far and where it walked between them (pedometer and compass,
:mod:`geosense.signs.walk_file`). :func:`track_signs` keeps one particle set along the walk:

* **State** per particle: position ``x (P, 2)`` m, the pedometer's scale error ``s (P,)``
  (measured length = true length x (1 + s)) and the compass course bias ``b (P,)`` deg, the
  two per-walk errors of the phone's odometry, estimated along the walk.
* **Motion model** for a leg measured as ``(distance_m, heading_deg)``: ``b += N(0, drift)``;
  course ``= heading_deg - b + N(0, noise)``; length ``= distance_m / (1 + s) x (1 +
  N(0, count_sigma))``; plus an isotropic ``N(0, position_sigma_m)`` per leg (the stops are
  not on one straight line with the walked path). The sigmas come from the walk's own sensor
  model (``odometry_model``, :mod:`geosense.sim.sensors`) or the config, all inflated by
  ``noise_inflation``; the priors are ``s ~ N(0, scale_sigma)``, ``b ~ N(0, bias_sigma_deg)``.
* **Measurement**: the single-pose likelihood of the step's observations (words cleaned and
  associated exactly as ``signs locate`` does: :func:`~geosense.signs.words.clean_readings`,
  :func:`~geosense.signs.association.associate`,
  :func:`~geosense.signs.association.prune_cooccurrence`), through
  :func:`~geosense.signs.particles.observation_log_likelihood` (eq. 5 with outlier mixing and
  the inside-a-building prior), times the step's GPS fix when ``use_gps``. A step whose words
  match no landmark is predicted only.
* **Initialization** (``init_rule="confident"``) at the first step whose single-pose answer
  (:func:`~geosense.signs.locate.locate_signs` on that step, with its GPS fix) is ``"ok"`` and
  rests on two texts read in full (``init_min_match``) within reading range of it, a GPS fix
  counting as one: every particle drawn from the observations' proposal (eq. 3) and weighed
  by the other observations, as a single pose, then by what the steps before it read (their
  words and GPS fixes, on each particle's walked-back past). After that, one readable sign
  per step is useful: the odometry says where to look for it. (The first rule,
  ``init_rule="texts"``: two distinct matched texts, or one and a GPS fix; it started on
  stray words, "24" and "COFFEE", 300 m off.)
* **Kidnapped-walker recovery**: at each later step where the start rule would start (with
  ``init_rule="texts"``: each step with matched words) a share ``recovery_share`` of the
  particles (picked at random) is re-drawn from the step's proposal;
  the set is then a mixture of the tracked particles (prior mass ``1 - kidnap_prob``) and the
  re-drawn ones (``kidnap_prob``), and the two masses are updated by their mean (untempered)
  likelihood: when the tracked belief cannot explain what is read and the proposal can (two
  consistent signs make a ~10^4 likelihood ratio), the re-drawn particles take over; one
  stray word (~10^2) does not move it.
* **Resampling**: systematic (:func:`systematic_resample`), when the effective sample size
  falls below ``ess_threshold`` x P.
* **Smoothing** (``smooth``, on): ``signs track`` reads the whole walk, so each pose is
  reported from the particles' ancestral paths (positions carried through every resampling)
  weighed at the last step; the steps before initialization are walked back from it along the
  reversed legs; a re-drawn (recovery) particle has no past, so a step where less than half of
  the final mass has one keeps its forward estimate. The forward filter's estimates stay in
  :attr:`Track.filtered`.
* **Estimate** per pose: the densest cluster of the weighted particles (a 3x3-cell grid peak,
  refined by mean shift in a ``mode_window_m`` window); ``radius_m`` is the ``radius_quantile``
  weighted quantile of *all* particles' distances from it (so a split belief has a large
  radius), combined in quadrature with ``radius_floor_m`` (the map's own error).
  ``status "ok"`` when ``radius_m <= max_radius_m`` (and ``min_matched`` observations were
  matched since initialization), else ``"unknown"`` with reason ``"uncertain"``;
  ``"ambiguous"`` (reason ``"two places explain the walk"``) when a second place more than
  ``sign.ambiguous_separation_m`` away holds ``sign.ambiguous_ratio`` of the best cluster's
  mass (:func:`split_belief`). Before the start: the step's single-pose answer when it is
  ``"ambiguous"``, else ``"unknown"``, reason ``"no sign read yet"`` or ``"no confident start
  yet"``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np
from numpy.typing import NDArray

from geosense import config as _config
from geosense.errors import InputError
from geosense.signs.association import MatchIndex, Observation, associate, prune_cooccurrence
from geosense.signs.config import SignConfig
from geosense.signs.observations import ObservationSet
from geosense.signs.particles import (
    GpsPrior,
    observation_log_likelihood,
    propose_particles,
    weighted_quantile,
)
from geosense.signs.walk_file import Leg, WalkInput, WalkStep, load_walk, parse_walk
from geosense.signs.words import clean_readings

if TYPE_CHECKING:
    from geosense.maps import LandmarkMap
    from geosense.signs.particles import SightModel
    from geosense.signs.results import Estimate

__all__ = [
    "MotionModel",
    "Track",
    "TrackConfig",
    "TrackedPose",
    "effective_sample_size",
    "motion_model_of",
    "predict",
    "split_belief",
    "systematic_resample",
    "track_signs",
]

NO_SIGN_YET = "no sign read yet"
UNCERTAIN = "uncertain"
SPLIT = "two places explain the walk"
NOT_STARTED = "no confident start yet"
AMBIGUOUS = "ambiguous"


# --------------------------------------------------------------------------------- config
@dataclass(frozen=True)
class TrackConfig:
    """Settings of :func:`track_signs` (see the module docstring for the model).

    Attributes
    ----------
    n_particles : particles of the tracked set [2000].
    sensor_model : ``"walk"`` [default]: the odometry sigmas of the walk file's
        ``odometry_model`` when it states them (else the fields below); ``"config"``: always
        the fields below.
    scale_sigma : prior sigma of the pedometer scale error [0.10] (the simulator's largest
        scale error, :class:`~geosense.sim.sensors.PedometerModel`).
    count_sigma : relative step-count noise per leg [0.02].
    bias_sigma_deg : prior sigma of the compass course bias [5] deg.
    drift_sigma_deg : random-walk drift of the bias per leg [1.5] deg.
    noise_sigma_deg : white course noise per leg [4] deg.
    position_sigma_m : isotropic position noise per leg [0.5] m.
    noise_inflation : the per-leg sigmas above (count, drift, noise, position) are multiplied
        by this [1.5] (a particle filter needs more process noise than the sensor's own, and
        the model is only approximate); the priors of the scale and the bias are not.
    ess_threshold : resample when the effective sample size is below this share of the
        particles [0.5].
    recovery_share : share of the particles re-drawn from the proposal of each step where the
        start rule (``init_rule``) would start [0.05]: a jump is a new start ("100" read twice,
        matched 1.1 km away, moved the forward estimate there on a Munich walk when every step
        with a matched word could re-draw).
    kidnap_prob : prior probability, at each such step, that the walker is not where the
        tracked belief says (the re-drawn particles' prior mass) [0.001].
    use_gps : weigh the particles by each step's GPS fix and gate the candidates by it, as
        ``signs locate`` does with an observation file's ``gps`` [True].
    gps_inflation : the fix's Gaussian has sigma ``accuracy_m`` x this [1.5] ...
    gps_outlier_prob : ... mixed with this share [0.2] of a broad Gaussian of
        ``gps_outlier_sigma_m`` [100] m: a phone's reported accuracy is over-confident for
        multipath and wrong fixes, and a walk multiplies tens of fixes.
    likelihood_power : the step's sign likelihood is raised to this power [0.3] (< 1 tempers
        it: the same mis-mapped sign is seen from consecutive stops, its errors are not
        independent).
    min_matched : a pose is located only when the belief rests on at least this many matched
        observations since initialization [2] (``min_observations`` of a single pose).
    init_texts : with ``init_rule="texts"``, the filter starts at the first step where at
        least this many distinct texts match the map [2], or one with a GPS fix (``use_gps``).
    init_rule : when the filter starts [``"confident"``]: at the first step whose single-pose
        answer (:func:`~geosense.signs.locate.locate_signs` on the step's observations, with
        ``sign`` and the step's GPS fix when ``use_gps``) is ``"ok"``: the single-pose engine's
        own doubts (a mode resting on one independent sign, an answer far from the GPS fix, a
        second hypothesis close) keep a track from starting on two stray words ("EINGANG" and
        "107" both match something 1 km away) or on one word the GPS fix contradicts.
        And the answer must rest on ``init_texts`` distinct texts read in full (a candidate
        within its reading range of the answer with match probability ``p(t | l) >=
        init_min_match``), a GPS fix counting as one.
        ``"texts"``: the ``init_texts`` rule above (the first version; it started 280-1040 m
        off on 2 of 10 Helsinki walks, ``docs/signs.md``).
    mode_window_m : mean-shift window of the estimate [10] m.
    radius_quantile : ``radius_m`` quantile of the particles' distances [0.68].
    max_radius_m : a pose is located (``"ok"``) when its radius is at most this [25] m ...
    min_probability : ... and the particle mass within ``mode_window_m`` of it is at least
        this [0].
    radius_floor_m : added in quadrature to ``radius_m`` [6] m: the map's own error (an OSM
        node anywhere in its footprint, a sign a few metres from it), which particles weighed
        against the map cannot see. Measured: without it the truth lies inside ``radius_m``
        for 13-39 % of the located poses, with 6 m for ~70 % (``docs/signs.md``).
    smooth : report each pose from the whole walk (the particles' ancestral paths, weighed
        at the last step; steps before the first readable sign walked back from it) instead of
        the forward filter's estimate at that step [True]; the forward estimates stay in
        ``Track.filtered``.
    sign : association and likelihood settings shared with ``signs locate``
        [:class:`~geosense.signs.config.SignConfig` defaults].
    """

    CONFIG_NAME: ClassVar[str] = "track config"

    n_particles: int = 2000
    sensor_model: Literal["walk", "config"] = "walk"
    scale_sigma: float = 0.10
    count_sigma: float = 0.02
    bias_sigma_deg: float = 5.0
    drift_sigma_deg: float = 1.5
    noise_sigma_deg: float = 4.0
    position_sigma_m: float = 0.5
    noise_inflation: float = 1.5
    ess_threshold: float = 0.5
    recovery_share: float = 0.05
    kidnap_prob: float = 0.001
    use_gps: bool = True
    gps_inflation: float = 1.5
    gps_outlier_prob: float = 0.2
    gps_outlier_sigma_m: float = 100.0
    likelihood_power: float = 0.3
    min_matched: int = 2
    init_texts: int = 2
    init_rule: Literal["confident", "texts"] = "confident"
    init_min_match: float = 0.9
    mode_window_m: float = 10.0
    radius_quantile: float = 0.68
    max_radius_m: float = 25.0
    min_probability: float = 0.0
    radius_floor_m: float = 6.0
    smooth: bool = True
    sign: SignConfig = field(default_factory=SignConfig)

    def __post_init__(self) -> None:
        def bad(msg: str) -> InputError:
            return InputError(f"track config: {msg}")

        for name in (
            "scale_sigma",
            "count_sigma",
            "bias_sigma_deg",
            "drift_sigma_deg",
            "noise_sigma_deg",
            "position_sigma_m",
            "noise_inflation",
            "recovery_share",
            "kidnap_prob",
            "ess_threshold",
            "mode_window_m",
            "radius_quantile",
            "max_radius_m",
            "min_probability",
            "radius_floor_m",
            "gps_inflation",
            "gps_outlier_prob",
            "gps_outlier_sigma_m",
            "likelihood_power",
            "init_min_match",
        ):
            v = getattr(self, name)
            if not math.isfinite(v) or v < 0:
                raise bad(f"{name} must be a finite number >= 0, got {v!r}")
        if self.init_rule not in ("confident", "texts"):
            raise bad(f"init_rule must be 'confident' or 'texts', got {self.init_rule!r}")
        if self.sensor_model not in ("walk", "config"):
            raise bad(f"sensor_model must be 'walk' or 'config', got {self.sensor_model!r}")
        if not 10 <= self.n_particles <= 1_000_000:
            raise bad(f"n_particles must be in [10, 1000000], got {self.n_particles}")
        if self.scale_sigma >= 0.5:
            raise bad("scale_sigma must be < 0.5")
        if self.min_matched < 1 or self.init_texts < 1:
            raise bad("min_matched and init_texts must be >= 1")
        for name in (
            "ess_threshold",
            "recovery_share",
            "kidnap_prob",
            "radius_quantile",
            "gps_outlier_prob",
            "min_probability",
            "init_min_match",
        ):
            if getattr(self, name) > 1:
                raise bad(f"{name} must be in [0, 1]")
        if self.mode_window_m <= 0 or self.max_radius_m <= 0:
            raise bad("mode_window_m and max_radius_m must be > 0")

    def replace(self, **overrides: Any) -> TrackConfig:
        """A copy with some settings changed (checked by :func:`geosense.config.load`).

        >>> TrackConfig().replace(n_particles=500).n_particles
        500
        >>> TrackConfig().replace(particles=5)
        Traceback (most recent call last):
        ...
        geosense.errors.InputError: track config: unknown settings: particles
        """
        return _config.load(TrackConfig, overrides, base=self)

    def to_dict(self) -> dict[str, Any]:
        return _config.to_dict(self)


# ---------------------------------------------------------------------------- motion
@dataclass(frozen=True)
class MotionModel:
    """The odometry noise the filter assumes (already inflated): relative step-count noise,
    prior sigmas of the scale error and the course bias, drift and white course noise per
    leg (degrees), position noise per leg (metres)."""

    scale_sigma: float
    count_sigma: float
    bias_sigma_deg: float
    drift_sigma_deg: float
    noise_sigma_deg: float
    position_sigma_m: float

    def to_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.__dict__.items()}


def _model_number(model: Mapping[str, Any], path: tuple[str, ...]) -> float | None:
    v: Any = model
    for key in path:
        if not isinstance(v, Mapping) or key not in v:
            return None
        v = v[key]
    if isinstance(v, list | tuple) and len(v) == 2:  # a range: its upper end
        v = v[1]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
        raise InputError(f"odometry_model {'.'.join(path)} must be a number >= 0, got {v!r}")
    return float(v)


def motion_model_of(walk: WalkInput, cfg: TrackConfig) -> MotionModel:
    """The motion model for ``walk``: its ``odometry_model``'s sigmas (``pedometer.scale_error``
    upper end, ``pedometer.count_sigma``, ``heading.*_sigma_deg``) where it states them and
    ``cfg.sensor_model == "walk"``, else ``cfg``'s; the per-leg sigmas inflated by
    ``cfg.noise_inflation``.

    >>> w = WalkInput(0, (), {"pedometer": {"scale_error": [0.05, 0.2]}})
    >>> round(motion_model_of(w, TrackConfig(noise_inflation=1.0)).scale_sigma, 3)
    0.2
    """
    m = walk.odometry_model if cfg.sensor_model == "walk" else None
    got: dict[str, float] = {}
    if m is not None:
        for name, path in {
            "scale_sigma": ("pedometer", "scale_error"),
            "count_sigma": ("pedometer", "count_sigma"),
            "bias_sigma_deg": ("heading", "bias_sigma_deg"),
            "drift_sigma_deg": ("heading", "drift_sigma_deg"),
            "noise_sigma_deg": ("heading", "noise_sigma_deg"),
        }.items():
            v = _model_number(m, path)
            if v is not None:
                got[name] = v
    k = cfg.noise_inflation
    return MotionModel(
        scale_sigma=min(0.45, got.get("scale_sigma", cfg.scale_sigma)),
        count_sigma=got.get("count_sigma", cfg.count_sigma) * k,
        bias_sigma_deg=got.get("bias_sigma_deg", cfg.bias_sigma_deg),
        drift_sigma_deg=got.get("drift_sigma_deg", cfg.drift_sigma_deg) * k,
        noise_sigma_deg=got.get("noise_sigma_deg", cfg.noise_sigma_deg) * k,
        position_sigma_m=cfg.position_sigma_m * k,
    )


@dataclass
class _Particles:
    """The tracked set: positions ``x (P, 2)`` m, scale errors ``s (P,)``, course biases
    ``b (P,)`` deg, normalized weights ``w (P,)``."""

    x: NDArray[np.float64]
    s: NDArray[np.float64]
    b: NDArray[np.float64]
    w: NDArray[np.float64]

    def take(self, idx: NDArray[np.intp]) -> _Particles:
        n = len(idx)
        return _Particles(
            self.x[idx].copy(), self.s[idx].copy(), self.b[idx].copy(), np.full(n, 1 / n)
        )


def predict(
    x: NDArray[np.float64],
    scale: NDArray[np.float64],
    bias_deg: NDArray[np.float64],
    leg: Leg,
    model: MotionModel,
    rng: np.random.Generator,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Move particles ``x (P, 2)`` m along a measured leg (module docstring).

    ``scale (P,)`` is each particle's pedometer scale error (kept), ``bias_deg (P,)`` its
    course bias, which drifts. Returns ``(new x (P, 2) m, new bias (P,) deg)``.

    >>> rng = np.random.default_rng(0)
    >>> m = MotionModel(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    >>> x, b = predict(np.zeros((1, 2)), np.array([0.25]), np.array([90.0]),
    ...                Leg(10.0, 90.0), m, rng)
    >>> np.round(x, 6).tolist(), b.tolist()
    ([[0.0, 8.0]], [90.0])
    """
    p = len(x)
    b = bias_deg + rng.normal(0.0, model.drift_sigma_deg, p)
    course = np.radians(leg.heading_deg - b + rng.normal(0.0, model.noise_sigma_deg, p))
    length = leg.distance_m / (1.0 + scale) * (1.0 + rng.normal(0.0, model.count_sigma, p))
    step = np.stack([np.sin(course), np.cos(course)], axis=1) * np.maximum(length, 0.0)[:, None]
    jitter = rng.normal(0.0, model.position_sigma_m, (p, 2)) if model.position_sigma_m else 0.0
    return x + step + jitter, b


# ---------------------------------------------------------------------------- resampling
def effective_sample_size(w: NDArray[np.float64]) -> float:
    """``1 / sum(w^2)`` of normalized weights ``w (P,)``.

    >>> effective_sample_size(np.full(4, 0.25)), effective_sample_size(np.array([1.0, 0, 0]))
    (4.0, 1.0)
    """
    return float(1.0 / np.sum(np.square(w)))


def systematic_resample(w: NDArray[np.float64], rng: np.random.Generator) -> NDArray[np.intp]:
    """Systematic resampling: ``(P,)`` indices into normalized weights ``w (P,)``; one uniform
    offset, ``P`` evenly spaced pointers, so index ``i`` appears ``floor`` or ``ceil`` of
    ``P w_i`` times.

    >>> systematic_resample(np.array([0.5, 0.0, 0.25, 0.25]), np.random.default_rng(0)).tolist()
    [0, 0, 2, 3]
    """
    p = len(w)
    pos = (rng.random() + np.arange(p)) / p
    cum = np.cumsum(w)
    cum[-1] = 1.0
    return np.minimum(np.searchsorted(cum, pos, side="right"), p - 1).astype(np.intp)


def _normalized(logw: NDArray[np.float64]) -> NDArray[np.float64] | None:
    m = float(np.max(logw))
    if not math.isfinite(m):
        return None
    w = np.exp(logw - m)
    return w / w.sum()


# ------------------------------------------------------------------------------ results
@dataclass(frozen=True)
class TrackedPose:
    """The estimate at one step of a walk.

    ``status`` ``"ok"``, ``"ambiguous"`` (two places far apart explain the walk: ``lat``/
    ``lon`` the densest, ``radius_m`` from all particles; or, before the start, the step's
    single-pose answer was ambiguous: its estimate and radius) or ``"unknown"`` (``reason``:
    ``"no sign read yet"``, ``"no confident start yet"`` or ``"uncertain"``, then
    ``lat``/``lon`` are the belief's centre, or None before the start);
    ``update``: ``"init"``, ``"observed"`` (words matched), ``"predicted"`` (odometry only) or
    ``"none"`` (before initialization); ``n_readings`` words read, ``n_matched`` of them with
    a candidate landmark; ``probability`` the particle mass within the estimate's window;
    ``ess`` the effective sample size after the update, ``resampled`` whether it resampled.
    """

    step: int
    pose_id: int | None
    status: str
    reason: str | None
    lat: float | None
    lon: float | None
    radius_m: float | None
    update: str
    n_readings: int
    n_matched: int
    probability: float | None = None
    ess: float | None = None
    resampled: bool = False
    xy: NDArray[np.float64] | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def to_dict(self) -> dict[str, Any]:
        return {
            "step": self.step,
            "pose_id": self.pose_id,
            "status": self.status,
            "reason": self.reason,
            "lat": self.lat,
            "lon": self.lon,
            "radius_m": self.radius_m,
            "update": self.update,
            "n_readings": self.n_readings,
            "n_matched": self.n_matched,
            "probability": self.probability,
            "ess": self.ess,
            "resampled": self.resampled,
        }


@dataclass(frozen=True)
class Track:
    """What :func:`track_signs` returns: one :class:`TrackedPose` per step, in order."""

    walk_id: int | None
    poses: tuple[TrackedPose, ...]
    motion: MotionModel | None = None
    filtered: tuple[TrackedPose, ...] = ()
    """The forward filter's estimates (equal to ``poses`` when ``smooth`` is off)."""

    def __len__(self) -> int:
        return len(self.poses)

    @property
    def n_located(self) -> int:
        return sum(p.ok for p in self.poses)

    def to_dict(self) -> dict[str, Any]:
        """``{"walk_id", "n_steps", "n_located", "motion_model", "poses": [...]}``."""
        return {
            "walk_id": self.walk_id,
            "n_steps": len(self.poses),
            "n_located": self.n_located,
            "motion_model": None if self.motion is None else self.motion.to_dict(),
            "poses": [p.to_dict() for p in self.poses],
        }

    def to_geojson(self) -> dict[str, Any]:
        """A FeatureCollection: the track (``role: "track"``, a LineString through the located
        poses, or no geometry when fewer than two are located) and one ``role: "pose"`` Point
        per step (no geometry before any sign was read)."""
        located = [(p.lon, p.lat) for p in self.poses if p.ok]
        line: dict[str, Any] | None = (
            {"type": "LineString", "coordinates": [list(c) for c in located]}
            if len(located) >= 2
            else None
        )
        feats: list[dict[str, Any]] = [
            {
                "type": "Feature",
                "geometry": line,
                "properties": {"role": "track", "walk_id": self.walk_id, "n_located": len(located)},
            }
        ]
        for p in self.poses:
            geom = (
                {"type": "Point", "coordinates": [p.lon, p.lat]}
                if p.lat is not None and p.lon is not None
                else None
            )
            props = {
                "role": "pose",
                **{k: v for k, v in p.to_dict().items() if k not in ("lat", "lon")},
            }
            feats.append({"type": "Feature", "geometry": geom, "properties": props})
        return {"type": "FeatureCollection", "features": feats}


# ---------------------------------------------------------------------------- estimate
def _mode(
    x: NDArray[np.float64], w: NDArray[np.float64], window_m: float
) -> tuple[NDArray[np.float64], float]:
    """The densest cluster's centre ``(2,)`` and its mass: the peak of the weights summed over
    3x3 cells of ``window_m / 2``, then mean shift within ``window_m`` of it (5 rounds)."""
    cell = window_m / 2.0
    ij = np.floor(x / cell).astype(np.int64)
    ij -= ij.min(axis=0)
    width = int(ij[:, 1].max()) + 3
    code = (ij[:, 0] + 1) * width + (ij[:, 1] + 1)
    uniq, inv = np.unique(code, return_inverse=True)
    mass = np.bincount(inv.reshape(-1), weights=w, minlength=len(uniq))
    smooth = np.zeros(len(uniq))
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            nb = uniq + di * width + dj
            pos = np.clip(np.searchsorted(uniq, nb), 0, len(uniq) - 1)
            smooth += np.where(uniq[pos] == nb, mass[pos], 0.0)
    g = int(np.argmax(smooth))
    sel = inv.reshape(-1) == g
    c = (x[sel] * w[sel, None]).sum(0) / max(w[sel].sum(), 1e-300)
    share = 0.0
    for _ in range(5):
        near = np.hypot(*(x - c).T) <= window_m
        share = float(w[near].sum())
        if share <= 0:
            break
        c = (x[near] * w[near, None]).sum(0) / share
    return c, share


# ------------------------------------------------------------------------------ tracker
@dataclass(frozen=True)
class _Context:
    m: LandmarkMap
    cfg: TrackConfig
    index: MatchIndex
    ranges: NDArray[np.float64]
    sight: SightModel | None


def _evidence(ctx: _Context, obs: ObservationSet, gps: _RobustGps | None) -> list[Observation]:
    """The step's observations with candidates (cleaned, associated, co-occurrence pruned)."""
    if not obs.readings:
        return []
    cfg = ctx.cfg.sign
    clean = clean_readings(obs.readings, ctx.index.vocab, cfg)
    gxy = gps.prior.xy if gps is not None else None
    gacc = gps.prior.accuracy_m if gps is not None else None
    found = [
        associate(c, ctx.m, cfg, index=ctx.index, gps_xy=gxy, gps_accuracy_m=gacc) for c in clean
    ]
    return [o for o in prune_cooccurrence(found, ctx.m, cfg) if len(o)]


@dataclass(frozen=True)
class _RobustGps:
    """A step's GPS fix as the tracker weighs it (``TrackConfig.gps_*``)."""

    prior: GpsPrior
    sigma_m: float
    p_out: float
    out_sigma_m: float

    def log_density(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(P,)`` log density (2-D, up to a constant) at particles ``x (P, 2)`` m."""
        d2 = ((x - self.prior.xy) ** 2).sum(axis=1)
        core = (
            math.log(max(1e-12, 1 - self.p_out))
            - 2 * math.log(self.sigma_m)
            - 0.5 * d2 / self.sigma_m**2
        )
        if self.p_out <= 0:
            return core
        far = math.log(self.p_out) - 2 * math.log(self.out_sigma_m) - 0.5 * d2 / self.out_sigma_m**2
        return np.logaddexp(core, far)


def _gps(ctx: _Context, obs: ObservationSet) -> _RobustGps | None:
    if not ctx.cfg.use_gps or obs.gps is None:
        return None
    try:
        xy = ctx.m.frame.xy(obs.gps.lat, obs.gps.lon)
    except InputError:
        return None  # a fix outside the map's frame says nothing here
    c = ctx.cfg
    prior = GpsPrior(np.asarray(xy, np.float64), float(obs.gps.accuracy_m))
    sigma = max(1.0, prior.accuracy_m) * max(c.gps_inflation, 1e-3)
    return _RobustGps(prior, sigma, c.gps_outlier_prob, max(c.gps_outlier_sigma_m, 1.0))


def _init(
    ctx: _Context,
    live: Sequence[Observation],
    gps: _RobustGps | None,
    model: MotionModel,
    rng: np.random.Generator,
) -> _Particles | None:
    p = ctx.cfg.n_particles
    m = ctx.m
    x, own = propose_particles(live, m.xy, ctx.ranges, p, rng, ctx.cfg.sign)
    logw = observation_log_likelihood(
        live, m.xy, ctx.ranges, x, ctx.cfg.sign, own=own, sight=ctx.sight
    )
    logw = logw * ctx.cfg.likelihood_power
    if gps is not None:
        logw = logw + gps.log_density(x)
    w = _normalized(logw)
    if w is None:
        return None
    s = rng.normal(0.0, model.scale_sigma, p).clip(-0.45, 0.45)
    b = rng.normal(0.0, model.bias_sigma_deg, p)
    return _Particles(x, s, b, w)


def _can_start(
    ctx: _Context, step: WalkStep, live: Sequence[Observation], gps: _RobustGps | None
) -> tuple[bool, Estimate | None]:
    """Whether the filter may start at ``step`` (``TrackConfig.init_rule``), and the step's
    single-pose answer when it was asked."""
    cfg = ctx.cfg
    if not live:
        return False, None
    if cfg.init_rule == "texts":
        need = 1 if gps is not None else cfg.init_texts
        return len({o.reading.tokens for o in live}) >= need, None
    from geosense.signs.locate import locate_signs

    # the single-pose answer is a deterministic check here: its own seed, not the walk's draws
    sc = replace(cfg.sign, use_gps=cfg.use_gps and gps is not None)
    est = locate_signs(ctx.m, step.observations, rng=np.random.default_rng(0), config=sc)
    if not est.ok or est.xy is None:
        return False, est
    full = 0
    for t in {o.reading.tokens for o in live}:
        for o in live:
            if o.reading.tokens != t:
                continue
            c = o.candidates[o.probs >= cfg.init_min_match]
            if len(c) and bool(np.any(np.hypot(*(ctx.m.xy[c] - est.xy).T) <= ctx.ranges[c])):
                full += 1
                break
    return full + int(gps is not None) >= cfg.init_texts, est


def _logsumexp(a: NDArray[np.float64]) -> float:
    m = float(np.max(a)) if len(a) else -math.inf
    if not math.isfinite(m):
        return m
    return m + math.log(float(np.sum(np.exp(a - m))))


def _update(
    ctx: _Context,
    pt: _Particles,
    live: Sequence[Observation],
    gps: _RobustGps | None,
    rng: np.random.Generator,
    may_jump: bool = True,
) -> tuple[_Particles, NDArray[np.bool_]]:
    """Recovery draws (when ``may_jump``), then the weights times the step's likelihood (and
    GPS).

    With recovery, the set is a two-component mixture: the tracked particles (prior mass
    ``1 - kidnap_prob``) and the re-drawn ones (``kidnap_prob``). The components' posterior
    masses use the *untempered* likelihood (the evidence that the walker was carried off);
    within each component the weights use the tempered one. Returns the set and which
    particles ``(P,)`` were re-drawn."""
    cfg = ctx.cfg
    m = ctx.m
    p = len(pt.x)
    x, s, b = pt.x.copy(), pt.s.copy(), pt.b.copy()
    logp = np.log(np.maximum(pt.w, 1e-300))
    rec = np.zeros(p, dtype=bool)
    if live:
        n_rec = round(cfg.recovery_share * p) if may_jump else 0
        if n_rec and cfg.kidnap_prob > 0:
            idx = rng.choice(p, size=n_rec, replace=False)
            x[idx], _ = propose_particles(live, m.xy, ctx.ranges, n_rec, rng, cfg.sign)
            donor = rng.integers(0, p, size=n_rec)  # keep the odometry calibration learned
            s[idx], b[idx] = pt.s[donor], pt.b[donor]
            rec[idx] = True
        raw = observation_log_likelihood(live, m.xy, ctx.ranges, x, cfg.sign, sight=ctx.sight)
    else:
        raw = np.zeros(p)
    g = gps.log_density(x) if gps is not None else np.zeros(p)
    logl = raw * cfg.likelihood_power + g
    if not rec.any():
        w = _normalized(logp + logl)
        if w is None:  # nothing explains the step at all: keep the prediction
            w = _normalized(logp)
        assert w is not None
        return _Particles(x, s, b, w), rec
    kept = ~rec
    lp = logp[kept] - _logsumexp(logp[kept])  # the tracked component, renormalized
    ev_track = _logsumexp(lp + raw[kept] + g[kept])
    ev_rec = _logsumexp(raw[rec] + g[rec]) - math.log(int(rec.sum()))
    odds = math.log(cfg.kidnap_prob) - math.log1p(-cfg.kidnap_prob) + ev_rec - ev_track
    if not math.isfinite(odds):
        odds = -math.inf if not math.isfinite(ev_rec) else math.inf
    pi = 1.0 / (1.0 + math.exp(-odds)) if odds > -700 else 0.0
    w = np.zeros(p)
    wt = _normalized(lp + logl[kept])
    wr = _normalized(logl[rec])
    if wt is None or wr is None:  # one component explains nothing
        pi = 1.0 if wt is None else 0.0
    if wt is not None:
        w[kept] = (1.0 - pi) * wt
    if wr is not None:
        w[rec] = pi * wr
    if w.sum() <= 0:
        w = np.full(p, 1.0 / p)
    return _Particles(x, s, b, w / w.sum()), rec


def _check_rng(rng: np.random.Generator | int | None) -> np.random.Generator:
    from geosense.signs.locate import as_generator

    return as_generator(rng)


def track_signs(
    walk: WalkInput | Mapping[str, Any] | str | Path,
    landmark_map: LandmarkMap,
    config: TrackConfig | None = None,
    rng: np.random.Generator | int | None = None,
) -> Track:
    """Track a walker along a walk from the signs it reads and its odometry.

    Parameters
    ----------
    walk:
        A parsed :class:`~geosense.signs.walk_file.WalkInput`, a walk document (checked by
        :func:`~geosense.signs.walk_file.parse_walk`) or the path of a walk file.
    landmark_map:
        The landmark map.
    config:
        Tracker settings (default :class:`TrackConfig`).
    rng:
        Random generator or a non-negative seed (None: fresh entropy).

    Returns
    -------
    Track
        One :class:`TrackedPose` per step (module docstring).

    Raises
    ------
    InputError
        A malformed walk (missing steps or odometry, NaN headings, negative step lengths ...),
        a bad odometry model or seed.
    """
    cfg = config or TrackConfig()
    gen = _check_rng(rng)
    if isinstance(walk, str | Path):
        walk = load_walk(walk)
    elif not isinstance(walk, WalkInput):
        walk = parse_walk(walk)
    m = landmark_map
    model = motion_model_of(walk, cfg)
    sc = cfg.sign
    sight: SightModel | None = None
    if sc.line_of_sight or sc.avoid_buildings:
        from geosense.signs.sight import Sight, SightView

        full = Sight.for_map(m, sc.sight_cell_m)
        sight = SightView(full, check_views=sc.line_of_sight) if full is not None else None
    ranges = np.full(len(m), float(sc.range_m)) if sc.range_m is not None else np.asarray(m.range_m)
    ctx = _Context(m, cfg, MatchIndex.for_map(m), np.asarray(ranges, np.float64), sight)

    pt: _Particles | None = None
    n_seen = 0  # matched observations since initialization
    hist: list[NDArray[np.float64]] = []  # per step, positions aligned with pt (ancestry)
    before: list[tuple[list[Observation], _RobustGps | None]] = []  # steps before the start
    read_any = False  # a word matched the map before the start
    info: list[dict[str, Any]] = []
    filtered: list[TrackedPose] = []
    for k, step in enumerate(walk.steps):
        gps = _gps(ctx, step.observations)
        live = _evidence(ctx, step.observations, gps)
        row: dict[str, Any] = {
            "n_readings": len(step.observations.readings),
            "n_matched": len(live),
        }
        info.append(row)
        if pt is not None and step.odometry is not None:
            pt.x, pt.b = predict(pt.x, pt.s, pt.b, step.odometry, model, gen)
        if pt is None:
            start, est = _can_start(ctx, step, live, gps)
            pt = _init(ctx, live, gps, model, gen) if start else None
            read_any = read_any or bool(live)
            if pt is None:
                before.append((live, gps))
                row["update"] = "none"
                filtered.append(_not_started(k, step.pose_id, row, est, read_any))
                continue
            row["update"] = "init"
            hist = _backtrack(pt, walk, k, model, gen)
            pt.w = _weigh_past(ctx, pt.w, hist, before)
        else:
            # a jump is a new start: only where the start rule would start
            may_jump = cfg.init_rule == "texts" or _can_start(ctx, step, live, gps)[0]
            pt, rec = _update(ctx, pt, live, gps, gen, may_jump)
            for h in hist:  # a re-drawn particle has no past (NaN: not in the smoother there)
                h[rec] = np.nan
            row["update"] = "observed" if live else "predicted"
        n_seen += len(live)
        hist.append(pt.x.copy())
        row["ess"] = effective_sample_size(pt.w)
        row["resampled"] = row["ess"] < cfg.ess_threshold * len(pt.w)
        filtered.append(_pose(ctx, k, step.pose_id, pt.x, pt.w, row, n_seen))
        if row["resampled"]:
            idx = systematic_resample(pt.w, gen)
            pt = pt.take(idx)
            hist = [h[idx] for h in hist]
    forward = tuple(filtered)
    if not cfg.smooth or pt is None:
        return Track(walk.walk_id, forward, model, forward)
    smoothed = tuple(
        _smoothed(ctx, k, walk.steps[k].pose_id, hist[k], pt.w, info[k], n_seen, forward[k])
        for k in range(len(walk.steps))
    )
    return Track(walk.walk_id, smoothed, model, forward)


def _smoothed(
    ctx: _Context,
    k: int,
    pose_id: int | None,
    x: NDArray[np.float64],
    w: NDArray[np.float64],
    row: Mapping[str, Any],
    n_seen: int,
    forward: TrackedPose,
) -> TrackedPose:
    """The smoothed pose of step ``k``: the final weights ``w (P,)`` on the particles'
    positions ``x (P, 2)`` then (NaN: re-drawn since); the forward estimate when less than
    half of the final mass has a past there (the walker was found again later)."""
    has = np.isfinite(x[:, 0])
    if float(w[has].sum()) < 0.5:
        return forward
    return _pose(ctx, k, pose_id, x[has], w[has] / w[has].sum(), row, n_seen)


def _weigh_past(
    ctx: _Context,
    w: NDArray[np.float64],
    past: Sequence[NDArray[np.float64]],
    evidence: Sequence[tuple[Sequence[Observation], _RobustGps | None]],
) -> NDArray[np.float64]:
    """The start's weights ``w (P,)`` times what the steps before it saw (their words, too few
    to start on, tempered like every step, and their GPS fixes), evaluated on each particle's
    walked-back positions ``past[j] (P, 2)``: the walk is read as a whole, so a start at the
    last stop still uses the signs read on the way there."""
    cfg = ctx.cfg
    logw = np.log(np.maximum(w, 1e-300))
    for x, (live, gps) in zip(past, evidence, strict=True):
        if live:
            ll = observation_log_likelihood(
                live, ctx.m.xy, ctx.ranges, x, cfg.sign, sight=ctx.sight
            )
            logw = logw + cfg.likelihood_power * ll
        if gps is not None:
            logw = logw + gps.log_density(x)
    out = _normalized(logw)
    return w if out is None else out


def _backtrack(
    pt: _Particles, walk: WalkInput, k0: int, model: MotionModel, rng: np.random.Generator
) -> list[NDArray[np.float64]]:
    """Positions ``(P, 2)`` of the particles at the steps before ``k0`` (the first one with
    a readable sign): each particle walked back along the reversed legs with its own scale
    error and bias (the smoother's view of those steps)."""
    out: list[NDArray[np.float64]] = []
    x, b = pt.x, pt.b.copy()
    for j in range(k0 - 1, -1, -1):
        leg = walk.steps[j + 1].odometry
        assert leg is not None
        x, b = predict(
            x, pt.s, b, Leg(leg.distance_m, (leg.heading_deg + 180.0) % 360.0), model, rng
        )
        out.append(x)
    return out[::-1]


def _not_started(
    k: int, pose_id: int | None, row: Mapping[str, Any], est: Estimate | None, read_any: bool
) -> TrackedPose:
    """A step before the filter started: the single-pose answer when it is ``"ambiguous"``
    (located, with its radius covering the hypotheses), else ``"unknown"`` (reason ``"no
    sign read yet"`` or, once a word matched the map, ``"no confident start yet"``)."""
    n = (int(row["n_readings"]), int(row["n_matched"]))
    if est is not None and est.status == AMBIGUOUS and est.lat is not None and est.xy is not None:
        return TrackedPose(
            k, pose_id, AMBIGUOUS, est.reason, est.lat, est.lon, est.radius_m, "none", *n,
            probability=est.hypotheses[0].probability if est.hypotheses else None,
            xy=np.asarray(est.xy, np.float64),
        )  # fmt: skip
    why = NOT_STARTED if read_any else NO_SIGN_YET
    return TrackedPose(k, pose_id, "unknown", why, None, None, None, "none", *n)


def split_belief(
    x: NDArray[np.float64],
    w: NDArray[np.float64],
    centre: NDArray[np.float64],
    share: float,
    cfg: TrackConfig,
) -> bool:
    """Whether the belief ``x (P, 2)`` m, ``w (P,)`` holds a second place: the densest
    cluster of the particles farther than ``sign.ambiguous_separation_m`` from ``centre``
    ``(2,)`` holds at least ``sign.ambiguous_ratio`` of the best cluster's mass ``share``
    (the rule of a single pose's ``"ambiguous"``, :func:`~geosense.signs.locate.ambiguity`).

    >>> x = np.array([[0.0, 0.0], [1.0, 0.0], [300.0, 0.0], [301.0, 0.0]])
    >>> cfg = TrackConfig()
    >>> split_belief(x, np.full(4, 0.25), np.array([0.5, 0.0]), 0.5, cfg)
    True
    >>> split_belief(x, np.array([0.45, 0.45, 0.05, 0.05]), np.array([0.5, 0.0]), 0.9, cfg)
    False
    """
    sc = cfg.sign
    if not sc.flag_ambiguous or share <= 0:
        return False
    far = np.hypot(*(x - centre).T) > sc.ambiguous_separation_m
    if float(w[far].sum()) < sc.ambiguous_ratio * share:
        return False
    _, other = _mode(x[far], w[far], cfg.mode_window_m)
    return other >= sc.ambiguous_ratio * share


def _pose(
    ctx: _Context,
    k: int,
    pose_id: int | None,
    x: NDArray[np.float64],
    w: NDArray[np.float64],
    row: Mapping[str, Any],
    n_seen: int,
) -> TrackedPose:
    """The estimate of particles ``x (P, 2)`` with weights ``w (P,)`` at step ``k``."""
    cfg = ctx.cfg
    centre, share = _mode(x, w, cfg.mode_window_m)
    spread = weighted_quantile(np.hypot(*(x - centre).T), w, cfg.radius_quantile)
    radius = math.hypot(spread, cfg.radius_floor_m)
    lat, lon = ctx.m.frame.to_latlon(centre[0], centre[1])
    ok = radius <= cfg.max_radius_m and n_seen >= cfg.min_matched and share >= cfg.min_probability
    status, reason = ("ok", None) if ok else ("unknown", UNCERTAIN)
    if n_seen >= cfg.min_matched and split_belief(x, w, centre, share, cfg):
        status, reason = AMBIGUOUS, SPLIT
    return TrackedPose(
        step=k,
        pose_id=pose_id,
        status=status,
        reason=reason,
        lat=float(lat),
        lon=float(lon),
        radius_m=float(radius),
        update=str(row.get("update", "none")),
        n_readings=int(row["n_readings"]),
        n_matched=int(row["n_matched"]),
        probability=share,
        ess=row.get("ess"),
        resampled=bool(row.get("resampled", False)),
        xy=np.asarray(centre, np.float64),
    )

"""The sign localization pipeline: words and bearings -> :class:`Estimate`.

``readings`` (text + compass bearing + confidence, e.g. from ``OBS.json``, the paper's
low-bandwidth mode where a phone runs OCR itself and sends only words)
-> :mod:`~geosense.signs.words` (filters, map-dictionary spell correction)
-> :mod:`~geosense.signs.association` (candidates per word, co-occurrence, top n)
-> :mod:`~geosense.signs.particles` (importance sampling, modes)
-> :class:`~geosense.signs.particles.Estimate`.

"unknown" with reason ``"not enough data"`` when fewer than ``min_observations`` (2) observations
keep a candidate, or when ``n_images`` is given and text survived in fewer than half of them.

Observation file (``OBS.json``)::

    {"observations": [{"text": "Cafe Java", "bearing_deg": 132.5, "confidence": 0.93,
                       "image": 0}],
     "gps": {"lat": 48.137, "lon": 11.575, "accuracy_m": 25} | null,
     "n_images": 4}

``text`` and ``bearing_deg`` are required; ``confidence`` (default 1), ``image`` (index of the
photo the word was read in), ``gps`` and ``n_images`` are optional. Other keys are ignored.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from geosense.errors import InputError
from geosense.signs.association import MatchIndex, associate, prune_cooccurrence
from geosense.signs.config import SignConfig
from geosense.signs.particles import Association, Estimate, Hypothesis, estimate_pose
from geosense.signs.words import Reading, clean_readings

if TYPE_CHECKING:
    from geosense.maps import LandmarkMap

__all__ = [
    "GpsFix",
    "ObservationSet",
    "load_observations",
    "locate_signs",
    "parse_observations",
]

NOT_ENOUGH = "not enough data"


@dataclass(frozen=True)
class GpsFix:
    """An optional GPS prior: WGS84 degrees and a 1-sigma accuracy in metres."""

    lat: float
    lon: float
    accuracy_m: float


@dataclass(frozen=True)
class ObservationSet:
    """A parsed observation file."""

    readings: tuple[Reading, ...]
    gps: GpsFix | None = None
    n_images: int | None = None


# ---------------------------------------------------------------------------- parsing
def _number(v: Any, what: str) -> float:
    if isinstance(v, np.floating | np.integer):
        v = float(v)
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise InputError(f"{what} must be a number, got {json.dumps(v)}")
    f = float(v)
    if not math.isfinite(f):
        raise InputError(f"{what} must be a finite number, got {v}")
    return f


def _reading(o: Any, i: int) -> Reading:
    where = f"observation {i}"
    if not isinstance(o, Mapping) and hasattr(o, "text") and hasattr(o, "bearing_deg"):
        # a Reading, or any word object (e.g. geosense.signs.spotting.Word) with these fields
        o = {k: getattr(o, k, None) for k in ("text", "bearing_deg", "confidence", "image")}
    if not isinstance(o, Mapping):
        raise InputError(f"{where} must be an object with text and bearing_deg")
    for key in ("text", "bearing_deg"):
        if key not in o:
            raise InputError(f"{where}: missing field {key!r}")
    text = o["text"]
    if not isinstance(text, str):
        raise InputError(f"{where}: text must be a string")
    if o["bearing_deg"] is None:
        raise InputError(f"{where}: bearing_deg is missing (null)")
    bearing = _number(o["bearing_deg"], f"{where}: bearing_deg")
    if not 0.0 <= bearing < 360.0:
        raise InputError(f"{where}: bearing_deg must be in [0, 360), got {bearing:g}")
    conf = o.get("confidence", 1.0)
    conf = 1.0 if conf is None else _number(conf, f"{where}: confidence")
    if not 0.0 <= conf <= 1.0:
        raise InputError(f"{where}: confidence must be in [0, 1], got {conf:g}")
    image = o.get("image")
    if isinstance(image, np.integer):
        image = int(image)
    if image is not None and (isinstance(image, bool) or not isinstance(image, int) or image < 0):
        raise InputError(f"{where}: image must be a non-negative integer index")
    return Reading(text=text, bearing_deg=bearing, confidence=conf, image=image)


def _gps(g: Any) -> GpsFix | None:
    if g is None:
        return None
    if isinstance(g, GpsFix):
        return g
    if not isinstance(g, Mapping):
        raise InputError("gps must be null or an object with lat, lon, accuracy_m")
    for key in ("lat", "lon", "accuracy_m"):
        if key not in g:
            raise InputError(f"gps: missing field {key!r}")
    lat, lon = _number(g["lat"], "gps: lat"), _number(g["lon"], "gps: lon")
    acc = _number(g["accuracy_m"], "gps: accuracy_m")
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise InputError(f"gps: lat/lon out of range: {lat:g}, {lon:g}")
    if acc <= 0:
        raise InputError(f"gps: accuracy_m must be > 0, got {acc:g}")
    return GpsFix(lat, lon, acc)


def parse_observations(doc: Any) -> ObservationSet:
    """Validate an observation document (the parsed ``OBS.json``).

    >>> s = parse_observations({"observations": [{"text": "Cafe Java", "bearing_deg": 132.5}]})
    >>> s.readings[0]
    Reading(text='Cafe Java', bearing_deg=132.5, confidence=1.0, image=None)
    >>> parse_observations({"observations": [{"text": "x", "bearing_deg": 400}]})
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: observation 0: bearing_deg must be in [0, 360), got 400
    """
    if not isinstance(doc, Mapping):
        raise InputError('observation file must be a JSON object with an "observations" list')
    if "observations" not in doc:
        raise InputError('observation file: missing field "observations"')
    obs = doc["observations"]
    if not isinstance(obs, list):
        raise InputError('"observations" must be a list')
    if not obs:
        raise InputError("observation list is empty: nothing to localize from")
    readings = tuple(_reading(o, i) for i, o in enumerate(obs))
    n_images = doc.get("n_images")
    if n_images is not None:
        if isinstance(n_images, bool) or not isinstance(n_images, int) or n_images < 1:
            raise InputError("n_images must be a positive integer")
        for i, r in enumerate(readings):
            if r.image is None:
                raise InputError(f"observation {i}: image index required when n_images is given")
            if r.image >= n_images:
                raise InputError(f"observation {i}: image {r.image} >= n_images {n_images}")
    return ObservationSet(readings, _gps(doc.get("gps")), n_images)


def load_observations(path: str | Path) -> ObservationSet:
    """Read and validate an ``OBS.json`` file (``-`` is not special; pass a path)."""
    path = Path(path)
    try:
        raw = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"observation file not found: {path}") from None
    except IsADirectoryError:
        raise InputError(f"observation file is a folder: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read observation file {path}: {exc}") from None
    try:
        doc = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path.name} is not valid JSON: {exc.msg} (line {exc.lineno})") from None
    return parse_observations(doc)


# ---------------------------------------------------------------------------- pipeline
def locate_signs(
    map: LandmarkMap,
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
    map:
        The landmark map.
    observations:
        An :class:`ObservationSet`, or readings (:class:`~geosense.signs.words.Reading` or
        dicts with ``text``, ``bearing_deg`` and optional ``confidence``, ``image``).
    rng:
        Random generator or seed (None: fresh entropy).
    config:
        Engine settings (default :class:`~geosense.signs.config.SignConfig`).
    gps, n_images:
        Optional GPS prior and number of images taken (override the set's own).

    Raises
    ------
    InputError
        Malformed observations (missing fields, NaN or out-of-range bearings, empty list).
    """
    cfg = config or SignConfig()
    if isinstance(observations, ObservationSet):
        obs_set = observations
    else:
        items = list(observations)
        if not items:
            raise InputError("observation list is empty: nothing to localize from")
        obs_set = parse_observations({"observations": items, "n_images": n_images})
    gps_fix = _gps(gps) if gps is not None else obs_set.gps
    n_img = n_images if n_images is not None else obs_set.n_images
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    return _run(map, obs_set.readings, gen, cfg, gps_fix, n_img)


def _run(
    m: LandmarkMap,
    readings: Sequence[Reading],
    rng: np.random.Generator,
    cfg: SignConfig,
    gps: GpsFix | None,
    n_images: int | None,
) -> Estimate:
    index = MatchIndex.for_map(m)
    clean = clean_readings(readings, index.vocab, cfg)

    gps_xy = gps_acc = None
    if gps is not None and cfg.use_gps:
        try:
            gps_xy = m.frame.xy(gps.lat, gps.lon)
        except InputError:
            return _unknown(clean, (), "gps outside the map", "the GPS fix is outside the map")
        gps_acc = gps.accuracy_m

    obs = [associate(c, m, cfg, index=index, gps_xy=gps_xy, gps_accuracy_m=gps_acc) for c in clean]
    obs = prune_cooccurrence(obs, m, cfg)

    if n_images is not None:
        with_text = {c.reading.image for c in clean if not c.dropped}
        if len(with_text) < cfg.min_text_image_fraction * n_images:
            detail = f"text found in {len(with_text)} of {n_images} images"
            return _unknown(clean, obs, NOT_ENOUGH, detail)
    live = [i for i, o in enumerate(obs) if len(o)]
    if len(live) < cfg.min_observations:
        detail = f"{len(live)} observation(s) matched the map, {cfg.min_observations} needed"
        return _unknown(clean, obs, NOT_ENOUGH, detail)

    sight = None
    if cfg.line_of_sight or cfg.avoid_buildings:
        from geosense.signs.sight import Sight, SightView

        full = Sight.for_map(m, cfg.sight_cell_m)
        sight = SightView(full, check_views=cfg.line_of_sight) if full is not None else None
    ranges = (
        np.full(len(m), float(cfg.range_m)) if cfg.range_m is not None else np.asarray(m.range_m)
    )
    res = estimate_pose(
        [obs[i] for i in live],
        m.xy,
        ranges,
        rng,
        cfg,
        gps_xy=gps_xy,
        gps_accuracy_m=gps_acc,
        sight=sight,
    )
    pts = np.asarray([res.xy, *(md.xy for md in res.modes)], dtype=np.float64)
    lats, lons = m.frame.to_latlon(pts[:, 0], pts[:, 1])
    lat, lon = lats[0], lons[0]

    hyps = []
    for h, md in enumerate(res.modes, start=1):
        hyps.append(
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
        )
    best = res.modes[0].landmarks
    assoc_of = {i: (best[j], float(res.assoc_prob[j])) for j, i in enumerate(live)}
    assocs = []
    for i, c in enumerate(clean):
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
                    n_candidates=len(obs[i]),
                )
            )
        else:
            assocs.append(_assoc_unmatched(c, obs[i] if i < len(obs) else None))
    return Estimate(
        status="ok",
        reason=None,
        lat=float(lat),
        lon=float(lon),
        radius_m=float(res.radius_m),
        xy=res.xy,
        hypotheses=tuple(hyps),
        associations=tuple(assocs),
        observations=tuple(obs),
        result=res,
    )


def _assoc_unmatched(c: Any, o: Any) -> Association:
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
    )


def _unknown(clean: Sequence[Any], obs: Sequence[Any], reason: str, detail: str) -> Estimate:
    assocs = tuple(
        _assoc_unmatched(c, obs[i] if i < len(obs) else None) for i, c in enumerate(clean)
    )
    return Estimate(
        status="unknown",
        reason=reason,
        detail=detail,
        associations=assocs,
        observations=tuple(obs),
    )


def locate_images(map: LandmarkMap, images: Sequence[Any], headings_deg: Any = None, **kwargs: Any):
    """Photos + headings -> text spotting -> :func:`locate_signs`; see
    :func:`geosense.signs.locate_images.locate_images` (where it lives, with its options)."""
    from geosense.signs.locate_images import locate_images as _locate_images

    return _locate_images(map, images, headings_deg, **kwargs)

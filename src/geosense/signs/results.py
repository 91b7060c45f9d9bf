"""What sign localization returns: :class:`Estimate`, its :class:`Hypothesis` list and one
:class:`Association` per observation.

Every type has ``to_dict()`` (JSON-ready); :class:`Estimate` also has ``to_geojson()``. The
``--json`` document of ``geosense signs locate``::

    {"status": "ok" | "ambiguous" | "unknown", "reason": ..., "detail": ..., "lat": ..., "lon": ...,
     "radius_m": ...,
     "hypotheses": [{"lat", "lon", "probability", "radius_m", "landmarks": [...], ...}],
     "associations": [{"text", "cleaned", "bearing_deg", "status", "landmark_id", "name",
                       "probability", "n_candidates", "count"}]}
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from geosense.signs.association import Observation
    from geosense.signs.particles import FilterResult

__all__ = ["AMBIGUOUS", "OK", "STATUSES", "UNKNOWN", "Association", "Estimate", "Hypothesis"]

OK = "ok"
AMBIGUOUS = "ambiguous"
UNKNOWN = "unknown"
STATUSES = (OK, AMBIGUOUS, UNKNOWN)
"""Every ``Estimate.status``."""


def _renamed(obj: object) -> None:
    warnings.warn(
        f"{type(obj).__name__}.to_json() is now to_dict(); to_json goes in the next release",
        DeprecationWarning,
        stacklevel=3,
    )


@dataclass(frozen=True)
class Hypothesis:
    """A ranked location hypothesis (one data-association mode of the particle filter).

    ``lat``, ``lon`` in WGS84 degrees; ``probability`` the mode's posterior mass;
    ``radius_m`` the 68 % radius of its particles; ``mean_weight`` their average normalized
    weight times the particle count; ``n_particles`` how many particles it holds.
    """

    lat: float
    lon: float
    probability: float
    radius_m: float
    landmarks: tuple[str | None, ...]
    """OSM id of the landmark each observation is associated with (None: unexplained)."""
    names: tuple[str | None, ...]
    mean_weight: float = 0.0
    n_particles: int = 0

    def to_dict(self) -> dict[str, Any]:
        """``landmarks``: the ids it uses; ``per_observation``: one id (or null) per
        observation that reached the filter."""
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

    def to_json(self) -> dict[str, Any]:
        """Deprecated name of :meth:`to_dict`."""
        _renamed(self)
        return self.to_dict()


@dataclass(frozen=True)
class Association:
    """What one observation (after merging identical ones, see ``count``) became."""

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
    count: int = 1
    """How many identical readings (same text, bearing and image) this observation merges."""

    def to_dict(self) -> dict[str, Any]:
        return {
            "text": self.text,
            "cleaned": self.cleaned,
            "bearing_deg": self.bearing_deg,
            "status": self.status,
            "landmark_id": self.landmark_id,
            "name": self.name,
            "probability": self.probability,
            "n_candidates": self.n_candidates,
            "count": self.count,
        }

    def to_json(self) -> dict[str, Any]:
        """Deprecated name of :meth:`to_dict`."""
        _renamed(self)
        return self.to_dict()


@dataclass(frozen=True)
class Estimate:
    """Where the observer stands: the result of :func:`geosense.locate_signs`.

    ``status`` is ``"ok"``, ``"ambiguous"`` (located, but the best hypothesis does not
    dominate: ``reason`` and ``detail`` say why, ``radius_m`` covers the hypotheses; see
    :attr:`located`) or ``"unknown"`` (then ``reason`` says why, e.g. ``"not enough data"``,
    ``detail`` gives the numbers, and ``lat``, ``lon``, ``radius_m`` are None).
    ``xy`` is the estimate in the map's local frame (metres east, north); ``observations``
    and ``result`` keep what the filter saw and returned, for diagnostics.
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
        """A confident answer (``status == "ok"``)."""
        return self.status == "ok"

    @property
    def located(self) -> bool:
        """An answer with a position: ``"ok"`` or ``"ambiguous"``."""
        return self.status in (OK, AMBIGUOUS) and self.lat is not None and self.lon is not None

    def to_dict(self) -> dict[str, Any]:
        """The ``--json`` document (see the module docstring)."""
        return {
            "status": self.status,
            "reason": self.reason,
            "detail": self.detail,
            "lat": self.lat,
            "lon": self.lon,
            "radius_m": self.radius_m,
            "hypotheses": [h.to_dict() for h in self.hypotheses],
            "associations": [a.to_dict() for a in self.associations],
        }

    def to_json(self) -> dict[str, Any]:
        """Deprecated name of :meth:`to_dict`."""
        _renamed(self)
        return self.to_dict()

    def to_geojson(self) -> dict[str, Any]:
        """A FeatureCollection: the estimate (``role: "estimate"``, no geometry when unknown),
        the ranked hypotheses and the matched landmarks."""
        feats: list[dict[str, Any]] = []
        if self.located and self.lat is not None and self.lon is not None:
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

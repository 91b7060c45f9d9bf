"""The walk file (``walks/walk_NNNNN.json``, format ``"geosense-walk"`` version 1): parsing and
checking what :func:`geosense.signs.track.track_signs` reads.

A walk is a sequence of steps; each step is an ``OBS.json`` document (``observations``,
``gps``, ``n_images``; :mod:`geosense.signs.observations`) plus the odometry of the leg into
it, measured by the phone's pedometer and compass::

    {"format": "geosense-walk", "version": 1, "walk_id": 0,
     "odometry_model": {"pedometer": {...}, "heading": {...}} | absent,
     "steps": [{"pose_id": 0, "observations": [...], "gps": ..., "n_images": 3,
                "odometry": null},
               {"pose_id": 1, "observations": [], ...,
                "odometry": {"distance_m": 9.7, "heading_deg": 122.5, ...}}, ...]}

Step 0's odometry is ignored (``null`` in simulated walks); every later step needs one with a
finite ``distance_m >= 0`` (metres, at most :data:`MAX_LEG_M`) and a ``heading_deg`` in
``[0, 360)`` (the compass course of the leg). An empty ``observations`` list is a step where
no sign was read (the tracker predicts only). Anything else wrong is one
:class:`~geosense.errors.InputError` naming the step and the field.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from geosense.errors import InputError
from geosense.signs.observations import (
    ObservationSet,
    parse_gps,
    parse_observations,
    read_text_file,
)

__all__ = ["MAX_LEG_M", "MAX_STEPS", "Leg", "WalkInput", "WalkStep", "load_walk", "parse_walk"]

WALK_FORMAT = "geosense-walk"
WALK_VERSION = 1
MAX_STEPS = 10_000
"""Most steps one walk file may hold."""
MAX_LEG_M = 1_000.0
"""Longest leg between two steps, metres (a phone's stops are metres to tens of metres apart)."""


@dataclass(frozen=True)
class Leg:
    """What the phone measured on the leg into a step: ``distance_m`` (pedometer, metres) and
    ``heading_deg`` (compass course, degrees clockwise from north, in [0, 360))."""

    distance_m: float
    heading_deg: float

    def to_dict(self) -> dict[str, Any]:
        return {"distance_m": self.distance_m, "heading_deg": self.heading_deg}


@dataclass(frozen=True)
class WalkStep:
    """One stop: its observations (``readings`` may be empty) and the leg into it (``None`` at
    the first step)."""

    pose_id: int | None
    observations: ObservationSet
    odometry: Leg | None


@dataclass(frozen=True)
class WalkInput:
    """A parsed walk file: its steps, in order, and the odometry model it states (the
    simulator's ``WalkConfig`` as a dict; ``None`` when absent)."""

    walk_id: int | None
    steps: tuple[WalkStep, ...]
    odometry_model: Mapping[str, Any] | None = None

    def __len__(self) -> int:
        return len(self.steps)


def _finite(v: Any, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise InputError(f"{what} must be a number, got {type(v).__name__}")
    f = float(v)
    if not math.isfinite(f):
        raise InputError(f"{what} must be a finite number, got {v}")
    return f


def _leg(o: Any, where: str) -> Leg:
    if not isinstance(o, Mapping):
        raise InputError(f"{where}: odometry must be an object with distance_m and heading_deg")
    for key in ("distance_m", "heading_deg"):
        if o.get(key) is None:
            raise InputError(f"{where}: odometry is missing {key!r}")
    d = _finite(o["distance_m"], f"{where}: odometry distance_m")
    h = _finite(o["heading_deg"], f"{where}: odometry heading_deg")
    if not 0.0 <= d <= MAX_LEG_M:
        raise InputError(f"{where}: odometry distance_m must be in [0, {MAX_LEG_M:g}], got {d:g}")
    if not 0.0 <= h < 360.0:
        raise InputError(f"{where}: odometry heading_deg must be in [0, 360), got {h:g}")
    return Leg(d, h)


def _step(s: Any, k: int) -> WalkStep:
    where = f"step {k}"
    if not isinstance(s, Mapping):
        raise InputError(f"{where} must be an object with observations and odometry")
    if "observations" not in s:
        raise InputError(f'{where}: missing field "observations"')
    pose_id = s.get("pose_id")
    if pose_id is not None and (isinstance(pose_id, bool) or not isinstance(pose_id, int)):
        raise InputError(f"{where}: pose_id must be an integer or null")
    try:
        if isinstance(s["observations"], list | tuple) and not s["observations"]:
            obs = ObservationSet((), parse_gps(s.get("gps")), None)
        else:
            obs = parse_observations(s)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    leg = None
    if k > 0:
        if s.get("odometry") is None:
            raise InputError(f"{where}: missing odometry (the leg from step {k - 1})")
        leg = _leg(s["odometry"], where)
    return WalkStep(pose_id, obs, leg)


def parse_walk(doc: Any) -> WalkInput:
    """Validate a walk document (the parsed walk file; see the module docstring).

    >>> w = parse_walk({"format": "geosense-walk", "version": 1, "steps": [
    ...     {"observations": [{"text": "Cafe", "bearing_deg": 10}]},
    ...     {"observations": [], "odometry": {"distance_m": 8.0, "heading_deg": 90.0}}]})
    >>> len(w), w.steps[1].odometry
    (2, Leg(distance_m=8.0, heading_deg=90.0))
    >>> parse_walk({"format": "geosense-walk", "version": 1, "steps": [{"observations": []},
    ...     {"observations": [], "odometry": {"distance_m": -1, "heading_deg": 0}}]})
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: step 1: odometry distance_m must be in [0, 1000], got -1
    """
    if not isinstance(doc, Mapping):
        raise InputError('walk file must be a JSON object with "format" and "steps"')
    if doc.get("format") != WALK_FORMAT:
        raise InputError(f'not a walk file: "format" must be "{WALK_FORMAT}"')
    if doc.get("version") != WALK_VERSION or isinstance(doc.get("version"), bool):
        raise InputError(f"walk file version {doc.get('version')!r} is not supported (1)")
    if "steps" not in doc:
        raise InputError('walk file: missing field "steps"')
    steps = doc["steps"]
    if not isinstance(steps, list):
        raise InputError('walk file: "steps" must be a list')
    if not steps:
        raise InputError("walk file has no steps: nothing to track")
    if len(steps) > MAX_STEPS:
        raise InputError(f"walk file has {len(steps)} steps; at most {MAX_STEPS} are read")
    walk_id = doc.get("walk_id")
    if walk_id is not None and (isinstance(walk_id, bool) or not isinstance(walk_id, int)):
        raise InputError("walk_id must be an integer or null")
    model = doc.get("odometry_model")
    if model is not None and not isinstance(model, Mapping):
        raise InputError("odometry_model must be an object or absent")
    return WalkInput(walk_id, tuple(_step(s, k) for k, s in enumerate(steps)), model)


def load_walk(path: str | Path) -> WalkInput:
    """Read and validate a walk file.

    Raises
    ------
    InputError
        One line naming the file: missing, a folder, unreadable, too large, not JSON, or a
        document :func:`parse_walk` refuses.
    """
    path = Path(path)
    raw = read_text_file(path, "walk file")
    try:
        doc = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path} is not valid JSON: {exc.msg} (line {exc.lineno})") from None
    except (RecursionError, ValueError):
        raise InputError(
            f"{path} is not usable JSON (nested too deeply or a huge number)"
        ) from None
    try:
        return parse_walk(doc)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    except RecursionError:
        raise InputError(f"{path}: a value is nested too deeply") from None

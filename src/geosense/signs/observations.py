"""The observation file (``OBS.json``): parsing, checking and bounding what a client sends.

A phone that ran OCR itself sends only words and bearings (paper 1's low-bandwidth mode)::

    {"observations": [{"text": "Cafe Java", "bearing_deg": 132.5, "confidence": 0.93,
                       "image": 0}],
     "gps": {"lat": 48.137, "lon": 11.575, "accuracy_m": 25} | null,
     "n_images": 4}

``text`` and ``bearing_deg`` are required; ``confidence`` (default 1), ``image`` (index of the
photo the word was read in), ``count`` (how many identical readings the entry stands for,
default 1), ``gps`` and ``n_images`` are optional. Other keys are ignored.

Bounds (a phone sends tens of observations): identical observations (same text, bearing and
image) are merged into one, keeping the best confidence and the count
(:func:`merge_identical`); at most :data:`MAX_OBSERVATIONS` distinct observations remain, from
at most :data:`MAX_READINGS` entries in a file of at most :data:`MAX_FILE_BYTES`; texts are at
most :data:`MAX_TEXT_CHARS` characters. Anything else wrong is an
:class:`~geosense.errors.InputError` that names the entry (and the file) and what is wrong.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from geosense.errors import InputError
from geosense.signs.words import Reading

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_GPS_ACCURACY_M",
    "MAX_IMAGES",
    "MAX_OBSERVATIONS",
    "MAX_READINGS",
    "MAX_TEXT_CHARS",
    "GpsFix",
    "ObservationSet",
    "load_observations",
    "merge_identical",
    "parse_gps",
    "parse_observations",
    "read_text_file",
]

MAX_OBSERVATIONS = 200
"""Most distinct observations (after merging identical ones) one request may hold. A phone
sends tens; the filter's work grows with their number (the co-occurrence check with its
square), and 200 take 0.7 s in-process (docs/signs.md)."""
MAX_READINGS = 100_000
"""Most entries in an ``"observations"`` list, before merging."""
MAX_FILE_BYTES = 64 * 1024 * 1024
"""Largest observation file read, bytes."""
MAX_TEXT_CHARS = 500
"""Longest text of one observation, characters (a sign's name is a few dozen)."""
MAX_IMAGES = 10_000
"""Largest ``n_images`` and image index."""
MAX_GPS_ACCURACY_M = 100_000.0
"""Largest GPS accuracy accepted, metres (a fix worse than 100 km says nothing here)."""


@dataclass(frozen=True)
class GpsFix:
    """An optional GPS prior: WGS84 degrees and a 1-sigma accuracy in metres."""

    lat: float
    lon: float
    accuracy_m: float

    def to_dict(self) -> dict[str, Any]:
        return {"lat": self.lat, "lon": self.lon, "accuracy_m": self.accuracy_m}


@dataclass(frozen=True)
class ObservationSet:
    """A parsed, merged observation file."""

    readings: tuple[Reading, ...]
    gps: GpsFix | None = None
    n_images: int | None = None

    def to_dict(self) -> dict[str, Any]:
        """The ``OBS.json`` document of this set."""
        return {
            "observations": [r.to_dict() for r in self.readings],
            "gps": None if self.gps is None else self.gps.to_dict(),
            "n_images": self.n_images,
        }


# ---------------------------------------------------------------------------- values
def _json_text(v: Any) -> str:
    try:
        text = json.dumps(v)
    except (TypeError, ValueError, RecursionError):
        text = type(v).__name__
    return text if len(text) <= 40 else text[:37] + "..."


def _number(v: Any, what: str) -> float:
    if isinstance(v, np.floating | np.integer):
        v = v.item()
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise InputError(f"{what} must be a number, got {_json_text(v)}")
    try:
        f = float(v)
    except OverflowError:
        raise InputError(f"{what} is out of range (a {len(str(abs(v)))}-digit number)") from None
    if not math.isfinite(f):
        raise InputError(f"{what} must be a finite number, got {v}")
    return f


def _index(v: Any, what: str, *, low: int, high: int) -> int:
    if isinstance(v, np.integer):
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
        raise InputError(f"{what} must be an integer in [{low}, {high}], got {_json_text(v)}")
    return v


def _text(v: Any, where: str) -> str:
    if not isinstance(v, str):
        raise InputError(f"{where}: text must be a string, got {_json_text(v)}")
    if len(v) > MAX_TEXT_CHARS:
        raise InputError(f"{where}: text is {len(v)} characters long, at most {MAX_TEXT_CHARS}")
    try:
        v.encode("utf-8")
    except UnicodeEncodeError as exc:
        bad = f"U+{ord(v[exc.start]):04X}"
        raise InputError(f"{where}: text is not valid Unicode (lone surrogate {bad})") from None
    return v


def _reading(o: Any, i: int) -> Reading:
    where = f"observation {i}"
    if isinstance(o, Reading):
        o = o.to_dict()
    elif not isinstance(o, Mapping) and hasattr(o, "text") and hasattr(o, "bearing_deg"):
        # any word object with these fields (e.g. geosense.spotting.Word)
        o = {k: getattr(o, k, None) for k in ("text", "bearing_deg", "confidence", "image")}
    if not isinstance(o, Mapping):
        raise InputError(f"{where} must be an object with text and bearing_deg")
    for key in ("text", "bearing_deg"):
        if key not in o:
            raise InputError(f"{where}: missing field {key!r}")
    text = _text(o["text"], where)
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
    if image is not None:
        image = _index(image, f"{where}: image", low=0, high=MAX_IMAGES - 1)
    count = o.get("count")
    count = 1 if count is None else _index(count, f"{where}: count", low=1, high=MAX_READINGS)
    return Reading(text=text, bearing_deg=bearing, confidence=conf, image=image, count=count)


def parse_gps(g: Any) -> GpsFix | None:
    """The optional GPS prior of an observation document (``null`` or an object with
    ``lat``, ``lon`` in degrees and ``accuracy_m`` in ``(0, MAX_GPS_ACCURACY_M]``).

    >>> parse_gps({"lat": 48.1, "lon": 11.5, "accuracy_m": 20})
    GpsFix(lat=48.1, lon=11.5, accuracy_m=20.0)
    >>> parse_gps({"lat": 48.1, "lon": 11.5, "accuracy_m": 1e300})
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: gps: accuracy_m must be in (0, 100000] metres, got 1e+300
    """
    if g is None:
        return None
    if isinstance(g, GpsFix):
        g = g.to_dict()
    if not isinstance(g, Mapping):
        raise InputError("gps must be null or an object with lat, lon, accuracy_m")
    for key in ("lat", "lon", "accuracy_m"):
        if key not in g:
            raise InputError(f"gps: missing field {key!r}")
    lat, lon = _number(g["lat"], "gps: lat"), _number(g["lon"], "gps: lon")
    acc = _number(g["accuracy_m"], "gps: accuracy_m")
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise InputError(f"gps: lat/lon out of range: {lat:g}, {lon:g}")
    if not 0.0 < acc <= MAX_GPS_ACCURACY_M:
        raise InputError(
            f"gps: accuracy_m must be in (0, {MAX_GPS_ACCURACY_M:g}] metres, got {acc:g}"
        )
    return GpsFix(lat, lon, acc)


def merge_identical(readings: Iterable[Reading]) -> tuple[Reading, ...]:
    """One reading per distinct ``(text, bearing_deg, image)``, in order of first appearance,
    with the best confidence and the summed ``count``: the same word at the same bearing in
    the same photo is one observation, however often it is sent.

    >>> merge_identical([Reading("Cafe", 10.0, 0.6), Reading("Cafe", 10.0, 0.9),
    ...                  Reading("Cafe", 12.0)])
    (Reading(text='Cafe', bearing_deg=10.0, confidence=0.9, image=None, count=2), \
Reading(text='Cafe', bearing_deg=12.0, confidence=1.0, image=None, count=1))
    """
    out: list[Reading] = []
    seen: dict[tuple[str, float, int | None], int] = {}
    for r in readings:
        key = (r.text, r.bearing_deg, r.image)
        j = seen.get(key)
        if j is None:
            seen[key] = len(out)
            out.append(r)
        else:
            o = out[j]
            out[j] = replace(o, confidence=max(o.confidence, r.confidence), count=o.count + r.count)
    return tuple(out)


def parse_observations(doc: Any) -> ObservationSet:
    """Validate, merge and bound an observation document (the parsed ``OBS.json``).

    >>> s = parse_observations({"observations": [{"text": "Cafe Java", "bearing_deg": 132.5}]})
    >>> s.readings[0]
    Reading(text='Cafe Java', bearing_deg=132.5, confidence=1.0, image=None, count=1)
    >>> parse_observations({"observations": [{"text": "x", "bearing_deg": 400}]})
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: observation 0: bearing_deg must be in [0, 360), got 400

    Raises
    ------
    InputError
        Anything malformed or beyond the bounds of the module docstring.
    """
    if not isinstance(doc, Mapping):
        raise InputError('observation file must be a JSON object with an "observations" list')
    if "observations" not in doc:
        raise InputError('observation file: missing field "observations"')
    obs = doc["observations"]
    if not isinstance(obs, list | tuple):
        raise InputError(f'"observations" must be a list, got {_json_text(obs)}')
    if not obs:
        raise InputError("observation list is empty: nothing to localize from")
    if len(obs) > MAX_READINGS:
        raise InputError(f"{len(obs)} observations; at most {MAX_READINGS} are read")
    readings = tuple(_reading(o, i) for i, o in enumerate(obs))
    n_images = doc.get("n_images")
    if n_images is not None:
        n_images = _index(n_images, "n_images", low=1, high=MAX_IMAGES)
        for i, r in enumerate(readings):
            if r.image is None:
                raise InputError(f"observation {i}: image index required when n_images is given")
            if r.image >= n_images:
                raise InputError(f"observation {i}: image {r.image} >= n_images {n_images}")
    merged = merge_identical(readings)
    if len(merged) > MAX_OBSERVATIONS:
        raise InputError(
            f"{len(merged)} distinct observations; at most {MAX_OBSERVATIONS} per request "
            "(identical text + bearing + image count once)"
        )
    return ObservationSet(merged, parse_gps(doc.get("gps")), n_images)


def read_text_file(path: Path, what: str) -> str:
    """The UTF-8 text of ``path`` (at most :data:`MAX_FILE_BYTES`); one-line
    :class:`InputError` naming the ``what`` (``"observation file"``, ``"walk file"``) when it is
    missing, a folder, too large, unreadable or not UTF-8."""
    try:
        size = path.stat().st_size
        if path.is_dir():
            raise InputError(f"{what} is a folder: {path}")
        if size > MAX_FILE_BYTES:
            raise InputError(f"{what} {path} is {size} bytes; at most {MAX_FILE_BYTES} are read")
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{what} not found: {path}") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise InputError(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    except ValueError as exc:  # a path the OS cannot name (an embedded NUL byte)
        raise InputError(f"cannot read {what} {path!r}: {exc}") from None


def load_observations(path: str | Path) -> ObservationSet:
    """Read and validate an ``OBS.json`` file (``-`` is not special; pass a path).

    Raises
    ------
    InputError
        One line naming the file: missing, unreadable, not JSON, or a document
        :func:`parse_observations` refuses.
    """
    path = Path(path)
    raw = read_text_file(path, "observation file")
    try:
        doc = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path} is not valid JSON: {exc.msg} (line {exc.lineno})") from None
    except RecursionError:
        raise InputError(f"{path} is not usable JSON: nested too deeply") from None
    except ValueError:  # Python refuses integers of more than 4300 digits
        raise InputError(f"{path} is not usable JSON: a number has too many digits") from None
    try:
        return parse_observations(doc)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    except RecursionError:  # a nested value echoed in a message
        raise InputError(f"{path}: a value is nested too deeply") from None

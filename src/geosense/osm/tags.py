"""Which OSM tags make a landmark, which texts a sign may show, and how wide a street is.

Pure functions on tag dictionaries; no I/O.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

LANDMARK_KEYS: tuple[str, ...] = (
    "shop",
    "amenity",
    "tourism",
    "office",
    "craft",
    "leisure",
    "healthcare",
    "historic",
    "club",
)
"""Keys whose named objects are places a sign can show (paper 1, III-A). Order sets the ``kind``."""

TEXT_KEYS: tuple[str, ...] = (
    "name",
    "brand",
    "official_name",
    "short_name",
    "alt_name",
    "inscription",
)
"""Tags whose values may be written on the sign, besides the ``name:<lang>`` variants."""

STREET_CLASSES: frozenset[str] = frozenset(
    {
        "motorway", "trunk", "primary", "secondary", "tertiary", "unclassified", "residential",
        "living_street", "pedestrian", "service", "road", "footway", "path", "cycleway", "steps",
        "track", "bridleway", "busway",
        "motorway_link", "trunk_link", "primary_link", "secondary_link", "tertiary_link",
    }
)  # fmt: skip
"""``highway=*`` values kept as streets (stops, crossings, platforms and the like are not)."""

FRONTAGE_CLASSES: frozenset[str] = STREET_CLASSES - {
    "service", "footway", "path", "cycleway", "steps", "track", "bridleway",
}  # fmt: skip
"""Street classes shop fronts face; minor paths are used only when no such street is near."""

DEFAULT_WIDTH_M: Mapping[str, float] = {
    "motorway": 16.0, "trunk": 14.0, "primary": 12.0, "secondary": 10.0, "tertiary": 8.0,
    "unclassified": 6.0, "residential": 6.0, "living_street": 5.0, "pedestrian": 8.0,
    "service": 4.0, "road": 6.0, "busway": 6.0, "footway": 3.0, "path": 2.0, "cycleway": 2.5,
    "steps": 3.0, "track": 3.0, "bridleway": 2.0,
}  # fmt: skip
"""Carriageway width by ``highway`` class when OSM has neither ``width`` nor ``lanes`` (metres).
Links use their parent class. Values follow common European urban cross-sections."""

LANE_WIDTH_M = 3.5
"""Width of one lane (metres), for ``lanes=*``."""

_NUMBER = re.compile(r"^\s*([0-9]+(?:[.,][0-9]+)?)\s*(m|meters?|metres?|ft|')?\s*$", re.IGNORECASE)


def parse_length_m(value: str | None) -> float:
    """Parse an OSM length (``"7"``, ``"7.5 m"``, ``"3,5"``, ``"20 ft"``) into metres; NaN if not.

    >>> [parse_length_m(v) for v in ("7.5 m", "3,5", "10'", "wide")]
    [7.5, 3.5, 3.048, nan]
    """
    if not value:
        return math.nan
    m = _NUMBER.match(value)
    if not m:
        return math.nan
    x = float(m.group(1).replace(",", "."))
    if m.group(2) and m.group(2).lower() in ("ft", "'"):
        x *= 0.3048
    return round(x, 6) if x > 0 else math.nan


def landmark_kind(tags: Mapping[str, str]) -> str | None:
    """``"shop=bakery"`` style kind of a named place, or None when it is not a landmark.

    >>> landmark_kind({"name": "Rischart", "shop": "bakery"})
    'shop=bakery'
    >>> landmark_kind({"shop": "bakery"}) is None  # no name: nothing to read
    True
    >>> landmark_kind({"name": "Volksbank", "amenity": "bank"})
    'amenity=bank'
    """
    if not tags.get("name", "").strip():
        return None
    for key in LANDMARK_KEYS:
        value = tags.get(key)
        if value and value != "no":
            return f"{key}={value}"
    return None


def sign_texts(tags: Mapping[str, str]) -> tuple[str, ...]:
    """Texts a sign of this place may show: ``name`` first, then brand, variants and inscription.

    Values with ``;`` are split; duplicates (exact) are dropped; order is stable.

    >>> sign_texts({"name": "Café Luitpold", "brand": "Luitpold", "name:en": "Cafe Luitpold"})
    ('Café Luitpold', 'Luitpold', 'Cafe Luitpold')
    """
    keys = list(TEXT_KEYS) + sorted(k for k in tags if k.startswith("name:"))
    out: dict[str, None] = {}
    for k in keys:
        for part in tags.get(k, "").split(";"):
            part = " ".join(part.split())
            if part:
                out.setdefault(part, None)
    return tuple(out)


def street_class(tags: Mapping[str, str]) -> str | None:
    """The ``highway`` class of a way kept as a street, or None.

    >>> street_class({"highway": "residential"}), street_class({"highway": "bus_stop"})
    ('residential', None)
    """
    hw = tags.get("highway")
    return hw if hw in STREET_CLASSES else None


def street_width_m(tags: Mapping[str, str]) -> float:
    """Street width in metres: ``width`` tag, else ``lanes`` x 3.5 m, else the class default.

    >>> street_width_m({"highway": "residential", "width": "9"})
    9.0
    >>> street_width_m({"highway": "primary", "lanes": "4"})
    14.0
    >>> street_width_m({"highway": "primary_link"})
    12.0
    """
    w = parse_length_m(tags.get("width") or tags.get("est_width"))
    if math.isfinite(w) and 1.0 <= w <= 100.0:
        return w
    lanes = parse_length_m(tags.get("lanes"))
    if math.isfinite(lanes) and 1 <= lanes <= 12:
        return lanes * LANE_WIDTH_M
    hw = tags.get("highway", "")
    return DEFAULT_WIDTH_M.get(hw.removesuffix("_link"), 6.0)


def building_height_m(tags: Mapping[str, str]) -> tuple[float, float]:
    """``(height_m, levels)`` from ``height`` / ``building:levels``; NaN where absent.

    >>> building_height_m({"height": "21 m", "building:levels": "6"})
    (21.0, 6.0)
    >>> building_height_m({"building": "yes"})
    (nan, nan)
    """
    return parse_length_m(tags.get("height")), parse_length_m(tags.get("building:levels"))

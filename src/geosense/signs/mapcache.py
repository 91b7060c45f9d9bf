"""Values derived from a :class:`~geosense.maps.LandmarkMap`, built once and kept while it lives.

The sign engine derives several structures from a map (the text match index, the line-of-sight
raster, street-plate spans, landmark outlines, walkways). Each is costly to build and the same for
every solve on that map, so each is cached per map object: keyed by ``id(map)`` (a map is a
mutable dataclass, not hashable) and dropped by a weak reference's callback when the map is
garbage-collected, so a new map that happens to reuse the address never sees a stale value.

Safe under threads in the sense the server needs: two threads missing at once both build, and the
last one stored wins (equal values); no lock is held while building.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Hashable
from typing import Any, Generic, TypeVar

T = TypeVar("T")


class PerMap(Generic[T]):
    """A cache of one kind of value per (map, parameters).

    Examples
    --------
    >>> _SIGHT: PerMap[Sight | None] = PerMap()
    >>> _SIGHT.get(m, cell_m, lambda: Sight(m.buildings, m.xy, cell_m=cell_m))  # doctest: +SKIP
    """

    def __init__(self) -> None:
        self._items: dict[tuple[int, Hashable], tuple[weakref.ref[Any], T]] = {}

    def get(self, m: object, params: Hashable, build: Callable[[], T]) -> T:
        """The value for map ``m`` and ``params``; ``build()`` makes it on the first call."""
        key = (id(m), params)
        hit = self._items.get(key)
        if hit is not None and hit[0]() is m:
            return hit[1]
        value = build()
        items = self._items
        self._items[key] = (weakref.ref(m, lambda _r, k=key: items.pop(k, None)), value)
        return value

    def __len__(self) -> int:
        return len(self._items)

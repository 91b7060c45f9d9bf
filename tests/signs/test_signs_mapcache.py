"""The per-map cache the sign engine's derived structures share (signs/mapcache.py)."""

from __future__ import annotations

import gc

from geosense.signs.mapcache import PerMap


class _Map:  # any weak-referenceable object stands for a LandmarkMap
    pass


def test_built_once_per_map_and_parameters() -> None:
    cache: PerMap[list[int]] = PerMap()
    calls: list[int] = []

    def build(v: int):
        return lambda: calls.append(v) or [v]

    m = _Map()
    first = cache.get(m, 1.0, build(1))
    assert cache.get(m, 1.0, build(99)) is first  # cached: the second builder is not called
    assert cache.get(m, 2.0, build(2)) == [2]  # other parameters, another value
    assert cache.get(_Map(), 1.0, build(3)) == [3]  # another map, another value
    assert calls == [1, 2, 3]


def test_dropped_with_its_map_and_never_stale() -> None:
    cache: PerMap[str] = PerMap()
    m = _Map()
    cache.get(m, None, lambda: "old")
    assert len(cache) == 1
    del m
    gc.collect()
    assert len(cache) == 0  # the weak reference's callback removed the entry
    # a new map (possibly at the freed address) is built afresh
    assert cache.get(_Map(), None, lambda: "new") == "new"


def test_a_live_map_keeps_its_value_when_another_dies() -> None:
    cache: PerMap[str] = PerMap()
    keep, drop = _Map(), _Map()
    cache.get(keep, None, lambda: "keep")
    cache.get(drop, None, lambda: "drop")
    del drop
    gc.collect()
    assert len(cache) == 1
    assert cache.get(keep, None, lambda: "rebuilt") == "keep"

"""Wall-clock and CPU time of a query's stages (``details.timing`` of a :class:`GeoContext`)."""

from __future__ import annotations

import time


class StageTimer:
    """Laps of named stages, plus the running total (``total_s``) and CPU time (``cpu_s``).

    >>> t = StageTimer()
    >>> t.lap("features_s")
    >>> sorted(t.as_dict())
    ['cpu_s', 'features_s', 'total_s']
    """

    def __init__(self) -> None:
        self._t0 = self._last = time.perf_counter()
        self._c0 = time.process_time()
        self._laps: dict[str, float] = {}

    def lap(self, name: str) -> None:
        """Record the time since the previous lap (or the start) as ``name`` seconds (a
        repeated name is overwritten: the last run of that stage counts)."""
        now = time.perf_counter()
        self._laps[name] = round(now - self._last, 4)
        self._last = now

    def as_dict(self) -> dict[str, float]:
        """The laps so far with ``total_s`` (since the start) and ``cpu_s`` (this process)."""
        return {
            **self._laps,
            "total_s": round(time.perf_counter() - self._t0, 4),
            "cpu_s": round(time.process_time() - self._c0, 4),
        }

"""What a server process holds: its maps and photo indexes (loaded once) and the locks that
serialize photo queries (:class:`Runtime`, shareable by several apps), and the bounded lanes
each app runs its requests in (:func:`make_lanes`).

Requests never run the library on the event loop. Each kind of work has its own *lane*: a
small thread pool plus a bound on how many requests may wait for it, beyond which the server
answers 503 (busy) at once instead of queueing without end:

* ``signs``: sign solves (CPU-bound numpy and Python, milliseconds). One thread per process:
  two solves in one process would only take turns on the GIL, so parallelism comes from
  worker processes (``--workers``), each with its own copy of the maps, or from solver
  processes fed by this one (``--sign-processes``, :mod:`geosense.serve.solvers`), which
  spread the solves evenly over the cores whatever connection they arrive on.
* ``ocr``: text spotting of uploaded photos (ONNX Runtime, about a second per photo).
* ``files``: thumbnails of collection photos for the page (two threads, so they never wait
  behind a photo query).
* ``photos``: photo geotagging (pycolmap, seconds). While the library's concurrent
  ``geotag_photo`` calls on one index share a scratch database, queries on one index take an
  exclusive lock that holds across worker processes (``fcntl.flock`` on a file in the temp
  folder); ``serialize_photo_queries=False`` removes it.
"""

from __future__ import annotations

import asyncio
import contextlib
import fcntl
import functools
import hashlib
import logging
import tempfile
import threading
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from geosense.serve.engines import Format, InputError, MapEngine, PhotoEngine, solve_signs
from geosense.serve.limits import Busy, ServeConfig
from geosense.serve.solvers import ProcessSignLane

log = logging.getLogger(__name__)
T = TypeVar("T")


class Lane:
    """A bounded executor: ``threads`` worker threads and at most ``queue`` waiting requests.

    The counters are touched only from the event loop thread, so they need no lock.
    """

    def __init__(self, name: str, threads: int, queue: int) -> None:
        self.name = name
        self.threads = threads
        self.queue = queue
        self.pending = 0
        self.served = 0
        self._pool: ThreadPoolExecutor | None = None  # started on first use, again after shutdown

    async def run(self, fn: Callable[..., T], /, *args: Any, **kwargs: Any) -> T:
        """Run ``fn(*args, **kwargs)`` in the lane; :class:`Busy` when the lane is full."""
        if self.pending >= self.threads + self.queue:
            raise Busy(self.name, self.pending - self.threads)
        if self._pool is None:
            self._pool = ThreadPoolExecutor(
                self.threads, thread_name_prefix=f"geosense-{self.name}"
            )
        self.pending += 1
        try:
            loop = asyncio.get_running_loop()
            return await loop.run_in_executor(self._pool, functools.partial(fn, *args, **kwargs))
        finally:
            self.pending -= 1
            self.served += 1

    def stats(self) -> dict[str, int]:
        return {"threads": self.threads, "queue": self.queue, "in_flight": self.pending}

    def shutdown(self) -> None:
        """Stop taking work; what is running finishes (at interpreter exit at the latest)."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None


class SignLane(Lane):
    """The ``signs`` lane in this process: one thread (see the module docstring)."""

    async def solve(
        self, engine: MapEngine, doc: dict[str, Any], seed: int | None, fmt: Format
    ) -> tuple[bytes, float, float]:
        """:func:`~geosense.serve.engines.solve_signs` in the lane's thread."""
        return await self.run(solve_signs, engine, doc, seed, fmt)

    def start(self) -> list[int]:
        """Nothing to start (the thread starts on first use); no solver processes."""
        return []


class IndexLock:
    """An exclusive lock on one photo index, held across threads and worker processes."""

    def __init__(self, key: str) -> None:
        digest = hashlib.sha256(key.encode()).hexdigest()[:16]
        self.path = Path(tempfile.gettempdir()) / f"geosense-serve-{digest}.lock"
        self._thread = threading.Lock()

    @contextlib.contextmanager
    def hold(self) -> Iterator[None]:
        with self._thread, open(self.path, "a+b") as f:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(f.fileno(), fcntl.LOCK_UN)


@dataclass
class Runtime:
    """Everything one server process serves from."""

    maps: dict[str, MapEngine]
    indexes: dict[str, PhotoEngine]
    config: ServeConfig
    locks: dict[str, IndexLock] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.locks = {name: IndexLock(e.lock_key) for name, e in self.indexes.items()}

    @classmethod
    def load(
        cls,
        maps: Mapping[str, str | Path],
        indexes: Mapping[str, str | Path],
        config: ServeConfig | None = None,
    ) -> Runtime:
        """Open every map (warmed) and photo index; raises the library's MapError /
        PhotoIndexError for a bad one."""
        if not maps and not indexes:
            raise InputError("nothing to serve: give at least one --map NAME=PATH or --index")
        m = {}
        for name, path in maps.items():
            log.info("loading map %s", name)
            m[name] = MapEngine.open(name, path)
        ix = {}
        for name, path in indexes.items():
            log.info("opening photo index %s", name)
            ix[name] = PhotoEngine.open(name, path)
        return cls(m, ix, config or ServeConfig())

    @contextlib.contextmanager
    def photo_lock(self, index: str) -> Iterator[None]:
        """Held around one photo query on ``index`` (a no-op when queries may overlap)."""
        if not self.config.serialize_photo_queries:
            yield
            return
        with self.locks[index].hold():
            yield


def make_lanes(config: ServeConfig, maps: Mapping[str, MapEngine] | None = None) -> dict[str, Any]:
    """The lanes of one app (see the module docstring); they live as long as the app. With
    ``config.sign_processes``, the ``signs`` lane is a pool of solver processes loading
    ``maps`` (:class:`~geosense.serve.solvers.ProcessSignLane`)."""
    photo_threads = 1 if config.serialize_photo_queries else 2
    signs: Any = SignLane("signs", 1, config.sign_queue)
    if config.sign_processes and maps:
        signs = ProcessSignLane(dict(maps), config.sign_processes, config.sign_queue)
    return {
        "signs": signs,
        "ocr": Lane("ocr", 1, config.heavy_queue),
        "photos": Lane("photos", photo_threads, config.heavy_queue),
        "files": Lane("files", 2, 4 * config.heavy_queue),
    }

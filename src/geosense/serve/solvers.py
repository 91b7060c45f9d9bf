"""Sign solves in processes of their own (``--sign-processes N``).

One server process parses every request on its event loop (cheap: well under a millisecond)
and hands the CPU-bound sign solve (milliseconds of numpy and Python) to a pool of ``N``
solver processes, each holding its own copy of the maps, loaded once at start. The pool takes
the next solve from whichever request arrives first, whatever connection it came on, so the
cores stay evenly loaded. With ``--workers N`` instead, the kernel gives each *connection* to
one worker for its whole life: a few keep-alive clients can all land on one worker while the
other idles (measured: 8 clients, 2 workers, one worker did all the work).

A solver process ignores Ctrl-C (the server stops the pool), dies with the server (Linux's
parent-death signal), and a solver that dies mid-solve (killed, out of memory) costs the
requests it held a 503 ``Retry-After`` while the pool is started again.

Processes are started with ``spawn`` (a fresh interpreter), never forked from a server that
already runs threads and an event loop.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import multiprocessing
import os
import signal
import sys
import threading
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from geosense.serve.engines import Format, InputError, MapEngine, solve_signs
from geosense.serve.limits import Busy

log = logging.getLogger(__name__)

MAX_SIGN_PROCESSES = 64

_ENGINES: dict[str, MapEngine] = {}
"""The maps of this solver process (filled by :func:`_init`)."""


class SolverRestarted(Exception):
    """The solver process holding a request died; the pool is started again (503)."""

    def __init__(self) -> None:
        super().__init__("a sign solver process stopped and is being restarted; retry shortly")


def parent_death_signal() -> None:
    """Ask Linux to send this process SIGTERM when the thread that started it ends (no
    orphan keeps running after its server died); a no-op elsewhere."""
    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG


def _init(maps: dict[str, str], barrier: Any = None) -> None:
    """Start of a solver process: its maps loaded (and warmed) once; ``barrier``: the one
    :func:`_ready` waits on."""
    global _BARRIER
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C: the server shuts the pool down
    parent_death_signal()
    for name, path in maps.items():
        _ENGINES[name] = MapEngine.open(name, path)
    _BARRIER = barrier


_BARRIER: Any = None


START_TIMEOUT_S = 600.0
"""Longest wait for every solver process to load its maps at start, seconds."""


def _ready() -> int:
    """This process's pid once every process of the pool is ready (a process waiting here
    takes no other task, so ``processes`` of these land on ``processes`` processes)."""
    if _BARRIER is not None:
        _BARRIER.wait(START_TIMEOUT_S)
    return os.getpid()


def _solve(name: str, doc: dict[str, Any], seed: int | None, fmt: Format):
    return solve_signs(_ENGINES[name], doc, seed, fmt)


class ProcessSignLane:
    """The ``signs`` lane of :mod:`geosense.serve.runtime` run by ``processes`` solver
    processes: the same bounded queue (at most ``processes + queue`` requests in flight,
    503 beyond) and the same ``solve`` / ``stats`` / ``shutdown`` methods."""

    def __init__(self, maps: dict[str, MapEngine], processes: int, queue: int) -> None:
        if not 1 <= processes <= MAX_SIGN_PROCESSES:
            raise InputError(
                f"sign_processes must be in [0, {MAX_SIGN_PROCESSES}], got {processes}"
            )
        paths = {}
        for name, engine in maps.items():
            if engine.path is None:
                raise InputError(f"map {name!r} has no folder to load in a solver process")
            paths[name] = str(engine.path)
        self.name = "signs"
        self.threads = processes
        self.queue = queue
        self.pending = 0
        self.served = 0
        self.pids: list[int] = []
        self._paths = paths
        self._pool: ProcessPoolExecutor | None = None

    def _make_pool(self, *, whole: bool = False) -> ProcessPoolExecutor:
        ctx = multiprocessing.get_context("spawn")
        return ProcessPoolExecutor(
            self.threads,
            mp_context=ctx,
            initializer=_init,
            initargs=(self._paths, ctx.Barrier(self.threads) if whole else None),
        )

    def start(self) -> list[int]:
        """Start every solver process and wait until each has loaded its maps; their pids.
        (The pool starts one process per task submitted while none is idle, so ``processes``
        tasks at once start them all, and their barrier keeps one process from taking two.)
        """
        self._pool = self._make_pool(whole=True)
        futures = [self._pool.submit(_ready) for _ in range(self.threads)]
        try:
            self.pids = sorted({f.result() for f in futures})
        except (BrokenProcessPool, threading.BrokenBarrierError):
            self.shutdown()
            raise InputError("a sign solver process failed to start (see the log above)") from None
        return self.pids

    async def solve(
        self, engine: MapEngine, doc: dict[str, Any], seed: int | None, fmt: Format
    ) -> tuple[bytes, float, float]:
        """:func:`~geosense.serve.engines.solve_signs` in a solver process."""
        if self.pending >= self.threads + self.queue:
            raise Busy(self.name, self.pending - self.threads)
        if self._pool is None:
            self._pool = self._make_pool()
            self.pids = []  # started again, lazily: the new processes' pids are not known
        pool = self._pool
        self.pending += 1
        try:
            loop = asyncio.get_running_loop()
            return await loop.run_in_executor(pool, _solve, engine.name, doc, seed, fmt)
        except BrokenProcessPool:
            log.error("a sign solver process died; starting the pool again")
            if self._pool is pool:
                self._pool = None
                # wait: the broken pool's manager thread ends now (its processes are gone), not
                # at interpreter exit, where Python 3.11 can race it ("Bad file descriptor")
                pool.shutdown(wait=True, cancel_futures=True)
            raise SolverRestarted() from None
        finally:
            self.pending -= 1
            self.served += 1

    def stats(self) -> dict[str, Any]:
        return {
            "processes": self.threads,
            "queue": self.queue,
            "in_flight": self.pending,
            "pids": list(self.pids),
        }

    def shutdown(self) -> None:
        """Stop taking work; solves in flight finish (milliseconds: the server has already
        waited for its requests), then the processes exit and are joined here, so no pool
        thread is left for interpreter exit to race with."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

"""The Ray runtime: batch work spread over processes of one machine or over a cluster.

One small API for every batch command (``photos index``, ``eval signs``, ...)::

    with runtime(workers=2) as rt:                 # local Ray with 2 CPUs
        out = rt.map_ordered(fn, items, desc="SIFT")
        out = rt.actor_map(make_state, fn, items)  # fn(state, item); state made once per actor
        job = rt.submit(fn, arg)                   # one task running while the caller goes on
        value = job.result()

* ``workers=1`` (the default) runs everything **in-process**, in order, and never imports Ray
  (for debugging, and for the tests of the serial path).
* ``workers=N > 1`` starts a local Ray runtime with ``N`` CPUs (no dashboard) and shuts it down
  on exit.
* ``address="HOST:PORT"`` (``--ray-address``, or the ``RAY_ADDRESS`` environment variable)
  joins an existing cluster (``ray start --head`` on the head node); ``workers`` then caps the
  tasks in flight (``None``: the cluster's CPUs). The cluster is left running on exit.

Results come back **in the order of the items**, whatever order the tasks finish in, so a
parallel run gives the same output as the serial one when ``fn`` is deterministic per item
(every caller seeds per item, never from a shared generator).

Errors: a user error (:class:`~geosense.errors.GeosenseError`) raised inside a task is
re-raised in the caller as the same exception with the same one-line message (not Ray's
wrapper with a remote traceback); the tasks still in flight are cancelled. Anything else
keeps its traceback (a bug). Ctrl-C and SIGTERM (:class:`~geosense.errors.Terminated`) cancel
the tasks in flight and shut the local runtime down before they propagate.

Our additions to plain Ray: the in-process path, ordered results with a tqdm bar over
completions, the one-line error contract, and an up-front TCP check of a cluster address (an
unreachable head is a one-line :class:`~geosense.errors.InputError` within seconds, instead of
Ray's minute of retries).
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import socket
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from geosense.errors import GeosenseError, InputError

__all__ = [
    "MAX_WORKERS",
    "Pending",
    "Runtime",
    "check_address",
    "check_workers",
    "default_threads",
    "resolve_address",
    "runtime",
    "usable_cpus",
]

log = logging.getLogger(__name__)

T = TypeVar("T")
R = TypeVar("R")
S = TypeVar("S")

MAX_WORKERS = 1024
"""Largest ``--workers`` accepted (a local runtime starts one process per worker)."""

CONNECT_TIMEOUT_S = 5.0
"""Seconds the up-front TCP check of a cluster address waits for the head node."""

THREADS_ENV = "GEOSENSE_THREADS"
"""Set in every Ray worker to its task's CPUs: what "all cores" means there for the native
libraries geosense starts (ONNX Runtime's text spotting, :func:`default_threads`), so N workers
on N cores do not each start N threads."""

WORKER_NICENESS_ENV = "RAY_worker_niceness"
"""Ray's setting of its worker processes' niceness (read by the raylet from the environment)."""

_POLL_S = 0.5
"""How often the driver wakes while waiting for tasks (so Ctrl-C / SIGTERM are handled)."""


def check_workers(workers: int | None) -> int | None:
    """``workers`` checked: ``None`` or an integer in ``[1, MAX_WORKERS]``.

    >>> check_workers(2)
    2
    >>> check_workers(0)
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: --workers must be an integer in [1, 1024], got 0
    """
    if workers is None:
        return None
    if (
        isinstance(workers, bool)
        or not isinstance(workers, int)
        or not (1 <= workers <= MAX_WORKERS)
    ):
        raise InputError(f"--workers must be an integer in [1, {MAX_WORKERS}], got {workers!r}")
    return int(workers)


def resolve_address(address: str | None, workers: int | None) -> str | None:
    """The cluster to join: ``address``, else ``$RAY_ADDRESS``; ``None`` for no cluster.

    An explicit ``workers=1`` means in-process: ``$RAY_ADDRESS`` is then ignored, and an
    explicit ``address`` with it is an :class:`InputError` (the two ask for opposite things).
    """
    if address is not None:
        address = address.strip()
        if not address:
            raise InputError("--ray-address is empty")
        if workers == 1:
            raise InputError("--workers 1 runs in-process: drop --ray-address (or raise --workers)")
        return address
    if workers == 1:
        return None
    env = os.environ.get("RAY_ADDRESS", "").strip()
    return env or None


def check_address(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Raise :class:`InputError` unless the head node at ``address`` (``HOST:PORT``, or
    ``ray://HOST:PORT``) accepts a TCP connection within ``timeout_s``. ``"auto"`` and
    ``"local"`` (Ray's own discovery of a cluster started on this machine) are not checked.

    >>> check_address("nonsense")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: --ray-address must be HOST:PORT (...), got 'nonsense'
    """
    if address in ("auto", "local"):
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError(
            f"--ray-address must be HOST:PORT (ray://HOST:PORT, or auto), got {address!r}"
        )
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise InputError(f"cannot reach the Ray cluster at {address}: {reason}") from None


def default_threads() -> int:
    """Threads a stage asked for "all cores" should start: ``$GEOSENSE_THREADS`` inside a Ray
    worker (its task's CPUs), else the CPUs this process may run on (``taskset``, a cgroup
    cpuset: ``os.sched_getaffinity``; the machine's cores where that is not available)."""
    try:
        n = int(os.environ.get(THREADS_ENV, "0"))
    except ValueError:
        n = 0
    return n if n > 0 else usable_cpus()


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity mask), at least 1.

    >>> usable_cpus() >= 1
    True
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not on Linux
        return max(1, os.cpu_count() or 1)


def _in_worker(threads: float) -> None:
    os.environ[THREADS_ENV] = str(max(1, int(threads)))


# ------------------------------------------------------------------------- task wrappers
@dataclass(frozen=True)
class _UserError:
    """A user error raised inside a task, carried back as a value (type + message)."""

    error: GeosenseError


def _call(fn: Callable[..., R], *args: Any) -> R | _UserError:
    try:
        return fn(*args)
    except GeosenseError as exc:
        return _UserError(exc)


def _task(threads: float, fn: Callable[..., R], *args: Any) -> R | _UserError:
    _in_worker(threads)
    return _call(fn, *args)


def _unwrap(value: Any) -> Any:
    if isinstance(value, _UserError):
        raise value.error
    return value


class _StatefulCall:
    """What an actor runs: ``state = make_state()`` once, then ``fn(state, item)`` per call."""

    def __init__(self, make_state: Callable[[], Any], threads: float = 1.0) -> None:
        _in_worker(threads)
        out = _call(make_state)
        self.state = out
        self.error = out if isinstance(out, _UserError) else None

    def run(self, fn: Callable[[Any, Any], Any], item: Any) -> Any:
        if self.error is not None:
            return self.error
        return _call(fn, self.state, item)


# ------------------------------------------------------------------------------ runtime
@dataclass
class Pending(Generic[R]):
    """A task started by :meth:`Runtime.submit`: a Ray object ref, or (in-process) its value."""

    value: Any = None
    ref: Any = None
    ray: Any = None

    def result(self) -> R:
        """Wait for the task (waking every half second, so Ctrl-C / SIGTERM are handled) and
        return its value; a user error raised in it is re-raised here as itself. The task is
        cancelled if the wait is interrupted."""
        if self.ref is None:
            return _unwrap(self.value)
        ray, ref = self.ray, self.ref
        try:
            while not ray.wait([ref], num_returns=1, timeout=_POLL_S)[0]:
                pass
            try:
                self.value = ray.get(ref)
            except ray.exceptions.RayTaskError as exc:
                cause = getattr(exc, "cause", None)
                if isinstance(cause, BaseException):
                    raise cause from None
                raise
            self.ref = None
        finally:
            self.cancel()
        return _unwrap(self.value)

    def cancel(self) -> None:
        """Stop the task if it still runs (after an error elsewhere); no-op when done."""
        if self.ref is not None:
            with contextlib.suppress(Exception):
                self.ray.cancel(self.ref, force=True)
            self.ref = None


@dataclass
class Runtime:
    """A place to run tasks: in-process (``ray is None``) or a Ray runtime.

    ``workers`` is how many tasks run at once (``None`` on a cluster: its CPUs).
    """

    workers: int | None
    address: str | None = None
    ray: Any = None

    @property
    def in_process(self) -> bool:
        return self.ray is None

    @property
    def parallelism(self) -> int:
        """How many tasks (or actors) run at once."""
        if self.ray is None:
            return 1
        if self.workers is not None:
            return self.workers
        return max(1, int(self.ray.cluster_resources().get("CPU", 1)))

    def map_ordered(
        self,
        fn: Callable[[T], R],
        items: Sequence[T],
        *,
        desc: str | None = None,
        unit: str = "item",
        progress: bool = True,
        num_cpus: float = 1.0,
        size: Callable[[T], int] | None = None,
    ) -> list[R]:
        """``[fn(item) for item in items]`` (see :meth:`imap_ordered`)."""
        return list(
            self.imap_ordered(
                fn, items, desc=desc, unit=unit, progress=progress, num_cpus=num_cpus, size=size
            )
        )

    def imap_ordered(
        self,
        fn: Callable[[T], R],
        items: Sequence[T],
        *,
        desc: str | None = None,
        unit: str = "item",
        progress: bool = True,
        num_cpus: float = 1.0,
        size: Callable[[T], int] | None = None,
    ) -> Iterator[R]:
        """``fn(item)`` for each item, as Ray tasks of ``num_cpus`` each, yielded in the order
        of ``items`` as soon as every earlier one is done (a consumer writes them in order
        while later tasks run; at most ``2 * parallelism`` results wait in memory).

        A tqdm bar over completions on stderr (``progress``); ``size(item)`` is how many
        ``unit`` an item counts for on the bar (default 1). ``fn`` and the items must be
        picklable (module-level functions, dataclasses, paths); on a cluster every path they
        name must be on storage all nodes see.
        """
        from tqdm import tqdm

        items = list(items)
        weight = size or (lambda _: 1)
        total = sum(weight(it) for it in items)
        bar = tqdm(total=total, desc=desc, unit=unit, disable=None if progress else True)
        with bar:
            if self.ray is None:
                for it in items:
                    value = fn(it)
                    bar.update(weight(it))
                    yield value
                return
            ray = self.ray
            task = ray.remote(num_cpus=num_cpus, max_retries=0)(_task)
            fn_ref = ray.put(fn)
            window = max(1, self.parallelism) * 2  # one queued task per worker keeps it busy
            yield from self._drive(
                len(items),
                lambda i: task.remote(num_cpus, fn_ref, items[i]),
                window,
                lambda i: bar.update(weight(items[i])),
            )

    def submit(self, fn: Callable[..., R], *args: Any, num_cpus: float = 1.0) -> Pending[R]:
        """Start ``fn(*args)`` as one Ray task of ``num_cpus`` while the caller goes on (a
        vocabulary trained while other tasks extract features); in-process it runs now, to
        the end. :meth:`Pending.result` returns its value (a user error re-raised as itself)."""
        if self.ray is None:
            try:
                return Pending(value=fn(*args))
            except GeosenseError as exc:
                return Pending(value=_UserError(exc))
        task = self.ray.remote(num_cpus=num_cpus, max_retries=0)(_task)
        return Pending(ref=task.remote(num_cpus, fn, *args), ray=self.ray)

    def actor_map(
        self,
        make_state: Callable[[], S],
        fn: Callable[[S, T], R],
        items: Sequence[T],
        *,
        desc: str | None = None,
        unit: str = "item",
        progress: bool = True,
        num_cpus: float = 1.0,
    ) -> list[R]:
        """``[fn(state, item) for item in items]`` with ``state = make_state()`` made once per
        worker (a Ray actor of ``num_cpus``: a map or an index loaded once, not per item);
        results in the order of ``items``. In-process: one state, items in order."""
        from tqdm import tqdm

        items = list(items)
        bar = tqdm(total=len(items), desc=desc, unit=unit, disable=None if progress else True)
        with bar:
            if self.ray is None:
                state = make_state()
                out = []
                for it in items:
                    out.append(fn(state, it))
                    bar.update(1)
                return out
            if not items:
                return []
            ray = self.ray
            actor_cls = ray.remote(num_cpus=num_cpus, max_restarts=0)(_StatefulCall)
            n = min(self.parallelism, len(items))
            state_ref = ray.put(make_state)  # a map or an index: shipped once, not per actor
            actors = [actor_cls.remote(state_ref, num_cpus) for _ in range(n)]
            fn_ref = ray.put(fn)
            free = list(range(n))
            owner: dict[int, int] = {}

            def submit(i: int) -> Any:
                a = free.pop()
                owner[i] = a
                return actors[a].run.remote(fn_ref, items[i])

            def done(i: int) -> None:
                free.append(owner.pop(i))
                bar.update(1)

            try:
                return list(self._drive(len(items), submit, len(items), done, lambda: bool(free)))
            finally:
                for a in actors:
                    with contextlib.suppress(Exception):
                        ray.kill(a)

    def _drive(
        self,
        n: int,
        submit: Callable[[int], Any],
        window: int,
        done: Callable[[int], None],
        can_submit: Callable[[], bool] = lambda: True,
    ) -> Iterator[Any]:
        """Yield the results of tasks ``0..n-1`` in order: ``submit(i)`` starts task ``i``
        (an object ref) once fewer than ``window`` tasks are started and not yet yielded;
        ``done(i)`` is called when task ``i`` finishes. What is in flight is cancelled on any
        error, Ctrl-C, SIGTERM or an abandoned generator."""
        ray = self.ray
        ready: dict[int, Any] = {}
        pending: dict[Any, int] = {}
        nxt = first = 0
        try:
            while first < n:
                while nxt < n and nxt - first < window and can_submit():
                    pending[submit(nxt)] = nxt
                    nxt += 1
                if first not in ready:
                    got, _ = ray.wait(list(pending), num_returns=1, timeout=_POLL_S)
                    for ref in got:
                        i = pending.pop(ref)
                        try:
                            value = ray.get(ref)
                        except ray.exceptions.RayTaskError as exc:
                            cause = getattr(exc, "cause", None)
                            if isinstance(cause, BaseException):
                                raise cause from None
                            raise
                        ready[i] = _unwrap(value)
                        done(i)
                while first in ready:
                    yield ready.pop(first)
                    first += 1
        finally:
            for ref in pending:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)


@contextlib.contextmanager
def runtime(workers: int | None = 1, address: str | None = None) -> Iterator[Runtime]:
    """The runtime for ``workers`` / ``address`` (see the module docstring), shut down on exit.

    ``workers=None`` and no address (argument or ``$RAY_ADDRESS``) is in-process. A Ray that
    is already initialised in this process (a test, a notebook) is used as it is and left
    running.

    Raises
    ------
    InputError
        ``workers`` outside ``[1, MAX_WORKERS]``, ``workers=1`` with an address, a malformed
        or unreachable cluster address, or Ray refusing to start.
    """
    workers = check_workers(workers)
    addr = resolve_address(address, workers)
    if addr is None and (workers is None or workers == 1):
        yield Runtime(workers=1)
        return
    if addr is not None:
        check_address(addr)
    ray, started = _start(workers, addr)
    try:
        yield Runtime(workers=workers, address=addr, ray=ray)
    finally:
        if started:
            with contextlib.suppress(Exception):
                ray.shutdown()


def _start(workers: int | None, address: str | None) -> tuple[Any, bool]:
    """Import Ray and initialise it (local with ``workers`` CPUs, or joining ``address``);
    returns ``(ray, started_here)``. The caller's SIGINT/SIGTERM handlers are kept."""
    try:
        import ray
    except ImportError:  # pragma: no cover - ray is a dependency
        raise InputError("--workers > 1 needs Ray: pip install 'ray>=2.9'") from None
    if ray.is_initialized():
        return ray, False
    handlers = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(ValueError):
            handlers[sig] = signal.getsignal(sig)
    kwargs: dict[str, Any] = {
        "include_dashboard": False,
        "log_to_driver": logging.getLogger("geosense").isEnabledFor(logging.INFO),
        "logging_level": logging.WARNING,
        "configure_logging": True,
    }
    if address is None:  # resolve_address found no $RAY_ADDRESS either
        kwargs["num_cpus"] = workers
        # Ray starts its workers at nice 15; ours do the command's work while this process
        # waits, so they run at the priority the in-process path runs at (on a busy machine
        # nice-15 workers got ~20 % of a core each: measured, docs/scale.md)
        os.environ.setdefault(WORKER_NICENESS_ENV, "0")
    else:
        kwargs["address"] = address
    try:
        ray.init(**kwargs)
    except (ConnectionError, RuntimeError, ValueError, TimeoutError) as exc:
        from geosense.errors import first_line

        where = f"join the Ray cluster at {address}" if address else "start a local Ray runtime"
        raise InputError(f"cannot {where}: {first_line(exc)}") from None
    finally:
        for sig, h in handlers.items():
            with contextlib.suppress(ValueError, TypeError):
                signal.signal(sig, h)
    log.info("Ray runtime: %s", ray.cluster_resources())
    return ray, True

"""Starting and stopping the server: names and paths checked, the socket bound, uvicorn run.

One worker (the default) loads everything in this process and serves it. ``workers > 1``
starts uvicorn's supervisor: the socket is bound here once, and each worker process loads
its own copy of the maps and indexes (their names and paths reach the workers through the
environment, see :data:`~geosense.serve.app.SPEC_ENV`), so the CPU-bound sign solves of
different requests run on different cores.

Stopping: SIGTERM or Ctrl-C stops accepting connections, lets requests in flight finish (up
to ``graceful_timeout_s``), then exits with code 0.
"""

from __future__ import annotations

import contextlib
import ipaddress
import json
import logging
import os
import re
import signal
import socket
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path

from geosense.serve.engines import GeosenseError, InputError, probe_index, probe_map
from geosense.serve.limits import ServeConfig

log = logging.getLogger(__name__)

NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
MAX_WORKERS = 64


def parse_named(values: list[str], option: str) -> dict[str, Path]:
    """``["NAME=PATH", ...]`` -> ``{NAME: PATH}``; one-line errors for a missing ``=``, a bad
    or repeated name.

    >>> parse_named(["munich=maps/munich"], "--map")
    {'munich': PosixPath('maps/munich')}
    >>> parse_named(["maps/munich"], "--map")
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: --map expects NAME=PATH, got 'maps/munich'
    """
    out: dict[str, Path] = {}
    for v in values:
        name, sep, path = v.partition("=")
        if not sep or not path:
            raise InputError(f"{option} expects NAME=PATH, got {v!r}")
        if not NAME_RE.match(name):
            raise InputError(
                f"{option}: name {name!r} must be 1-64 letters, digits, '.', '_' or '-' "
                "(starting with a letter or digit)"
            )
        if name in out:
            raise InputError(f"{option}: name {name!r} given twice")
        out[name] = Path(path)
    return out


def check_host(host: str) -> str:
    """An IP address to listen on (``localhost`` means 127.0.0.1); warns when it is not a
    loopback address."""
    if host == "localhost":
        return "127.0.0.1"
    try:
        ip = ipaddress.ip_address(host)
    except ValueError:
        raise InputError(f"--host must be an IP address, got {host!r}") from None
    if not ip.is_loopback:
        log.warning("listening on %s: the API is reachable from other machines", host)
    return host


def bind(host: str, port: int) -> socket.socket:
    """A listening-ready TCP socket on ``host:port`` (InputError when it cannot be bound)."""
    if not 1 <= port <= 65535:
        raise InputError(f"--port must be in [1, 65535], got {port}")
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise InputError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    sock.set_inheritable(True)
    return sock


@contextlib.contextmanager
def _stop_quietly() -> Iterator[None]:
    """SIGTERM and SIGINT handlers that do nothing while uvicorn runs: uvicorn catches the
    signal, shuts down gracefully, then raises it again for the handler it found, which is
    this one, so a stopped server exits 0 instead of dying of the signal."""
    previous = {s: signal.signal(s, lambda *_: None) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def serve(
    maps: Mapping[str, Path],
    indexes: Mapping[str, Path],
    *,
    config: ServeConfig | None = None,
    host: str = "127.0.0.1",
    port: int = 8080,
    workers: int = 1,
    root_path: str = "",
    access_log: bool = True,
    proxy_headers: bool = False,
    forwarded_allow_ips: str | None = None,
) -> None:
    """Load the maps and indexes and serve them until SIGTERM / Ctrl-C.

    Raises
    ------
    InputError
        Bad host, port or worker count, a port already in use.
    MapError, PhotoIndexError
        A map or index that cannot be opened.
    """
    import uvicorn

    from geosense.serve.app import SPEC_ENV, create_app
    from geosense.serve.runtime import Runtime

    cfg = config or ServeConfig()
    if not maps and not indexes:
        raise InputError("nothing to serve: give at least one --map NAME=PATH or --index")
    if not 1 <= workers <= MAX_WORKERS:
        raise InputError(f"--workers must be in [1, {MAX_WORKERS}], got {workers}")
    if root_path and (not root_path.startswith("/") or root_path.endswith("/")):
        raise InputError(f"--root-path must start with '/' and not end with one: {root_path!r}")
    host = check_host(host)
    for p in maps.values():
        probe_map(p)
    for p in indexes.values():
        probe_index(p)
    common = dict(
        log_level="info",
        access_log=access_log,
        proxy_headers=proxy_headers,
        forwarded_allow_ips=forwarded_allow_ips,
        timeout_graceful_shutdown=max(1, round(cfg.graceful_timeout_s)),
        server_header=False,
        root_path=root_path,
    )
    if workers == 1:
        runtime = Runtime.load(maps, indexes, cfg)  # errors before the port is taken
        sock = bind(host, port)
        app = create_app(runtime)
        _announce(host, port, maps, indexes, workers)
        server = uvicorn.Server(uvicorn.Config(app, **common))
        with _stop_quietly():
            server.run(sockets=[sock])
        if not server.started:
            raise GeosenseError("the server did not start (see the log above)")
        return

    from uvicorn.supervisors import Multiprocess

    sock = bind(host, port)
    spec = {
        "maps": {k: str(Path(v).resolve()) for k, v in maps.items()},
        "indexes": {k: str(Path(v).resolve()) for k, v in indexes.items()},
        "config": _config_dict(cfg),
    }
    os.environ[SPEC_ENV] = json.dumps(spec)
    ucfg = uvicorn.Config(
        "geosense.serve.app:app_from_env", factory=True, workers=workers, **common
    )
    _announce(host, port, maps, indexes, workers)
    supervisor = Multiprocess(ucfg, sockets=[sock])
    supervisor.run()
    failed = [p for p in supervisor.processes if p.exitcode == 3]
    if failed:
        raise GeosenseError("a worker process failed to start (see the log above)")


def _config_dict(cfg: ServeConfig) -> dict[str, object]:
    from geosense.serve.engines import config_dict

    return config_dict(cfg)


def _announce(
    host: str, port: int, maps: Mapping[str, Path], indexes: Mapping[str, Path], workers: int
) -> None:
    shown = f"[{host}]" if ":" in host else host
    what = ", ".join([*(f"map {n}" for n in maps), *(f"index {n}" for n in indexes)])
    print(
        f"geosense serve: http://{shown}:{port}/ ({what}; {workers} worker"
        f"{'s' if workers > 1 else ''}); stop with Ctrl-C or SIGTERM",
        file=sys.stderr,
        flush=True,
    )

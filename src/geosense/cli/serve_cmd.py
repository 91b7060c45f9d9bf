"""`geosense serve`: the HTTP API and the map page."""

from __future__ import annotations

from pathlib import Path

import typer


def serve(
    maps: list[str] | None = typer.Option(
        None, "--map", help="NAME=PATH of a map folder or tile folder (repeatable)."
    ),
    indexes: list[str] | None = typer.Option(
        None, "--index", help="NAME=PATH of a photo index (repeatable)."
    ),
    host: str = typer.Option(
        "127.0.0.1", "--host", help="IP address to listen on (other machines: 0.0.0.0)."
    ),
    port: int = typer.Option(8080, "--port", help="TCP port."),
    workers: int = typer.Option(
        1, "--workers", help="Worker processes, each with its own copy of the maps (~cores)."
    ),
    sign_processes: int | None = typer.Option(
        None,
        "--sign-processes",
        help="Sign solver processes fed by each server process (~cores; 0: in-thread). "
        "Spreads solves evenly whatever connection they arrive on.",
    ),
    limits: Path | None = typer.Option(
        None, "--limits", help="JSON file of limits (see docs/serve.md)."
    ),
    settings: list[str] | None = typer.Option(
        None, "--set", help="Change one limit, e.g. --set max_photos=4 (repeatable)."
    ),
    root_path: str = typer.Option(
        "", "--root-path", help="Path prefix behind a reverse proxy, e.g. /geosense."
    ),
    proxy_headers: bool = typer.Option(
        False, "--proxy-headers", help="Trust X-Forwarded-For/-Proto from --forwarded-allow-ips."
    ),
    forwarded_allow_ips: str | None = typer.Option(
        None, "--forwarded-allow-ips", help="Proxy addresses trusted with --proxy-headers."
    ),
    access_log: bool = typer.Option(True, "--access-log/--no-access-log", help="Log requests."),
) -> None:
    """Serve the maps and photo indexes over HTTP: the JSON API and a map page at /."""
    from geosense.serve.engines import load_config, load_config_file, parse_settings
    from geosense.serve.limits import ServeConfig
    from geosense.serve.run import parse_named
    from geosense.serve.run import serve as run_server

    base = load_config_file(ServeConfig, limits) if limits is not None else ServeConfig()
    cfg = load_config(ServeConfig, parse_settings(settings or []), base=base)
    if sign_processes is not None:
        cfg = load_config(ServeConfig, {"sign_processes": sign_processes}, base=cfg)
    run_server(
        parse_named(maps or [], "--map"),
        parse_named(indexes or [], "--index"),
        config=cfg,
        host=host,
        port=port,
        workers=workers,
        root_path=root_path,
        access_log=access_log,
        proxy_headers=proxy_headers,
        forwarded_allow_ips=forwarded_allow_ips,
    )

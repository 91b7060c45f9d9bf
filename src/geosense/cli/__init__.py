"""The ``geosense`` command line: one Typer app, one module per command group.

Each subcommand is a thin layer over the library. User errors (:class:`GeosenseError`) are
printed as one line on stderr with exit code 2; nothing else is caught.
"""

from __future__ import annotations

import logging
import sys

import typer

from geosense._version import __version__
from geosense.cli import demo_cmd, eval_cmd, map_cmd, photos_cmd, serve_cmd, signs_cmd, sim_cmd
from geosense.errors import GeosenseError

app = typer.Typer(
    name="geosense",
    help="Where am I? Localize a camera from shop signs on OpenStreetMap or geotagged photos.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.add_typer(map_cmd.app, name="map")
app.add_typer(signs_cmd.app, name="signs")
app.add_typer(photos_cmd.app, name="photos")
app.add_typer(sim_cmd.app, name="simulate")
app.add_typer(eval_cmd.app, name="eval")
app.command("demo")(demo_cmd.demo)
app.command("serve")(serve_cmd.serve)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"geosense {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    verbose: int = typer.Option(
        0, "--verbose", "-v", count=True, help="More log output (-vv: debug)."
    ),
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    level = logging.WARNING if verbose == 0 else logging.INFO if verbose == 1 else logging.DEBUG
    logging.basicConfig(
        level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr
    )


def _is_usage_error(exc: BaseException) -> bool:
    """A Click/Typer usage error (bad option, missing argument): it prints itself."""
    mod = type(exc).__module__
    return (mod.startswith("click") or mod.startswith("typer")) and hasattr(exc, "show")


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point; returns the process exit code."""
    try:
        rc = app(args=argv, standalone_mode=False)
    except GeosenseError as exc:
        print(f"geosense: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except typer.Abort:
        print("geosense: aborted", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print("geosense: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if _is_usage_error(exc):
            exc.show()  # type: ignore[attr-defined]
            return int(getattr(exc, "exit_code", 2))
        raise
    return int(rc) if isinstance(rc, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

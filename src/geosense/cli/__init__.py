"""The ``geosense`` command line: one Typer app, one module per command group.

Each subcommand is a thin layer over the library: it parses, calls one library function and
prints. User errors (:class:`GeosenseError`) and parser errors are printed as one line on stderr
with exit code 2; Ctrl-C exits with 130 and SIGTERM with 143; anything else is a bug and keeps
its traceback.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import sys
from collections.abc import Iterator

import typer

from geosense._version import __version__
from geosense.cli import demo_cmd, eval_cmd, map_cmd, photos_cmd, serve_cmd, signs_cmd, sim_cmd
from geosense.cli._common import guard_options
from geosense.errors import GeosenseError, Terminated, one_line

app = typer.Typer(
    name="geosense",
    help="Where am I? Localize a camera from shop signs on OpenStreetMap or geotagged photos.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts are plain: "[seed, pose_id]" must not vanish as markup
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


_INTERRUPTED = 130
"""Exit code of Ctrl-C (128 + SIGINT)."""


def _is_click_error(exc: BaseException) -> bool:
    """An error of the command-line parser (bad option, missing argument, bad value)."""
    mod = type(exc).__module__
    return (mod.startswith("click") or mod.startswith("typer")) and hasattr(exc, "format_message")


def _usage_message(exc: Exception) -> str:
    """One line for a parser error: what is wrong, and where to look."""
    text = one_line(exc.format_message()) or type(exc).__name__  # type: ignore[attr-defined]
    ctx = getattr(exc, "ctx", None)
    path = getattr(ctx, "command_path", None)
    return f"{text} (see '{path} --help')" if path else text


def _on_sigterm(signum: int, frame: object) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # the clean-up must not be cut short again
    raise Terminated()


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """Turn SIGTERM into :class:`Terminated` while a command runs, so that every atomic output
    deletes its temporary folder (only possible in the main thread; elsewhere a no-op)."""
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _raised_from(exc: BaseException, kind: type[Terminated]) -> Terminated | None:
    """The ``kind`` exception that ``exc`` was raised from or during, if any (a native library
    that is interrupted by our SIGTERM handler re-raises it as its own error)."""
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, kind):
            return cur
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return None


def _error(message: str) -> None:
    print(f"geosense: error: {one_line(message) or 'unknown error'}", file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point; returns the process exit code.

    User errors and parser errors print one line ``geosense: error: ...`` and give 2; Ctrl-C
    gives 130 and SIGTERM 143, after every output under construction has been cleaned up.
    """
    try:
        with _sigterm_raises():
            command = guard_options(typer.main.get_command(app))
            rc = command.main(args=argv, prog_name="geosense", standalone_mode=False)
        if rc == _INTERRUPTED:  # Typer turns a KeyboardInterrupt into this return value
            raise KeyboardInterrupt
    except GeosenseError as exc:
        _error(str(exc) or type(exc).__name__)
        return exc.exit_code
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except typer.Abort:
        print("geosense: aborted", file=sys.stderr, flush=True)
        return 130
    except KeyboardInterrupt:
        print("geosense: interrupted", file=sys.stderr, flush=True)
        return _INTERRUPTED
    except Terminated as exc:
        print("geosense: terminated", file=sys.stderr, flush=True)
        return exc.exit_code
    except Exception as exc:
        terminated = _raised_from(exc, Terminated)
        if terminated is not None:  # SIGTERM inside a C extension's import or callback
            print("geosense: terminated", file=sys.stderr, flush=True)
            return terminated.exit_code
        if type(exc).__name__ == "NoArgsIsHelpError":  # a group called alone: its help
            exc.show()  # type: ignore[attr-defined]
            return 2
        if _is_click_error(exc):
            _error(_usage_message(exc))
            return 2
        raise
    return int(rc) if isinstance(rc, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

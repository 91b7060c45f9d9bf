"""User-facing error types.

Every error a user can cause (bad file, bad argument, unknown map) is raised as a subclass of
:class:`GeosenseError`. The CLI catches these and prints one line on stderr with exit code 2;
anything else is a bug and keeps its traceback.
"""

from __future__ import annotations


class GeosenseError(Exception):
    """Base class of all user errors (exit code 2 in the CLI)."""

    exit_code = 2


class InputError(GeosenseError):
    """A bad input file or argument: unreadable image, malformed JSON, NaN heading, ..."""


class MapError(GeosenseError):
    """A landmark map that cannot be built or loaded (bad OSM file, missing or corrupt map)."""


class PhotoIndexError(GeosenseError):
    """A photo index that is missing, corrupt or incompatible."""


IndexError_ = PhotoIndexError  # deprecated name (it read like the builtin), kept for one release


class DatasetError(GeosenseError):
    """A simulated or evaluation dataset that is missing, malformed or incompatible."""


class Terminated(BaseException):
    """The process was asked to stop (SIGTERM). Like ``KeyboardInterrupt`` it is not an
    ``Exception``, so no step swallows it, and every atomic output cleans up on its way out;
    the command line exits with 143 (128 + SIGTERM)."""

    exit_code = 143


def one_line(text: str) -> str:
    """``text`` as one line: its non-blank lines joined with ``"; "``.

    >>> one_line("bad header\\n\\n  at offset 12 ")
    'bad header; at offset 12'
    """
    return "; ".join(line.strip() for line in text.splitlines() if line.strip())


def first_line(exc: BaseException) -> str:
    """The first line of an exception's message (its type name when the message is empty), for
    the one-line errors a library's exception is turned into.

    >>> first_line(RuntimeError("bad header\\n  at offset 12"))
    'bad header'
    >>> first_line(ValueError())
    'ValueError'
    """
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__

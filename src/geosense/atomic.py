"""Atomic, guarded outputs: nothing half-written at a user's output path, nothing else replaced.

Files are written to a temporary sibling and ``os.replace``-d into place (atomic on POSIX within
one file system). Folders are built in a temporary sibling folder and renamed at the end; an
error, Ctrl-C or SIGTERM (which the command line turns into :class:`~geosense.errors.Terminated`)
deletes the temporary folder and leaves the previous output as it was.

Every output folder has a *kind* (``"landmark-map"``, ``"signs-report"``, ...) and carries a
marker file, :data:`MARKER`, naming it. An existing folder may be replaced only by an output of
the same kind: one with the marker, or one written before markers existed, recognised by its own
metadata file (:data:`OUTPUT_KINDS`). An empty folder is always accepted. The working directory
and its parents are never replaced, whatever they contain.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from geosense.errors import InputError

MARKER = ".geosense-output.json"
"""Name of the marker file in every output folder: ``{"kind": KIND, "marker_version": 1}``."""

OUTPUT_KINDS: dict[str, tuple[str, str, str | None]] = {
    "landmark-map": ("meta.json", "format", "geosense-map"),
    "map-tiles": ("tiles.json", "format", "geosense-tiles"),
    "photo-index": ("index.json", "format", "geosense-photo-index"),
    "sharded-photo-index": ("shards.json", "format", "geosense-sharded-photo-index"),
    "scene-model": ("scene.json", "format", "geosense-scene"),
    "signs-dataset": ("manifest.json", "format", "geosense-signs-dataset"),
    "photos-dataset": ("manifest.json", "format", "geosense-photos-dataset"),
    "eval-report": ("results.json", "geosense_version", None),
    "demo": ("summary.json", "timings_s", None),
}
"""Output kinds and how an output written before :data:`MARKER` existed is recognised:
``kind -> (file, key, value)``: ``file`` is a JSON object whose ``key`` equals ``value``
(``None``: the key is present). Kinds not listed here are recognised by the marker only."""

_TITLES = {
    "landmark-map": "landmark map",
    "map-tiles": "map tile set",
    "photo-index": "photo index",
    "sharded-photo-index": "sharded photo index",
    "scene-model": "scene model",
    "signs-dataset": "sign dataset",
    "photos-dataset": "photo dataset",
    "eval-report": "evaluation report",
    "demo": "demo output",
}


def _title(kind: str) -> str:
    return _TITLES.get(kind, kind)


def _a(kind: str) -> str:
    title = _title(kind)
    return f"{'an' if title[0] in 'aeiou' else 'a'} {title}"


_OUTPUT_ERRNOS = {errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOSPC, errno.EDQUOT}


def sha256_file(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of a file's bytes, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_parent(path: str | os.PathLike[str]) -> Path:
    """Raise :class:`InputError` unless the folder that would hold ``path`` exists."""
    path = Path(path)
    parent = path.parent
    if not parent.is_dir():
        raise InputError(f"output folder does not exist: {parent}")
    return path


# ----------------------------------------------------------------------------- output kinds
def _read_json_object(path: Path) -> dict[str, Any] | None:
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.loads(f.read(1 << 20))
    except (OSError, ValueError, RecursionError):
        return None
    return doc if isinstance(doc, dict) else None


def output_kind(path: str | os.PathLike[str]) -> str | None:
    """The kind of geosense output the folder ``path`` holds, or ``None``.

    The marker file decides; without one, the legacy metadata files of :data:`OUTPUT_KINDS`.

    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     before = output_kind(d)
    ...     _ = Path(d, "meta.json").write_text('{"format": "geosense-map", "version": 1}')
    ...     (before, output_kind(d))
    (None, 'landmark-map')
    """
    path = Path(path)
    if not path.is_dir():
        return None
    marker = _read_json_object(path / MARKER)
    if marker is not None and isinstance(marker.get("kind"), str):
        return str(marker["kind"])
    for kind, (file, key, value) in OUTPUT_KINDS.items():
        doc = _read_json_object(path / file) if (path / file).is_file() else None
        if doc is not None and key in doc and (value is None or doc[key] == value):
            return kind
    return None


def _guarded(path: Path) -> str | None:
    """Why ``path`` may never be an output folder (the working directory or a parent of it)."""
    try:
        target, cwd = path.resolve(), Path.cwd().resolve()
    except (OSError, RuntimeError):
        return None
    if target == cwd:
        return "it is the working directory"
    if target in cwd.parents:
        return "it contains the working directory"
    return None


def check_output_location(path: str | os.PathLike[str]) -> Path:
    """The checks of an output folder that need no kind: its parent folder exists and can be
    written, it is not the working directory or a parent of it, and it is not an existing file.
    The command line runs them on every ``-o`` while parsing, before any work starts.

    Raises
    ------
    InputError
        One line saying which check failed.
    """
    path = check_parent(path)
    why = _guarded(path)
    if why:
        raise InputError(f"refusing to write an output to {path}: {why}")
    if path.exists() and not path.is_dir():
        raise InputError(f"output path exists and is not a folder: {path}")
    _probe_writable(path)
    return path


def _probe_writable(path: Path) -> None:
    """Create and remove a hidden folder beside ``path``: a read-only or full disk is reported
    now, not after the work whose result could not be written."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".probe", dir=path.parent))
    except OSError as exc:
        err = _as_input_error(exc, path)
        if err is None:
            raise InputError(f"cannot write {path}: {(exc.strerror or str(exc)).lower()}") from None
        raise err from None


def check_output_dir(
    path: str | os.PathLike[str], *, kind: str | None = None, overwrite: bool = True
) -> Path:
    """Check that ``path`` may receive a new output folder of ``kind``; return it as a Path.

    Call it before expensive work so that a refused output is reported at once;
    :func:`output_dir` calls it again.

    Parameters
    ----------
    path : the output folder a user asked for.
    kind : the kind of output (:data:`OUTPUT_KINDS`); ``None`` accepts only a missing or empty
        folder.
    overwrite : when false, an existing non-empty folder is refused even if it is of ``kind``.

    Raises
    ------
    InputError
        The parent folder is missing; ``path`` is a file, the working directory or one of its
        parents; or ``path`` is a non-empty folder that is not a geosense output of ``kind``.
    """
    path = check_output_location(path)
    if not path.is_dir():
        return path
    try:
        empty = not any(path.iterdir())
    except OSError as exc:
        raise InputError(f"cannot read output folder {path}: {exc.strerror or exc}") from None
    if empty:
        return path
    if not overwrite:
        raise InputError(f"output folder exists and is not empty: {path}")
    found = output_kind(path)
    if kind is not None and found == kind:
        return path
    if found is not None:
        want = _a(kind) if kind else "a new output"
        raise InputError(
            f"{path} holds a geosense {_title(found)}, not {want}: refusing to replace it "
            "(choose a new or empty folder)"
        )
    raise InputError(
        f"output folder {path} exists and is not a geosense {_title(kind or 'output')}: "
        "refusing to replace it (choose a new or empty folder)"
    )


def _is_ours(name: str | bytes | int, path: Path) -> bool:
    """Whether a file named in an ``OSError`` is the output folder ``path``, its temporary or
    previous sibling, something inside them, or the folder that holds them."""
    if isinstance(name, int):
        return False
    where = Path(os.fsdecode(name)).absolute()
    parent = path.parent.absolute()
    if where == parent:
        return True
    for p in (where, *where.parents):
        if p.parent == parent:
            return p.name.lstrip(".").startswith(path.name)
    return False


def _as_input_error(exc: OSError, path: Path) -> InputError | None:
    """The user's error behind an ``OSError`` while writing ``path`` (permissions, a full or
    read-only disk), or ``None`` for anything else (an input file it failed to read, say)."""
    if exc.errno not in _OUTPUT_ERRNOS:
        return None
    if any(n is not None and not _is_ours(n, path) for n in (exc.filename, exc.filename2)):
        return None
    reason = exc.strerror or os.strerror(exc.errno or 0)
    return InputError(f"cannot write {path}: {reason.lower()}")


def write_marker(folder: str | os.PathLike[str], kind: str) -> Path:
    """Write the :data:`MARKER` of ``kind`` into ``folder`` (what :func:`output_dir` does)."""
    doc = {"kind": kind, "marker_version": 1}
    marker = Path(folder) / MARKER
    marker.write_text(json.dumps(doc) + "\n", encoding="utf-8")
    return marker


# ----------------------------------------------------------------------------------- files
def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; return the path.

    Raises
    ------
    InputError
        The folder is missing, or ``path`` cannot be written (permissions, disk full).
    """
    path = Path(path)
    check_parent(path)
    if path.is_dir():
        raise InputError(f"output path is a folder: {path}")
    tmp: str | None = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        if isinstance(exc, OSError) and (err := _as_input_error(exc, path)) is not None:
            raise err from None
        raise
    return path


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike[str], obj: Any, *, indent: int | None = 2) -> Path:
    """Write ``obj`` as JSON (UTF-8, no ASCII escaping) atomically."""
    return write_text(path, json.dumps(obj, indent=indent, ensure_ascii=False) + "\n")


# --------------------------------------------------------------------------------- folders
@contextlib.contextmanager
def output_dir(
    path: str | os.PathLike[str],
    *,
    kind: str | None = None,
    overwrite: bool = True,
    in_place: bool = False,
) -> Iterator[Path]:
    """Build an output folder atomically; yield the folder to write into.

    By default the folder is built in a temporary sibling that replaces ``path`` on success; on
    any exception (Ctrl-C and SIGTERM included) it is deleted and ``path`` is left as it was.
    With ``in_place`` the previous output is moved to a hidden sibling, the new one is built at
    ``path`` itself (for outputs that record their own absolute paths), and on an exception the
    partial folder is deleted and the previous one moved back.

    The :data:`MARKER` of ``kind`` is written first, so the finished folder carries it.

    Parameters
    ----------
    path : the output folder.
    kind : the output's kind; an existing folder is replaced only when it holds the same kind
        (see :func:`check_output_dir`). ``None``: only a missing or empty folder is accepted.
    overwrite : when false, an existing non-empty folder is refused even if of ``kind``.
    in_place : build at ``path`` instead of in a temporary sibling.

    Raises
    ------
    InputError
        From :func:`check_output_dir`, and when the folder cannot be written (permissions, a
        full or read-only disk).
    """
    path = Path(path)
    check_output_dir(path, kind=kind, overwrite=overwrite)
    if in_place:
        with _in_place(path, kind) as folder:
            yield folder
        return
    tmp: Path | None = None
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
        os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes 0700; give the usual permissions
        if kind is not None:
            write_marker(tmp, kind)
        yield tmp
        check_output_dir(path, kind=kind, overwrite=overwrite)  # still ours to replace?
        if path.exists():
            old = path.with_name(f".{path.name}.old-{os.getpid()}")
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(exc, OSError) and (err := _as_input_error(exc, path)) is not None:
            raise err from None
        raise


@contextlib.contextmanager
def _in_place(path: Path, kind: str | None) -> Iterator[Path]:
    backup: Path | None = None
    created = False
    try:
        if path.exists():
            backup = path.with_name(f".{path.name}.previous-{os.getpid()}")
            os.replace(path, backup)
        path.mkdir()
        created = True
        os.chmod(path, 0o777 & ~_umask())
        if kind is not None:
            write_marker(path, kind)
        yield path
    except BaseException as exc:
        if created:
            shutil.rmtree(path, ignore_errors=True)
        if backup is not None:
            os.replace(backup, path)
        if isinstance(exc, OSError) and (err := _as_input_error(exc, path)) is not None:
            raise err from None
        raise
    if backup is not None:
        shutil.rmtree(backup, ignore_errors=True)

"""pycolmap plumbing shared by the photo stages: quiet logs, seeds, databases and the index lock.

Every stage that runs COLMAP goes through this module, so the rules below hold everywhere:

* **The index database is only read or briefly written under the index lock.** Long COLMAP
  jobs (feature extraction, matching, mapping) run in per-call scratch databases; their results
  are copied into ``INDEX/database.db`` while :func:`index_lock` is held. Concurrent
  ``photos locate`` (and ``photos index``) processes on one index therefore never write the same
  rows at once (COLMAP aborts the process on a SQLite constraint failure).
* **Seeded.** :func:`seed_colmap` seeds COLMAP's global generator, and every RANSAC this package
  runs gets the caller's seed (:func:`two_view_options`), so the same seed gives the same
  numbers.
* **User files are checked before COLMAP opens them** (:func:`check_database_file`): a garbage
  or truncated database is a :class:`~geosense.errors.PhotoIndexError`, not a native abort.
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import os
import struct
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from geosense.errors import PhotoIndexError

log = logging.getLogger(__name__)

QUERY_IMAGE_ID = 2_000_000_000
"""Image id given to a query in its scratch database (far above any collection id)."""

MAX_SEED = 2**31 - 1
"""Largest seed COLMAP takes (its seeds are C ``int``; -1 means "unseeded")."""

_SQLITE_MAGIC = b"SQLite format 3\x00"


def keep_python_sigterm() -> None:
    """Give SIGTERM back to Python's handler after pycolmap is imported: importing it installs
    glog's failure handler for SIGTERM, which printed a native stack trace and killed the
    process before any clean-up (a ``photos index`` stopped with SIGTERM left its temporary
    folder behind). Python's own record of the handler is unchanged, so re-installing it is
    enough; only possible in the main thread (elsewhere a no-op)."""
    import signal

    with contextlib.suppress(ValueError, TypeError):
        handler = signal.getsignal(signal.SIGTERM)
        if handler is not None:
            signal.signal(signal.SIGTERM, handler)


def quiet_colmap() -> None:
    """Keep COLMAP's glog lines (INFO and WARNING) off the terminal unless the user asked for
    debug output (``-vv``); its errors still show. Also :func:`keep_python_sigterm`."""
    import pycolmap

    keep_python_sigterm()
    if logging.getLogger("geosense").isEnabledFor(logging.DEBUG):
        return
    os.environ.setdefault("GLOG_minloglevel", "2")
    with contextlib.suppress(AttributeError):
        pycolmap.logging.minloglevel = 2


def seed_colmap(seed: int) -> None:
    """Seed COLMAP's global random generator (used by its samplers that take no seed)."""
    import pycolmap

    keep_python_sigterm()
    pycolmap.set_random_seed(int(seed))


def two_view_options(seed: int) -> Any:
    """Two-view geometric verification options with a seeded RANSAC (COLMAP's default draws a
    fresh ``std::random_device`` seed for every image pair)."""
    import pycolmap

    opts = pycolmap.TwoViewGeometryOptions()
    opts.ransac.random_seed = int(seed)
    return opts


# --------------------------------------------------------------------------------------------
# The index lock


class _Lock:
    """One exclusive lock per index folder: ``flock`` on the folder itself (no lock file is
    written into the index) for other processes, a re-entrant thread lock for this one."""

    def __init__(self) -> None:
        self.thread_lock = threading.RLock()
        self.depth = 0
        self.fd: int | None = None


_LOCKS: dict[str, _Lock] = {}
_LOCKS_GUARD = threading.Lock()


@contextlib.contextmanager
def index_lock(root: str | os.PathLike[str]) -> Iterator[None]:
    """Hold the exclusive lock of the index folder ``root`` (blocking until it is free).

    Re-entrant within a process. Hold it only around short reads and writes of the index
    database and the scene cache; run COLMAP's long jobs in scratch databases outside it.
    """
    key = os.path.realpath(root)
    with _LOCKS_GUARD:
        lock = _LOCKS.setdefault(key, _Lock())
    with lock.thread_lock:
        if lock.depth == 0:
            fd = os.open(key, os.O_RDONLY)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX)
            except BaseException:
                os.close(fd)
                raise
            lock.fd = fd
        lock.depth += 1
        try:
            yield
        finally:
            lock.depth -= 1
            if lock.depth == 0 and lock.fd is not None:
                os.close(lock.fd)  # closing the descriptor releases the flock
                lock.fd = None


# --------------------------------------------------------------------------------------------
# Databases


def check_database_file(path: str | os.PathLike[str]) -> None:
    """Raise :class:`PhotoIndexError` unless ``path`` looks like a complete SQLite database.

    Reads only the 100-byte header: the SQLite magic string, a valid page size, and (when the
    header's page count is current) a file at least that many pages long, so a truncated copy
    is caught. COLMAP itself would abort or fail deep inside on such files.
    """
    p = Path(path)
    if not p.is_file():
        raise PhotoIndexError(f"photo index incomplete: {p} is missing")
    size = p.stat().st_size
    if size == 0:
        raise PhotoIndexError(f"photo index incomplete: {p} is empty (0 bytes)")
    with open(p, "rb") as f:
        header = f.read(100)
    if len(header) < 100 or not header.startswith(_SQLITE_MAGIC):
        raise PhotoIndexError(f"corrupt photo index: {p} is not a SQLite database")
    (page_size,) = struct.unpack(">H", header[16:18])
    page_size = 65536 if page_size == 1 else page_size
    if page_size < 512 or page_size & (page_size - 1):
        raise PhotoIndexError(f"corrupt photo index: {p} has a bad SQLite header")
    change_counter, n_pages = struct.unpack(">II", header[24:32])
    (valid_for,) = struct.unpack(">I", header[92:96])
    if valid_for == change_counter and n_pages and size < n_pages * page_size:
        raise PhotoIndexError(
            f"corrupt photo index: {p} is truncated ({size} of {n_pages * page_size} bytes)"
        )


def open_database(path: str | os.PathLike[str]) -> Any:
    """``pycolmap.Database.open`` with COLMAP's refusal turned into :class:`PhotoIndexError`."""
    import pycolmap

    try:
        return pycolmap.Database.open(Path(path))
    except (RuntimeError, ValueError) as exc:
        raise PhotoIndexError(
            f"corrupt photo index: COLMAP cannot open {path} ({_first_line(exc)})"
        ) from None


@contextlib.contextmanager
def database(path: str | os.PathLike[str]) -> Iterator[Any]:
    """An open COLMAP database, closed on exit."""
    db = open_database(path)
    try:
        yield db
    finally:
        db.close()


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def scratch_name(image_id: int) -> str:
    """The name a collection photo gets in a scratch database: COLMAP's pair lists are
    ``name1 name2`` lines, so a photo name with a space would not match (silently).

    >>> scratch_name(12)
    'image-12'
    """
    return f"image-{int(image_id)}"


def copy_image(src: Any, dst: Any, image_id: int, *, keep_id: bool, name: str | None = None) -> int:
    """Copy one image (camera, image row, keypoints, descriptors) from database ``src`` into
    ``dst``, named ``name`` (default: its own name); returns its id in ``dst`` (the same id
    with ``keep_id``, else the next free one)."""
    import pycolmap

    im = src.read_image(image_id)
    cid = dst.write_camera(src.read_camera(im.camera_id))
    new = pycolmap.Image(
        name=im.name if name is None else name,
        camera_id=cid,
        image_id=image_id if keep_id else 0,
    )
    new_id = int(dst.write_image(new, keep_id))
    dst.write_keypoints(new_id, src.read_keypoints(image_id))
    dst.write_descriptors(new_id, src.read_descriptors(image_id))
    return new_id


def copy_two_view_geometries(
    src: Any, dst: Any, pairs: Iterable[tuple[int, int]], *, skip_existing: bool = False
) -> int:
    """Copy the matches and two-view geometries of the image-id ``pairs`` that ``src`` has
    (ids are the same in both databases); returns how many were copied."""
    n = 0
    for i, j in pairs:
        if not src.exists_two_view_geometry(i, j):
            continue
        if skip_existing and dst.exists_two_view_geometry(i, j):
            continue
        if src.exists_matches(i, j) and not dst.exists_matches(i, j):
            dst.write_matches(i, j, src.read_matches(i, j))
        dst.write_two_view_geometry(i, j, src.read_two_view_geometry(i, j))
        n += 1
    return n


def write_query(db: Any, features: Any, name: str) -> int:
    """Write a query photo's camera, image, keypoints and descriptors into a scratch database
    under :data:`QUERY_IMAGE_ID`; returns that id."""
    import pycolmap

    cid = db.write_camera(features.camera)
    db.write_image(pycolmap.Image(name=name, camera_id=cid, image_id=QUERY_IMAGE_ID), True)
    db.write_keypoints(QUERY_IMAGE_ID, features.keypoints)
    db.write_descriptors(QUERY_IMAGE_ID, features.colmap_descriptors())
    return QUERY_IMAGE_ID


def match_pairs(
    db_path: Path, pairs: list[tuple[str, str]], work_dir: Path, *, num_threads: int, seed: int
) -> None:
    """pycolmap ``match_image_pairs`` (SIFT matching + seeded two-view geometric verification,
    CPU) of the named ``pairs`` in the scratch database ``db_path``; the pair list is written
    to ``work_dir``."""
    import pycolmap

    if not pairs:
        return
    pairs_file = work_dir / "pairs.txt"
    pairs_file.write_text("".join(f"{a} {b}\n" for a, b in pairs), encoding="utf-8")
    mo = pycolmap.FeatureMatchingOptions()
    mo.num_threads = num_threads
    mo.use_gpu = False
    po = pycolmap.ImportedPairingOptions()
    po.match_list_path = pairs_file
    pycolmap.match_image_pairs(
        db_path,
        matching_options=mo,
        pairing_options=po,
        verification_options=two_view_options(seed),
        device=pycolmap.Device.cpu,
    )

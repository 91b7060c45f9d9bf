"""Photo index: SIFT features in a COLMAP database plus a visual-word index for retrieval.

Layout of an ``INDEX`` folder::

    index.json        manifest: format, version, config, photo folder, one record per photo,
                      the photos skipped (sizes COLMAP cannot take), the visual index's SHA-256
    database.db       COLMAP database: cameras, images, SIFT keypoints/descriptors, and the
                      pairwise matches computed so far (reused by every scene built later)
    visual_index.bin  pycolmap ``VisualIndex`` (vocabulary trained on this collection's own
                      descriptors, inverted file with Hamming embedding and keypoint geometry)
    scenes/<key>/     cached scene models (see :mod:`geosense.photos.cache`)

Everything vision-related is pycolmap: ``extract_features`` (SIFT at ``max_image_size``),
``VisualIndex.build/add/write``, and ``VocabTreePairGenerator`` for retrieval with spatial
verification (AMIGO 3.1). The installed pycolmap 4.2 binding of ``VisualIndex.query`` copies its
output list and returns nothing, so retrieval goes through the pair generator, which runs the
same query with verification inside COLMAP.

Features are extracted into a scratch database and copied into ``database.db`` in a fixed
order under the index lock (:func:`~geosense.photos.colmap.index_lock`): the vocabulary photos
(:func:`vocabulary_photos`, a seeded subset) by name, then the others by name, whatever order
COLMAP's threads or Ray's tasks finish in, so the same photos give the same index. The
vocabulary trains on the first group while the second is extracted.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import sqlite3
import tempfile
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geosense.atomic import output_dir, sha256_file, write_json
from geosense.config import load, to_dict
from geosense.errors import InputError, PhotoIndexError
from geosense.imagefile import check_image_file
from geosense.parallel import Runtime, check_workers, resolve_address, runtime
from geosense.photos.collection import (
    CollectionScan,
    PhotoRecord,
    SkippedPhoto,
    list_photos,
    read_collection,
)
from geosense.photos.colmap import (
    QUERY_IMAGE_ID,
    check_database_file,
    database,
    index_lock,
    quiet_colmap,
    seed_colmap,
)
from geosense.photos.config import IndexConfig
from geosense.photos.map_record import map_record

__all__ = [
    "FORMAT",
    "QUERY_IMAGE_ID",
    "VERSION",
    "ExtractJob",
    "FeatureSource",
    "Features",
    "IndexConfig",
    "PhotoIndex",
    "build_index",
    "extract_chunk",
    "extract_once",
    "extract_query_features",
    "keypoints4",
    "photo_sha256",
    "query_database",
    "read_features",
    "retrieve",
    "train_vocabulary",
    "vocabulary_photos",
    "vocabulary_sample",
]

log = logging.getLogger(__name__)

FORMAT = "geosense-photo-index"
VERSION = 1
_TABLES = {"cameras", "images", "keypoints", "descriptors", "matches", "two_view_geometries"}


@dataclass
class PhotoIndex:
    """An on-disk photo index (see the module docstring for the layout).

    ``photos`` keeps the collection order; ``image_ids`` maps a photo name to its COLMAP image
    id in ``database.db``; ``skipped`` lists the photos of the folder left out (sizes COLMAP
    cannot take).
    """

    root: Path
    photo_dir: Path
    config: IndexConfig
    photos: list[PhotoRecord]
    image_ids: dict[str, int]
    num_visual_words: int
    meta: dict[str, Any] = field(default_factory=dict)
    skipped: list[SkippedPhoto] = field(default_factory=list)
    visual_index_sha256: str | None = None
    map: dict[str, Any] | None = None
    """The map the index remembers (``photos index --map``; :mod:`geosense.photos.map_record`)."""
    visible_scenes: frozenset[str] | None = None
    """When set, the only cached scenes this view of the index finds (their keys): an
    evaluation's snapshot of the cache (:func:`geosense.photos.cache.freeze_scene_cache`), so a
    query's answer does not depend on which other queries ran before it. Not stored."""

    @property
    def db_path(self) -> Path:
        return self.root / "database.db"

    @property
    def vocab_path(self) -> Path:
        return self.root / "visual_index.bin"

    @property
    def scenes_dir(self) -> Path:
        return self.root / "scenes"

    def record(self, name: str) -> PhotoRecord:
        for p in self.photos:
            if p.name == name:
                return p
        raise KeyError(name)

    @property
    def by_name(self) -> dict[str, PhotoRecord]:
        return {p.name: p for p in self.photos}

    @property
    def name_of_id(self) -> dict[int, str]:
        return {i: n for n, i in self.image_ids.items()}

    def info(self) -> dict[str, Any]:
        """Summary for ``geosense photos index --json``."""
        no_gps = [p.name for p in self.photos if not p.has_gps]
        return {
            "format": FORMAT,
            "version": VERSION,
            "index": str(self.root),
            "photo_dir": str(self.photo_dir),
            "n_photos": len(self.photos),
            "n_gps": len(self.photos) - len(no_gps),
            "no_gps": no_gps,
            "n_skipped": len(self.skipped),
            "skipped": [s.to_dict() for s in self.skipped],
            "num_visual_words": self.num_visual_words,
            "n_scenes": len(list(self.scenes_dir.glob("*/scene.json")))
            if self.scenes_dir.is_dir()
            else 0,
            "config": to_dict(self.config),
            "map": self.map,
        }

    def _manifest(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "version": VERSION,
            "photo_dir": str(self.photo_dir),
            "config": to_dict(self.config),
            "num_visual_words": self.num_visual_words,
            "visual_index_sha256": self.visual_index_sha256,
            "photos": [{**p.to_dict(), "image_id": self.image_ids[p.name]} for p in self.photos],
            "skipped": [s.to_dict() for s in self.skipped],
            **({"meta": self.meta} if self.meta else {}),
            **({"map": self.map} if self.map else {}),
        }

    def save_manifest(self, root: Path | None = None) -> None:
        write_json((root or self.root) / "index.json", self._manifest())

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> PhotoIndex:
        """Open an index folder; :class:`PhotoIndexError` when missing, corrupt or incompatible.

        Checked before anything is used: the manifest (format, version, every field), the
        database's SQLite header, tables and images (against the manifest), and the visual
        index's SHA-256 (indexes written before it was recorded: its size).
        """
        root = Path(path)
        man = root / "index.json"
        if not root.is_dir() or not man.is_file():
            raise PhotoIndexError(f"not a photo index (no index.json): {root}")
        try:
            d = json.loads(man.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError, RecursionError):
            raise PhotoIndexError(
                f"corrupt photo index manifest {man}: not readable JSON"
            ) from None
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise PhotoIndexError(f"{man} is not a {FORMAT} manifest")
        if d.get("version") != VERSION:
            raise PhotoIndexError(f"{man}: unsupported index version {d.get('version')!r}")
        try:
            photos, ids = [], {}
            for rec in d["photos"]:
                rec = dict(rec)
                ids[rec["name"]] = int(rec.pop("image_id"))
                photos.append(PhotoRecord.from_dict(rec))
            sha = d.get("visual_index_sha256")
            idx = cls(
                root=root,
                photo_dir=Path(d["photo_dir"]),
                config=load(IndexConfig, d["config"]),
                photos=photos,
                image_ids=ids,
                num_visual_words=int(d["num_visual_words"]),
                meta=dict(d.get("meta") or {}),
                skipped=[
                    SkippedPhoto(str(s["name"]), str(s["reason"])) for s in d.get("skipped", [])
                ],
                visual_index_sha256=None if sha is None else str(sha),
                map=_map_entry(d.get("map")),
            )
        except (KeyError, TypeError, ValueError, AttributeError, InputError) as exc:
            what = f"missing {exc}" if isinstance(exc, KeyError) else "malformed"
            raise PhotoIndexError(f"corrupt photo index manifest {man}: {what}") from None
        with index_lock(root):
            idx.check_files()
        return idx

    def check_files(self, *, deep: bool = False) -> None:
        """Raise :class:`PhotoIndexError` unless the database and the visual index are whole.

        ``deep`` adds SQLite's ``quick_check`` of every page (reads the whole database; for
        ``photos index``, which is about to write into it). Call under :func:`index_lock`.
        """
        check_database_file(self.db_path)
        self._check_tables(deep=deep)
        vi = self.vocab_path
        if not vi.is_file():
            raise PhotoIndexError(f"photo index incomplete: {vi} is missing")
        if vi.stat().st_size == 0:
            raise PhotoIndexError(f"photo index incomplete: {vi} is empty (0 bytes)")
        if self.visual_index_sha256 is not None and sha256_file(vi) != self.visual_index_sha256:
            raise PhotoIndexError(
                f"corrupt photo index: {vi} does not match the one the index was built with"
            )

    def _check_tables(self, *, deep: bool) -> None:
        """The database's tables and images, read by SQLite itself without writing anything
        (``immutable``: no journal files are made; skipped while a write-ahead log is pending,
        which only COLMAP's own reader can merge)."""
        if Path(f"{self.db_path}-wal").exists():
            return
        uri = f"{self.db_path.resolve().as_uri()}?mode=ro&immutable=1"
        try:
            con = sqlite3.connect(uri, uri=True)
            try:
                tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master")}
                if not _TABLES <= tables:
                    raise PhotoIndexError(
                        f"corrupt photo index: {self.db_path} is not a COLMAP database"
                    )
                rows = dict(con.execute("SELECT image_id, name FROM images"))
                if deep and con.execute("PRAGMA quick_check").fetchone()[0] != "ok":
                    raise sqlite3.DatabaseError("quick_check failed")
            finally:
                con.close()
        except sqlite3.Error:
            raise PhotoIndexError(f"corrupt photo index: {self.db_path} is damaged") from None
        missing = [n for n, i in self.image_ids.items() if rows.get(i) != n]
        if missing:
            raise PhotoIndexError(
                f"corrupt photo index: {self.db_path} lacks {len(missing)} of the "
                f"{len(self.image_ids)} photos of index.json (e.g. {missing[0]})"
            )


# --------------------------------------------------------------------------------------------
# Features


def keypoints4(kp: NDArray[np.float32]) -> NDArray[np.float32]:
    """COLMAP keypoints ``(N, 6)`` affine ``[x, y, a11, a12, a21, a22]`` (or ``(N, 4)``) ->
    ``(N, 4)`` ``[x, y, scale, orientation_rad]`` (contiguous float32)."""
    kp = np.asarray(kp, dtype=np.float32)
    if kp.shape[1] == 4:
        return np.ascontiguousarray(kp)
    scale = np.hypot(kp[:, 2], kp[:, 4])
    ori = np.arctan2(kp[:, 4], kp[:, 2])
    return np.ascontiguousarray(np.stack([kp[:, 0], kp[:, 1], scale, ori], axis=1))


@dataclass
class Features:
    """SIFT features of one photo: ``keypoints (N, 6)`` float32 pixels of the full-size image,
    ``descriptors (N, 128)`` uint8, and the pycolmap ``Camera`` COLMAP inferred (EXIF focal
    length when present, else ``1.2 * max(w, h)``)."""

    keypoints: NDArray[np.float32]
    descriptors: NDArray[np.uint8]
    camera: Any

    def colmap_keypoints(self) -> Any:
        import pycolmap

        return pycolmap.keypoints_from_matrix(keypoints4(self.keypoints))

    def colmap_descriptors(self) -> Any:
        import pycolmap

        return pycolmap.FeatureDescriptors(
            pycolmap.FeatureExtractorType.SIFT, np.ascontiguousarray(self.descriptors)
        )


def _extract_into(db_path: Path, image_dir: Path, names: list[str], config: IndexConfig) -> None:
    import pycolmap

    quiet_colmap()
    pycolmap.extract_features(
        db_path,
        image_dir,
        image_names=names,
        camera_mode=pycolmap.CameraMode.PER_IMAGE,
        reader_options=pycolmap.ImageReaderOptions(),
        extraction_options=config.extraction_options(),
        device=pycolmap.Device.cpu,
    )


def extract_query_features(image: str | os.PathLike[str], config: IndexConfig) -> Features:
    """SIFT features of a query photo, extracted exactly like the collection's.

    Raises :class:`InputError` when ``image`` is missing, not a readable image, or of a size
    COLMAP cannot take (checked by :func:`geosense.imagefile.check_image_file` first).
    """
    path = Path(image)
    check_image_file(path, decode=True)
    with tempfile.TemporaryDirectory(prefix="geosense-q-") as tmp:
        db_path = Path(tmp) / "q.db"
        _extract_into(db_path, path.parent.resolve(), [path.name], config)
        with database(db_path) as db:
            im = db.read_image_with_name(path.name)
            if im is None or not db.exists_keypoints(im.image_id):
                raise InputError(f"could not extract features from {path}")
            kp = np.array(db.read_keypoints(im.image_id), dtype=np.float32)
            desc = np.array(db.read_descriptors(im.image_id).data, dtype=np.uint8)
            cam = db.read_camera(im.camera_id)
    return Features(kp, desc, cam)


def read_features(db: Any, image_id: int) -> Features:
    """Features of a collection photo from the index database."""
    im = db.read_image(image_id)
    return Features(
        np.array(db.read_keypoints(image_id), dtype=np.float32),
        np.array(db.read_descriptors(image_id).data, dtype=np.uint8),
        db.read_camera(im.camera_id),
    )


# --------------------------------------------------------------------------------------------
# Building


def _auto_words(n_desc: int) -> int:
    k = 2 ** int(np.floor(np.log2(max(n_desc, 1) / 100.0))) if n_desc >= 200 else 64
    return int(np.clip(k, 64, 65536))


VOCAB_MIN_PHOTOS = 64
"""Fewest photos the vocabulary is trained from (``IndexConfig.vocab_photos = 0``): all of a
collection this small; 64 photos of 4096 SIFT features give 262 144 descriptors, more than
the 200 000 the default sample takes."""

VOCAB_MAX_PHOTOS = 512
"""Most photos the automatic vocabulary subset takes (their descriptors are held in memory
while the sample is drawn: <= 268 MB at 4096 features)."""


def vocabulary_photos(names: Sequence[str], config: IndexConfig) -> list[str]:
    """The seeded subset of ``names`` whose descriptors train the vocabulary (sorted).

    ``config.vocab_photos`` of them (``0``: a quarter of the collection, at least
    :data:`VOCAB_MIN_PHOTOS` and at most :data:`VOCAB_MAX_PHOTOS`; all of a small one). They
    are extracted first so the vocabulary can train while the other photos are extracted;
    the subset depends only on the names and the seed, so serial and parallel runs agree.

    >>> cfg = IndexConfig(vocab_photos=2, seed=3)
    >>> vocabulary_photos(["a", "b", "c", "d"], cfg) == vocabulary_photos(["d", "c", "b", "a"], cfg)
    True
    >>> vocabulary_photos(["a", "b"], IndexConfig())
    ['a', 'b']
    """
    names = sorted(names)
    n = len(names)
    k = config.vocab_photos or int(np.clip(-(-n // 4), VOCAB_MIN_PHOTOS, VOCAB_MAX_PHOTOS))
    if k >= n:
        return names
    rng = np.random.default_rng([config.seed, 17])  # its own stream: not the descriptor sample's
    return sorted(names[i] for i in rng.choice(n, size=k, replace=False))


def vocabulary_sample(
    blocks: Sequence[NDArray[np.uint8]], n_photos: int, config: IndexConfig
) -> tuple[NDArray[np.uint8], int]:
    """The seeded training sample ``(n_train, 128)`` uint8 and the vocabulary size.

    ``blocks`` are the descriptors ``(N_i, 128)`` of the vocabulary photos in name order, out
    of a collection of ``n_photos``; the automatic size (:func:`_auto_words`) is taken for the
    descriptor count the whole collection is expected to have (the subset's, scaled). Raises
    :class:`InputError` when the photos have no features at all.
    """
    rng = np.random.default_rng(config.seed)
    n_total = int(sum(len(b) for b in blocks))
    if n_total == 0:
        raise InputError("no SIFT features in any photo: nothing to index")
    expected = round(n_total * max(n_photos, len(blocks)) / max(len(blocks), 1))
    words = config.num_visual_words or _auto_words(expected)
    n_train = min(n_total, config.train_descriptors, max(words * 40, 2000))
    allb = np.concatenate(blocks, axis=0)
    pick = np.sort(rng.choice(n_total, size=n_train, replace=False))
    return np.ascontiguousarray(allb[pick]), int(min(words, n_train))


def train_vocabulary(train_u8: NDArray[np.uint8], words: int, config: IndexConfig) -> bytes:
    """k-means vocabulary of ``words`` visual words on ``train_u8 (n, 128)`` uint8, as the
    bytes of a pycolmap ``VisualIndex`` file (picklable: a Ray task's result).

    One thread, COLMAP seeded just before k-means: the same sample gives the same bytes
    (several threads do not: COLMAP's generator is per thread; measured: 4 builds of one
    sample, 3-4 distinct vocabularies on a busy machine with -1, one with 1)."""
    import pycolmap

    train = pycolmap.FeatureDescriptors(pycolmap.FeatureExtractorType.SIFT, train_u8).to_float()
    vi = pycolmap.VisualIndex.create(128, 64)
    bo = pycolmap.VisualIndex.BuildOptions()
    bo.num_visual_words = int(words)
    bo.num_iterations = config.kmeans_iterations
    bo.num_rounds = 1
    bo.num_threads = 1
    log.info("training %d visual words on %d descriptors", words, len(train_u8))
    seed_colmap(config.seed)
    vi.build(bo, train)
    with tempfile.TemporaryDirectory(prefix="geosense-vocab-") as tmp:
        path = Path(tmp) / "vocab.bin"
        vi.write(path)
        return path.read_bytes()


def _visual_index_from_bytes(data: bytes, where: Path) -> Any:
    import pycolmap

    tmp = where / ".vocabulary.bin.tmp"
    tmp.write_bytes(data)
    try:
        return pycolmap.VisualIndex.read(tmp)
    finally:
        tmp.unlink(missing_ok=True)


def _train_vocabulary(db: Any, image_ids: list[int], config: IndexConfig) -> Any:
    """The vocabulary of the photos ``image_ids`` of ``db`` (all of them; benchmarks)."""
    blocks = [np.asarray(db.read_descriptors(i).data) for i in image_ids]
    sample, words = vocabulary_sample(blocks, len(blocks), config)
    with tempfile.TemporaryDirectory(prefix="geosense-vocab-") as tmp:
        return _visual_index_from_bytes(train_vocabulary(sample, words, config), Path(tmp))


def _add_to_visual_index(vi: Any, db: Any, image_ids: list[int], config: IndexConfig) -> None:
    import pycolmap
    from tqdm import tqdm

    io = pycolmap.VisualIndex.IndexOptions()
    io.num_threads = 1  # like training: several threads give a different index run to run
    for i in tqdm(image_ids, desc="visual index", unit="photo", leave=False, disable=None):
        f = read_features(db, i)
        vi.add(io, i, f.colmap_keypoints(), f.colmap_descriptors().to_float())
    vi.prepare()


def build_index(
    photo_dir: str | os.PathLike[str],
    out: str | os.PathLike[str],
    gps_csv: str | os.PathLike[str] | None = None,
    *,
    config: IndexConfig | Mapping[str, Any] | None = None,
    workers: int | None = 1,
    ray_address: str | None = None,
    names: Sequence[str] | None = None,
    map_dir: str | os.PathLike[str] | None = None,
    features: FeatureSource | None = None,
    vocabulary: bytes | None = None,
    words: bool = False,
) -> PhotoIndex:
    """Index a photo folder into ``out`` (created, or extended when it is already an index).

    ``names`` restricts the index to those photos of the folder (one shard of a sharded
    index, :mod:`geosense.photos.shards`); default all. ``map_dir``: a map folder the index
    records (:func:`geosense.photos.map_record.map_record`; it must cover the collection) and
    ``photos locate`` / ``eval photos`` anchor on when no map is given; on an existing index
    it replaces the recorded one. ``features``: photos already extracted with the same SIFT
    settings (the shards' one extraction) are copied from there; the index is the one
    extraction gives. ``vocabulary``: a trained vocabulary (:func:`train_vocabulary`'s bytes)
    a new index takes instead of training its own (the shards of a sharded index share the
    one trained on the whole collection); an existing index keeps its own. ``words``: also
    read the words of every photo not read yet (text spotting, for the sign anchors; cached
    in ``INDEX/words/photos.json``, :func:`geosense.photos.scene_words.read_index_words`) on
    the same workers, so no query runs OCR; default False (a scene's first query reads them).

    ``workers`` / ``ray_address``: where feature extraction runs (:func:`geosense.parallel.
    runtime`: 1 = in-process, N = a local Ray runtime of N CPUs, an address = a cluster whose
    nodes all see ``photo_dir``). This process stays the one writer of the database; the index
    is the same whatever runs the extraction.

    ``config`` is an :class:`IndexConfig` or the settings a user gave (a mapping for
    :func:`geosense.config.load`, ``"preset"`` allowed; for an existing index they are applied
    to its own settings, which must not change).

    New photos get SIFT features and join the visual index; photos already indexed are not
    touched (their features, the vocabulary and cached scenes stay). Photos without GPS are
    indexed and reported by :meth:`PhotoIndex.info`; photos of a size COLMAP cannot take are
    skipped, logged as one warning and listed in :attr:`PhotoIndex.skipped`. A brand-new index
    is built in a temporary sibling folder and renamed into place. Everything is checked
    before any work starts (and before a progress bar is shown).

    Raises :class:`InputError` for a missing/empty folder, an unreadable photo, no GPS tag on
    any photo, or a bad CSV; :class:`PhotoIndexError` when ``out`` is a corrupt index.
    """
    resolve_address(ray_address, check_workers(workers))  # bad values: before any work
    where = {"workers": workers, "address": ray_address}
    photo_dir = Path(photo_dir).resolve()
    out = Path(out)
    if (out / "index.json").is_file():
        idx = PhotoIndex.load(out)
        if isinstance(config, Mapping):
            config = load(IndexConfig, config, base=idx.config)
        rec = None
        if map_dir is not None:
            rec = map_record(map_dir, [(p.lat, p.lon) for p in idx.photos if p.has_gps])
        idx = _extend_index(idx, photo_dir, gps_csv, config, where, names, features)
        if rec is not None:
            with index_lock(idx.root):
                idx.map = rec
                idx.save_manifest()
        if words:
            from geosense.photos.index_words import read_index_words

            with runtime(**where) as rt:
                read_index_words(idx, rt)
        return idx
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError(f"output exists and is not a photo index: {out}")
    if isinstance(config, Mapping):
        config = load(IndexConfig, config)
    config = config or IndexConfig()
    scan = read_collection(photo_dir, gps_csv, names=None if names is None else list(names))
    if not any(r.has_gps for r in scan.records):
        raise InputError(
            f"no photo in {photo_dir} has a GPS tag (EXIF or --gps CSV): nothing to geotag with"
        )
    rec = None
    if map_dir is not None:  # before any work
        rec = map_record(map_dir, [(r.lat, r.lon) for r in scan.records if r.has_gps])
    _log_scan(scan)
    with output_dir(out, kind="photo-index") as tmp, runtime(**where) as rt:
        idx = PhotoIndex(tmp, photo_dir, config, [], {}, 0, map=rec)
        _add_photos(idx, scan, new_vocabulary=True, rt=rt, source=features, vocabulary=vocabulary)
        if words:
            from geosense.photos.index_words import read_index_words

            read_index_words(idx, rt)
        idx.save_manifest()
    idx.root = out
    return idx


def _map_entry(d: Any) -> dict[str, Any] | None:
    """The manifest's ``"map"`` entry, checked (``None`` when absent)."""
    if d is None:
        return None
    if not (isinstance(d, dict) and isinstance(d.get("path"), str)
            and isinstance(d.get("sha256"), str)):  # fmt: skip
        raise ValueError("map")
    return dict(d)


def _job_size(job: ExtractJob) -> int:
    return len(job.names)


def _log_scan(scan: CollectionScan) -> None:
    for line in scan.warnings():
        log.warning("%s", line)


def _extend_index(
    idx: PhotoIndex,
    photo_dir: Path,
    gps_csv: Any,
    config: IndexConfig | None,
    where: dict[str, Any],
    only: Sequence[str] | None = None,
    features: FeatureSource | None = None,
) -> PhotoIndex:
    if config is not None and config != idx.config:
        changed = [k for k, v in to_dict(config).items() if to_dict(idx.config)[k] != v]
        raise InputError(
            f"index {idx.root} keeps its settings ({', '.join(changed)} differ); "
            "use a new INDEX folder"
        )
    if photo_dir != idx.photo_dir.resolve():
        raise InputError(
            f"index {idx.root} was built from {idx.photo_dir}; add photos to that folder"
        )
    with index_lock(idx.root):
        idx.check_files(deep=True)
    names, _ = list_photos(photo_dir)
    if only is not None:
        keep = set(only)
        names = [n for n in names if n in keep]
    new = [n for n in names if n not in idx.image_ids]
    scan = read_collection(photo_dir, gps_csv, names=new) if new else None
    if scan is None or not scan.records:
        skipped = list(scan.skipped) if scan is not None else []
        if skipped != idx.skipped:
            if scan is not None:
                _log_scan(scan)
            with index_lock(idx.root):
                idx.skipped = skipped
                idx.save_manifest()
        log.info("index %s is up to date (%d photos)", idx.root, len(idx.photos))
        return idx
    _log_scan(scan)
    with index_lock(idx.root), runtime(**where) as rt:
        _add_photos(idx, scan, new_vocabulary=False, rt=rt, source=features)
        idx.save_manifest()
    return idx


@dataclass(frozen=True)
class ExtractJob:
    """One task of feature extraction: the photos ``names`` of ``photo_dir`` (sorted), SIFT
    with ``config`` (its ``num_threads`` threads). Picklable: a Ray task's argument."""

    photo_dir: Path
    names: tuple[str, ...]
    config: IndexConfig


def extract_chunk(job: ExtractJob) -> list[Features]:
    """SIFT features of ``job.names``, in that order (one scratch database, removed after).

    Runs anywhere the photo folder is visible (a Ray worker on shared storage); writes nothing
    into the index. Raises :class:`InputError` when a photo yields no features record.
    """
    seed_colmap(job.config.seed)
    out: list[Features] = []
    with tempfile.TemporaryDirectory(prefix="geosense-sift-") as tmp:
        scratch = Path(tmp) / "sift.db"
        _extract_into(scratch, job.photo_dir, list(job.names), job.config)
        with database(scratch) as src:
            for name in job.names:
                im = src.read_image_with_name(name)
                if im is None or not src.exists_keypoints(im.image_id):
                    raise InputError(f"could not extract features from {job.photo_dir / name}")
                out.append(read_features(src, im.image_id))
    return out


@dataclass(frozen=True)
class FeatureSource:
    """Features extracted earlier into a COLMAP database ``db_path`` (photos by name) with the
    SIFT settings of ``config``: an index built with the same settings copies a photo's
    features from there instead of extracting them again (the shards of a sharded index share
    one extraction; :func:`extract_once`)."""

    db_path: Path
    config: IndexConfig

    def usable_for(self, config: IndexConfig) -> bool:
        """Whether features extracted with ``self.config`` are what ``config`` would extract."""
        keys = ("max_image_size", "max_num_features", "first_octave")
        return all(getattr(self.config, k) == getattr(config, k) for k in keys)


def extract_once(
    photo_dir: Path, names: Sequence[str], db_path: Path, config: IndexConfig, rt: Runtime
) -> FeatureSource:
    """SIFT of ``names`` (sorted) into the scratch database ``db_path``, as Ray tasks when
    ``rt`` has workers (one writer, this process); the :class:`FeatureSource` of them."""
    import dataclasses

    cfg = config if rt.in_process else dataclasses.replace(config, num_threads=1)
    jobs = [ExtractJob(photo_dir, c, cfg) for c in _chunks(sorted(names), rt.parallelism)]
    results = rt.imap_ordered(extract_chunk, jobs, desc="SIFT", unit="photo", size=_job_size)
    for job, feats in zip(jobs, results, strict=True):
        with database(db_path) as dst:
            for name, f in zip(job.names, feats, strict=True):
                _write_features(dst, name, f)
    return FeatureSource(db_path, config)


def _write_features(dst: Any, name: str, f: Features) -> int:
    """Append one photo (camera, image row, keypoints, descriptors) to the index database;
    returns its new image id."""
    import pycolmap

    cid = dst.write_camera(f.camera)
    iid = int(dst.write_image(pycolmap.Image(name=name, camera_id=cid, image_id=0), False))
    dst.write_keypoints(iid, np.ascontiguousarray(f.keypoints))
    dst.write_descriptors(iid, f.colmap_descriptors())
    return iid


def _chunks(names: list[str], parallelism: int) -> list[tuple[str, ...]]:
    """Photo names cut into extraction tasks: one batch of COLMAP's threads in-process; on Ray
    about four tasks per worker (a slow chunk does not hold the others up), at most 16 photos
    each (results are streamed into the database in order)."""
    if parallelism <= 1:
        size = max(2, os.cpu_count() or 2)
    else:
        size = int(np.clip(-(-len(names) // (4 * parallelism)), 1, 16))
    return [tuple(names[i : i + size]) for i in range(0, len(names), size)]


def _since(t0: float) -> float:
    return time.perf_counter() - t0


def _add_photos(
    idx: PhotoIndex,
    scan: CollectionScan,
    *,
    new_vocabulary: bool,
    rt: Runtime | None = None,
    source: FeatureSource | None = None,
    vocabulary: bytes | None = None,
) -> None:
    """Extract the scan's photos (chunks of photos: in-process with COLMAP's threads, or Ray
    tasks of one thread each), write them into the index database (this process is the one
    writer), and add them to the visual index.

    A new vocabulary is trained from the seeded subset :func:`vocabulary_photos`: those
    photos are extracted first, then the vocabulary trains as one more task while the other
    photos are extracted (in-process: one after the other). Image ids follow that order (the
    subset by name, then the rest by name). The features of a photo do not depend on the
    chunk or the thread it was extracted in, so serial and parallel runs give the same
    database and the same visual index. Photos ``source`` holds (extracted with the same
    settings) are copied from it, not extracted again; they are written in the same order.
    A new index given a trained ``vocabulary`` uses it (no training; photos by name)."""
    import dataclasses

    import pycolmap

    rt = rt or Runtime(workers=1)
    seed_colmap(idx.config.seed)
    records = sorted(scan.records, key=lambda r: r.name)
    names = [r.name for r in records]
    ids: dict[str, int] = {}
    with index_lock(idx.root), database(idx.db_path) as dst:  # left by an interrupted run: kept
        for name in names:
            old = dst.read_image_with_name(name)
            if old is not None and dst.exists_keypoints(old.image_id):
                ids[name] = int(old.image_id)
    cfg = idx.config if rt.in_process else dataclasses.replace(idx.config, num_threads=1)
    trains = new_vocabulary and vocabulary is None
    first = vocabulary_photos(names, idx.config) if trains else []
    in_first = set(first)
    rest = [n for n in names if n not in in_first]

    src = source if source is not None and source.usable_for(idx.config) else None
    have: set[str] = set()
    if src is not None:
        with database(src.db_path) as db:
            have = {n for n in names if db.read_image_with_name(n) is not None}

    def extract(todo: list[str], what: str) -> None:
        copied = [n for n in todo if n in have]
        if copied:
            with database(src.db_path) as db, index_lock(idx.root):  # type: ignore[union-attr]
                with database(idx.db_path) as dst:
                    for name in copied:  # a source holding every photo: the extraction order
                        f = read_features(db, int(db.read_image_with_name(name).image_id))
                        ids[name] = _write_features(dst, name, f)
        todo = [n for n in todo if n not in have]
        jobs = [ExtractJob(idx.photo_dir, c, cfg) for c in _chunks(todo, rt.parallelism)]
        for job, feats in zip(
            jobs,
            rt.imap_ordered(extract_chunk, jobs, desc=what, unit="photo", size=_job_size),
            strict=True,
        ):
            with index_lock(idx.root), database(idx.db_path) as dst:
                for name, f in zip(job.names, feats, strict=True):
                    ids[name] = _write_features(dst, name, f)

    vocab = None
    t0 = time.perf_counter()
    try:
        if first:
            extract([n for n in first if n not in ids], "SIFT (vocabulary photos)")
            with database(idx.db_path) as db:
                blocks = [np.asarray(db.read_descriptors(ids[n]).data) for n in first]
            sample, words = vocabulary_sample(blocks, len(names), idx.config)
            del blocks
            log.info("%d vocabulary photos extracted: %.1f s", len(first), _since(t0))
            vocab = rt.submit(train_vocabulary, sample, words, idx.config)
            del sample
        extract([n for n in rest if n not in ids], "SIFT")
        log.info("%d photos extracted: %.1f s", len(names), _since(t0))
        if vocab is not None:
            vi = _visual_index_from_bytes(vocab.result(), idx.root)
            log.info("vocabulary ready: %.1f s", _since(t0))
        elif new_vocabulary and vocabulary is not None:
            vi = _visual_index_from_bytes(vocabulary, idx.root)
        else:
            try:
                vi = pycolmap.VisualIndex.read(idx.vocab_path)
            except (RuntimeError, ValueError):
                raise PhotoIndexError(
                    f"corrupt photo index: cannot read {idx.vocab_path}"
                ) from None
    finally:
        if vocab is not None:
            vocab.cancel()
    new_ids = [ids[n] for n in names]
    for r, iid in zip(records, new_ids, strict=True):
        idx.image_ids[r.name] = iid
    with database(idx.db_path) as db:
        _add_to_visual_index(vi, db, new_ids, idx.config)
    log.info("inverted file of %d photos built: %.1f s", len(new_ids), _since(t0))
    tmp_vi = idx.vocab_path.with_name(".visual_index.bin.tmp")
    vi.write(tmp_vi)
    os.replace(tmp_vi, idx.vocab_path)
    idx.visual_index_sha256 = sha256_file(idx.vocab_path)
    idx.num_visual_words = int(vi.num_visual_words())
    idx.photos.extend(scan.records)
    idx.skipped = list(scan.skipped)


# --------------------------------------------------------------------------------------------
# Retrieval


@contextlib.contextmanager
def query_database(features: Features) -> Iterator[tuple[Any, int]]:
    """A scratch COLMAP database holding only the query (image id :data:`QUERY_IMAGE_ID`)."""
    from geosense.photos.colmap import write_query

    tmp = Path(tempfile.mkdtemp(prefix="geosense-qdb-"))
    try:
        with database(tmp / "query.db") as db:
            yield db, write_query(db, features, "__query__")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def retrieve(
    idx: PhotoIndex, features: Features, *, top_k: int = 20, verify: bool = True
) -> list[str]:
    """Names of the ``top_k`` collection photos most similar to the query, best first.

    Visual-word voting with Hamming embedding, then (``verify``) spatial verification of the
    candidates' keypoint geometry (COLMAP's re-ranking), as in AMIGO 3.1.
    """
    import pycolmap

    quiet_colmap()
    if len(features.keypoints) == 0:
        return []
    id_to_name = idx.name_of_id
    opts = pycolmap.VocabTreePairingOptions()
    opts.vocab_tree_path = idx.vocab_path
    opts.num_images = top_k + 1
    opts.num_images_after_verification = top_k + 1 if verify else 0
    opts.num_threads = idx.config.threads
    with query_database(features) as (db, qid):
        try:
            gen = pycolmap.VocabTreePairGenerator(opts, db, [qid])
        except (RuntimeError, ValueError):  # a corrupt vocabulary file surfaces here
            raise PhotoIndexError(f"corrupt photo index: cannot read {idx.vocab_path}") from None
        pairs: list[tuple[int, int]] = []
        while not gen.has_finished():
            pairs.extend(gen.next())
    ranked = [int(b if a == qid else a) for a, b in pairs]
    names = [id_to_name[i] for i in ranked if i in id_to_name]
    return names[:top_k]


def photo_sha256(path: str | os.PathLike[str]) -> str:
    """Hash used to recognise a query that is itself part of the collection."""
    return sha256_file(path)

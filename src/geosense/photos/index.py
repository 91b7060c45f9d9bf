"""Photo index: SIFT features in a COLMAP database plus a visual-word index for retrieval.

Layout of an ``INDEX`` folder::

    index.json        manifest: format, version, config, photo folder, one record per photo
    database.db       COLMAP database: cameras, images, SIFT keypoints/descriptors, and the
                      pairwise matches computed so far (reused by every scene built later)
    visual_index.bin  pycolmap ``VisualIndex`` (vocabulary trained on this collection's own
                      descriptors, inverted file with Hamming embedding and keypoint geometry)
    scenes/<key>/     cached scene models (see :mod:`geosense.photos.scene`)

Everything vision-related is pycolmap: ``extract_features`` (SIFT at ``max_image_size``),
``VisualIndex.build/add/write``, and ``VocabTreePairGenerator`` for retrieval with spatial
verification (AMIGO 3.1). The installed pycolmap 4.2 binding of ``VisualIndex.query`` copies its
output list and returns nothing, so retrieval goes through the pair generator, which runs the
same query with verification inside COLMAP.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geosense.atomic import output_dir, sha256_file, write_json
from geosense.config import from_dict
from geosense.errors import IndexError_, InputError
from geosense.photos.collection import PhotoRecord, image_size, scan_collection

log = logging.getLogger(__name__)

FORMAT = "geosense-photo-index"
VERSION = 1
QUERY_IMAGE_ID = 2_000_000_000
"""Image id given to a query in its scratch database (far above any collection id)."""


def _quiet_colmap() -> None:
    """Keep COLMAP's glog INFO lines off the terminal unless the user asked for debug output."""
    if not logging.getLogger("geosense").isEnabledFor(logging.DEBUG):
        os.environ.setdefault("GLOG_minloglevel", "1")
        import pycolmap

        with contextlib.suppress(AttributeError):
            pycolmap.logging.minloglevel = 1


@dataclass(frozen=True)
class IndexConfig:
    """How features and the visual index are built (stored in the manifest).

    Attributes
    ----------
    max_image_size:
        Longer image side (pixels) SIFT runs at; the issue's bounded size. Default 1600.
    max_num_features:
        SIFT features kept per photo (largest scales first). Default 4096.
    first_octave:
        SIFT's first octave: -1 (COLMAP's default) upsamples the image once, 0 does not
        (about 5x less SIFT time at 1024 px, losing only the finest-scale features).
    num_visual_words:
        Vocabulary size; ``0`` picks ``~n_descriptors / 100`` rounded down to a power of two
        in [64, 65536]; it is trained on ``40 x`` as many descriptors (faiss wants >= 39 per
        word), so k-means stays cheap for small collections.
    train_descriptors:
        Largest number of descriptors sampled (seeded) to train the vocabulary. Default 200000.
    kmeans_iterations:
        k-means iterations for the vocabulary. Default 15.
    num_threads:
        Threads for pycolmap (-1: all cores).
    seed:
        Seed of the descriptor sample.
    """

    max_image_size: int = 1600
    max_num_features: int = 4096
    first_octave: int = -1
    num_visual_words: int = 0
    train_descriptors: int = 200_000
    kmeans_iterations: int = 15
    num_threads: int = -1
    seed: int = 0

    def __post_init__(self) -> None:
        if self.max_image_size < 64:
            raise InputError(f"max_image_size must be >= 64 px, got {self.max_image_size}")
        if self.max_num_features < 64:
            raise InputError(f"max_num_features must be >= 64, got {self.max_num_features}")
        if self.first_octave not in (-1, 0, 1):
            raise InputError(f"first_octave must be -1, 0 or 1, got {self.first_octave}")
        if self.num_visual_words < 0:
            raise InputError("num_visual_words must be >= 0 (0 = automatic)")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> IndexConfig:
        return from_dict(cls, d, what="index config keys", lists_to_tuples=False)

    def extraction_options(self) -> Any:
        import pycolmap

        eo = pycolmap.FeatureExtractionOptions()
        eo.max_image_size = self.max_image_size
        eo.sift.max_num_features = self.max_num_features
        eo.sift.first_octave = self.first_octave
        eo.num_threads = self.num_threads
        eo.use_gpu = False
        return eo


@dataclass
class PhotoIndex:
    """An on-disk photo index (see the module docstring for the layout).

    ``photos`` keeps the collection order; ``image_ids`` maps a photo name to its COLMAP image
    id in ``database.db``.
    """

    root: Path
    photo_dir: Path
    config: IndexConfig
    photos: list[PhotoRecord]
    image_ids: dict[str, int]
    num_visual_words: int
    meta: dict[str, Any] = field(default_factory=dict)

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
            "num_visual_words": self.num_visual_words,
            "n_scenes": len(list(self.scenes_dir.glob("*/scene.json")))
            if self.scenes_dir.is_dir()
            else 0,
            "config": asdict(self.config),
        }

    def _manifest(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "version": VERSION,
            "photo_dir": str(self.photo_dir),
            "config": asdict(self.config),
            "num_visual_words": self.num_visual_words,
            "photos": [{**p.to_dict(), "image_id": self.image_ids[p.name]} for p in self.photos],
            **({"meta": self.meta} if self.meta else {}),
        }

    def save_manifest(self, root: Path | None = None) -> None:
        write_json((root or self.root) / "index.json", self._manifest())

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> PhotoIndex:
        """Open an index folder; :class:`IndexError_` when missing, corrupt or incompatible."""
        import json

        root = Path(path)
        man = root / "index.json"
        if not root.is_dir() or not man.is_file():
            raise IndexError_(f"not a photo index (no index.json): {root}")
        try:
            d = json.loads(man.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise IndexError_(f"corrupt photo index manifest {man}: {exc}") from exc
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise IndexError_(f"{man} is not a {FORMAT} manifest")
        if d.get("version") != VERSION:
            raise IndexError_(f"{man}: unsupported index version {d.get('version')!r}")
        try:
            photos, ids = [], {}
            for rec in d["photos"]:
                rec = dict(rec)
                ids[rec["name"]] = int(rec.pop("image_id"))
                photos.append(PhotoRecord.from_dict(rec))
            idx = cls(
                root=root,
                photo_dir=Path(d["photo_dir"]),
                config=IndexConfig.from_dict(d["config"]),
                photos=photos,
                image_ids=ids,
                num_visual_words=int(d["num_visual_words"]),
                meta=d.get("meta", {}),
            )
        except (KeyError, TypeError, ValueError, InputError) as exc:
            raise IndexError_(f"corrupt photo index manifest {man}: {exc}") from exc
        for f in (idx.db_path, idx.vocab_path):
            if not f.is_file() or f.stat().st_size == 0:
                raise IndexError_(f"photo index incomplete: {f} is missing")
        return idx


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

    _quiet_colmap()
    reader = pycolmap.ImageReaderOptions()
    pycolmap.extract_features(
        db_path,
        image_dir,
        image_names=names,
        camera_mode=pycolmap.CameraMode.PER_IMAGE,
        reader_options=reader,
        extraction_options=config.extraction_options(),
        device=pycolmap.Device.cpu,
    )


def extract_query_features(image: str | os.PathLike[str], config: IndexConfig) -> Features:
    """SIFT features of a query photo, extracted exactly like the collection's.

    Raises :class:`InputError` when ``image`` is missing or not a readable image.
    """
    import pycolmap

    path = Path(image)
    if not path.is_file():
        raise InputError(f"query photo not found: {path}")
    image_size(path)  # clear error for non-images and truncated files
    with tempfile.TemporaryDirectory(prefix="geosense-q-") as tmp:
        db_path = Path(tmp) / "q.db"
        _extract_into(db_path, path.parent.resolve(), [path.name], config)
        db = pycolmap.Database.open(db_path)
        try:
            im = db.read_image_with_name(path.name)
            if im is None or not db.exists_keypoints(im.image_id):
                raise InputError(f"could not extract features from {path}")
            kp = np.array(db.read_keypoints(im.image_id), dtype=np.float32)
            desc = np.array(db.read_descriptors(im.image_id).data, dtype=np.uint8)
            cam = db.read_camera(im.camera_id)
        finally:
            db.close()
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


def _train_vocabulary(db: Any, image_ids: list[int], config: IndexConfig) -> Any:
    import pycolmap

    rng = np.random.default_rng(config.seed)
    blocks = [np.asarray(db.read_descriptors(i).data) for i in image_ids]
    n_total = int(sum(len(b) for b in blocks))
    if n_total == 0:
        raise InputError("no SIFT features in any photo: nothing to index")
    words = config.num_visual_words or _auto_words(n_total)
    n_train = min(n_total, config.train_descriptors, max(words * 40, 2000))
    allb = np.concatenate(blocks, axis=0)
    pick = np.sort(rng.choice(n_total, size=n_train, replace=False))
    train_u8 = np.ascontiguousarray(allb[pick])
    train = pycolmap.FeatureDescriptors(pycolmap.FeatureExtractorType.SIFT, train_u8).to_float()
    vi = pycolmap.VisualIndex.create(128, 64)
    bo = pycolmap.VisualIndex.BuildOptions()
    bo.num_visual_words = min(words, n_train)
    bo.num_iterations = config.kmeans_iterations
    bo.num_rounds = 1
    bo.num_threads = config.num_threads
    log.info("training %d visual words on %d descriptors", bo.num_visual_words, n_train)
    vi.build(bo, train)
    return vi


def _add_to_visual_index(vi: Any, db: Any, image_ids: list[int], config: IndexConfig) -> None:
    import pycolmap
    from tqdm import tqdm

    io = pycolmap.VisualIndex.IndexOptions()
    io.num_threads = config.num_threads
    for i in tqdm(image_ids, desc="visual index", unit="photo", leave=False, disable=None):
        f = read_features(db, i)
        vi.add(io, i, f.colmap_keypoints(), f.colmap_descriptors().to_float())
    vi.prepare()


def build_index(
    photo_dir: str | os.PathLike[str],
    out: str | os.PathLike[str],
    gps_csv: str | os.PathLike[str] | None = None,
    *,
    config: IndexConfig | None = None,
) -> PhotoIndex:
    """Index a photo folder into ``out`` (created, or extended when it is already an index).

    New photos get SIFT features and join the visual index; photos already indexed are not
    touched (their features, the vocabulary and cached scenes stay). Photos without GPS are
    indexed and reported by :meth:`PhotoIndex.info`. A brand-new index is built in a temporary
    sibling folder and renamed into place.

    Raises :class:`InputError` for a missing/empty folder, an unreadable photo, no GPS tag on
    any photo, or a bad CSV; :class:`IndexError_` when ``out`` is a corrupt index.
    """
    photo_dir = Path(photo_dir).resolve()
    out = Path(out)
    if (out / "index.json").is_file():
        return _extend_index(PhotoIndex.load(out), photo_dir, gps_csv, config)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError(f"output exists and is not a photo index: {out}")
    config = config or IndexConfig()
    records = scan_collection(photo_dir, gps_csv)
    if not any(r.has_gps for r in records):
        raise InputError(
            f"no photo in {photo_dir} has a GPS tag (EXIF or --gps CSV): nothing to geotag with"
        )
    with output_dir(out, kind="photo-index") as tmp:
        idx = PhotoIndex(tmp, photo_dir, config, [], {}, 0)
        _add_photos(idx, records, new_vocabulary=True)
        idx.save_manifest()
    idx.root = out
    return idx


def _extend_index(
    idx: PhotoIndex, photo_dir: Path, gps_csv: Any, config: IndexConfig | None
) -> PhotoIndex:
    if config is not None and config != idx.config:
        raise InputError("an existing index keeps its feature settings; use a new INDEX folder")
    if photo_dir != idx.photo_dir.resolve():
        raise InputError(
            f"index {idx.root} was built from {idx.photo_dir}; add photos to that folder"
        )
    from geosense.photos.collection import list_photos

    names, _ = list_photos(photo_dir)
    new = [n for n in names if n not in idx.image_ids]
    if not new:
        log.info("index %s is up to date (%d photos)", idx.root, len(idx.photos))
        return idx
    records = scan_collection(photo_dir, gps_csv, names=new)
    _add_photos(idx, records, new_vocabulary=False)
    idx.save_manifest()
    return idx


def _add_photos(idx: PhotoIndex, records: list[PhotoRecord], *, new_vocabulary: bool) -> None:
    import pycolmap
    from tqdm import tqdm

    names = [r.name for r in records]
    batch = max(2, os.cpu_count() or 2)
    with tqdm(total=len(names), desc="SIFT", unit="photo", disable=None) as bar:
        for i in range(0, len(names), batch):
            chunk = names[i : i + batch]
            db = pycolmap.Database.open(idx.db_path)
            todo = [n for n in chunk if db.read_image_with_name(n) is None]
            db.close()
            if todo:
                _extract_into(idx.db_path, idx.photo_dir, todo, idx.config)
            bar.update(len(chunk))
    db = pycolmap.Database.open(idx.db_path)
    try:
        new_ids: list[int] = []
        for r in records:
            im = db.read_image_with_name(r.name)
            if im is None or not db.exists_keypoints(im.image_id):
                raise InputError(f"could not extract features from {idx.photo_dir / r.name}")
            idx.image_ids[r.name] = int(im.image_id)
            new_ids.append(int(im.image_id))
        if new_vocabulary:
            vi = _train_vocabulary(db, new_ids, idx.config)
        else:
            vi = pycolmap.VisualIndex.read(idx.vocab_path)
        _add_to_visual_index(vi, db, new_ids, idx.config)
    finally:
        db.close()
    tmp = idx.vocab_path.with_name(".visual_index.bin.tmp")
    vi.write(tmp)
    os.replace(tmp, idx.vocab_path)
    idx.num_visual_words = int(vi.num_visual_words())
    idx.photos.extend(records)


# --------------------------------------------------------------------------------------------
# Retrieval


@contextlib.contextmanager
def query_database(features: Features) -> Iterator[tuple[Any, int]]:
    """A scratch COLMAP database holding only the query (image id :data:`QUERY_IMAGE_ID`)."""
    import pycolmap

    tmp = Path(tempfile.mkdtemp(prefix="geosense-qdb-"))
    try:
        db = pycolmap.Database.open(tmp / "query.db")
        cid = db.write_camera(features.camera)
        im = pycolmap.Image(name="__query__", camera_id=cid, image_id=QUERY_IMAGE_ID)
        iid = db.write_image(im, use_image_id=True)
        db.write_keypoints(iid, features.keypoints)
        db.write_descriptors(iid, features.colmap_descriptors())
        try:
            yield db, iid
        finally:
            db.close()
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

    _quiet_colmap()
    if len(features.keypoints) == 0:
        return []
    id_to_name = idx.name_of_id
    opts = pycolmap.VocabTreePairingOptions()
    opts.vocab_tree_path = idx.vocab_path
    opts.num_images = top_k + 1
    opts.num_images_after_verification = top_k + 1 if verify else 0
    opts.num_threads = idx.config.num_threads
    with query_database(features) as (db, qid):
        try:
            gen = pycolmap.VocabTreePairGenerator(opts, db, [qid])
        except Exception as exc:  # a corrupt vocabulary file surfaces here
            raise IndexError_(f"cannot read visual index {idx.vocab_path}: {exc}") from exc
        pairs: list[tuple[int, int]] = []
        while not gen.has_finished():
            pairs.extend(gen.next())
    ranked = [int(b if a == qid else a) for a, b in pairs]
    names = [id_to_name[i] for i in ranked if i in id_to_name]
    return names[:top_k]


def photo_sha256(path: str | os.PathLike[str]) -> str:
    """Hash used to recognise a query that is itself part of the collection."""
    return sha256_file(path)

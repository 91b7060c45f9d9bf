"""Geotagged photo collections: find the photos in a folder, read their GPS tags.

A collection is a folder of photos (``.jpg``, ``.jpeg``, ``.png``, ``.tif``) with GPS in EXIF;
a CSV ``name,lat,lon[,accuracy_m]`` may supply or override the tags (``name`` is the file name
relative to the folder). Photos without any tag are kept in the index (they can still be
retrieved and reconstructed) but never take part in geo-registration.

Every photo is opened with Pillow once: a file with an image extension that does not decode is
a user error (:class:`~geosense.errors.InputError`), files with other extensions are ignored
and counted.
"""

from __future__ import annotations

import csv
import logging
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import piexif
from PIL import Image, UnidentifiedImageError

from geosense.atomic import sha256_file
from geosense.errors import InputError

log = logging.getLogger(__name__)

IMAGE_EXTENSIONS = (".jpg", ".jpeg", ".png", ".tif", ".tiff")
"""File name endings (lower case) that are treated as photos."""

DEFAULT_ACCURACY_M = 10.0
"""Accuracy assumed for a GPS tag that states none (metres, 1 sigma); a typical phone fix."""


@dataclass(frozen=True)
class PhotoRecord:
    """One photo of a collection.

    ``name`` is the path relative to the collection folder (``/`` separated); ``lat``/``lon``
    in degrees (``None`` without a tag); ``accuracy_m`` the tag's 1-sigma accuracy in metres;
    ``gps_source`` is ``"exif"``, ``"csv"`` or ``None``; ``width``/``height`` in pixels;
    ``sha256`` of the file's bytes (used to recognise a query that is itself in the index).
    """

    name: str
    lat: float | None
    lon: float | None
    accuracy_m: float | None
    gps_source: str | None
    width: int
    height: int
    sha256: str

    @property
    def has_gps(self) -> bool:
        return self.lat is not None and self.lon is not None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PhotoRecord:
        return cls(**d)


def image_size(path: str | os.PathLike[str]) -> tuple[int, int]:
    """``(width, height)`` of an image; fully decodes it so truncated files are caught.

    Raises :class:`InputError` when the file is not a readable image.
    """
    try:
        with Image.open(path) as im:
            im.load()
            return int(im.width), int(im.height)
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise InputError(f"not a readable image: {path} ({exc})") from exc


def _rational(v: Any) -> float:
    num, den = v
    if den == 0:
        raise ValueError("zero denominator")
    return num / den


def _dms(values: Any) -> float:
    d, m, s = (_rational(v) for v in values)
    return d + m / 60.0 + s / 3600.0


def read_exif_gps(path: str | os.PathLike[str]) -> tuple[float, float, float | None] | None:
    """GPS ``(lat, lon, accuracy_m | None)`` from a photo's EXIF, or ``None`` without a tag.

    A malformed or out-of-range GPS block counts as no tag (logged), not as an error.
    """
    try:
        exif = piexif.load(str(path))
    except Exception:  # piexif raises bare ValueError/struct.error/... on odd files
        return None
    gps = exif.get("GPS") or {}
    try:
        lat = _dms(gps[piexif.GPSIFD.GPSLatitude])
        lon = _dms(gps[piexif.GPSIFD.GPSLongitude])
        if gps.get(piexif.GPSIFD.GPSLatitudeRef, b"N") in (b"S", "S"):
            lat = -lat
        if gps.get(piexif.GPSIFD.GPSLongitudeRef, b"E") in (b"W", "W"):
            lon = -lon
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        return None
    if not (math.isfinite(lat) and math.isfinite(lon)) or abs(lat) > 90 or abs(lon) > 180:
        log.warning("ignoring out-of-range EXIF GPS in %s", path)
        return None
    acc = None
    if piexif.GPSIFD.GPSHPositioningError in gps:
        try:
            acc = _rational(gps[piexif.GPSIFD.GPSHPositioningError])
        except (TypeError, ValueError, ZeroDivisionError):
            acc = None
    return lat, lon, acc


def _to_dms(value: float) -> tuple[tuple[int, int], tuple[int, int], tuple[int, int]]:
    value = abs(value)
    d = int(value)
    m = int((value - d) * 60)
    s = (value - d - m / 60.0) * 3600.0
    return (d, 1), (m, 1), (round(s * 1_000_000), 1_000_000)


def write_gps_exif(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    lat: float | None,
    lon: float | None,
    *,
    accuracy_m: float | None = None,
    max_size: int | None = None,
    quality: int = 92,
) -> Path:
    """Copy ``src`` to ``dst`` as a JPEG with a GPS tag in EXIF (a test/simulation helper).

    ``max_size`` (pixels) downscales the longer side first; ``lat``/``lon`` ``None`` writes
    no GPS block. Other EXIF of ``src`` is not carried over.
    """
    with Image.open(src) as im:
        im = im.convert("RGB")
        if max_size and max(im.size) > max_size:
            s = max_size / max(im.size)
            im = im.resize((round(im.width * s), round(im.height * s)), Image.Resampling.LANCZOS)
        exif: dict[str, Any] = {"0th": {}, "Exif": {}, "GPS": {}, "1st": {}}
        if lat is not None and lon is not None:
            g = exif["GPS"]
            g[piexif.GPSIFD.GPSVersionID] = (2, 3, 0, 0)
            g[piexif.GPSIFD.GPSLatitudeRef] = b"N" if lat >= 0 else b"S"
            g[piexif.GPSIFD.GPSLatitude] = _to_dms(lat)
            g[piexif.GPSIFD.GPSLongitudeRef] = b"E" if lon >= 0 else b"W"
            g[piexif.GPSIFD.GPSLongitude] = _to_dms(lon)
            if accuracy_m is not None:
                g[piexif.GPSIFD.GPSHPositioningError] = (round(accuracy_m * 1000), 1000)
        dst = Path(dst)
        im.save(dst, "JPEG", quality=quality, exif=piexif.dump(exif))
    return dst


def read_gps_csv(path: str | os.PathLike[str]) -> dict[str, tuple[float, float, float | None]]:
    """Read ``name,lat,lon[,accuracy_m]`` (header row required) -> ``{name: (lat, lon, acc)}``."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"GPS CSV not found: {path}")
    out: dict[str, tuple[float, float, float | None]] = {}
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            fields = set(reader.fieldnames or [])
            if not {"name", "lat", "lon"} <= fields:
                raise InputError(f"{path}: header must contain name,lat,lon (got {sorted(fields)})")
            for line, row in enumerate(reader, start=2):
                try:
                    lat, lon = float(row["lat"]), float(row["lon"])
                    acc_s = (row.get("accuracy_m") or "").strip()
                    acc = float(acc_s) if acc_s else None
                except (TypeError, ValueError) as exc:
                    raise InputError(f"{path}:{line}: bad number ({exc})") from exc
                if (
                    not (math.isfinite(lat) and math.isfinite(lon))
                    or abs(lat) > 90
                    or abs(lon) > 180
                ):
                    raise InputError(f"{path}:{line}: lat/lon out of range: {lat}, {lon}")
                if acc is not None and not (math.isfinite(acc) and acc > 0):
                    raise InputError(f"{path}:{line}: accuracy_m must be positive: {acc}")
                out[str(row["name"]).strip()] = (lat, lon, acc)
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a UTF-8 CSV file") from exc
    return out


def list_photos(photo_dir: str | os.PathLike[str]) -> tuple[list[str], int]:
    """Photo names (relative, sorted) under ``photo_dir`` and the number of other files."""
    root = Path(photo_dir)
    if not root.is_dir():
        raise InputError(f"photo folder not found: {root}")
    names: list[str] = []
    others = 0
    for p in sorted(root.rglob("*")):
        if not p.is_file() or any(part.startswith(".") for part in p.relative_to(root).parts):
            continue
        if p.suffix.lower() in IMAGE_EXTENSIONS:
            names.append(p.relative_to(root).as_posix())
        else:
            others += 1
    return names, others


def scan_collection(
    photo_dir: str | os.PathLike[str],
    gps_csv: str | os.PathLike[str] | None = None,
    *,
    names: list[str] | None = None,
) -> list[PhotoRecord]:
    """Read every photo's size, hash and GPS tag (CSV rows override EXIF).

    ``names`` restricts the scan to those photos (relative names). Raises :class:`InputError`
    for a missing or empty folder, an undecodable photo, or a CSV naming unknown photos.
    """
    root = Path(photo_dir)
    all_names, others = list_photos(root)
    if not all_names:
        raise InputError(
            f"no photos ({'/'.join(e[1:] for e in IMAGE_EXTENSIONS)}) in {root}"
            + (f" ({others} other files ignored)" if others else "")
        )
    if others:
        log.warning("%d non-image files in %s ignored", others, root)
    csv_tags = read_gps_csv(gps_csv) if gps_csv is not None else {}
    unknown = sorted(set(csv_tags) - set(all_names))
    if unknown:
        raise InputError(
            f"GPS CSV names {len(unknown)} photos not in {root}: {', '.join(unknown[:3])}"
        )
    records = []
    for name in names if names is not None else all_names:
        path = root / name
        w, h = image_size(path)
        tag: tuple[float, float, float | None] | None
        source: str | None
        if name in csv_tags:
            tag, source = csv_tags[name], "csv"
        else:
            tag = read_exif_gps(path)
            source = "exif" if tag is not None else None
        lat, lon, acc = tag if tag is not None else (None, None, None)
        if tag is not None and acc is None:
            acc = DEFAULT_ACCURACY_M
        records.append(PhotoRecord(name, lat, lon, acc, source, w, h, sha256_file(path)))
    return records

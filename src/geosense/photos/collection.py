"""Geotagged photo collections: find the photos in a folder, check them, read their GPS tags.

A collection is a folder of photos (``.jpg``, ``.jpeg``, ``.png``, ``.tif``) with GPS in EXIF;
a CSV ``name,lat,lon[,accuracy_m]`` may supply or override the tags (``name`` is the file name
relative to the folder). Photos without any tag are kept in the index (they can still be
retrieved and reconstructed) but never take part in geo-registration.

Every photo goes through :func:`geosense.imagefile.check_image_file` (fully decoded) before
COLMAP sees it:

* a photo of a size COLMAP cannot take (a side under 16 px, an aspect over 20, more than 200
  megapixels or a decompression bomb) is **skipped and counted** (:class:`SkippedPhoto`);
* a file with an image extension that does not decode (truncated, not an image) is a user
  error (:class:`~geosense.errors.InputError`), as is a malformed GPS tag (a reference letter
  other than N/S/E/W, a position out of range); files with other extensions are ignored and
  counted.

EXIF is read with Pillow (``Image.getexif().get_ifd(0x8825)``, the GPS IFD).
"""

from __future__ import annotations

import csv
import logging
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from PIL import ExifTags, Image, TiffImagePlugin

from geosense.atomic import sha256_file
from geosense.errors import InputError
from geosense.imagefile import ImageSizeError, check_image_file
from geosense.spotting.camera import read_exif_direction

log = logging.getLogger(__name__)

IMAGE_EXTENSIONS = (".jpg", ".jpeg", ".png", ".tif", ".tiff")
"""File name endings (lower case) that are treated as photos."""

DEFAULT_ACCURACY_M = 10.0
"""Accuracy assumed for a GPS tag that states none (metres, 1 sigma); a typical phone fix."""

_GPS_IFD = ExifTags.IFD.GPSInfo
_G = ExifTags.GPS


@dataclass(frozen=True)
class PhotoRecord:
    """One photo of a collection.

    ``name`` is the path relative to the collection folder (``/`` separated); ``lat``/``lon``
    in degrees (``None`` without a tag); ``accuracy_m`` the tag's 1-sigma accuracy in metres;
    ``gps_source`` is ``"exif"``, ``"csv"`` or ``None``; ``width``/``height`` in pixels;
    ``sha256`` of the file's bytes (used to recognise a query that is itself in the index).
    ``compass_deg``: the photo's EXIF compass heading (``GPSImgDirection``, degrees in
    ``[0, 360)``, ``None`` without one), read once when the photo is indexed;
    ``compass_read`` is False for a record of an index written before that reading was
    stored (the caller then reads the EXIF itself, :meth:`compass`).
    """

    name: str
    lat: float | None
    lon: float | None
    accuracy_m: float | None
    gps_source: str | None
    width: int
    height: int
    sha256: str
    compass_deg: float | None = None
    compass_read: bool = False

    @property
    def has_gps(self) -> bool:
        return self.lat is not None and self.lon is not None

    def compass(self, photo_dir: str | os.PathLike[str]) -> float | None:
        """The stored compass reading, or (an old index's record) the EXIF's, read now."""
        if self.compass_read:
            return self.compass_deg
        return read_exif_direction(Path(photo_dir) / self.name)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        read = d.pop("compass_read")
        if not read:  # keeps the old manifest's form: "absent" means "not read"
            d.pop("compass_deg")
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PhotoRecord:
        d = dict(d)
        read = "compass_deg" in d
        deg = d.pop("compass_deg", None)
        if deg is not None:
            deg = float(deg)
            if not (math.isfinite(deg) and 0.0 <= deg < 360.0):
                raise ValueError(f"compass_deg {deg!r} not in [0, 360)")
        return cls(**d, compass_deg=deg, compass_read=read)


@dataclass(frozen=True)
class SkippedPhoto:
    """A photo left out of the index: ``name`` (relative) and why (one line)."""

    name: str
    reason: str

    def to_dict(self) -> dict[str, str]:
        return asdict(self)


@dataclass(frozen=True)
class CollectionScan:
    """What :func:`read_collection` found: the usable photos (``records``, collection order),
    the ``skipped`` ones, and how many other (non-image) files the folder holds."""

    root: Path
    records: tuple[PhotoRecord, ...]
    skipped: tuple[SkippedPhoto, ...]
    other_files: int

    def warnings(self) -> list[str]:
        """One line per kind of thing left out (for the log, once the scan is accepted)."""
        out = []
        if self.skipped:
            shown = ", ".join(f"{s.name} ({s.reason})" for s in self.skipped[:3])
            more = f" and {len(self.skipped) - 3} more" if len(self.skipped) > 3 else ""
            out.append(
                f"skipped {len(self.skipped)} of {len(self.records) + len(self.skipped)} "
                f"photos in {self.root} that COLMAP cannot take: {shown}{more}"
            )
        if self.other_files:
            out.append(f"{self.other_files} non-image files in {self.root} ignored")
        return out


def image_size(path: str | os.PathLike[str]) -> tuple[int, int]:
    """``(width, height)`` of an image, fully decoded so truncated files are caught.

    Raises :class:`InputError` when the file is not a readable image of an accepted size
    (:func:`geosense.imagefile.check_image_file`).
    """
    info = check_image_file(path, decode=True)
    return info.width, info.height


# --------------------------------------------------------------------------------------------
# EXIF GPS


def _ref(value: Any) -> str:
    if isinstance(value, bytes):
        value = value.decode("ascii", errors="replace")
    return str(value).strip("\x00 ").upper()


def _dms(values: Any) -> float:
    d, m, s = (float(v) for v in values)
    return d + m / 60.0 + s / 3600.0


def read_exif_gps(path: str | os.PathLike[str]) -> tuple[float, float, float | None] | None:
    """GPS ``(lat, lon, accuracy_m | None)`` from a photo's EXIF, or ``None`` without a tag.

    No GPS block, no latitude/longitude, or a block of zero fractions (what cameras write
    without a fix) is no tag. A tag that is there but wrong is an :class:`InputError` naming
    the photo: a reference other than N/S (E/W), or a position out of range. An unreadable
    ``GPSHPositioningError`` is ignored (the default accuracy applies).
    """
    try:
        with Image.open(path) as im:
            gps = dict(im.getexif().get_ifd(_GPS_IFD))
    except (OSError, ValueError, SyntaxError, TypeError, KeyError):
        return None  # no readable EXIF block at all: an untagged photo
    if _G.GPSLatitude not in gps or _G.GPSLongitude not in gps:
        return None
    try:
        lat, lon = _dms(gps[_G.GPSLatitude]), _dms(gps[_G.GPSLongitude])
    except (TypeError, ValueError, ZeroDivisionError):
        raise InputError(f"malformed EXIF GPS position in {path}") from None
    if math.isnan(lat) or math.isnan(lon):
        log.info("EXIF GPS of %s has zero fractions (no fix): untagged", path)
        return None
    lat_ref = _ref(gps.get(_G.GPSLatitudeRef, "N")) or "N"
    lon_ref = _ref(gps.get(_G.GPSLongitudeRef, "E")) or "E"
    if lat_ref not in ("N", "S"):
        raise InputError(f"EXIF GPSLatitudeRef of {path} must be N or S, got {lat_ref!r}")
    if lon_ref not in ("E", "W"):
        raise InputError(f"EXIF GPSLongitudeRef of {path} must be E or W, got {lon_ref!r}")
    lat = -lat if lat_ref == "S" else lat
    lon = -lon if lon_ref == "W" else lon
    if not (math.isfinite(lat) and math.isfinite(lon)) or abs(lat) > 90 or abs(lon) > 180:
        raise InputError(f"EXIF GPS position of {path} is out of range: {lat}, {lon}")
    acc = None
    if _G.GPSHPositioningError in gps:
        try:
            acc = float(gps[_G.GPSHPositioningError])
        except (TypeError, ValueError, ZeroDivisionError):
            acc = None
        if acc is not None and not (math.isfinite(acc) and acc > 0):
            acc = None
    return lat, lon, acc


def _to_dms(value: float) -> tuple[TiffImagePlugin.IFDRational, ...]:
    value = abs(value)
    d = int(value)
    m = int((value - d) * 60)
    s = (value - d - m / 60.0) * 3600.0
    rational = TiffImagePlugin.IFDRational
    return rational(d, 1), rational(m, 1), rational(round(s * 1_000_000), 1_000_000)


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
        exif = Image.Exif()
        if lat is not None and lon is not None:
            g = exif.get_ifd(_GPS_IFD)
            g[_G.GPSVersionID] = b"\x02\x03\x00\x00"
            g[_G.GPSLatitudeRef] = "N" if lat >= 0 else "S"
            g[_G.GPSLatitude] = _to_dms(lat)
            g[_G.GPSLongitudeRef] = "E" if lon >= 0 else "W"
            g[_G.GPSLongitude] = _to_dms(lon)
            if accuracy_m is not None:
                g[_G.GPSHPositioningError] = TiffImagePlugin.IFDRational(
                    round(accuracy_m * 1000), 1000
                )
        dst = Path(dst)
        im.save(dst, "JPEG", quality=quality, exif=exif)
    return dst


# --------------------------------------------------------------------------------------------
# CSV tags


def read_gps_csv(path: str | os.PathLike[str]) -> dict[str, tuple[float, float, float | None]]:
    """Read ``name,lat,lon[,accuracy_m]`` (header row required) -> ``{name: (lat, lon, acc)}``.

    Raises :class:`InputError` (naming the file and line) for anything else: a missing or
    unreadable file, not UTF-8, no ``name,lat,lon`` header, an empty or repeated name, a
    number that does not parse, a position out of range, an accuracy that is not positive.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"GPS CSV not found: {path}")
    out: dict[str, tuple[float, float, float | None]] = {}
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.DictReader(f)
            fields = set(reader.fieldnames or [])
            if not {"name", "lat", "lon"} <= fields:
                shown = ", ".join(sorted(repr(x) for x in fields)[:6])
                raise InputError(
                    f"{path}: header must contain name,lat,lon (got {shown or 'none'})"
                )
            for row in reader:
                line = reader.line_num
                name = (row.get("name") or "").strip()
                if not name:
                    raise InputError(f"{path}:{line}: empty photo name")
                if name in out:
                    raise InputError(f"{path}:{line}: photo {name!r} is listed twice")
                try:
                    lat, lon = float(row["lat"]), float(row["lon"])
                    acc_s = (row.get("accuracy_m") or "").strip()
                    acc = float(acc_s) if acc_s else None
                except (TypeError, ValueError):
                    raise InputError(
                        f"{path}:{line}: bad number (lat, lon and accuracy_m must be numbers)"
                    ) from None
                if (
                    not (math.isfinite(lat) and math.isfinite(lon))
                    or abs(lat) > 90
                    or abs(lon) > 180
                ):
                    raise InputError(f"{path}:{line}: lat/lon out of range: {lat}, {lon}")
                if acc is not None and not (math.isfinite(acc) and acc > 0):
                    raise InputError(f"{path}:{line}: accuracy_m must be positive: {acc}")
                out[name] = (lat, lon, acc)
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a UTF-8 CSV file") from None
    except csv.Error as exc:
        raise InputError(f"{path}: not a readable CSV file ({exc})") from None
    except OSError as exc:
        raise InputError(f"cannot read GPS CSV {path} ({exc.strerror or 'I/O error'})") from None
    return out


# --------------------------------------------------------------------------------------------
# Folders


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


def read_collection(
    photo_dir: str | os.PathLike[str],
    gps_csv: str | os.PathLike[str] | None = None,
    *,
    names: list[str] | None = None,
) -> CollectionScan:
    """Check every photo and read its size, hash and GPS tag (CSV rows override EXIF).

    ``names`` restricts the scan to those photos (relative names). Nothing is logged: the
    caller logs :meth:`CollectionScan.warnings` once it accepts the scan, so a user error is
    the only line a failed run prints.

    Raises
    ------
    InputError
        A missing or empty folder, an undecodable photo, a malformed EXIF GPS tag, a bad CSV
        or one naming photos not in the folder, or no usable photo at all.
    """
    root = Path(photo_dir)
    all_names, others = list_photos(root)
    if not all_names:
        raise InputError(
            f"no photos ({'/'.join(e[1:] for e in IMAGE_EXTENSIONS)}) in {root}"
            + (f" ({others} other files ignored)" if others else "")
        )
    csv_tags = read_gps_csv(gps_csv) if gps_csv is not None else {}
    unknown = sorted(set(csv_tags) - set(all_names))
    if unknown:
        raise InputError(
            f"GPS CSV names {len(unknown)} photos not in {root}: {', '.join(unknown[:3])}"
        )
    records: list[PhotoRecord] = []
    skipped: list[SkippedPhoto] = []
    for name in names if names is not None else all_names:
        path = root / name
        try:
            info = check_image_file(path, decode=True)
        except ImageSizeError as exc:
            reason = str(exc).replace(f"{path} is ", "").replace(f" {path}", "")
            skipped.append(SkippedPhoto(name, reason))
            continue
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
        sha = sha256_file(path)
        compass = read_exif_direction(path)
        rec = PhotoRecord(name, lat, lon, acc, source, info.width, info.height, sha, compass, True)
        records.append(rec)
    if not records and skipped:
        raise InputError(
            f"no usable photos in {root}: all {len(skipped)} are of a size COLMAP cannot take "
            f"({skipped[0].name}: {skipped[0].reason})"
        )
    return CollectionScan(root, tuple(records), tuple(skipped), others)


def scan_collection(
    photo_dir: str | os.PathLike[str],
    gps_csv: str | os.PathLike[str] | None = None,
    *,
    names: list[str] | None = None,
) -> list[PhotoRecord]:
    """The usable photos of :func:`read_collection` (its warnings logged)."""
    scan = read_collection(photo_dir, gps_csv, names=names)
    for line in scan.warnings():
        log.warning("%s", line)
    return list(scan.records)

"""Readers for the simulated datasets the evaluations consume (formats in ``docs/evaluation.md``).

Both readers validate the manifest and every line they read and raise
:class:`~geosense.errors.DatasetError` with the file and line number of the first problem.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from geosense.errors import DatasetError

SIGNS_FORMAT = "geosense-signs-dataset"
PHOTOS_FORMAT = "geosense-photos-dataset"
SUPPORTED_VERSION = 1


def _json_error(exc: BaseException) -> str:
    if isinstance(exc, RecursionError):
        return "nested too deeply"
    if isinstance(exc, UnicodeDecodeError):
        return "not UTF-8 text"
    if isinstance(exc, json.JSONDecodeError):
        return f"invalid JSON at column {exc.colno}"
    return "invalid JSON"


def read_manifest(root: Path, fmt: str) -> dict[str, Any]:
    """Load ``root/manifest.json`` and check its ``format`` and ``version``."""
    if not root.is_dir():
        raise DatasetError(f"dataset folder not found: {root}")
    path = root / "manifest.json"
    if not path.is_file():
        raise DatasetError(f"not a geosense dataset (no manifest.json): {root}")
    try:
        manifest = json.loads(path.read_bytes().decode("utf-8"))
    except OSError as exc:
        raise DatasetError(
            f"cannot read {path}: {(exc.strerror or 'unreadable').lower()}"
        ) from None
    except (ValueError, RecursionError) as exc:
        raise DatasetError(f"{path}: {_json_error(exc)}") from None
    if not isinstance(manifest, dict) or manifest.get("format") != fmt:
        got = manifest.get("format") if isinstance(manifest, dict) else type(manifest).__name__
        raise DatasetError(f"{path}: expected format {fmt!r}, found {_short(got)}")
    if manifest.get("version") != SUPPORTED_VERSION:
        raise DatasetError(f"{path}: unsupported version {_short(manifest.get('version'))}")
    return manifest


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """All JSON objects of a JSON-lines file (blank lines skipped)."""
    if not path.is_file():
        raise DatasetError(f"missing dataset file: {path}")
    out: list[dict[str, Any]] = []
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise DatasetError(
            f"cannot read {path}: {(exc.strerror or 'unreadable').lower()}"
        ) from None
    for no, line in enumerate(raw.splitlines(), 1):
        if not line.strip():
            continue
        try:
            obj = json.loads(line.decode("utf-8"))
        except (ValueError, RecursionError) as exc:
            raise DatasetError(f"{path}:{no}: {_json_error(exc)}") from None
        if not isinstance(obj, dict):
            raise DatasetError(f"{path}:{no}: expected a JSON object")
        out.append(obj)
    return out


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _num(obj: Any, key: str, where: str, limit: float | None = None) -> float:
    """``obj[key]`` as a finite float (within ``[-limit, limit]`` when given)."""
    if not isinstance(obj, dict):
        raise DatasetError(f"{where}: expected an object with {key!r}")
    v = obj.get(key)
    ok = isinstance(v, int | float) and not isinstance(v, bool)
    try:
        number = float(v) if ok else math.nan
    except OverflowError:
        number = math.inf
    if not math.isfinite(number) or (limit is not None and abs(number) > limit):
        rule = "a finite number" if limit is None else f"a number in [-{limit:g}, {limit:g}]"
        raise DatasetError(f"{where}: {key!r} must be {rule}, got {_short(v)}")
    return number


def _latlon(obj: Any, where: str) -> None:
    _num(obj, "lat", where, 90.0)
    _num(obj, "lon", where, 180.0)


@dataclass(frozen=True)
class SignsDataset:
    """A simulated sign dataset: ``manifest`` and the ``poses`` (dicts, as in poses.jsonl)."""

    root: Path
    manifest: dict[str, Any]
    poses: list[dict[str, Any]]


def load_signs_dataset(root: str | Path) -> SignsDataset:
    """Read and validate ``root/manifest.json`` and ``root/poses.jsonl``.

    Checks every field the evaluation uses (pose ids, true and GPS coordinates, photo headings,
    visible texts and bearings); image files are checked only when an image is used.
    """
    root = Path(root)
    manifest = read_manifest(root, SIGNS_FORMAT)
    poses = read_jsonl(root / "poses.jsonl")
    seen: set[int] = set()
    for i, p in enumerate(poses, 1):
        where = f"{root / 'poses.jsonl'}:{i}"
        pid = p.get("pose_id")
        if not isinstance(pid, int) or isinstance(pid, bool) or not 0 <= pid < 2**63:
            raise DatasetError(f"{where}: 'pose_id' must be an integer >= 0")
        if pid in seen:
            raise DatasetError(f"{where}: pose_id {pid} appears twice")
        seen.add(pid)
        _latlon(p, where)
        gps = p.get("gps")
        if gps is not None:
            if not isinstance(gps, dict):
                raise DatasetError(f"{where}: 'gps' must be an object or null")
            _latlon(gps, where + " gps")
        photos = p.get("photos")
        if not isinstance(photos, list):
            raise DatasetError(f"{where}: 'photos' must be a list")
        for j, ph in enumerate(photos):
            w = f"{where} photo {j}"
            if not isinstance(ph, dict):
                raise DatasetError(f"{w}: expected an object")
            _num(ph, "heading_deg", w)
            _num(ph, "true_heading_deg", w)
            image = ph.get("image")
            if image is not None and (not isinstance(image, str) or ".." in Path(image).parts):
                raise DatasetError(f"{w}: 'image' must be a path inside the dataset")
            vis = ph.get("visible", [])
            if not isinstance(vis, list):
                raise DatasetError(f"{w}: 'visible' must be a list")
            for v in vis:
                if not isinstance(v, dict) or not isinstance(v.get("text"), str):
                    raise DatasetError(f"{w}: every visible item needs a 'text' string")
                _num(v, "true_bearing_deg", w)
    if not poses:
        raise DatasetError(f"dataset has no poses: {root / 'poses.jsonl'}")
    return SignsDataset(root=root, manifest=manifest, poses=poses)


@dataclass(frozen=True)
class PhotosDataset:
    """A simulated photo dataset: manifest, queries (with phone GPS) and their truth, by name."""

    root: Path
    manifest: dict[str, Any]
    queries: list[dict[str, Any]]
    truth: dict[str, dict[str, Any]]
    collection_truth: dict[str, dict[str, Any]]

    @property
    def collection_dir(self) -> Path:
        return self.root / "collection"

    @property
    def collection_csv(self) -> Path | None:
        p = self.root / "collection.csv"
        return p if p.is_file() else None


def load_photos_dataset(root: str | Path) -> PhotosDataset:
    """Read and validate a photo dataset (manifest, queries.jsonl, truth.jsonl).

    ``collection_truth.jsonl`` is optional (used only for the figures).
    """
    root = Path(root)
    manifest = read_manifest(root, PHOTOS_FORMAT)
    if not (root / "collection").is_dir():
        raise DatasetError(f"dataset has no collection folder: {root / 'collection'}")
    queries = read_jsonl(root / "queries.jsonl")
    truth_rows = read_jsonl(root / "truth.jsonl")
    truth: dict[str, dict[str, Any]] = {}
    for i, t in enumerate(truth_rows, 1):
        where = f"{root / 'truth.jsonl'}:{i}"
        if not isinstance(t.get("name"), str):
            raise DatasetError(f"{where}: 'name' must be a string")
        _latlon(t, where)
        _num(t, "heading_deg", where)
        truth[t["name"]] = t
    for i, q in enumerate(queries, 1):
        where = f"{root / 'queries.jsonl'}:{i}"
        name = q.get("name")
        if not isinstance(name, str):
            raise DatasetError(f"{where}: 'name' must be a string")
        if name not in truth:
            raise DatasetError(f"{where}: query {name!r} has no row in truth.jsonl")
        gps = q.get("gps")
        if gps is not None:
            _latlon(gps, where + " gps")
    if not queries:
        raise DatasetError(f"dataset has no queries: {root / 'queries.jsonl'}")
    ct_path = root / "collection_truth.jsonl"
    rows = read_jsonl(ct_path) if ct_path.is_file() else []
    ct = {r["name"]: r for r in rows if isinstance(r.get("name"), str)}
    return PhotosDataset(
        root=root, manifest=manifest, queries=queries, truth=truth, collection_truth=ct
    )

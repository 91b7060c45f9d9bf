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


def read_manifest(root: Path, fmt: str) -> dict[str, Any]:
    """Load ``root/manifest.json`` and check its ``format`` and ``version``."""
    if not root.is_dir():
        raise DatasetError(f"dataset folder not found: {root}")
    path = root / "manifest.json"
    if not path.is_file():
        raise DatasetError(f"not a geosense dataset (no manifest.json): {root}")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise DatasetError(f"cannot read {path}: {exc}") from None
    if not isinstance(manifest, dict) or manifest.get("format") != fmt:
        got = manifest.get("format") if isinstance(manifest, dict) else type(manifest).__name__
        raise DatasetError(f"{path}: expected format {fmt!r}, found {got!r}")
    if manifest.get("version") != SUPPORTED_VERSION:
        raise DatasetError(f"{path}: unsupported version {manifest.get('version')!r}")
    return manifest


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """All JSON objects of a JSON-lines file (blank lines skipped)."""
    if not path.is_file():
        raise DatasetError(f"missing dataset file: {path}")
    out: list[dict[str, Any]] = []
    with path.open(encoding="utf-8") as f:
        for no, line in enumerate(f, 1):
            if not line.strip():
                continue
            try:
                obj = json.loads(line)
            except ValueError as exc:
                raise DatasetError(f"{path}:{no}: invalid JSON: {exc}") from None
            if not isinstance(obj, dict):
                raise DatasetError(f"{path}:{no}: expected a JSON object")
            out.append(obj)
    return out


def _num(obj: dict[str, Any], key: str, where: str) -> float:
    v = obj.get(key)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise DatasetError(f"{where}: {key!r} must be a finite number, got {v!r}")
    return float(v)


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
    for i, p in enumerate(poses, 1):
        where = f"{root / 'poses.jsonl'}:{i}"
        if not isinstance(p.get("pose_id"), int):
            raise DatasetError(f"{where}: 'pose_id' must be an integer")
        _num(p, "lat", where)
        _num(p, "lon", where)
        gps = p.get("gps")
        if gps is not None:
            if not isinstance(gps, dict):
                raise DatasetError(f"{where}: 'gps' must be an object or null")
            _num(gps, "lat", where + " gps")
            _num(gps, "lon", where + " gps")
        photos = p.get("photos")
        if not isinstance(photos, list):
            raise DatasetError(f"{where}: 'photos' must be a list")
        for j, ph in enumerate(photos):
            w = f"{where} photo {j}"
            if not isinstance(ph, dict):
                raise DatasetError(f"{w}: expected an object")
            _num(ph, "heading_deg", w)
            _num(ph, "true_heading_deg", w)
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
        for k in ("lat", "lon", "heading_deg"):
            _num(t, k, where)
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
            _num(gps, "lat", where + " gps")
            _num(gps, "lon", where + " gps")
    if not queries:
        raise DatasetError(f"dataset has no queries: {root / 'queries.jsonl'}")
    ct_path = root / "collection_truth.jsonl"
    ct = {r["name"]: r for r in read_jsonl(ct_path) if "name" in r} if ct_path.is_file() else {}
    return PhotosDataset(
        root=root, manifest=manifest, queries=queries, truth=truth, collection_truth=ct
    )

"""Shared helpers for the benchmark scripts: where the real data is, and JSON output."""

from __future__ import annotations

import json
import os
import platform
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results"


EXTRACTS = {
    "munich": "munich_altstadt.osm.pbf",
    "helsinki": "helsinki.osm.pbf",
    "vancouver": "vancouver.osm.pbf",
    "moscow": "moscow_kitaygorod.osm.pbf",
}
"""The OpenStreetMap extracts under ``../shared/data/osm`` by city: Munich and Helsinki are the
reported cities, Vancouver and Moscow the held-out ones on which settings are chosen."""


def shared_data() -> Path:
    """``../shared/data`` (or ``$GEOSENSE_SHARED_DATA``); exits with a message when absent."""
    d = Path(os.environ.get("GEOSENSE_SHARED_DATA", REPO.parent / "shared" / "data"))
    if not d.is_dir():
        sys.exit(f"benchmark needs the real data in {d} (set GEOSENSE_SHARED_DATA)")
    return d


def answer_summary(error_m: Any, radius_m: Any, status: Any) -> dict[str, Any]:
    """Accuracy and honesty of a run of sign answers, per pose ``(N,)``: ``error_m`` (NaN:
    not located), ``radius_m`` and ``status``. Mean / median / largest error over the located,
    share within 10 m and unknown / ambiguous shares over all, share of truths inside the
    radius, and the confident far-off answers ("ok", > 50 m off, radius < 50 m)."""
    import numpy as np

    e, r, st = np.asarray(error_m, float), np.asarray(radius_m, float), np.asarray(status)
    ok = np.isfinite(e)
    return {
        "mean_error_m": float(np.nanmean(e)) if ok.any() else None,
        "median_error_m": float(np.nanmedian(e)) if ok.any() else None,
        "within_10m": float(np.mean(np.where(ok, e, np.inf) <= 10.0)),
        "unknown": float(np.mean(st == "unknown")),
        "ambiguous": float(np.mean(st == "ambiguous")),
        "inside_radius": float(np.mean(e[ok] <= r[ok])) if ok.any() else None,
        "ok_far_confident": int(np.sum((st == "ok") & ok & (e > 50) & (r < 50))),
        "max_error_m": float(np.nanmax(e)) if ok.any() else None,
    }


def independent_poses(m: Any, osm: Path, n: int, seed: int) -> Any:
    """The first ``n`` poses of the independent protocol (``geosense.sim.independent``) drawn
    from the raw extract ``osm`` with ``seed``: per pose ``(xy, record)``, the truth ``(2,)``
    in ``m``'s local frame (metres) and the protocol's record (``photos``, ``gps``, ...)."""
    import numpy as np

    from geosense.sim.independent import Protocol, ProtocolConfig, draw_pose, read_extract

    proto = Protocol(read_extract(osm), ProtocolConfig())
    for pid in range(n):
        r = draw_pose(proto, pid, seed)
        yield np.asarray(m.frame.xy(r["lat"], r["lon"]), np.float64), r


def true_landmarks(m: Any) -> Any:
    """For the independent protocol's sightings (``geosense.sim.independent``): a function
    giving the indices of the map ``m``'s landmarks a sighting ``v`` can be (a street plate:
    every landmark of its name; a place: the landmarks of its OSM id; [] if none)."""
    from collections import defaultdict

    by_id: dict[str, list[int]] = defaultdict(list)
    by_name: dict[str, list[int]] = defaultdict(list)
    for i, (lid, name, st) in enumerate(zip(m.ids, m.names, m.is_street, strict=True)):
        (by_name[str(name)] if st else by_id[str(lid)]).append(i)

    def of(v: dict[str, Any]) -> list[int]:
        if v["kind"] == "highway":
            return by_name.get(v["text"], [])
        return by_id.get(v["landmark_id"], [])

    return of


def save(name: str, results: dict[str, Any]) -> Path:
    """Write ``benchmarks/results/<name>.json`` with machine info; return its path."""
    from geosense import __version__

    RESULTS.mkdir(parents=True, exist_ok=True)
    doc = {
        "benchmark": name,
        "geosense_version": __version__,
        "date": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "platform": platform.platform(),
            "packages": _versions(),
            "sign_fonts": _fonts(),
        },
        "results": results,
    }
    out = RESULTS / f"{name}.json"  # an absolute NAME is written where it says
    out.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"wrote {out.relative_to(REPO) if out.is_relative_to(REPO) else out}")
    return out


PACKAGES = ("numpy", "onnxruntime", "opencv-python-headless", "pycolmap", "rapidocr", "shapely")
"""Packages whose versions move the figures (OCR words, COLMAP models, geometry)."""


def _versions() -> dict[str, str | None]:
    from importlib.metadata import PackageNotFoundError, version

    out: dict[str, str | None] = {}
    for p in PACKAGES:
        try:
            out[p] = version(p)
        except PackageNotFoundError:
            out[p] = None
    return out


def _fonts() -> dict[str, Any] | None:
    """The simulator's sign fonts (their count changes every simulated world for a seed)."""
    from geosense.errors import InputError
    from geosense.sim.fonts import font_set

    try:
        f = font_set()
    except InputError:
        return None
    return {"n_faces": f["n_faces"], "id": f["id"]}


def cached_photo_case(
    osm: Path, work: Path, city: str, photos: int, queries: int, seed: int
) -> tuple[Any, Any, Any]:
    """The map of the extract ``osm``, a simulated collection of it (``photos``, ``queries``,
    ``seed``) and its photo index, under ``work`` as ``CITY_map`` and ``CITY_sim`` (index in
    ``CITY_sim/index``), each built only when missing; returns ``(map, dataset, index)``."""
    from geosense.eval.datasets import load_photos_dataset
    from geosense.maps import LandmarkMap
    from geosense.osm.build import build_map
    from geosense.photos.index import PhotoIndex, build_index
    from geosense.sim.scenarios import simulate_photos

    mdir, ddir = work / f"{city}_map", work / f"{city}_sim"
    if not mdir.exists():
        build_map(osm).save(mdir)
    m = LandmarkMap.load(mdir)
    if not ddir.exists():
        simulate_photos(m, ddir, photos=photos, queries=queries, seed=seed, progress=False)
    ds = load_photos_dataset(ddir)
    ipath = ddir / "index"
    if (ipath / "index.json").exists():
        idx = PhotoIndex.load(ipath)
    else:
        idx = build_index(ds.collection_dir, ipath, gps_csv=ds.collection_csv)
    return m, ds, idx

"""Tiny synthetic worlds and datasets (in the documented formats) for the evaluation tests."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw

from geosense.geo import LocalFrame, angle_diff_deg, bearing_deg, unit_vector
from geosense.maps import Buildings, LandmarkMap, Streets

FRAME = LocalFrame(60.1699, 24.9384)
NAMES = [
    "Cafe Java",
    "Kirja Kauppa",
    "Apteekki",
    "Pizzeria Roma",
    "Hotel Nord",
    "Bar Sora",
    "Kukka Shop",
    "Sushi Ten",
    "Optikko",
    "Leipomo",
]


def tiny_map() -> LandmarkMap:
    """10 signs on the facades of two parallel blocks either side of a 20 m wide street."""
    xs = np.linspace(-80, 80, 5)
    xy = np.concatenate([np.stack([xs, np.full(5, 12.0)], 1), np.stack([xs, np.full(5, -12.0)], 1)])
    facing = np.array([180.0] * 5 + [0.0] * 5)
    streets = Streets(
        ids=np.array(["way/1"], dtype=object),
        names=np.array(["Testikatu"], dtype=object),
        highway=np.array(["residential"], dtype=object),
        width_m=np.array([20.0]),
        lines=[np.array([[-150.0, 0.0], [150.0, 0.0]])],
    )
    rings = [
        np.array([[-120, y0], [120, y0], [120, y1], [-120, y1], [-120, y0]], float)
        for y0, y1 in ((12.0, 40.0), (-40.0, -12.0))
    ]
    buildings = Buildings(
        ids=np.array(["way/10", "way/11"], dtype=object),
        rings=rings,
        height_m=np.array([15.0, 18.0]),
        levels=np.array([5.0, np.nan]),
    )
    return LandmarkMap.from_arrays(
        frame=FRAME,
        ids=[f"node/{i + 1}" for i in range(10)],
        names=NAMES,
        xy=xy,
        facing_deg=facing,
        range_m=np.full(10, 60.0),
        streets=streets,
        buildings=buildings,
        meta={"source_sha256": "f" * 64},
    )


def _jpeg(path: Path, boxes: list[tuple[list[float], str]], w: int = 160, h: int = 120) -> None:
    im = Image.new("RGB", (w, h), (200, 190, 180))
    d = ImageDraw.Draw(im)
    for box, text in boxes:
        d.rectangle(box, fill=(255, 255, 255))
        d.text((box[0] + 2, box[1] + 2), text[:8], fill=(0, 0, 0))
    path.parent.mkdir(parents=True, exist_ok=True)
    im.save(path, quality=80)


def write_signs_dataset(root: Path, lmap: LandmarkMap, n_poses: int = 8, seed: int = 3) -> Path:
    """Poses along the street centre line, 4 photos each (turning in place, 90 deg apart)."""
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True)
    hfov, W, H = 90.0, 160, 120
    lines = []
    for k in range(n_poses):
        p = np.array([rng.uniform(-70, 70), rng.uniform(-4, 4)])
        lat, lon = FRAME.to_latlon(p[0], p[1])
        g = p + rng.normal(0, 15, 2)
        glat, glon = FRAME.to_latlon(g[0], g[1])
        photos = []
        for j in range(4):
            th = (45.0 + 90 * j) % 360
            h = (th + rng.normal(0, 3)) % 360
            visible = []
            b = bearing_deg(p, lmap.xy)
            dist = np.hypot(*(lmap.xy - p).T)
            off = angle_diff_deg(b, th)
            for i in np.flatnonzero((np.abs(off) < hfov / 2) & (dist <= lmap.range_m)):
                cx = W / 2 + off[i] / hfov * W
                visible.append(
                    {
                        "landmark_id": str(lmap.ids[i]),
                        "text": str(lmap.names[i]),
                        "true_bearing_deg": float(b[i]),
                        "distance_m": float(dist[i]),
                        "box": [cx - 15, 40.0, cx + 15, 55.0],
                    }
                )
            if k == 1 and j < 3:  # pose 1: text in one photo only -> text-spotting failure
                visible = []
            name = f"images/p{k:05d}_{j}.jpg"
            _jpeg(root / name, [(v["box"], v["text"]) for v in visible], W, H)
            photos.append(
                {
                    "image": name,
                    "heading_deg": float(h),
                    "true_heading_deg": th,
                    "hfov_deg": hfov,
                    "width": W,
                    "height": H,
                    "visible": visible,
                }
            )
        lines.append(
            {
                "pose_id": k,
                "lat": float(lat),
                "lon": float(lon),
                "x_m": float(p[0]),
                "y_m": float(p[1]),
                "gps": {"lat": float(glat), "lon": float(glon), "accuracy_m": 15.0},
                "photos": photos,
            }
        )
    (root / "poses.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    manifest = {
        "format": "geosense-signs-dataset",
        "version": 1,
        "map_sha256": "f" * 64,
        "seed": seed,
        "params": {"n_poses": n_poses, "hfov_deg": hfov},
        "n_poses": n_poses,
    }
    (root / "manifest.json").write_text(json.dumps(manifest))
    return root


def triangulating_locator(fail_pose: int | None = None):
    """A small real locator: exact-name association, least-squares bearing intersection."""

    def run(lmap: Any, ds: Any, pose: dict[str, Any], rng: np.random.Generator):
        from geosense.eval.signs_eval import PoseRun, ground_truth_words

        if pose["pose_id"] == fail_pose:
            raise RuntimeError("engine exploded")
        words = ground_truth_words(pose)
        idx = {str(n): i for i, n in enumerate(lmap.names)}
        rows = [(idx[w["text"]], w["bearing_deg"]) for w in words if w["text"] in idx]
        counts = [len(ph["visible"]) for ph in pose["photos"]]
        if len({i for i, _ in rows}) < 2:
            est = {
                "status": "unknown",
                "reason": "not enough landmarks",
                "lat": None,
                "lon": None,
                "radius_m": None,
                "hypotheses": [],
                "associations": [],
            }
            return PoseRun(est, counts, words)
        # line through landmark l with direction u (observer -> landmark): n . x = n . l
        A, b = [], []
        for i, brg in rows:
            u = unit_vector(brg)
            n = np.array([-u[1], u[0]])
            A.append(n)
            b.append(n @ lmap.xy[i])
        x, *_ = np.linalg.lstsq(np.array(A), np.array(b), rcond=None)
        lat, lon = lmap.frame.to_latlon(x[0], x[1])
        ids = [str(lmap.ids[i]) for i, _ in rows]
        est = {
            "status": "ok",
            "reason": None,
            "lat": float(lat),
            "lon": float(lon),
            "radius_m": 5.0,
            "hypotheses": [
                {"lat": float(lat), "lon": float(lon), "probability": 1.0, "landmarks": ids}
            ],
            "associations": [
                {
                    "text": str(lmap.names[i]),
                    "landmark_id": str(lmap.ids[i]),
                    "name": str(lmap.names[i]),
                    "probability": 1.0,
                }
                for i, _ in rows
            ],
        }
        return PoseRun(est, counts, words)

    return run


def write_photos_dataset(root: Path, n_coll: int = 12, n_q: int = 6, seed: int = 5) -> Path:
    """A collection around one square and queries with truth; images are plain JPEGs."""
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True)
    coll, ctruth, queries, truth = [], [], [], []
    for k in range(n_coll):
        p = rng.uniform(-40, 40, 2)
        lat, lon = FRAME.to_latlon(*p)
        name = f"c{k:05d}.jpg"
        _jpeg(root / "collection" / name, [])
        coll.append(f"{name},{lat:.8f},{lon:.8f},10.0")
        ctruth.append(
            {
                "name": name,
                "lat": float(lat),
                "lon": float(lon),
                "heading_deg": float(rng.uniform(0, 360)),
            }
        )
    for k in range(n_q):
        p = rng.uniform(-30, 30, 2)
        h = float(rng.uniform(0, 360))
        s = p + unit_vector(h) * 20.0
        lat, lon = FRAME.to_latlon(*p)
        slat, slon = FRAME.to_latlon(*s)
        g = p + rng.normal(0, 30, 2)
        glat, glon = FRAME.to_latlon(*g)
        name = f"queries/q{k:05d}.jpg"
        _jpeg(root / name, [])
        queries.append(
            {"name": name, "gps": {"lat": float(glat), "lon": float(glon), "accuracy_m": 30.0}}
        )
        truth.append(
            {
                "name": name,
                "lat": float(lat),
                "lon": float(lon),
                "heading_deg": h,
                "scene": {"lat": float(slat), "lon": float(slon)},
                "distance_m": 20.0,
            }
        )
    (root / "collection.csv").write_text("name,lat,lon,accuracy_m\n" + "\n".join(coll) + "\n")
    for fn, rows in (
        ("collection_truth.jsonl", ctruth),
        ("queries.jsonl", queries),
        ("truth.jsonl", truth),
    ):
        (root / fn).write_text("".join(json.dumps(r) + "\n" for r in rows))
    (root / "manifest.json").write_text(
        json.dumps({"format": "geosense-photos-dataset", "version": 1, "seed": seed})
    )
    return root


def noisy_geotagger(
    truth_dir: Path,
    *,
    fail: str | None = None,
    unknown: str | None = None,
    sigma_m: float = 3.0,
    seed: int = 0,
):
    """Returns the truth plus noise (a stand-in for AMIGO) in the ``GeoContext.to_dict`` shape."""
    truth = {
        json.loads(x)["name"]: json.loads(x)
        for x in (truth_dir / "truth.jsonl").read_text().splitlines()
        if x
    }
    ct = {
        r["name"]: {"lat": r["lat"], "lon": r["lon"]}
        for r in map(json.loads, (truth_dir / "collection_truth.jsonl").read_text().splitlines())
    }
    names = [
        json.loads(x)["name"]
        for x in (truth_dir / "collection_truth.jsonl").read_text().splitlines()
        if x
    ]
    rng = np.random.default_rng(seed)

    def run(index: Any, image: Path) -> dict[str, Any]:
        name = f"{image.parent.name}/{image.name}"
        if name == fail:
            raise RuntimeError("SfM crashed")
        if name == unknown:
            return {"status": "unknown", "reason": "no cluster with >= 5 photos"}
        t = truth[name]
        x, y = FRAME.to_xy(t["lat"], t["lon"])
        d = rng.normal(0, sigma_m, 2)
        lat, lon = FRAME.to_latlon(x + d[0], y + d[1])
        sx, sy = FRAME.to_xy(t["scene"]["lat"], t["scene"]["lon"])
        slat, slon = FRAME.to_latlon(sx + d[1], sy - d[0])
        return {
            "status": "ok",
            "reason": None,
            "lat": float(lat),
            "lon": float(lon),
            "heading_deg": float((t["heading_deg"] + rng.normal(0, 5)) % 360),
            "scene": {"lat": float(slat), "lon": float(slon)},
            "distance_m": 20.0 + float(rng.normal(0, 2)),
            "cluster": {"photos": 6, "inliers": 50},
            "refined": [{"name": n, **ct[n]} for n in names[:5]],
            "candidates": [
                {"name": n, "rank": i + 1, "in_cluster": i < 6, **ct[n]}
                for i, n in enumerate(names[:8])
            ],
        }

    return run

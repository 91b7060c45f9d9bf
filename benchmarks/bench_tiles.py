"""Tiled maps vs one whole map: same poses, same engine, side by side (Vancouver, 23k landmarks).

A tiled map is what lets sign localization run past one machine: each tile is an independent
map folder, a router (words per 150 m cell) picks the tiles a request needs. This measures what
tiling costs or saves: accuracy, per-pose latency (warm caches), and the largest tile a worker
must hold. Run: ``.venv/bin/python benchmarks/bench_tiles.py``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import save, shared_data

from geosense.geo import haversine_m
from geosense.osm.build import build_map
from geosense.signs.locate import locate_signs
from geosense.signs.tiled import locate_tiled
from geosense.sim.sign_observations import generate_poses
from geosense.tiles import TileSet, write_tiles

N_POSES = 60
TILE_M = 1500.0


def _errors(ests, poses) -> np.ndarray:
    return np.asarray(
        [
            float(haversine_m(p.lat, p.lon, e.lat, e.lon)) if e.ok else np.nan
            for e, p in zip(ests, poses, strict=True)
        ]
    )


def _summary(err: np.ndarray, times: list[float]) -> dict:
    ok = np.isfinite(err)
    return {
        "located": float(ok.mean()),
        "mean_error_m": float(np.nanmean(err)),
        "median_error_m": float(np.nanmedian(err)),
        "within_10m": float(np.mean(err[ok] <= 10.0)),
        "latency_ms_median": 1000 * float(np.median(times)),
        "latency_ms_p95": 1000 * float(np.percentile(times, 95)),
    }


def main() -> None:
    m = build_map(shared_data() / "osm" / "vancouver.osm.pbf")
    poses = generate_poses(m, N_POSES, np.random.default_rng(7))
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        write_tiles(m, Path(d) / "tiles", tile_m=TILE_M)
        split_s = time.perf_counter() - t0
        ts = TileSet.load(Path(d) / "tiles")
        rows = {}
        for label in ("whole", "tiled"):
            ests, times = [], []
            for rep in range(2):  # first pass warms caches (tile loads, match indexes)
                ests, times = [], []
                for k, p in enumerate(poses):
                    rng = np.random.default_rng(1000 + k)
                    t = time.perf_counter()
                    if label == "whole":
                        e = locate_signs(m, p.readings, rng=rng)
                    else:
                        e, _ = locate_tiled(ts, p.readings, rng=rng)
                    times.append(time.perf_counter() - t)
                    ests.append(e)
                if rep == 0:
                    continue
            rows[label] = _summary(_errors(ests, poses), times)
        sizes = [t.n_landmarks for t in ts.tiles]
        rows["tiling"] = {
            "tile_m": TILE_M,
            "tiles": len(ts.tiles),
            "landmarks_whole": len(m),
            "landmarks_largest_tile": max(sizes),
            "landmarks_median_tile": float(np.median(sizes)),
            "router_words": len(ts.words),
            "split_s": split_s,
        }
    w, t = rows["whole"], rows["tiled"]
    rows["ratios"] = {
        "tiled_over_whole_mean_error": t["mean_error_m"] / w["mean_error_m"],
        "tiled_over_whole_latency": t["latency_ms_median"] / w["latency_ms_median"],
        "largest_tile_over_whole_landmarks": max(sizes) / len(m),
    }
    print(f"{'':8s} {'located':>8s} {'mean m':>7s} {'median m':>9s} {'<=10 m':>7s} {'ms med':>7s}")
    for label in ("whole", "tiled"):
        r = rows[label]
        print(
            f"{label:8s} {r['located']:8.2f} {r['mean_error_m']:7.2f} {r['median_error_m']:9.2f} "
            f"{r['within_10m']:7.2f} {r['latency_ms_median']:7.1f}"
        )
    print(rows["tiling"])
    print(rows["ratios"])
    save("tiles", rows)


if __name__ == "__main__":
    main()

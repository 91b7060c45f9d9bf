"""How the simulated world differs from the map, measured on real maps (the numbers of
``docs/simulator.md``).

For each city (Munich Altstadt, Helsinki; seed 0): the world with the default map errors and
the exact world (``map_error=OFF``) side by side:

* outlines: per mapped building the offset applied, the Hausdorff distance and the mean
  distance from the world's outline to the map's, the share with a facade jog;
* buildings only in the map / only in the world (and the frontage blocks both worlds add);
* signs: distance from the landmark's map position to the board (shop signs by mount: facade,
  corner, blade; street-name plates), the share of each mount, landmarks without a sign;
* walks (no rendering): 10 walks of 20 stops, the pedometer's relative leg-length error and the
  compass course error;
* the photo compass model (sampled) and the independent protocol on the raw extract (40 poses:
  kinds of the places named, distances).

Run: ``.venv/bin/python benchmarks/bench_world.py``; writes ``benchmarks/results/world.json``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import shapely

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import save, shared_data

CITIES = {"munich": "munich_altstadt.osm.pbf", "helsinki": "helsinki.osm.pbf"}


def _dist(values) -> dict:
    v = np.asarray(values, np.float64)
    if not len(v):
        return {"n": 0}
    return {
        "n": len(v),
        "mean": round(float(v.mean()), 2),
        "median": round(float(np.median(v)), 2),
        "p10": round(float(np.percentile(v, 10)), 2),
        "p90": round(float(np.percentile(v, 90)), 2),
    }


def outlines(m, w) -> dict:
    """Map outline vs world outline of every mapped building the world has."""
    haus, mean_d, shift = [], [], []
    for b in np.flatnonzero(w.map_index >= 0).tolist():
        ring = w.p0[w.first_wall[b] : w.first_wall[b + 1]]
        if len(ring) < 3:
            continue
        world = shapely.LinearRing(ring)
        mapped_xy = np.asarray(m.buildings.rings[w.map_index[b]])[:-1]
        mapped = shapely.LinearRing(mapped_xy)
        haus.append(world.hausdorff_distance(mapped))
        pts = shapely.points(shapely.get_coordinates(world.segmentize(0.5)))
        mean_d.append(float(np.mean(shapely.distance(pts, mapped))))
        a, b2 = shapely.Polygon(ring).centroid, shapely.Polygon(mapped_xy).centroid
        shift.append(float(a.distance(b2)))
    return {
        "hausdorff_m": _dist(haus),
        "mean_outline_distance_m": _dist(mean_d),
        "centroid_shift_m": _dist(shift),
    }


def signs(w) -> dict:
    from geosense.sim.scenarios import world_signs

    rows = world_signs(w)
    shop = [r for r in rows if r["kind"] == "sign"]
    out = {"boards": len(rows), "shop_signs": len(shop), "plates": len(rows) - len(shop)}
    for mount in ("facade", "corner", "blade"):
        sel = [r["node_distance_m"] for r in shop if r["mount"] == mount]
        out[f"share_{mount}"] = round(len(sel) / max(len(shop), 1), 3)
        out[f"node_distance_m_{mount}"] = _dist(sel)
    out["node_distance_m_shop_signs"] = _dist([r["node_distance_m"] for r in shop])
    plates = [r["node_distance_m"] for r in rows if r["kind"] == "plate"]
    out["node_distance_m_plates"] = _dist(plates)
    # how often the board does not face where the map's facing model says (any face > 60 deg)
    from geosense.geo import angle_diff_deg

    index = {str(i): k for k, i in enumerate(w.map.ids)}
    off = [
        min(abs(float(angle_diff_deg(f, w.map.facing_deg[index[r["landmark_id"]]])))
            for f in r["facing_deg"]) > 60.0
        for r in shop
    ]  # fmt: skip
    out["facing_off_by_over_60deg_share"] = round(float(np.mean(off)), 3) if off else None
    info = w.info()
    out["landmarks_without_sign"] = info["landmarks_without_sign"]
    out["landmarks_without_sign_share"] = round(info["landmarks_without_sign"] / len(w.map), 3)
    return out


def walks(w, n: int = 10, steps: int = 20) -> dict:
    from scipy.spatial import cKDTree

    from geosense.geo import angle_diff_deg
    from geosense.sim.walks import WalkConfig, plan_walk, street_graph
    from geosense.sim.world import WALK_EXCLUDE

    graph = street_graph(w.map, WALK_EXCLUDE)
    tree = cKDTree(w.walk_xy)
    cfg = WalkConfig(steps=steps)
    rel, course, turn = [], [], []
    for k in range(n):
        wk = plan_walk(graph, w.walk_xy, tree, k, cfg, np.random.default_rng([0, 5, k]))
        rel += list(wk.distance_m[1:] / wk.true_distance_m[1:] - 1)
        e = angle_diff_deg(wk.heading_deg[1:], wk.true_course_deg[1:]).tolist()
        course += e
        turn += list(np.diff(e))
    return {
        "walks": n,
        "stops": steps,
        "relative_leg_length_error": _dist(np.abs(rel)),
        "course_error_deg_abs": _dist(np.abs(course)),
        "turn_error_deg_abs": _dist(np.abs(turn)),
    }


def protocol(osm: Path) -> dict:
    from geosense.eval.datasets import load_signs_dataset
    from geosense.sim.independent import simulate_protocol

    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "p"
        t = time.perf_counter()
        man = simulate_protocol(osm, out, poses=40, seed=1, progress=False)
        dt = time.perf_counter() - t
        poses = load_signs_dataset(out).poses
    vis = [ph["visible"][0] for p in poses for ph in p["photos"]]
    kinds = [v["kind"].split("=")[0] for v in vis]
    return {
        "poses": len(poses),
        "observations": len(vis),
        "poses_with_3": sum(len(p["photos"]) == 3 for p in poses),
        "kind_share": {k: round(kinds.count(k) / len(kinds), 3) for k in sorted(set(kinds))},
        "distance_m": _dist([v["distance_m"] for v in vis]),
        "extract": man["extract"],
        "seconds": round(dt, 1),
    }


def main() -> None:
    import os

    from geosense.maps import LandmarkMap
    from geosense.osm.build import build_map
    from geosense.sim.map_error import OFF
    from geosense.sim.sensors import CompassErrorModel
    from geosense.sim.world import WorldConfig, build_world

    results: dict = {"load_average_start": os.getloadavg(), "seed": 0}
    for city, fname in CITIES.items():
        osm = shared_data() / "osm" / fname
        with tempfile.TemporaryDirectory() as d:
            build_map(osm).save(Path(d) / "m")
            m = LandmarkMap.load(Path(d) / "m")
        on = build_world(m, seed=0)
        off = build_world(m, seed=0, config=WorldConfig(map_error=OFF))
        info = on.info()
        mapped = len(m.buildings)
        results[city] = {
            "landmarks": len(m),
            "buildings": {
                "mapped": mapped,
                "only_in_map": info["map_only_buildings"],
                "only_in_map_share": round(info["map_only_buildings"] / max(mapped, 1), 4),
                "only_in_world": info["unmapped_buildings"],
                "frontage_blocks": info["synthetic_buildings"],
                "jogged_share": round(float(on.jogged[on.map_index >= 0].mean()), 3),
            },
            "outlines": outlines(m, on),
            "signs_map_error": signs(on),
            "signs_exact": signs(off),
            "walks": walks(on),
            "protocol": protocol(osm),
        }
        r = results[city]
        print(f"== {city}: {r['landmarks']} landmarks, buildings {r['buildings']}")
        print(f"   outlines: {r['outlines']}")
        for k in ("signs_exact", "signs_map_error"):
            s = r[k]
            print(
                f"   {k}: shop signs {s['shop_signs']} (facade {s['share_facade']}, corner "
                f"{s['share_corner']}, blade {s['share_blade']}), node distance "
                f"{s['node_distance_m_shop_signs']}, plates {s['node_distance_m_plates']}, "
                f"without sign {s['landmarks_without_sign_share']}, facing off > 60 deg "
                f"{s['facing_off_by_over_60deg_share']}"
            )
        print(f"   walks: {r['walks']}")
        print(f"   protocol: {r['protocol']}")
    rng = np.random.default_rng(0)
    cm = CompassErrorModel()
    err = np.abs(cm.sample(100_000, rng))
    results["photo_compass"] = {
        "model_mean_abs_deg": round(cm.mean_abs_error_deg(), 2),
        "sampled": _dist(err),
    }
    print(f"photo compass: {results['photo_compass']}")
    results["load_average_end"] = os.getloadavg()
    save("world", results)


if __name__ == "__main__":
    main()

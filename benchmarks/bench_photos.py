"""Photo geotagging: index throughput, retrieval latency, cached scene vs per-query SfM.

Strecha fountain-P11 put on the globe (EPFL, yaw 30 deg), 1 m Gaussian GPS noise per axis in
EXIF of 1024-px copies; every photo is a held-out query located from the other ten. For each
query, in one run and side by side:

* ``reconstruct``: AMIGO's way, SfM of the cluster for this query (pairwise matches cleared
  first, so matching is counted too), the scene is then cached;
* ``cached``: the same query again, registered into the cached scene model only;
* ``floor``: the ground-truth cameras fitted to the same noisy tags (a perfect reconstruction);
* ``pycolmap_align``: the same scene geo-registered with ``pycolmap.align_reconstruction_to_
  locations`` (3-D Sim3 to the tags at height 0) instead of upright vector + 2-D similarity.

Then: the floor's heading error over 200 noise seeds (how often even a perfect
reconstruction is more than 5 deg off); the OpenSfM Berlin phone photos (real EXIF GPS, 3
photos): statuses with the default cluster rule and with ``min_cluster_photos=2``
(registration on real phone photos); and a simulated 40-photo Helsinki collection, where every
query's cluster is AMIGO-sized (top 20), cached vs per-query SfM again, and what determinism
costs there: every query reconstructed (AMIGO's way) with one mapper thread (the default, which
makes SfM deterministic) and with all cores, interleaved, each twice (are the two runs
identical?).

The timing goals live here, not in the tests (a test never depends on machine speed): a cached
query within 2 s, and faster than reconstructing (the ratio, measured side by side). The load
average is recorded next to the timings.

Run: ``.venv/bin/python benchmarks/bench_photos.py`` (about 20-30 min on 2 idle cores);
``--no-berlin --no-sim`` for the fountain only.
"""

from __future__ import annotations

import itertools
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import cached_photo_case, save, shared_data

SEED = 2026
SIGMA_M = 1.0


def _err(gt, k, lat, lon):
    x, y = gt.frame.to_xy(lat, lon)
    return float(np.hypot(x - gt.enu[k, 0], y - gt.enu[k, 1]))


def _clear_matches(idx) -> None:
    import pycolmap

    db = pycolmap.Database.open(idx.db_path)
    db.clear_matches()
    db.clear_two_view_geometries()
    db.close()


def _pycolmap_align(idx, gt, tags, k, res, rng) -> dict[str, Any]:
    """Geo-register the cached scene with pycolmap's own Sim3 alignment to the tags: with the
    2-D tags at height 0, and with 3-D tags (true height + the same noise) for comparison."""
    import pycolmap

    from geosense.photos.cache import load_scene
    from geosense.photos.groundtruth import heading_error_deg
    from geosense.photos.index import extract_query_features
    from geosense.photos.register import register_query
    from geosense.photos.retrieve import match_query

    scene = load_scene(idx, res["details"]["scene_key"])
    q = extract_query_features(idx.photo_dir / gt.names[k], idx.config)
    names = list(res["details"]["verified"])
    reg = register_query(scene, q, dict(zip(names, match_query(idx, q, names), strict=True)))
    out: dict[str, Any] = {}
    if reg is None:
        return out
    others = [j for j in range(len(gt.names)) if j != k and gt.names[j] in scene.registered]
    heights = {
        "tags_2d_height_0": np.zeros(len(others)),
        "tags_3d_noisy_height": gt.enu[others, 2] + rng.normal(0, SIGMA_M, len(others)),
    }
    for label, z in heights.items():
        ro = pycolmap.RANSACOptions()
        ro.max_error = 3.0 * SIGMA_M
        sim = pycolmap.align_reconstruction_to_locations(
            scene.rec, [gt.names[j] for j in others], np.column_stack([tags[others], z]), 3, ro
        )
        if sim is None:
            out[label] = None
            continue
        M = np.asarray(sim.matrix())
        c = M[:, :3] @ reg.centre + M[:, 3]
        v = M[:, :3] @ reg.view_dir
        head = float(np.degrees(np.arctan2(v[0], v[1])) % 360.0)
        out[label] = {
            "error_m": float(np.hypot(c[0] - gt.enu[k, 0], c[1] - gt.enu[k, 1])),
            "heading_err_deg": heading_error_deg(head, float(gt.heading_deg[k])),
        }
    return out


def fountain(data: Path, work: Path, first_octave: int, n_queries: int) -> dict[str, Any]:
    from geosense.photos.groundtruth import (
        floor_error,
        heading_error_deg,
        load_ground_truth,
        noisy_tags,
        write_tagged_copies,
    )
    from geosense.photos.index import IndexConfig, build_index, extract_query_features, retrieve
    from geosense.photos.locate import PhotoConfig, geotag_photo

    ds = data / "multiview" / "strecha_fountain_P11"
    gt = load_ground_truth(ds)
    tags = noisy_tags(gt, SIGMA_M, np.random.default_rng(SEED))
    photos = write_tagged_copies(ds, gt, tags, work / "photos", accuracy_m=SIGMA_M, max_size=1024)
    cfg = IndexConfig(max_image_size=1024, max_num_features=2048, first_octave=first_octave)
    t = time.perf_counter()
    idx = build_index(photos, work / "index", config=cfg)
    index_s = time.perf_counter() - t

    retr = []
    for name in gt.names:
        q = extract_query_features(photos / name, cfg)
        t = time.perf_counter()
        retrieve(idx, q, top_k=20)
        retr.append(time.perf_counter() - t)

    rows = []
    for k, name in list(enumerate(gt.names))[:n_queries]:
        _clear_matches(idx)
        t = time.perf_counter()
        rec = geotag_photo(idx, photos / name, config=PhotoConfig(use_cache=True)).to_dict()
        rec_s = time.perf_counter() - t
        t = time.perf_counter()
        cached = geotag_photo(idx, photos / name, config=PhotoConfig(use_cache=True)).to_dict()
        cached_s = time.perf_counter() - t
        fast_cfg = PhotoConfig(use_cache=True, verify=False, register_images=2)
        t = time.perf_counter()
        fast = geotag_photo(idx, photos / name, config=fast_cfg).to_dict()
        fast_s = time.perf_counter() - t
        thr = (cached["details"].get("similarity") or {}).get("threshold_m", 3.0)
        f_pos, f_head = floor_error(gt, tags, k, threshold_m=thr, rng=np.random.default_rng(0))
        row: dict[str, Any] = {
            "query": name,
            "reconstruct_status": rec["status"],
            "reconstruct_s": rec_s,
            "cached_status": cached["status"],
            "cached_s": cached_s,
            "cached_scene": bool(cached["details"].get("scene_cached")),
            "floor_m": f_pos,
            "floor_heading_deg": f_head,
            "cached_timing": cached["details"]["timing"],
            "reconstruct_timing": rec["details"]["timing"],
            "reconstruct_cpu_s": rec["details"]["timing"]["cpu_s"],
            "cached_cpu_s": cached["details"]["timing"]["cpu_s"],
            "fast_status": fast["status"],
            "fast_s": fast_s,
            "fast_cpu_s": fast["details"]["timing"]["cpu_s"],
        }
        for tag, r in (("reconstruct", rec), ("cached", cached), ("fast", fast)):
            if r["status"] == "ok":
                row[f"{tag}_error_m"] = _err(gt, k, r["lat"], r["lon"])
                row[f"{tag}_heading_err_deg"] = heading_error_deg(
                    r["heading_deg"], float(gt.heading_deg[k])
                )
        if cached["status"] == "ok":
            row["pycolmap_align"] = _pycolmap_align(
                idx, gt, tags, k, cached, np.random.default_rng(k)
            )
        rows.append(row)
        print(
            f"  {name}: reconstruct {rec_s:6.1f} s  cached {cached_s:5.2f} s  "
            f"fast {fast_s:5.2f} s  "
            f"err {row.get('cached_error_m', float('nan')):.2f} m (floor {f_pos:.2f})  "
            f"heading err {row.get('cached_heading_err_deg', float('nan')):.2f} deg "
            f"(floor {f_head:.2f})",
            flush=True,
        )

    def med(key, *sub):
        vals = []
        for r in rows:
            v = r.get(key)
            for s_ in sub:
                v = (v or {}).get(s_)
            if v is not None:
                vals.append(v)
        return statistics.median(vals) if vals else None

    def n_failed(label):
        return sum((r.get("pycolmap_align") or {}).get(label, 0) is None for r in rows)

    ok = [r for r in rows if r["cached_status"] == "ok"]
    summary = {
        "photos": len(gt.names),
        "index_s": index_s,
        "index_photos_per_s": len(gt.names) / index_s,
        "retrieval_ms_median": 1000 * statistics.median(retr),
        "located_cached": len(ok),
        "located_reconstruct": sum(r["reconstruct_status"] == "ok" for r in rows),
        "reconstruct_s_median": med("reconstruct_s"),
        "cached_s_median": med("cached_s"),
        "fast_cached_s_median": med("fast_s"),
        "speedup_median": statistics.median(r["reconstruct_s"] / r["cached_s"] for r in rows),
        "fast_speedup_median": statistics.median(r["reconstruct_s"] / r["fast_s"] for r in rows),
        "reconstruct_cpu_s_median": med("reconstruct_cpu_s"),
        "cached_cpu_s_median": med("cached_cpu_s"),
        "fast_cpu_s_median": med("fast_cpu_s"),
        "cached_features_s_median": med("cached_timing", "features_s"),
        "cached_retrieval_s_median": med("cached_timing", "retrieval_s"),
        "cached_verification_s_median": med("cached_timing", "verification_s"),
        "cached_scene_load_s_median": med("cached_timing", "scene_s"),
        "cached_register_s_median": med("cached_timing", "register_s"),
        "reconstruct_sfm_s_median": med("reconstruct_timing", "reconstruct_s"),
        "fast_error_m_median": med("fast_error_m"),
        "located_fast": sum(r["fast_status"] == "ok" for r in rows),
        "error_m_median": med("cached_error_m"),
        "reconstruct_error_m_median": med("reconstruct_error_m"),
        "floor_m_median": med("floor_m"),
        "error_over_floor": (med("cached_error_m") or np.nan) / med("floor_m"),
        "heading_err_deg_median": med("cached_heading_err_deg"),
        "heading_err_deg_max": max(r.get("cached_heading_err_deg", np.nan) for r in rows),
        "floor_heading_deg_median": med("floor_heading_deg"),
        "floor_heading_deg_max": max(r["floor_heading_deg"] for r in rows),
        "pycolmap_align_2d_failed": n_failed("tags_2d_height_0"),
        "pycolmap_align_3d_failed": n_failed("tags_3d_noisy_height"),
        "pycolmap_align_3d_error_m_median": med(
            "pycolmap_align", "tags_3d_noisy_height", "error_m"
        ),
        "pycolmap_align_3d_heading_err_deg_median": med(
            "pycolmap_align", "tags_3d_noisy_height", "heading_err_deg"
        ),
    }
    return {"summary": summary, "per_query": rows}


def floor_heading_stats(data: Path, n_seeds: int = 200) -> dict[str, Any]:
    """How often a *perfect* reconstruction's heading error exceeds 5 deg on the fountain with
    1 m tag noise: the floor over ``n_seeds`` noise draws (ground-truth cameras only, cheap)."""
    from geosense.photos.groundtruth import floor_error, load_ground_truth, noisy_tags

    gt = load_ground_truth(data / "multiview" / "strecha_fountain_P11")
    per_query, per_seed_max, per_seed_median = [], [], []
    for seed in range(n_seeds):
        tags = noisy_tags(gt, SIGMA_M, np.random.default_rng(seed))
        h = [
            floor_error(gt, tags, k, threshold_m=3.0 * SIGMA_M, rng=np.random.default_rng(0))[1]
            for k in range(len(gt.names))
        ]
        per_query += h
        per_seed_max.append(max(h))
        per_seed_median.append(float(np.median(h)))
    q, mx, md = np.array(per_query), np.array(per_seed_max), np.array(per_seed_median)
    out = {
        "seeds": n_seeds,
        "per_query_median_deg": float(np.median(q)),
        "per_query_p90_deg": float(np.percentile(q, 90)),
        "per_query_fraction_above_5deg": float((q > 5).mean()),
        "per_seed_max_fraction_above_5deg": float((mx > 5).mean()),
        "per_seed_median_fraction_above_5deg": float((md > 5).mean()),
    }
    print(f"  floor heading over {n_seeds} noise seeds: per query median "
          f"{out['per_query_median_deg']:.2f} deg, {100 * out['per_query_fraction_above_5deg']:.1f}"
          f"% of queries > 5 deg; the worst query of a seed > 5 deg in "
          f"{100 * out['per_seed_max_fraction_above_5deg']:.1f}% of seeds")  # fmt: skip
    return out


def _sim_collection(
    data: Path, work: Path, n_photos: int, n_queries: int
) -> tuple[Any, Any, float]:
    """The simulated Helsinki collection (seed 1) and its index; returns (dataset, index, s)."""
    from geosense.eval.datasets import load_photos_dataset
    from geosense.osm.build import build_map
    from geosense.photos.index import build_index
    from geosense.sim.scenarios import simulate_photos

    m = build_map(data / "osm" / "helsinki.osm.pbf")
    simulate_photos(m, work / "simp", photos=n_photos, queries=n_queries, seed=1, progress=False)
    ds = load_photos_dataset(work / "simp")
    t = time.perf_counter()
    idx = build_index(ds.collection_dir, work / "simp_index", gps_csv=ds.collection_csv)
    return ds, idx, time.perf_counter() - t


def simulated(ds: Any, idx: Any, index_s: float, n_photos: int, n_queries: int) -> dict[str, Any]:
    """Cached vs per-query SfM at AMIGO's cluster size: a simulated crowd-sourced collection
    (Helsinki, 40 photos of 4 places in one 500 m cluster, so every query reconstructs its
    top-20 retrieved photos). Per query: AMIGO's way (``use_cache=False``, pairwise matches
    cleared first), then the cached scene (after one untimed call that builds it)."""
    from geosense.photos.locate import PhotoConfig, geotag_photo

    rows = []
    for q in ds.queries:
        path = ds.root / q["name"]
        _clear_matches(idx)
        t = time.perf_counter()
        rec = geotag_photo(idx, path, config=PhotoConfig(use_cache=False))
        rec_s = time.perf_counter() - t
        geotag_photo(idx, path, config=PhotoConfig(use_cache=True))  # builds the scene
        t = time.perf_counter()
        cached = geotag_photo(idx, path, config=PhotoConfig(use_cache=True))
        cached_s = time.perf_counter() - t
        row = {
            "query": q["name"],
            "reconstruct_status": rec.status,
            "reconstruct_reason": rec.reason,
            "reconstruct_s": rec_s,
            "reconstruct_cpu_s": rec.details["timing"]["cpu_s"],
            "cached_status": cached.status,
            "cached_s": cached_s,
            "cached_cpu_s": cached.details["timing"]["cpu_s"],
            "cached_scene": bool(cached.details.get("scene_cached")),
            "cached_timing": cached.details.get("timing"),
            "retried_with_index_features": "features_retry_s" in cached.details.get("timing", {}),
            "retrieved": len(cached.candidates),
            "cluster_photos": cached.cluster_photos,
            "scene_registered": cached.details.get("scene_registered"),
        }
        rows.append(row)
        print(f"  {q['name']}: reconstruct {rec_s:6.1f} s ({rec.status})  cached {cached_s:5.2f} s "
              f"({cached.status}, scene {row['scene_registered']} photos)", flush=True)  # fmt: skip
    both = [r for r in rows if r["reconstruct_status"] == r["cached_status"] == "ok"]
    summary = {
        "photos": n_photos,
        "queries": n_queries,
        "index_s": index_s,
        "located_reconstruct": sum(r["reconstruct_status"] == "ok" for r in rows),
        "located_cached": sum(r["cached_status"] == "ok" for r in rows),
        "reconstruct_s_median": statistics.median(r["reconstruct_s"] for r in rows),
        "cached_s_median": statistics.median(r["cached_s"] for r in rows),
        "speedup_median": statistics.median(r["reconstruct_s"] / r["cached_s"] for r in both)
        if both
        else None,
        "cpu_speedup_median": statistics.median(
            r["reconstruct_cpu_s"] / r["cached_cpu_s"] for r in both
        )
        if both
        else None,
        "cached_scene_used": sum(r["cached_scene"] for r in rows),
        "retried_with_index_features": sum(r["retried_with_index_features"] for r in rows),
        "scene_registered_median": statistics.median(r["scene_registered"] or 0 for r in rows),
    }
    return {"summary": summary, "per_query": rows}


def determinism(
    ds: Any, idx: Any, n_queries: int, threads: tuple[int, ...] = (1, 2)
) -> dict[str, Any]:
    """The same command twice gives the same numbers, and what that costs: each query located
    AMIGO's way (``photos locate --no-cache --json``, a new process each time, as a user runs
    it; the cluster's pairs matched once beforehand, so the ``reconstruct_s`` lap is mapping)
    with each ``mapper_threads`` setting, the settings interleaved, twice each. Reports the
    laps side by side and whether the two runs of a setting printed identical results (every
    number but the timing)."""
    import json
    import subprocess

    from geosense.photos.locate import PhotoConfig, geotag_photo

    def run(path: Path, n: int) -> dict[str, Any]:
        cmd = [sys.executable, "-m", "geosense.cli", "photos", "locate", "--index", str(idx.root),
               str(path), "--no-cache", "--json", "--set", f"mapper_threads={n}"]  # fmt: skip
        out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
        return json.loads(out)

    def strip(d: dict[str, Any]) -> str:
        d = json.loads(json.dumps(d))
        d["details"].pop("timing")
        return json.dumps(d, sort_keys=True)

    rows = []
    for q in ds.queries[:n_queries]:
        path = ds.root / q["name"]
        geotag_photo(idx, path, config=PhotoConfig(use_cache=False))  # matches the cluster
        runs: dict[int, list[dict[str, Any]]] = {n: [] for n in threads}
        for _ in range(2):
            for n in threads:
                runs[n].append(run(path, n))
        row: dict[str, Any] = {"query": q["name"]}
        for n, rs in runs.items():
            row[f"threads_{n}_status"] = rs[0]["status"]
            row[f"threads_{n}_reconstruct_s"] = [
                r["details"]["timing"].get("reconstruct_s") for r in rs
            ]
            row[f"threads_{n}_identical"] = strip(rs[0]) == strip(rs[1])
        row["settings_agree"] = len({strip(rs[0]) for rs in runs.values()}) == 1
        rows.append(row)
        print("  " + q["name"] + ": " + "; ".join(
            f"{n} thread(s) {row[f'threads_{n}_reconstruct_s']} s, identical "
            f"{row[f'threads_{n}_identical']}" for n in threads
        ) + f"; settings agree {row['settings_agree']}", flush=True)  # fmt: skip
    base = threads[-1]
    summary: dict[str, Any] = {"queries": len(rows)}
    for n in threads:
        summary[f"threads_{n}_identical_runs"] = sum(r[f"threads_{n}_identical"] for r in rows)
        summary[f"threads_{n}_located"] = sum(r[f"threads_{n}_status"] == "ok" for r in rows)
        summary[f"threads_{n}_reconstruct_s_median"] = statistics.median(
            statistics.median(r[f"threads_{n}_reconstruct_s"]) for r in rows
        )
    for n in threads[:-1]:
        ratios = [
            statistics.median(r[f"threads_{n}_reconstruct_s"])
            / statistics.median(r[f"threads_{base}_reconstruct_s"])
            for r in rows
        ]
        summary[f"threads_{n}_over_{base}_reconstruct_s_median"] = statistics.median(ratios)
        summary[f"threads_{n}_over_{base}_reconstruct_s_total"] = sum(
            statistics.median(r[f"threads_{n}_reconstruct_s"]) for r in rows
        ) / sum(statistics.median(r[f"threads_{base}_reconstruct_s"]) for r in rows)
    summary["settings_agree"] = sum(r["settings_agree"] for r in rows)
    summary["load_average_1min_at_end"] = os.getloadavg()[0]
    return {"per_query": rows, "summary": summary}


ANCHOR_CITIES = {"munich": "munich_altstadt.osm.pbf", "helsinki": "helsinki.osm.pbf"}
# every city an extract exists for (``--anchor-cities``; Vancouver and Moscow are held out)
ANCHOR_EXTRACTS = {**ANCHOR_CITIES, "vancouver": "vancouver.osm.pbf",
                   "moscow": "moscow_kitaygorod.osm.pbf"}  # fmt: skip
NO_SIGNS = {"anchor_signs": False}  # sign anchors are on by default since issue #15's 8th session
ANCHOR_ABLATION = {
    "amigo": None,  # no map: AMIGO's fit, exactly as without anchoring
    "facades": {"anchor_compass": False, **NO_SIGNS},
    "signs": {"anchor_facades": False, "anchor_compass": False, "anchor_signs": True},
    "compass": {"anchor_facades": False, **NO_SIGNS},
    # the default before issue #15's third session: the camera height's scale +-1.3, 7 steps
    "old-default": {"anchor_height_scale_range": 1.3, "anchor_scale_steps": 7, **NO_SIGNS},
    "fac+comp": NO_SIGNS,  # the --map default before issue #15's eighth session
    "all": {"anchor_signs": True},
    "default": {},  # PhotoConfig() with the map: since the eighth session = "all"
    # issue #15, third session: default-off candidates, each on top of the default (since
    # the eighth session, of the default with signs)
    "+phone": {"anchor_query_gps": True},  # the query's own fix as one more tag
    "+clear": {"anchor_free_clear_m": 1.0},  # wall feet out of the free-space term
    "+hscale": {"anchor_height_scale_sigma": 0.1},  # camera-height prior on the scale
}


def _heading_err(a: float | None, b: float) -> float | None:
    return None if a is None else abs((float(a) - b + 180.0) % 360.0 - 180.0)


def anchoring(
    data: Path,
    work: Path,
    n_photos: int,
    n_queries: int,
    seed: int,
    cities: list[str] | None = None,
    labels: list[str] | None = None,
) -> dict[str, Any]:
    """Issue #15's ablation, side by side in one run: for each city a simulated crowd
    collection (``simulate photos --photos N --queries Q --seed S``: crowd GPS tags, EXIF
    compass on half the photos with a 15 deg phone error, a world that differs from the map)
    indexed once; every query located with AMIGO only (no map), + facades, + signs (words
    read in the scene's photos pinned to the map's landmarks), + compass, facades + compass
    (the previous "all") and all three, on the cached scene with its cached words (one
    untimed AMIGO call first builds the scene, one untimed call with signs reads its words;
    what that OCR cost is kept per query in ``scene_words_first``). Per configuration:
    located share, median user error and the phone GPS's on the same queries, median
    heading error, anchor statuses, and the anchoring stage's time (``details.timing.
    anchor_s``, cached scene). ``work`` keeps the maps, datasets and indexes (reused when
    there). ``cities`` (default Munich and Helsinki) and ``labels`` (default every row of
    :data:`ANCHOR_ABLATION`) choose what runs."""
    import json

    from geosense.geo import haversine_m
    from geosense.photos.locate import PhotoConfig, geotag_photo

    ablation = {k: ANCHOR_ABLATION[k] for k in (labels or ANCHOR_ABLATION)}
    out: dict[str, Any] = {}
    for city in cities or list(ANCHOR_CITIES):
        osm = ANCHOR_EXTRACTS[city]
        m, ds, idx = cached_photo_case(data / "osm" / osm, work, city, n_photos, n_queries, seed)
        rows = []
        for q in ds.queries:
            path = ds.root / q["name"]
            truth = ds.truth[q["name"]]
            # the phone's own fix (what its EXIF would carry); used by anchor_query_gps only
            fix = (q["gps"]["lat"], q["gps"]["lon"], q["gps"].get("accuracy_m"))
            geotag_photo(idx, path)  # builds / finds the cached scene
            # reads the scene's words once (cached in INDEX/words/): the timed calls below
            # are on a cached scene with cached words
            warm = geotag_photo(idx, path, config=PhotoConfig(anchor_signs=True), lmap=m)
            row: dict[str, Any] = {
                "query": q["name"],
                "phone_gps_error_m": haversine_m(q["gps"]["lat"], q["gps"]["lon"],
                                                 truth["lat"], truth["lon"]),
                "scene_words_first": warm.details.get("scene_words"),
            }  # fmt: skip
            for label, opts in ablation.items():
                cfg = PhotoConfig(**(opts or {}))
                t = time.perf_counter()
                r = geotag_photo(idx, path, config=cfg, lmap=None if opts is None else m,
                                 query_gps=fix)  # fmt: skip
                s_ = time.perf_counter() - t
                rec: dict[str, Any] = {"status": r.status, "s": s_}
                if r.ok:
                    rec["user_error_m"] = float(haversine_m(r.lat, r.lon, truth["lat"],
                                                            truth["lon"]))  # fmt: skip
                    rec["heading_error_deg"] = _heading_err(r.heading_deg, truth["heading_deg"])
                    anchor = r.details.get("anchor") or {}
                    rec["anchor_status"] = anchor.get("status")
                    rec["anchor_s"] = r.details["timing"].get("anchor_s")
                    rec["anchor_cpu_s"] = r.details["timing"].get("anchor_cpu_s")
                    rec["anchors"] = r.details.get("anchors")
                row[label] = rec
            rows.append(row)
            print(f"  {city} {q['name']}: phone {row['phone_gps_error_m']:.1f} m; " + "; ".join(
                f"{k} {v.get('user_error_m', float('nan')):.1f} m "
                f"{v.get('heading_error_deg') or float('nan'):.1f} deg {v.get('anchor_status')}"
                for k, v in row.items() if isinstance(v, dict)
            ), flush=True)  # fmt: skip
        summary: dict[str, Any] = {"photos": n_photos, "queries": len(rows), "seed": seed}
        for label in ablation:
            ok = [r for r in rows if r[label]["status"] == "ok"]
            med = statistics.median
            user = med(r[label]["user_error_m"] for r in ok) if ok else None
            phone = med(r["phone_gps_error_m"] for r in ok) if ok else None
            heads = [r[label]["heading_error_deg"] for r in ok if r[label].get("heading_error_deg")
                     is not None]  # fmt: skip
            cost = [r[label]["anchor_s"] for r in ok if r[label].get("anchor_s") is not None]
            cpu = [r[label]["anchor_cpu_s"] for r in ok if r[label].get("anchor_cpu_s") is not None]
            statuses: dict[str, int] = {}
            for r in ok:
                k = str(r[label].get("anchor_status"))
                statuses[k] = statuses.get(k, 0) + 1
            summary[label] = {
                "located": len(ok),
                "located_share": len(ok) / len(rows),
                "user_error_m_median": user,
                "phone_gps_error_m_median_same_queries": phone,
                "user_over_phone": user / phone if ok and phone else None,
                "heading_error_deg_median": med(heads) if heads else None,
                "anchor_statuses": statuses,
                "anchor_s_median": med(cost) if cost else None,
                "anchor_s_max": max(cost) if cost else None,
                "anchor_cpu_s_median": med(cpu) if cpu else None,
                "query_s_median": med(r[label]["s"] for r in rows),
            }
        first = [r["scene_words_first"] for r in rows if r.get("scene_words_first")]
        read = sum(w["read_now"] for w in first)
        summary["ocr_photos_read"] = read
        summary["ocr_s_per_photo"] = (
            sum(w["s"] for w in first if w["read_now"]) / read if read else None
        )
        summary["load_average_1min_at_end"] = os.getloadavg()[0]
        out[city] = {"summary": summary, "per_query": rows}
        json.dumps(out[city])  # every value is JSON-ready
    return out


def ambiguity_case() -> dict[str, Any]:
    """A scene that fits two places: an L-shaped block's facades and cameras, a map holding
    that block twice 40 m apart, tags (50 m noise) centred between. Without the rotation-only
    rule it must be reported ``ambiguous`` (no similarity), with it ``rotation_only`` (the
    rotation both places agree on, the position the tags give), never silently one block."""
    from geosense.photos.anchor import AnchorSettings, SceneGeometry, anchor_scene
    from geosense.photos.georegister import Similarity2D

    rng = np.random.default_rng(11)
    block = np.array([[-6, -6], [9, -6], [9, -1], [2, -1], [2, 6], [-6, 6], [-6, -6.0]])
    cams = np.array([[-12, -3], [-12, 4], [-10, 10], [-3, 11], [-11, -9.0], [4, 4], [10, -10]])
    fac = np.vstack([a + rng.uniform(0, 1, (30, 1)) * (b - a)
                     for a, b in itertools.pairwise(block)])  # fmt: skip
    t = np.radians(120.0)
    true = Similarity2D(2.5 * np.cos(t), 2.5 * np.sin(t), 7.0, -4.0)
    inv = np.linalg.inv(true.linear)

    def model(xy: np.ndarray) -> np.ndarray:
        return (xy - [true.tx, true.ty]) @ inv.T

    geom = SceneGeometry(model(cams).mean(axis=0), model(fac), model(cams))
    tags = cams + rng.normal(0, 50.0, cams.shape)
    tags += cams.mean(axis=0) - tags.mean(axis=0)
    rings = [block - np.array([20.0, 0.0]), block + np.array([20.0, 0.0])]
    out = {}
    for label, rot_only in (("strict", False), ("default", True)):
        res = anchor_scene(geom, tag_model_xy=model(cams), tag_xy=tags,
                           tag_sigma_m=np.full(len(cams), 50.0), amigo=true, rings=rings,
                           settings=AnchorSettings(compass=False, search_m=35.0,
                                                   rotation_only=rot_only))  # fmt: skip
        out[label] = {
            "status": res.status,
            "reason": res.reason,
            "places_apart_m": float(np.linalg.norm(res.best.centre_xy - res.second.centre_xy))
            if res.best is not None and res.second is not None
            else None,
        }
        print(f"  ambiguity ({label}): {res.status}: {res.reason}", flush=True)
    return out


def berlin(data: Path, work: Path) -> dict[str, Any]:
    from geosense.photos.index import IndexConfig, build_index
    from geosense.photos.locate import PhotoConfig, geotag_photo

    d = data / "multiview" / "opensfm_berlin" / "images"
    idx = build_index(d, work / "berlin", config=IndexConfig(max_image_size=1600))
    out = []
    for name in sorted(p.name for p in d.glob("*.jpg")):
        for min_cluster in (6, 2):
            t = time.perf_counter()
            r = geotag_photo(idx, d / name, config=PhotoConfig(min_cluster_photos=min_cluster))
            out.append({
                "query": name, "min_cluster_photos": min_cluster, "status": r.status,
                "reason": r.reason, "s": time.perf_counter() - t,
                "verified": r.details.get("verified"),
                "pose_inliers": r.details.get("pose_inliers"),
                "scene_registered": r.details.get("scene_registered"),
            })  # fmt: skip
            print(f"  berlin {name} min_cluster={min_cluster}: {r.status} {r.reason or ''}")
    reg = [o for o in out if o["min_cluster_photos"] == 2]
    return {
        "per_query": out,
        "registration_rate_min_cluster_2": sum(o["pose_inliers"] is not None for o in reg)
        / len(reg),
    }


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--first-octave", type=int, default=-1, help="SIFT first octave [-1]")
    ap.add_argument("--queries", type=int, default=11, help="fountain queries [all 11]")
    ap.add_argument("--no-berlin", action="store_true", help="skip the Berlin photos")
    ap.add_argument("--no-sim", action="store_true", help="skip the simulated collection")
    ap.add_argument("--sim-queries", type=int, default=8, help="simulated queries [8]")
    ap.add_argument("--no-fountain", action="store_true", help="skip the fountain")
    ap.add_argument("--no-determinism", action="store_true", help="skip the determinism cost")
    ap.add_argument(
        "--determinism-queries", type=int, default=8, help="queries of the determinism cost [8]"
    )
    ap.add_argument("--no-anchor", action="store_true", help="skip the anchoring ablation")
    ap.add_argument("--anchor-photos", type=int, default=120, help="anchoring: photos [120]")
    ap.add_argument("--anchor-queries", type=int, default=10, help="anchoring: queries [10]")
    ap.add_argument("--anchor-seed", type=int, default=6, help="anchoring: dataset seed [6]")
    ap.add_argument("--anchor-work", type=Path, default=None,
                    help="anchoring: keep (and reuse) maps, datasets, indexes here")  # fmt: skip
    ap.add_argument("--anchor-cities", default="munich,helsinki",
                    help=f"anchoring: comma list of {sorted(ANCHOR_EXTRACTS)} "
                         "[munich,helsinki]")  # fmt: skip
    ap.add_argument("--anchor-configs", default=None,
                    help=f"anchoring: comma list of {list(ANCHOR_ABLATION)} [all]")  # fmt: skip
    ap.add_argument("--no-ambiguity", action="store_true", help="skip the two-place scene")
    ap.add_argument("--name", default="photos", help="results/<name>.json [photos]")
    args = ap.parse_args()
    cities = [c for c in args.anchor_cities.split(",") if c]
    labels = [c for c in (args.anchor_configs or "").split(",") if c] or list(ANCHOR_ABLATION)
    for c in cities:
        if c not in ANCHOR_EXTRACTS:
            ap.error(f"--anchor-cities: unknown city {c!r}")
    for c in labels:
        if c not in ANCHOR_ABLATION:
            ap.error(f"--anchor-configs: unknown row {c!r}")
    data = shared_data()
    with tempfile.TemporaryDirectory(prefix="bench-photos-") as tmp:
        work = Path(tmp)
        f = floor_stats = None
        if not args.no_fountain:
            print("fountain-P11 (11 photos, leave-one-out):")
            f = fountain(data, work, args.first_octave, args.queries)
            f["summary"]["load_average_1min_at_end"] = os.getloadavg()[0]
            floor_stats = floor_heading_stats(data)
        b = None
        if not args.no_berlin:
            print("opensfm_berlin (3 phone photos):")
            b = berlin(data, work)
        sim = det = None
        if not (args.no_sim and args.no_determinism):
            ds, idx, index_s = _sim_collection(data, work, 40, args.sim_queries)
            if not args.no_sim:
                print(f"simulated collection (Helsinki, 40 photos, {args.sim_queries} queries):")
                sim = simulated(ds, idx, index_s, 40, args.sim_queries)
                sim["summary"]["load_average_1min_at_end"] = os.getloadavg()[0]
            if not args.no_determinism:
                print(f"determinism cost ({args.determinism_queries} simulated queries):")
                det = determinism(ds, idx, args.determinism_queries)
        anc = None
        if not args.no_anchor:
            print(f"anchoring ablation ({', '.join(cities)}):")
            awork = args.anchor_work or work / "anchor"
            awork.mkdir(parents=True, exist_ok=True)
            anc = anchoring(data, awork, args.anchor_photos, args.anchor_queries,
                            args.anchor_seed, cities, labels)  # fmt: skip
            if not args.no_ambiguity:
                anc["ambiguity"] = ambiguity_case()
    print()
    if anc is not None:
        print(f"{'anchoring':10s} {'config':8s} {'located':>8s} {'user m':>8s} {'phone m':>8s} "
              f"{'ratio':>6s} {'head deg':>8s} {'anchor s':>8s} {'cpu s':>8s}")  # fmt: skip
        for city in cities:
            for label in labels:
                a = anc[city]["summary"][label]

                def cell(v: Any, w: int = 8, p: int = 1) -> str:
                    return f"{v:{w}.{p}f}" if isinstance(v, float) else f"{v!s:>{w}s}"

                n_q = anc[city]["summary"]["queries"]
                print(f"{city:10s} {label:8s} {a['located']:>4d}/{n_q:<3d} "
                      f"{cell(a['user_error_m_median'])} "
                      f"{cell(a['phone_gps_error_m_median_same_queries'])} "
                      f"{cell(a['user_over_phone'], 6, 2)} "
                      f"{cell(a['heading_error_deg_median'])} "
                      f"{cell(a['anchor_s_median'], 8, 3)} "
                      f"{cell(a['anchor_cpu_s_median'], 8, 3)}")  # fmt: skip
        goals = {}
        for city in cities:
            if "default" not in labels:
                continue
            a = anc[city]["summary"]["default"]
            goals[f"{city}: >= 90% located"] = a["located_share"] >= 0.9
            goals[f"{city}: user error <= 0.3 x phone GPS"] = (a["user_over_phone"] or 9) <= 0.3
            goals[f"{city}: median heading <= 10 deg"] = (
                a["heading_error_deg_median"] or 999) <= 10  # fmt: skip
            goals[f"{city}: anchoring <= 0.5 s per query (median wall)"] = (
                a["anchor_s_median"] or 9) <= 0.5  # fmt: skip
            goals[f"{city}: anchoring <= 0.5 s per query (median CPU)"] = (
                a["anchor_cpu_s_median"] or 9) <= 0.5  # fmt: skip
        if "ambiguity" in anc:
            goals["ambiguity: two-place scene not silently anchored"] = (
                anc["ambiguity"]["strict"]["status"] == "ambiguous"
                and anc["ambiguity"]["default"]["status"] == "rotation_only"
            )
        anc["goals"] = {k: bool(v) for k, v in goals.items()}
        for goal, met in goals.items():
            print(f"{'goal: ' + goal:60s} {'met' if met else 'NOT MET'}")
    print(f"{'metric':48s} {'value':>12s}")
    sections = [("", f and f["summary"]), ("sim ", sim and sim["summary"]),
                ("determinism ", det and det["summary"])]  # fmt: skip
    for prefix, summary in sections:
        for key, val in (summary or {}).items():
            label = f"{prefix}{key}"
            print(
                f"{label:48s} {val:12.3f}"
                if isinstance(val, float)
                else f"{label:48s} {val!s:>12s}"
            )
    if b is not None:
        print(f"{'berlin registration rate (min cluster 2)':48s} "
              f"{b['registration_rate_min_cluster_2']:12.3f}")  # fmt: skip
    if f is not None:
        s = f["summary"]
        goals = {
            "cached query within 2 s (median wall)": s["cached_s_median"] <= 2.0,
            "cached faster than reconstructing (median ratio > 1)": s["speedup_median"] > 1.0,
            "11/11 located": s["located_cached"] == 11,
            "median error within 1.2x the floor": s["error_over_floor"] <= 1.2,
        }
        f["goals"] = goals
        for goal, met in goals.items():
            print(f"{'goal: ' + goal:60s} {'met' if met else 'NOT MET'}")
    params = {"seed": SEED, "sigma_m": SIGMA_M, "first_octave": args.first_octave,
              "queries": args.queries}  # fmt: skip
    save(args.name, {"fountain": f, "floor_heading": floor_stats, "berlin": b,
                     "simulated": sim, "determinism": det, "anchoring": anc,
                     "params": params})  # fmt: skip


if __name__ == "__main__":
    main()

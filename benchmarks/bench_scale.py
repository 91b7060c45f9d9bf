"""Past one machine: ``photos index`` and ``eval signs --mode images`` with 1 and 2 workers,
side by side in one run, plus the per-photo and per-shard costs docs/scale.md plans from.

1. ``geosense photos index`` of a simulated collection (default 200 photos on the Helsinki
   extract pyrosm ships, 1024x768 px, default SIFT settings), run as a user runs it (a fresh
   process each time, Ray start included): ``--workers 1 --set num_threads=1`` (in-process,
   one core: per-CPU scaling), ``--workers 2`` (a local Ray runtime: the vocabulary trains
   as a task while the other worker extracts), and in-process with the defaults (COLMAP's
   SIFT threads on every core). The indexes must be identical: manifest (paths aside),
   database rows, visual index bytes, and the top-20 visual-word retrieval of every query
   (COLMAP's spatially verified re-ranking is recorded too).
2. ``geosense eval signs --mode images`` of a simulated 20-pose walk-free dataset: ``--workers
   1`` (in-process, ONNX Runtime on every core), ``--workers 2``, and ``--workers 1`` pinned to
   one CPU (``taskset -c 0``: per-CPU scaling): results.json identical (per-pose ``seconds``
   aside) and the figures byte-identical.
   ``--only eval_photos``: ``geosense eval photos`` of a simulated 60-photo collection with
   6 queries, the same three ways, each on a copy of one fresh index (cold scene cache).
3. Per-photo costs of one index (SIFT seconds, vocabulary + inverted-file seconds, bytes per
   photo on disk) and retrieval time per query against synthetic indexes of three sizes
   (random SIFT-like descriptors; the cost curve, not accuracy).

The load average (1 min) is recorded with every timing: the machine this was written on is
shared, so the ratios are indicative; re-run on an idle machine for the record.

Run: ``.venv/bin/python benchmarks/bench_scale.py`` (about 15-20 min on 2 cores);
``--photos N --poses N`` to change the sizes, ``--quick`` for a smoke run.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import REPO, save

GEOSENSE = [sys.executable, "-m", "geosense"]
SEED = 2026
PARTS = ["index", "eval", "eval_cpu", "eval_photos", "retrieval", "sharded"]


def _load() -> float:
    return round(os.getloadavg()[0], 2)


def _run(args: list[str], cwd: Path, *, pin: bool = False) -> dict[str, Any]:
    """Run ``geosense ARGS`` (``pin``: on CPU 0 only, ``taskset -c 0``); its wall time and the
    load average before and after."""
    before = _load()
    t0 = time.perf_counter()
    pre = ["taskset", "-c", "0"] if pin else []
    p = subprocess.run(
        [*pre, *GEOSENSE, *args], cwd=cwd, capture_output=True, text=True, env={**os.environ}
    )
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"geosense {' '.join(args)} failed ({p.returncode}): {p.stderr[-2000:]}")
    return {"wall_s": round(wall, 2), "load_before": before, "load_after": _load()}


def _keep(runs: dict[str, Any], key: str, r: dict[str, Any]) -> None:
    """Record run ``r`` under ``key`` (its first run) and ``all_<key>`` (every run)."""
    runs.setdefault(key, r)
    runs.setdefault(f"all_{key}", []).append(r)


def _speedups(runs: dict[str, Any]) -> dict[str, float]:
    """2 workers against 1 (in-process) and against 1 pinned to one CPU, on the summed wall
    times of every run of each (interleaved runs: a load drift hits all three)."""
    tot = {
        k: sum(r["wall_s"] for r in runs[f"all_{k}"])
        for k in ("workers_1", "workers_2", "workers_1_one_cpu")
    }
    return {
        "speedup_2_vs_1": round(tot["workers_1"] / tot["workers_2"], 3),
        "speedup_2_vs_1_one_cpu": round(tot["workers_1_one_cpu"] / tot["workers_2"], 3),
    }


def _db_digest(db: Path) -> dict[str, Any]:
    con = sqlite3.connect(f"{db.resolve().as_uri()}?mode=ro", uri=True)
    try:
        out = {}
        for t in ("cameras", "images", "keypoints", "descriptors"):
            h = hashlib.sha256()
            n = 0
            for row in con.execute(f"SELECT * FROM {t} ORDER BY 1"):
                h.update(repr(row).encode())
                n += 1
            out[t] = [n, h.hexdigest()[:16]]
        return out
    finally:
        con.close()


def _manifest(index: Path) -> dict[str, Any]:
    """The manifest but for what differs by how it was asked for: the photo folder's path and
    ``config.num_threads`` (the runs compared use 1 thread, 2 workers, all cores)."""
    d = json.loads((index / "index.json").read_text())
    d.pop("photo_dir", None)
    d.get("config", {}).pop("num_threads", None)
    return d


def _retrievals(index: Path, queries: list[Path], *, verify: bool) -> list[list[str]]:
    from geosense.photos.index import PhotoIndex, extract_query_features, retrieve

    idx = PhotoIndex.load(index)
    return [
        retrieve(idx, extract_query_features(q, idx.config), top_k=20, verify=verify)
        for q in queries
    ]


def _strip_seconds(o: Any) -> Any:
    if isinstance(o, dict):
        return {k: _strip_seconds(v) for k, v in o.items() if k != "seconds"}
    if isinstance(o, list):
        return [_strip_seconds(v) for v in o]
    return o


def bench_index(
    work: Path, m: Any, n_photos: int, n_queries: int, interleave: bool = False
) -> dict[str, Any]:
    from geosense.sim.scenarios import simulate_photos

    ds = work / "photos-ds"
    simulate_photos(m, ds, photos=n_photos, queries=n_queries, seed=SEED, progress=False)
    coll = ds / "collection"
    runs: dict[str, Any] = {}
    base = ["photos", "index", str(coll), "-o"]
    # "1": in-process on one thread (num_threads=1: per-CPU scaling); "2": a local Ray
    # runtime of 2 CPUs; "d": in-process with the defaults (COLMAP's SIFT threads on every
    # core). Interleaved 1, 2, d, d, 2, 1 so a load drift hits all three.
    order = ("1", "2", "d", "d", "2", "1") if interleave else ("1", "2", "d")
    for k, w in enumerate(order):
        out = work / f"i{w}" if k < 3 else work / f"i{w}b"
        extra = ["--workers", "1", "--set", "num_threads=1"] if w == "1" else []
        extra = ["--workers", "2"] if w == "2" else extra
        r = _run([*base, str(out), *extra], work)
        print(f"  photos index [{w}]: {r}", flush=True)
        key = {"1": "workers_1", "2": "workers_2", "d": "in_process_default_threads"}[w]
        _keep(runs, key, r)
    queries = sorted((ds / "queries").glob("*.jpg"))
    r1 = _retrievals(work / "i1", queries, verify=False)
    r2 = _retrievals(work / "i2", queries, verify=False)
    # COLMAP's spatial re-ranking is not repeatable even on one index (seen while writing
    # this): recorded, not used as the identity check
    v1a = _retrievals(work / "i1", queries, verify=True)
    v1b = _retrievals(work / "i1", queries, verify=True)
    same = {
        "manifest": _manifest(work / "i1") == _manifest(work / "i2"),
        "database_rows": _db_digest(work / "i1" / "database.db")
        == _db_digest(work / "i2" / "database.db"),
        "visual_index_bytes": (work / "i1" / "visual_index.bin").read_bytes()
        == (work / "i2" / "visual_index.bin").read_bytes(),
        "retrieval_top20_visual_words": r1 == r2,
        "verified_retrieval_repeatable_on_one_index": v1a == v1b,
        "n_queries": len(queries),
        "manifest_default_threads": _manifest(work / "i1") == _manifest(work / "id"),
        "database_rows_default_threads": _db_digest(work / "i1" / "database.db")
        == _db_digest(work / "id" / "database.db"),
        "visual_index_bytes_default_threads": (work / "i1" / "visual_index.bin").read_bytes()
        == (work / "id" / "visual_index.bin").read_bytes(),
    }
    sizes = {
        "database_bytes": (work / "i1" / "database.db").stat().st_size,
        "visual_index_bytes": (work / "i1" / "visual_index.bin").stat().st_size,
    }
    tot = {
        k: sum(r["wall_s"] for r in runs[f"all_{k}"])
        for k in ("workers_1", "workers_2", "in_process_default_threads")
    }
    return {
        "n_photos": n_photos,
        "runs": runs,
        "speedup_2_vs_1": round(tot["workers_1"] / tot["workers_2"], 3),
        "speedup_2_vs_default_threads": round(
            tot["in_process_default_threads"] / tot["workers_2"], 3
        ),
        "identical": same,
        "disk": {**sizes, "bytes_per_photo": round(sum(sizes.values()) / n_photos)},
        "stages_1_core": _stage_costs(work / "i1", coll, n_photos),
    }


def _stage_costs(index: Path, coll: Path, n_photos: int) -> dict[str, Any]:
    """In this process, one core: SIFT seconds per photo (on 8 photos), vocabulary training
    and inverted-file seconds for the whole index (the parts one writer does)."""
    import dataclasses

    from geosense.photos import index as I
    from geosense.photos.colmap import database

    idx = I.PhotoIndex.load(index)
    cfg = dataclasses.replace(idx.config, num_threads=1)
    names = sorted(idx.image_ids)[:8]
    load0 = _load()
    t0 = time.perf_counter()
    I.extract_chunk(I.ExtractJob(coll.resolve(), tuple(names), cfg))
    sift = (time.perf_counter() - t0) / len(names)
    ids = sorted(idx.image_ids.values())
    first = [idx.image_ids[n] for n in I.vocabulary_photos(sorted(idx.image_ids), cfg)]
    with database(idx.db_path) as db:
        t0 = time.perf_counter()
        blocks = [np.asarray(db.read_descriptors(i).data) for i in first]
        sample, words = I.vocabulary_sample(blocks, len(ids), cfg)
        vi = I._visual_index_from_bytes(I.train_vocabulary(sample, words, cfg), index)
        train = time.perf_counter() - t0
        t0 = time.perf_counter()
        I._add_to_visual_index(vi, db, ids, cfg)
        add = time.perf_counter() - t0
    return {
        "sift_s_per_photo": round(sift, 3),
        "vocabulary_train_s": round(train, 2),
        "inverted_file_s_per_photo": round(add / len(ids), 4),
        "num_visual_words": int(vi.num_visual_words()),
        "vocabulary_photos": len(first),
        "vocabulary_train_descriptors": len(sample),
        "load": [load0, _load()],
    }


def bench_eval(
    work: Path, m: Any, map_dir: Path, n_poses: int, interleave: bool = False
) -> dict[str, Any]:
    from geosense.sim.scenarios import simulate_signs

    ds = work / "signs-ds"
    simulate_signs(m, ds, poses=n_poses, seed=SEED, progress=False)
    runs: dict[str, Any] = {}
    # "1": in-process with the defaults (ONNX Runtime threads on every core); "2": a local
    # Ray runtime of 2 CPUs (2 actors, 1 ONNX Runtime thread each); "p": in-process pinned to
    # one CPU (taskset: per-CPU scaling). Interleaved 1, 2, p, p, 2, 1 when asked.
    order = ("1", "2", "p", "p", "2", "1") if interleave else ("1", "2", "p")
    for w in order:
        workers = "2" if w == "2" else "1"
        args = ["eval", "signs", str(ds), "--map", str(map_dir), "--mode", "images",
                "--workers", workers, "-o", str(work / f"report{w}")]  # fmt: skip
        r = _run(args, work, pin=w == "p")
        print(f"  eval signs --mode images [{w}]: {r}", flush=True)
        key = {"1": "workers_1", "2": "workers_2", "p": "workers_1_one_cpu"}[w]
        _keep(runs, key, r)
    a, b, c = (
        _strip_seconds(json.loads((work / f"report{w}" / "results.json").read_text()))
        for w in ("1", "2", "p")
    )
    figs1 = sorted((work / "report1" / "figures").iterdir())
    same_figs = all(
        f.read_bytes() == (work / "report2" / "figures" / f.name).read_bytes() for f in figs1
    )
    return {
        "n_poses": n_poses,
        "runs": runs,
        **_speedups(runs),
        "identical": {
            "results_json_without_seconds": a == b,
            "results_json_one_cpu_without_seconds": a == c,
            "figures_bytes": same_figs,
            "n_figures": len(figs1),
        },
    }


def bench_eval_photos(
    work: Path, m: Any, map_dir: Path, n_photos: int, n_queries: int, interleave: bool = False
) -> dict[str, Any]:
    """``geosense eval photos DATASET --map MAP`` of a simulated crowd collection, each run on
    its own copy of one fresh index (cold scene cache: every query reconstructs its scene):
    ``--workers 1`` (in-process, COLMAP's matching threads on every core), ``--workers 2``
    (2 Ray actors, 1 thread each) and ``--workers 1`` pinned to one CPU (per-CPU scaling);
    results.json identical (``seconds`` and the index path aside)."""
    import shutil

    from geosense.photos.index import build_index
    from geosense.sim.scenarios import simulate_photos

    ds = work / "photos-eval-ds"
    simulate_photos(m, ds, photos=n_photos, queries=n_queries, seed=SEED, progress=False)
    build_index(ds / "collection", work / "pe-index", gps_csv=ds / "collection.csv")
    runs: dict[str, Any] = {}
    order = ("1", "2", "p", "p", "2", "1") if interleave else ("1", "2", "p")
    for k, w in enumerate(order):
        idx = work / f"pe-index-{k}"
        shutil.copytree(work / "pe-index", idx)
        args = ["eval", "photos", str(ds), "--index", str(idx), "--map", str(map_dir),
                "--views", "0", "--workers", "2" if w == "2" else "1",
                "-o", str(work / f"pe-report{w}")]  # fmt: skip
        r = _run(args, work, pin=w == "p")
        print(f"  eval photos [{w}]: {r}", flush=True)
        key = {"1": "workers_1", "2": "workers_2", "p": "workers_1_one_cpu"}[w]
        _keep(runs, key, r)

    def rows(w: str) -> Any:
        doc = json.loads((work / f"pe-report{w}" / "results.json").read_text())
        return _strip_seconds(doc["per_query"])

    a, b, c = rows("1"), rows("2"), rows("p")
    return {
        "n_photos": n_photos,
        "n_queries": n_queries,
        "located": sum(r["status"] == "ok" for r in a),
        "runs": runs,
        **_speedups(runs),
        "identical": {"per_query_without_seconds": a == b, "one_cpu": a == c},
    }


def bench_eval_cpu(work: Path, m: Any, map_dir: Path, n_poses: int) -> dict[str, Any]:
    """Where ``eval signs --mode images`` spends its CPU, in-process (ONNX Runtime on every
    core) and on 2 Ray actors (1 thread each): CPU seconds per pose measured inside the
    process that ran it (independent of the load, unlike the wall times), the Ray start, and
    when each actor began its first pose."""
    import functools

    from geosense.eval import signs_eval as SE
    from geosense.eval.datasets import load_signs_dataset
    from geosense.maps import LandmarkMap
    from geosense.parallel import runtime
    from geosense.sim.scenarios import simulate_signs

    here = str(Path(__file__).resolve().parent)
    os.environ["PYTHONPATH"] = os.pathsep.join([here, os.environ.get("PYTHONPATH", "")])
    import _scale_probe as P

    ds_dir = work / "signs-ds-cpu"
    simulate_signs(m, ds_dir, poses=n_poses, seed=SEED, progress=False)
    ds, lmap = load_signs_dataset(ds_dir), LandmarkMap.load(map_dir)
    cfg = SE.SignsEvalConfig(mode="images")
    loc = {"images": SE.images_locator(None), "text": SE.text_locator(None)}
    items = [(r, k) for r in ("images", "text") for k in range(len(ds.poses))]
    make = functools.partial(P.make_timed, functools.partial(SE._make_state, lmap, ds, loc, cfg))
    out: dict[str, Any] = {"n_poses": n_poses}
    for mode in ("in_process", "ray_2"):
        load0, t0 = _load(), time.time()
        if mode == "in_process":
            st = make()
            recs = [P.item_timed(st, it) for it in items]
            start = 0.0
        else:
            with runtime(2) as rt:
                start = time.time() - t0
                recs = rt.actor_map(make, P.item_timed, items, progress=False)
        wall = time.time() - t0
        procs = []
        for pid in sorted({r["pid"] for r in recs}):
            mine = [r for r in recs if r["pid"] == pid]
            img = [r for r in mine if r["item"][0] == "images"]
            procs.append({
                "image_poses": len(img),
                "image_pose_cpu_s": round(sum(r["cpu_s"] for r in img), 2),
                "image_pose_wall_s": round(sum(r["wall_s"] for r in img), 2),
                "first_pose_cpu_s": round(img[0]["cpu_s"], 2) if img else None,
                "text_pose_cpu_s": round(sum(r["cpu_s"] for r in mine if r not in img), 2),
                "cpu_s_before_state": round(mine[0]["made"]["cpu_s_before"], 2),
                "first_pose_starts_after_s": round(min(r["t0"] for r in mine) - t0, 2),
            })  # fmt: skip
        out[mode] = {"wall_s": round(wall, 2), "ray_start_s": round(start, 2),
                     "processes": procs, "load": [load0, _load()]}  # fmt: skip
        print(f"  {mode}: {out[mode]}", flush=True)
    return out


def bench_ray_start() -> dict[str, Any]:
    from geosense.parallel import runtime

    t0 = time.perf_counter()
    with runtime(2) as rt:
        up = time.perf_counter() - t0
        t1 = time.perf_counter()
        rt.map_ordered(abs, list(range(100)), progress=False)
        tasks = time.perf_counter() - t1
    return {"start_s": round(up, 2), "s_per_trivial_task": round(tasks / 100, 4), "load": _load()}


def bench_retrieval(work: Path, sizes: tuple[int, ...], n_desc: int, n_q: int) -> list[dict]:
    """Retrieval (visual words + spatial verification of the top 20, pycolmap) time per query
    against synthetic indexes of ``sizes`` photos, ``n_desc`` random descriptors each."""
    import pycolmap

    from geosense.photos import index as I
    from geosense.photos.colmap import database

    rng = np.random.default_rng(SEED)
    cfg = I.IndexConfig(num_threads=1, seed=SEED)
    out = []
    for n in sizes:
        root = work / f"synth{n}"
        root.mkdir()
        cam = pycolmap.Camera.create_from_model_name(1, "SIMPLE_RADIAL", 1200.0, 1024, 768)
        ids = {}
        t0 = time.perf_counter()
        with database(root / "database.db") as db:
            for k in range(n):
                kp = np.zeros((n_desc, 6), np.float32)
                kp[:, 0] = rng.uniform(0, 1024, n_desc)
                kp[:, 1] = rng.uniform(0, 768, n_desc)
                kp[:, 2] = kp[:, 5] = 2.0
                f = I.Features(kp, _sift_like(rng, n_desc), cam)
                ids[f"p{k:06d}.jpg"] = I._write_features(db, f"p{k:06d}.jpg", f)
            vi = I._train_vocabulary(db, list(ids.values()), cfg)
            I._add_to_visual_index(vi, db, list(ids.values()), cfg)
        vi.write(root / "visual_index.bin")
        build = time.perf_counter() - t0
        idx = I.PhotoIndex(root, root, cfg, [], ids, int(vi.num_visual_words()))
        times = []
        load0 = _load()
        for _ in range(n_q):
            kp = np.zeros((n_desc, 6), np.float32)
            kp[:, 0] = rng.uniform(0, 1024, n_desc)
            kp[:, 1] = rng.uniform(0, 768, n_desc)
            kp[:, 2] = kp[:, 5] = 2.0
            q = I.Features(kp, _sift_like(rng, n_desc), cam)
            t0 = time.perf_counter()
            I.retrieve(idx, q, top_k=20)
            times.append(time.perf_counter() - t0)
        row = {
            "n_photos": n,
            "descriptors_per_photo": n_desc,
            "build_s": round(build, 2),
            "query_s_median": round(float(np.median(times)), 4),
            "query_s_p90": round(float(np.percentile(times, 90)), 4),
            "visual_index_bytes": (root / "visual_index.bin").stat().st_size,
            "load": [load0, _load()],
        }
        print(f"  retrieval, {n} photos: {row}", flush=True)
        out.append(row)
    return out


def bench_sharded(work: Path, n_photos: int, n_queries: int, shard_m: float) -> dict[str, Any]:
    """Sharded vs single index on a collection simulated over Vancouver (spanning several
    km): ``eval photos`` of the same queries on both (each query routed by its phone fix),
    located share and errors side by side, build time and shard sizes."""
    from _common import shared_data

    from geosense.eval.run import eval_photos
    from geosense.geo import haversine_m
    from geosense.maps import LandmarkMap
    from geosense.osm.build import build_map
    from geosense.photos.index import IndexConfig, build_index
    from geosense.photos.shards import build_sharded_index
    from geosense.sim.scenarios import simulate_photos

    map_dir = work / "vancouver-map"
    build_map(shared_data() / "osm" / "vancouver.osm.pbf").save(map_dir)
    m = LandmarkMap.load(map_dir)
    ds = work / "vancouver-photos"
    simulate_photos(m, ds, photos=n_photos, queries=n_queries, seed=SEED, progress=False)
    truth = [json.loads(line) for line in (ds / "collection_truth.jsonl").read_text().splitlines()]
    lats = [t["lat"] for t in truth]
    lons = [t["lon"] for t in truth]
    span = {
        "north_south_m": round(float(haversine_m(min(lats), lons[0], max(lats), lons[0]))),
        "east_west_m": round(float(haversine_m(lats[0], min(lons), lats[0], max(lons)))),
    }
    print(f"  collection span: {span}", flush=True)
    cfg = IndexConfig(first_octave=0, num_threads=1)  # the fast preset, reproducible
    out: dict[str, Any] = {
        "n_photos": n_photos,
        "n_queries": n_queries,
        "span": span,
        "shard_m": shard_m,
        "margin_m": 500.0,
        "index": "fast preset",
    }
    t0 = time.perf_counter()
    build_index(ds / "collection", work / "single", ds / "collection.csv", config=cfg)
    out["single_build_s"] = round(time.perf_counter() - t0, 1)
    t0 = time.perf_counter()
    sh = build_sharded_index(ds / "collection", work / "sharded", ds / "collection.csv",
                             shard_m=shard_m, margin_m=500.0, config=cfg)  # fmt: skip
    out["sharded_build_s"] = round(time.perf_counter() - t0, 1)
    out["shards"] = [s.n_photos for s in sh.shards]
    rows = {}
    for name in ("single", "sharded"):
        t0 = time.perf_counter()
        res = eval_photos(ds, work / f"report-{name}", index_path=work / name, progress=False)
        rows[name] = {
            "seconds": round(time.perf_counter() - t0, 1),
            "located_fraction": res["located_fraction"],
            "user_mean_error_m": res["user"]["mean_error_m"],
            "user_median_error_m": res["user"]["median_error_m"],
            "scene_mean_error_m": res["scene"]["mean_error_m"],
            "per_query_user_error_m": [q.get("user_error_m") for q in res["per_query"]],
            "load": _load(),
        }
        print(f"  eval photos on the {name} index: {rows[name]}", flush=True)
    out["eval"] = rows
    return out


def _sift_like(rng: np.random.Generator, n: int) -> np.ndarray:
    """``(n, 128)`` uint8 non-negative descriptors with SIFT's L2 norm of ~512."""
    d = rng.gamma(0.6, 1.0, size=(n, 128))
    d = d / np.linalg.norm(d, axis=1, keepdims=True) * 512.0
    return np.clip(d, 0, 255).astype(np.uint8)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photos", type=int, default=200)
    ap.add_argument("--queries", type=int, default=4)
    ap.add_argument("--poses", type=int, default=20)
    ap.add_argument("--quick", action="store_true", help="smoke run: 12 photos, 4 poses")
    ap.add_argument(
        "--skip",
        nargs="*",
        default=[],
        choices=PARTS,
    )
    ap.add_argument("--only", choices=PARTS)
    ap.add_argument("--interleave", action="store_true", help="runs 1, 2, 2, 1 workers")
    ap.add_argument("--name", help="results file name (default from --only/--interleave)")
    ap.add_argument("--sharded-photos", type=int, default=120)
    ap.add_argument("--eval-photos", type=int, default=60, help="collection of eval_photos")
    ap.add_argument("--eval-queries", type=int, default=6)
    ap.add_argument("--sharded-queries", type=int, default=12)
    a = ap.parse_args()
    if a.quick:
        a.photos, a.poses = 12, 4
        a.eval_photos, a.eval_queries = 24, 2
    a.skip = [p for p in PARTS if p != a.only] if a.only else a.skip
    import pyrosm

    from geosense.maps import LandmarkMap
    from geosense.osm.build import build_map

    print("NOTE: the machine is shared while this runs; the lead should re-run it on an idle")
    print("      machine for the record (load averages are printed with every figure).")
    results: dict[str, Any] = {"cpus": os.cpu_count(), "load_at_start": _load()}
    with tempfile.TemporaryDirectory(prefix="bench-scale-", dir=REPO.parent) as tmp:
        work = Path(tmp)
        map_dir = work / "map"
        build_map(Path(pyrosm.get_data("helsinki_pbf"))).save(map_dir)
        m = LandmarkMap.load(map_dir)
        if "index" not in a.skip or "eval" not in a.skip:
            results["ray_runtime"] = bench_ray_start()
            print(f"ray runtime: {results['ray_runtime']}", flush=True)
        if "index" not in a.skip:
            print(f"photos index, {a.photos} photos:", flush=True)
            results["photos_index"] = bench_index(work, m, a.photos, a.queries, a.interleave)
        if "eval" not in a.skip:
            print(f"eval signs --mode images, {a.poses} poses:", flush=True)
            results["eval_signs_images"] = bench_eval(work, m, map_dir, a.poses, a.interleave)
        if "eval_cpu" not in a.skip:
            print(f"eval signs CPU per pose, {a.poses} poses:", flush=True)
            results["eval_signs_cpu"] = bench_eval_cpu(work, m, map_dir, a.poses)
        if "eval_photos" not in a.skip:
            print(f"eval photos, {a.eval_photos} photos, {a.eval_queries} queries:", flush=True)
            results["eval_photos"] = bench_eval_photos(
                work, m, map_dir, a.eval_photos, a.eval_queries, a.interleave
            )
        if "retrieval" not in a.skip:
            print("retrieval time per query vs index size (synthetic descriptors):", flush=True)
            sizes = (100, 400, 1600) if not a.quick else (20, 40, 80)
            results["retrieval_vs_size"] = bench_retrieval(work, sizes, 500, 10)
        if "sharded" not in a.skip:
            print("sharded vs single index (Vancouver):", flush=True)
            results["sharded_vs_single"] = bench_sharded(
                work, a.sharded_photos, a.sharded_queries, 1000.0
            )
    results["load_at_end"] = _load()
    for k in ("photos_index", "eval_signs_images", "eval_photos"):
        if k in results:
            r = results[k]
            print(f"{k}: speed-up 2 vs 1 worker {r['speedup_2_vs_1']}x, identical {r['identical']}")
    name = "scale_quick" if a.quick else f"scale_{a.only}" if a.only else "scale"
    name += "_interleaved" if a.interleave else ""
    save(a.name or name, results)


if __name__ == "__main__":
    main()

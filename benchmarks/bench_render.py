"""Simulator benchmark on the real Munich Altstadt map: render speed and sign legibility.

1. Speed: frames from random sidewalk poses looking at signs, 1024x768 and 640x480; *cold*
   (first view of a place: facade and sign textures are generated) and *warm* (the same view
   again: textures cached, i.e. the steady state of a walk). Wall time and single-thread CPU
   time (``cv2.setNumThreads(1)``; the machine is shared, CPU time is the fairer number).
2. SfM: pycolmap (SIFT, exhaustive matching, incremental mapping) on one simulated popular
   place of 12 crowd-sourced photos: registered photos, reprojection error, and the RMS of a
   3-D similarity fit of the SfM camera centres to the true positions (is the texture good
   enough, is the geometry an exact pinhole).
3. The tests' single-building scene (``tests/sim/sim_synthetic.py``): cold and warm CPU time
   of one 1024x768 frame (the timing that used to be asserted in a test), and the warm render
   of the Munich world with and without map errors on the same cameras, as a ratio.
4. Legibility: a simulated Munich walk (``simulate_signs``), every photo read by RapidOCR
   (the real engine, models from its wheel); for every ground-truth-visible mapped sign
   (shop signs and street-name plates) whether one RapidOCR line inside the sign's box (or all
   of them joined) matches the painted text (normalized, rapidfuzz ratio >= 80), by distance.

Run: ``.venv/bin/python benchmarks/bench_render.py [--poses 30] [--frames 20] [--no-ocr]
[--no-sfm]``; ``--samples docs/`` writes the sample frames of ``docs/simulator.md``. The load
average (``os.getloadavg``) is recorded beside the timings.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import save, shared_data


def speed(world, n: int, rng: np.random.Generator) -> dict:
    import cv2

    from geosense.geo import bearing_deg
    from geosense.sim import photometric
    from geosense.sim.render import Camera, render

    dc = world.decals
    signs = np.flatnonzero(dc.kinds == "sign")
    cams = []
    while len(cams) < n:
        d = signs[rng.integers(len(signs))]
        c = dc.centre_xy[d]
        dd = np.hypot(*(world.walk_xy - c).T)
        ok = np.flatnonzero((dd > 6) & (dd < 30))
        if not len(ok):
            continue
        p = world.walk_xy[ok[rng.integers(len(ok))]]
        h = float(bearing_deg(p, c)) + rng.uniform(-15, 15)
        cams.append((p, h % 360, rng.normal(2, 2), rng.normal(0, 1)))
    out = {}
    cv2.setNumThreads(1)
    for w, h in ((1024, 768), (640, 480)):
        world._tex.clear()
        world._dtex.clear()
        rows = {"cold_wall_ms": [], "cold_cpu_ms": [], "warm_wall_ms": [], "warm_cpu_ms": []}
        post = []
        for p, hd, pitch, roll in cams:
            cam = Camera(float(p[0]), float(p[1]), hd, float(pitch), float(roll), width=w, height=h)
            for kind in ("cold", "warm"):
                t0, c0 = time.perf_counter(), time.process_time()
                fr = render(world, cam)
                rows[f"{kind}_wall_ms"].append(1000 * (time.perf_counter() - t0))
                rows[f"{kind}_cpu_ms"].append(1000 * (time.process_time() - c0))
            t0 = time.process_time()
            img, prm = photometric.apply(fr.image, rng)
            photometric.encode_jpeg(img, prm["jpeg_quality"])
            post.append(1000 * (time.process_time() - t0))
        res = {
            k: {"mean": float(np.mean(v)), "median": float(np.median(v))} for k, v in rows.items()
        }
        res["photometric_jpeg_cpu_ms"] = {"mean": float(np.mean(post))}
        res["cold_over_warm_cpu"] = res["cold_cpu_ms"]["mean"] / res["warm_cpu_ms"]["mean"]
        out[f"{w}x{h}"] = res
    cv2.setNumThreads(-1)
    a, b = out["1024x768"]["warm_cpu_ms"]["mean"], out["640x480"]["warm_cpu_ms"]["mean"]
    out["warm_cpu_ratio_1024_over_640"] = a / b
    out["frames"] = n
    return out


def synthetic_scene() -> dict:
    """CPU time of the tests' single-building frame, first (textures made) and again."""
    import cv2

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "sim"))
    from sim_synthetic import single_building_map

    from geosense.sim.map_error import OFF
    from geosense.sim.render import Camera, render
    from geosense.sim.world import WorldConfig, build_world

    w = build_world(single_building_map(), seed=3, config=WorldConfig(map_error=OFF))
    cam = Camera(0.0, 0.0, 0.0)
    cv2.setNumThreads(1)
    out = {}
    for kind in ("cold", "warm"):
        t = time.process_time()
        render(w, cam)
        out[f"{kind}_cpu_ms"] = 1000 * (time.process_time() - t)
    cv2.setNumThreads(-1)
    return out


def map_error_ratio(m, seed: int, n: int, rng: np.random.Generator) -> dict:
    """Warm render CPU time of the same cameras in the world with map errors over the exact
    world (blade boards add walls), and the two world build times."""
    import cv2

    from geosense.sim.map_error import OFF
    from geosense.sim.render import Camera, render
    from geosense.sim.world import WorldConfig, build_world

    t0 = time.process_time()
    on = build_world(m, seed=seed)
    t1 = time.process_time()
    off = build_world(m, seed=seed, config=WorldConfig(map_error=OFF))
    t2 = time.process_time()
    cams = []
    while len(cams) < n:
        p = off.walk_xy[rng.integers(len(off.walk_xy))]
        cams.append(Camera(float(p[0]), float(p[1]), float(rng.uniform(0, 360))))
    cv2.setNumThreads(1)
    cpu = {}
    for name, w in (("on", on), ("off", off)):
        for cam in cams:
            render(w, cam)  # textures cached: the warm frame is timed below
        t = time.process_time()
        for cam in cams:
            render(w, cam)
        cpu[name] = 1000 * (time.process_time() - t) / n
    cv2.setNumThreads(-1)
    return {
        "frames": n,
        "warm_cpu_ms_map_error": cpu["on"],
        "warm_cpu_ms_exact": cpu["off"],
        "warm_cpu_ratio_map_error_over_exact": cpu["on"] / cpu["off"],
        "world_build_cpu_s_map_error": t1 - t0,
        "world_build_cpu_s_exact": t2 - t1,
    }


def legibility(m, world, poses: int, seed: int) -> dict:
    from rapidfuzz import fuzz
    from rapidocr import RapidOCR

    from geosense.sim.scenarios import simulate_signs
    from geosense.text import normalize_text

    logging.getLogger("RapidOCR").setLevel(logging.WARNING)
    engine = RapidOCR()
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "walk"
        simulate_signs(m, out, poses=poses, seed=seed, world=world)
        rows = [json.loads(x) for x in (out / "poses.jsonl").read_text().splitlines()]
        bins = {"0-25 m": [], "25-50 m": [], ">50 m": []}
        by_kind: dict[str, list[bool]] = {}
        distract: list[bool] = []
        t_ocr = []
        from tqdm import tqdm

        photos = [ph for p in rows for ph in p["photos"]]
        for ph in tqdm(photos, desc="RapidOCR", file=sys.stderr):
            t0 = time.perf_counter()
            r = engine(str(out / ph["image"]))
            t_ocr.append(time.perf_counter() - t0)
            dets = []
            if r.boxes is not None:
                for box, txt in zip(r.boxes, r.txts, strict=True):
                    b = np.asarray(box)
                    dets.append((b[:, 0].mean(), b[:, 1].mean(), txt))
            for v in ph["visible"]:
                x0, y0, x1, y1 = v["box"]
                mx, my = 0.2 * (x1 - x0) + 3, 0.2 * (y1 - y0) + 3
                inside = sorted(
                    (cx, t)
                    for cx, cy, t in dets
                    if x0 - mx <= cx <= x1 + mx and y0 - my <= cy <= y1 + my
                )
                want = normalize_text(v["text"])
                texts = [normalize_text(" ".join(t for _, t in inside))]
                texts += [normalize_text(t) for _, t in inside]
                ok = bool(want) and max(fuzz.ratio(g, want) for g in texts) >= 80
                if v["landmark_id"] is None:
                    distract.append(ok)
                    continue
                dist = v["distance_m"]
                key = "0-25 m" if dist < 25 else "25-50 m" if dist < 50 else ">50 m"
                bins[key].append(ok)
                by_kind.setdefault(v["kind"], []).append(ok)
    res = {
        "poses": poses,
        "photos": len(photos),
        "rule": "an OCR line inside the box (20% margin), or all of them joined, matches the "
        "painted text: normalized, rapidfuzz ratio >= 80",
        "read_fraction": {k: (float(np.mean(v)) if v else None) for k, v in bins.items()},
        "signs": {k: len(v) for k, v in bins.items()},
        "read_fraction_by_kind": {k: float(np.mean(v)) for k, v in by_kind.items()},
        "distractors_read_fraction": float(np.mean(distract)) if distract else None,
        "distractors": len(distract),
        "ocr_s_per_photo": float(np.mean(t_ocr)),
    }
    return res


def sfm(m, world, seed: int) -> dict:
    """pycolmap SfM on one simulated popular place: registered photos, reprojection error, and
    how metric the reconstruction is (3-D similarity fit of the SfM camera centres to the true
    camera positions; residual RMS in metres)."""
    import shutil

    import pycolmap

    from geosense.sim.scenarios import PhotoCollectionConfig, simulate_photos

    with tempfile.TemporaryDirectory() as d:
        ds = Path(d) / "ph"
        simulate_photos(
            m,
            ds,
            photos=12,
            queries=1,
            seed=seed,
            world=world,
            progress=False,
            config=PhotoCollectionConfig(photos_per_scene=12, p_random=0.0),
        )
        truth = {
            json.loads(x)["name"]: json.loads(x)
            for x in (ds / "collection_truth.jsonl").read_text().splitlines()
        }
        img_dir = Path(d) / "images"
        shutil.copytree(ds / "collection", img_dir)
        t0 = time.perf_counter()
        db = Path(d) / "db.db"
        pycolmap.extract_features(db, img_dir)
        pycolmap.match_exhaustive(db)
        recs = pycolmap.incremental_mapping(db, img_dir, Path(d) / "sparse")
        t_sfm = time.perf_counter() - t0
        if not recs:
            return {"photos": len(truth), "registered": 0, "sfm_s": t_sfm}
        rec = max(recs.values(), key=lambda r: r.num_reg_images())
        names = [im.name for im in rec.images.values()]
        src = np.array([im.projection_center() for im in rec.images.values()])
        dst = []
        for n in names:
            x, y = m.frame.to_xy(truth[n]["lat"], truth[n]["lon"])
            dst.append([float(x), float(y), 1.6])
        dst = np.array(dst)
        rms = _similarity_rms(src, dst)
        return {
            "photos": len(truth),
            "registered": rec.num_reg_images(),
            "points3D": rec.num_points3D(),
            "mean_reprojection_error_px": rec.compute_mean_reprojection_error(),
            "camera_centre_fit_rms_m": rms,
            "sfm_s": t_sfm,
        }


def _similarity_rms(src: np.ndarray, dst: np.ndarray) -> float:
    """RMS residual (dst units) of the best 3-D similarity src -> dst (Umeyama)."""
    ms, md = src.mean(0), dst.mean(0)
    a, b = src - ms, dst - md
    u, sv, vt = np.linalg.svd(b.T @ a / len(src))
    dfix = np.eye(3)
    dfix[2, 2] = np.sign(np.linalg.det(u @ vt))
    r = u @ dfix @ vt
    scale = np.trace(np.diag(sv) @ dfix) / (a**2).sum(1).mean()
    res = b - scale * (r @ a.T).T
    return float(np.sqrt((res**2).sum(1).mean()))


def samples(m, world, out_dir: Path, seed: int) -> list[str]:
    """Small sample frames for the docs: the sign walk (most signs in view, a street-name
    plate, an oblique partly hidden sign) and a crowd-sourced scene photo."""
    import cv2

    from geosense.sim.scenarios import (
        PhotoCollectionConfig,
        SignWalkConfig,
        simulate_photos,
        simulate_signs,
    )

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    with tempfile.TemporaryDirectory() as d:
        ds = Path(d) / "walk"
        simulate_signs(
            m, ds, poses=12, seed=seed, world=world, config=SignWalkConfig(), progress=False
        )
        photos = [
            ph
            for x in (ds / "poses.jsonl").read_text().splitlines()
            for ph in json.loads(x)["photos"]
        ]
        mapped = [(sum(v["landmark_id"] is not None for v in ph["visible"]), ph) for ph in photos]
        best = max(mapped, key=lambda t: t[0])[1]
        plate = next(
            (
                ph
                for _, ph in sorted(mapped, key=lambda t: -t[0])
                if any(v["kind"] == "plate" and v["distance_m"] < 20 for v in ph["visible"])
                and ph is not best
            ),
            photos[1],
        )
        oblique = next(
            (
                ph
                for ph in photos
                if ph not in (best, plate)
                and any(v["landmark_id"] and v["visible_fraction"] < 0.9 for v in ph["visible"])
            ),
            photos[2],
        )
        ph_ds = Path(d) / "photos"
        simulate_photos(
            m,
            ph_ds,
            photos=10,
            queries=1,
            seed=seed,
            world=world,
            config=PhotoCollectionConfig(photos_per_scene=10, p_random=0.0),
            progress=False,
        )
        scene = ph_ds / "collection" / "c00000.jpg"
        for name, src in (
            ("sim_signs_walk.png", ds / best["image"]),
            ("sim_street_plate.png", ds / plate["image"]),
            ("sim_oblique.png", ds / oblique["image"]),
            ("sim_photo_scene.png", scene),
        ):
            img = cv2.imread(str(src))
            small = cv2.resize(img, (512, 384), interpolation=cv2.INTER_AREA)
            from PIL import Image

            pil = Image.fromarray(small[..., ::-1]).quantize(colors=192, method=Image.MEDIANCUT)
            pil.save(out_dir / name, optimize=True)  # small files for the repository
            written.append(name)
    for mount in ("blade", "corner"):
        name = f"sim_{mount}.png"
        if _mount_sample(world, mount, out_dir / name, np.random.default_rng(seed)):
            written.append(name)
    return written


def _mount_sample(world, mount: str, path: Path, rng: np.random.Generator) -> bool:
    """A 512x384 view of a sign of ``mount`` ("blade": from along the street; "corner": the
    facade facing the other street) from a sidewalk 6-14 m away."""
    from PIL import Image

    from geosense.geo import bearing_deg
    from geosense.sim.render import Camera, render

    dc = world.decals
    for d in rng.permutation(np.flatnonzero((dc.mount == mount) & (dc.kinds == "sign"))):
        c, n = dc.centre_xy[d], world.normal[dc.wall[d]]
        dd = np.hypot(*(world.walk_xy - c).T)
        near = np.flatnonzero((dd > 6) & (dd < 14))
        ok = near[np.sum((world.walk_xy[near] - c) * n, 1) / dd[near] > 0.6]
        if not len(ok):
            continue
        p = world.walk_xy[ok[0]]
        cam = Camera(float(p[0]), float(p[1]), float(bearing_deg(p, c)), width=512, height=384)
        fr = render(world, cam)
        if any(v.decal == d and v.letter_px > 8 for v in fr.visible):
            img = Image.fromarray(fr.image).quantize(colors=192, method=Image.MEDIANCUT)
            img.save(path, optimize=True)
            return True
    return False


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--poses", type=int, default=30)
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-ocr", action="store_true")
    ap.add_argument("--no-sfm", action="store_true")
    ap.add_argument("--samples", type=Path, default=None, help="write docs sample PNGs here")
    args = ap.parse_args()
    from geosense.maps import LandmarkMap
    from geosense.osm.build import build_map
    from geosense.sim.world import build_world

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        build_map(shared_data() / "osm" / "munich_altstadt.osm.pbf").save(Path(d) / "m")
        m = LandmarkMap.load(Path(d) / "m")
    t1 = time.perf_counter()
    world = build_world(m, seed=args.seed)
    t2 = time.perf_counter()
    results = {"map_build_s": t1 - t0, "world_build_s": t2 - t1, "world": world.info()}
    if args.samples is not None:
        print("samples:", samples(m, world, args.samples, args.seed))
        return
    import os

    results["load_average_start"] = os.getloadavg()
    results["speed"] = speed(world, args.frames, np.random.default_rng(args.seed))
    results["synthetic_scene"] = synthetic_scene()
    results["map_error_render"] = map_error_ratio(
        m, args.seed, args.frames, np.random.default_rng(args.seed + 1)
    )
    if not args.no_sfm:
        results["sfm"] = sfm(m, world, args.seed)
    if not args.no_ocr:
        results["legibility"] = legibility(m, build_world(m, seed=args.seed), args.poses, args.seed)
    print(f"world build {results['world_build_s']:.1f} s  {results['world']}")
    print(
        f"{'frame':>10} {'cold wall':>10} {'cold cpu':>9} {'warm wall':>10} {'warm cpu':>9} "
        f"{'post cpu':>9} {'cold/warm':>9}"
    )
    for k, r in results["speed"].items():
        if not isinstance(r, dict):
            continue
        print(
            f"{k:>10} {r['cold_wall_ms']['mean']:>8.0f}ms {r['cold_cpu_ms']['mean']:>7.0f}ms "
            f"{r['warm_wall_ms']['mean']:>8.0f}ms {r['warm_cpu_ms']['mean']:>7.0f}ms "
            f"{r['photometric_jpeg_cpu_ms']['mean']:>7.0f}ms {r['cold_over_warm_cpu']:>9.2f}"
        )
    sy, me = results["synthetic_scene"], results["map_error_render"]
    print(
        f"single-building test scene 1024x768: cold {sy['cold_cpu_ms']:.0f} ms, warm "
        f"{sy['warm_cpu_ms']:.0f} ms CPU; Munich warm render with / without map errors: "
        f"{me['warm_cpu_ratio_map_error_over_exact']:.2f} ({me['frames']} frames)"
    )
    if "sfm" in results:
        sf = results["sfm"]
        print(
            f"SfM (pycolmap) on one simulated place: {sf.get('registered')}/{sf['photos']} "
            f"photos registered, {sf.get('points3D')} points, reprojection "
            f"{sf.get('mean_reprojection_error_px')} px, camera-centre similarity fit RMS "
            f"{sf.get('camera_centre_fit_rms_m')} m, {sf['sfm_s']:.0f} s"
        )
    if "legibility" in results:
        lg = results["legibility"]
        print(f"legibility ({lg['photos']} photos, {lg['poses']} poses):")
        for k, v in lg["read_fraction"].items():
            print(f"  {k:>8}: {v if v is None else f'{v:.3f}'}  (n={lg['signs'][k]})")
        print(
            f"  by kind: {lg['read_fraction_by_kind']}  distractors read: "
            f"{lg['distractors_read_fraction']} (n={lg['distractors']})"
        )
    results["load_average_end"] = os.getloadavg()
    print(f"load average: start {results['load_average_start']}, end {results['load_average_end']}")
    # a partial run does not overwrite the full results the docs quote
    save("render" if not (args.no_ocr or args.no_sfm) else "render_quick", results)


if __name__ == "__main__":
    main()

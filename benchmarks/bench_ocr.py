"""Text spotting: RapidOCR with its defaults vs geosense's spotting (RapidOCR, Tesseract), side
by side on the same real and simulated frames: word recall and median time per frame.

* real: every labelled photo of ``shared/data/scene_text`` (crops, street signs, scenes).
* simulated: frames of a ``geosense simulate signs`` walk on the Munich map, resized to 640x480
  (the time goal is <= 300 ms per 640x480 frame on 2 cores); labels are the painted texts.

Run: ``.venv/bin/python benchmarks/bench_ocr.py [--sim DATASET] [--sim-frames N]``. Without
``--sim`` a 10-pose walk (seed 5) is simulated into a temporary folder first.

``--walk DATASET --map MAP`` (or ``--walk-only``) also runs the whole photos -> position
pipeline on every pose of a walk, OCR once per photo, then the engine four ways: one reading per
line or per word, bearing from the box (per word) or the photo heading (the paper). It reports
mean/median error, unknown rate, text-spotting failures (no text in >= half the photos) and
association failures (the top hypothesis uses none of the landmarks truly in view), and the
phone GPS error of the same poses; once with the default spotting and once with ``--fast``.

Readers: RapidOCR as shipped; geosense's default; its fast profile (``SpottingConfig.fast()``,
the one meant for the 300 ms goal); the default plus script re-reading in kor/tha/hin (real
set only); Tesseract. ``--det-model/--rec-model [--rec-keys]`` add geosense with your own
PP-OCR model files (``SpottingConfig.det_model`` ...), with and without the script re-reading.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import save, shared_data

from geosense.spotting import SpottingConfig, get_engine, spot
from geosense.spotting.evaluate import count_read, label_words, load_scene_text
from geosense.spotting.images import load_image

Reader = Callable[[np.ndarray], list[str]]
SCRIPTS = ("kor", "tha", "hin")
"""Script re-reading languages of the ``+scripts`` reader: the scripts in scene_text that
RapidOCR's model cannot read (one fixed list for every image, no per-image hints)."""


def rapidocr_defaults() -> Reader:
    """RapidOCR exactly as shipped: ``RapidOCR()(image)``, words = its lines split on spaces."""
    from rapidocr import RapidOCR

    eng = RapidOCR(params={"Global.log_level": "error"})

    def read(rgb: np.ndarray) -> list[str]:
        out = eng(np.ascontiguousarray(rgb[:, :, ::-1]))
        return [w for t in (getattr(out, "txts", None) or ()) for w in str(t).split()]

    return read


def geosense_reader(config: SpottingConfig) -> Reader:
    eng = get_engine(config)

    def read(rgb: np.ndarray) -> list[str]:
        return [w.text for w in spot(rgb, config=config, engine=eng).words]

    return read


def run(reader: Reader, frames: list[tuple[str, np.ndarray, list[str]]]) -> dict:
    reader(frames[0][1])  # warm-up (model load, first-call allocations)
    per, times, got, tot = {}, [], 0, 0
    for name, rgb, labels in frames:
        t0 = time.perf_counter()
        words = reader(rgb)
        times.append(time.perf_counter() - t0)
        k, n = count_read(labels, words), len(label_words(labels))
        per[name] = {"read": k, "labelled": n, "words": words}
        got, tot = got + k, tot + n
    return {
        "words_read": got,
        "words_labelled": tot,
        "recall": got / tot if tot else 0.0,
        "median_ms": 1000 * statistics.median(times),
        "per_image": per,
    }


def real_frames() -> list[tuple[str, np.ndarray, list[str]]]:
    items = load_scene_text(shared_data() / "scene_text")
    return [(f"{x.subset}/{x.path.name}", load_image(x.path).rgb, list(x.words)) for x in items]


def sim_frames(dataset: Path | None, n_frames: int) -> list[tuple[str, np.ndarray, list[str]]]:
    if dataset is None:
        from geosense.maps import LandmarkMap
        from geosense.osm.build import build_map
        from geosense.sim.scenarios import simulate_signs

        tmp = Path(tempfile.mkdtemp(prefix="bench_ocr_"))
        build_map(shared_data() / "osm" / "munich_altstadt.osm.pbf").save(tmp / "map")
        dataset = tmp / "walk"
        simulate_signs(LandmarkMap.load(tmp / "map"), dataset, poses=10, seed=5, progress=False)
    frames = []
    for line in (dataset / "poses.jsonl").read_text().splitlines():
        for ph in json.loads(line)["photos"]:
            rgb = cv2.resize(load_image(dataset / ph["image"]).rgb, (640, 480), cv2.INTER_AREA)
            frames.append((ph["image"], rgb, [v["text"] for v in ph["visible"]]))
    return frames[:n_frames]


def walk(dataset: Path, map_dir: Path, spotting: SpottingConfig | None = None) -> dict:
    """The whole pipeline on a simulated walk, four ways (see the module docstring), with
    the default spotting settings or ``spotting`` (the fast profile)."""
    from geosense.geo import haversine_m
    from geosense.maps import LandmarkMap
    from geosense.signs.from_photos import readings_from_spots
    from geosense.signs.locate import locate_signs

    m = LandmarkMap.load(map_dir)
    poses = [json.loads(x) for x in (dataset / "poses.jsonl").read_text().splitlines()]
    scfg = spotting or SpottingConfig()
    eng = get_engine(scfg)
    spots, secs = {}, []
    for p in poses:
        for ph in p["photos"]:
            t0 = time.perf_counter()
            spots[ph["image"]] = spot(
                dataset / ph["image"], heading_deg=ph["heading_deg"], config=scfg, engine=eng
            )
            secs.append(time.perf_counter() - t0)
    gps = [float(haversine_m(p["gps"]["lat"], p["gps"]["lon"], p["lat"], p["lon"])) for p in poses]
    out: dict = {"poses": len(poses), "photos": len(secs), "median_spot_s": statistics.median(secs),
                 "gps_mean_error_m": float(np.mean(gps)), "variants": {}}  # fmt: skip
    for unit in ("line", "word"):
        for bearing in ("word", "photo"):
            errs, unknown, spot_fail, assoc_fail, better = [], 0, 0, 0, 0
            for p, g in zip(poses, gps, strict=True):
                ss = [spots[ph["image"]] for ph in p["photos"]]
                if 2 * sum(1 for s in ss if not s.words) >= len(ss):
                    spot_fail += 1
                    unknown += 1
                    continue
                obs = readings_from_spots(ss, unit=unit, bearing=bearing)  # type: ignore[arg-type]
                obs = [
                    {k: o[k] for k in ("text", "bearing_deg", "confidence", "image")} for o in obs
                ]
                rng = np.random.default_rng([0, p["pose_id"]])
                est = locate_signs(m, obs, rng=rng, n_images=len(ss))
                if est.status != "ok":
                    unknown += 1
                    continue
                errs.append(float(haversine_m(est.lat, est.lon, p["lat"], p["lon"])))
                vis = {v["landmark_id"] for ph in p["photos"] for v in ph["visible"]} - {None}
                used = {
                    str(x) for x in (est.hypotheses[0].landmarks if est.hypotheses else ()) if x
                }
                assoc_fail += not (used & vis)
                better += errs[-1] < g
            n = len(poses)
            out["variants"][f"{unit}s, {bearing} bearing"] = {
                "mean_error_m": float(np.mean(errs)) if errs else None,
                "median_error_m": float(np.median(errs)) if errs else None,
                "p90_error_m": float(np.percentile(errs, 90)) if errs else None,
                "unknown_rate": unknown / n,
                "text_spotting_failure_rate": spot_fail / n,
                "association_failure_rate": assoc_fail / n,
                "better_than_gps_rate": better / n,
            }
    out["spotting"] = asdict(scfg)
    label = "default" if spotting is None else "given"
    print(f"walk {dataset} ({label} spotting): {len(poses)} poses, {len(secs)} photos, "
          f"phone GPS mean error {out['gps_mean_error_m']:.1f} m")  # fmt: skip
    print(f"{'variant':24s} {'mean m':>7s} {'med m':>6s} {'unknown':>8s} {'spot f':>7s} "
          f"{'assoc f':>8s} {'< GPS':>6s}")  # fmt: skip
    for name, v in out["variants"].items():
        print(f"{name:24s} {v['mean_error_m'] or float('nan'):7.2f} "
              f"{v['median_error_m'] or float('nan'):6.2f} {v['unknown_rate']:8.3f} "
              f"{v['text_spotting_failure_rate']:7.3f} {v['association_failure_rate']:8.3f} "
              f"{v['better_than_gps_rate']:6.2f}")  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim", type=Path, default=None, help="a `simulate signs` dataset folder")
    ap.add_argument("--sim-frames", type=int, default=30, help="simulated frames to use")
    ap.add_argument("--walk", type=Path, default=None, help="a walk to run the pipeline on")
    ap.add_argument("--map", type=Path, default=None, help="the walk's map folder")
    ap.add_argument("--walk-only", action="store_true", help="only the pipeline part")
    for opt in ("--det-model", "--rec-model", "--rec-keys"):
        ap.add_argument(opt, default=None, help="also measure these PP-OCR model files")
    args = ap.parse_args()
    own = {k: v for k in ("det_model", "rec_model", "rec_keys") if (v := getattr(args, k))}
    if args.walk is not None and args.map is None:
        sys.exit("--walk needs --map")
    if args.walk_only:
        if args.walk is None:
            sys.exit("--walk-only needs --walk and --map")
        save("ocr_walk", {"default": walk(args.walk, args.map),
                          "fast": walk(args.walk, args.map, SpottingConfig.fast())})  # fmt: skip
        return
    sets = {
        "real scene_text": real_frames(),
        "simulated 640x480": sim_frames(args.sim, args.sim_frames),
    }
    readers = {
        "rapidocr-defaults": rapidocr_defaults,
        "geosense-rapidocr": lambda: geosense_reader(SpottingConfig()),
        "geosense-rapidocr-fast": lambda: geosense_reader(SpottingConfig.fast()),
        "geosense-rapidocr+scripts": lambda: geosense_reader(SpottingConfig(script_langs=SCRIPTS)),
        "geosense-tesseract": lambda: geosense_reader(SpottingConfig(engine="tesseract")),
    }
    if own:  # your own PP-OCR models, with and without the script re-reading
        readers["geosense-own-models"] = lambda: geosense_reader(SpottingConfig(**own))
        readers["geosense-own-models+scripts"] = lambda: geosense_reader(
            SpottingConfig(script_langs=SCRIPTS, **own)
        )
    # the script re-reading is for the multilingual real set; a Munich walk's map asks for none
    skip = {"simulated 640x480": {"geosense-rapidocr+scripts", "geosense-own-models+scripts"}}
    results: dict = {"load_average_at_start": os.getloadavg()[0], "scripts": SCRIPTS, "sets": {}}
    for set_name, frames in sets.items():
        results["sets"][set_name] = {"frames": len(frames), "engines": {}}
        for name, make in readers.items():
            if name in skip.get(set_name, ()):
                continue
            print(f"{set_name}: {name} ...", flush=True)
            results["sets"][set_name]["engines"][name] = run(make(), frames)
    results["load_average_at_end"] = os.getloadavg()[0]
    print(f"{'set':20s} {'engine':28s} {'read':>9s} {'recall':>7s} {'x dflt':>7s} {'med ms':>8s}")
    for set_name, s in results["sets"].items():
        base = s["engines"]["rapidocr-defaults"]
        for name, r in s["engines"].items():
            ratio = r["recall"] / base["recall"] if base["recall"] else float("nan")
            print(
                f"{set_name:20s} {name:28s} {r['words_read']:4d}/{r['words_labelled']:<4d} "
                f"{r['recall']:7.3f} {ratio:7.2f} {r['median_ms']:8.0f}"
            )
            r["recall_ratio_vs_rapidocr_defaults"] = ratio
        for eng in [e for e in s["engines"] if e.startswith("geosense-") and "tesseract" not in e]:
            worse = [
                img
                for img, v in s["engines"][eng]["per_image"].items()
                if v["read"] < base["per_image"][img]["read"]
            ]
            s[f"images_where_{eng}_reads_fewer_than_defaults"] = worse
            print(f"{set_name}: images where {eng} reads fewer than defaults: {worse}")
    la0, la1 = results["load_average_at_start"], results["load_average_at_end"]
    print(f"load average {la0:.1f} -> {la1:.1f}")
    if args.walk is not None:
        results["walk"] = walk(args.walk, args.map)
        results["walk_fast"] = walk(args.walk, args.map, SpottingConfig.fast())
    save("ocr", results)


if __name__ == "__main__":
    main()

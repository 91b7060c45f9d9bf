"""Text spotting: RapidOCR with its defaults vs geosense's spotting (RapidOCR, Tesseract), side
by side on the same real and simulated frames: word recall and median time per frame.

* real: every labelled photo of ``shared/data/scene_text`` (crops, street signs, scenes).
* simulated: frames of a ``geosense simulate signs`` walk on the Munich map, resized to 640x480
  (the time goal is <= 300 ms per 640x480 frame on 2 cores); labels are the painted texts.

Run: ``.venv/bin/python benchmarks/bench_ocr.py [--sim DATASET] [--sim-frames N]``. Without
``--sim`` a 10-pose walk (seed 5) is simulated into a temporary folder first.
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
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import save, shared_data

from geosense.signs.images import load_image
from geosense.signs.spotting import SpottingConfig, get_engine, spot
from geosense.signs.spotting_eval import count_read, label_words, load_scene_text

Reader = Callable[[np.ndarray], list[str]]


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim", type=Path, default=None, help="a `simulate signs` dataset folder")
    ap.add_argument("--sim-frames", type=int, default=30, help="simulated frames to use")
    args = ap.parse_args()
    sets = {
        "real scene_text": real_frames(),
        "simulated 640x480": sim_frames(args.sim, args.sim_frames),
    }
    readers = {
        "rapidocr-defaults": rapidocr_defaults,
        "geosense-rapidocr": lambda: geosense_reader(SpottingConfig()),
        "geosense-rapidocr-960": lambda: geosense_reader(SpottingConfig(det_limit_side_px=960)),
        "geosense-tesseract": lambda: geosense_reader(SpottingConfig(engine="tesseract")),
    }
    results: dict = {"load_average_at_start": os.getloadavg()[0], "sets": {}}
    for set_name, frames in sets.items():
        results["sets"][set_name] = {"frames": len(frames), "engines": {}}
        for name, make in readers.items():
            results["sets"][set_name]["engines"][name] = run(make(), frames)
    results["load_average_at_end"] = os.getloadavg()[0]
    print(f"{'set':20s} {'engine':24s} {'read':>9s} {'recall':>7s} {'x dflt':>7s} {'med ms':>8s}")
    for set_name, s in results["sets"].items():
        base = s["engines"]["rapidocr-defaults"]
        for name, r in s["engines"].items():
            ratio = r["recall"] / base["recall"] if base["recall"] else float("nan")
            print(
                f"{set_name:20s} {name:24s} {r['words_read']:4d}/{r['words_labelled']:<4d} "
                f"{r['recall']:7.3f} {ratio:7.2f} {r['median_ms']:8.0f}"
            )
            r["recall_ratio_vs_rapidocr_defaults"] = ratio
        worse = [
            img
            for img, v in s["engines"]["geosense-rapidocr"]["per_image"].items()
            if v["read"] < base["per_image"][img]["read"]
        ]
        s["images_where_geosense_reads_fewer_than_defaults"] = worse
        print(f"{set_name}: images where geosense-rapidocr reads fewer than defaults: {worse}")
    la0, la1 = results["load_average_at_start"], results["load_average_at_end"]
    print(f"load average {la0:.1f} -> {la1:.1f}")
    save("ocr", results)


if __name__ == "__main__":
    main()

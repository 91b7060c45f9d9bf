"""Sign localization on simulated image walks: the whole pipeline, the default against the old one.

Per city: ``simulate_signs(map, poses=N, seed=S)`` (the perturbed world of
:mod:`geosense.sim.map_error`, on by default), then ``eval_signs`` in ``images`` mode (RapidOCR on
the rendered photos) with and without the phone GPS fix as a prior, for the default engine and
the old default (``bench_signs_protocols.OLD_DEFAULT``). Prints and writes, per row: mean /
median error, within 10 m, failure (unknown) and ambiguous rates, share of truths inside the
radius, confident far-off answers ("ok", > 50 m off, radius < 50 m), the largest error, the
phone GPS's mean error, and the ground-truth-text baseline on the same poses.

Run: ``.venv/bin/python benchmarks/bench_signs_images.py [--cities munich,helsinki] [--poses 30]
[--seed 5] [--work DIR]``; writes ``benchmarks/results/signs_image_walks.json``. Slow (OCR):
~1-2 minutes per row on a shared 2-core machine.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import save, shared_data
from bench_signs_protocols import CITIES, OLD_DEFAULT

from geosense.eval.run import eval_signs
from geosense.eval.signs_eval import SignsEvalConfig
from geosense.osm.build import build_map
from geosense.signs.config import SignConfig
from geosense.sim.scenarios import simulate_signs

KEYS = (
    "n_poses",
    "mean_error_m",
    "median_error_m",
    "within_10m",
    "failure_rate",
    "ambiguous_rate",
    "inside_radius_rate",
    "confident_far",
)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cities", default="munich,helsinki")
    ap.add_argument("--poses", type=int, default=30)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--work", type=Path, default=None, help="folder for datasets and reports")
    args = ap.parse_args(argv)
    work = args.work or Path(tempfile.mkdtemp(prefix="geosense-image-walks-"))
    results: dict[str, Any] = {"poses": args.poses, "seed": args.seed, "cities": {}}
    engines = {
        "default": SignConfig(),
        "mixture visibility": SignConfig(visibility="mixture"),
        "old default": SignConfig().replace(**OLD_DEFAULT),
    }
    for city in args.cities.split(","):
        root = work / city
        root.mkdir(parents=True, exist_ok=True)
        m = build_map(shared_data() / "osm" / CITIES[city])
        ds = root / "ds"
        if not ds.exists():
            simulate_signs(m, ds, poses=args.poses, seed=args.seed, progress=False)
        results["cities"][city] = {}
        for name, eng in engines.items():
            for gps in (False, True):
                t0 = time.time()
                cfg = SignsEvalConfig(mode="images", use_gps=gps, n_maps=0)
                out = root / f"report_{name.replace(' ', '_')}_{'gps' if gps else 'nogps'}"
                r = eval_signs(ds, m, out, cfg, engine_config=eng, progress=False)
                row = {k: r.get(k) for k in KEYS}
                errs = [p["error_m"] for p in r["per_pose"] if p.get("error_m") is not None]
                row["max_error_m"] = max(errs, default=None)
                row["gps_mean_error_m"] = r["gps"]["mean_error_m"]
                row["ground_truth_text"] = {
                    k: r.get("ground_truth_text", {}).get(k)
                    for k in ("mean_error_m", "median_error_m", "within_10m", "failure_rate")
                }
                row["seconds"] = time.time() - t0
                label = f"{name}{' + gps' if gps else ''}"
                results["cities"][city][label] = row
                print(city, label, row, flush=True)
    save("signs_image_walks", results)
    return results


if __name__ == "__main__":
    main()

"""Honest sign answers on simulated image walks: OCR once, then solve every configuration.

Per city: ``simulate_signs(map, poses=N, seed=S)`` (the perturbed world of
:mod:`geosense.sim.map_error`), then for every pose text spotting on its rendered photos
(RapidOCR, exactly what ``eval signs --mode images`` runs: :func:`geosense.signs.from_photos.
locate_images` with the dataset's field of view) **once**; the words it sends to the engine are
cached in ``WORK/CITY/words.json``. Every configuration then solves the cached words with
:func:`geosense.signs.locate.locate_signs` and the same generator the evaluation gives the pose
(``default_rng([0, pose_id])``), with and without the pose's phone GPS fix. Same input as the
images pipeline, so the figures are those of ``eval signs --mode images`` (checked: ``--check``
runs ``eval_signs`` for the default and compares the per-pose errors).

Per row: mean / median error over located poses, share within 10 m (over all poses), unknown and
ambiguous shares, truth inside ``radius_m`` (located poses), confident far-off answers ("ok",
> 50 m off, radius < 50 m), the largest error, how many "ok" answers within 20 m the row turned
into "ambiguous" compared with the first configuration (demoted), the phone GPS's mean error,
and the CPU ms per solve. ``--diagnose`` prints, for every located pose > 50 m off, its words,
associations, distinct landmarks and texts of the best mode, and the hypotheses' mass and
distance; for every other pose not answered "ok", each reading's fate (dropped by a filter, no
candidate, unexplained, matched) beside the texts its photos showed.

``--world-points`` adds, per configuration, a row solved on a copy of the map whose places'
points are moved to where the rendered world hung their signs (the dataset's
``world_signs.jsonl``; streets, buildings and everything else unchanged, the same words): how
much of the error is the map's points, the bound of what a map-side model of where a sign hangs
could gain. A diagnostic, never a result.

Run: ``.venv/bin/python benchmarks/bench_signs_honest.py [--cities munich,helsinki]
[--poses 30] [--seed 5] [--work DIR] [--diagnose] [--world-points]``; writes
``benchmarks/results/signs_honest.json`` (or ``--name``).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import EXTRACTS, answer_summary, save, shared_data
from bench_signs_protocols import FAR_OFF_CONFIGS, NO_HONESTY, RADIUS_CONFIGS, SWITCH_CONFIGS

from geosense.maps import LandmarkMap
from geosense.osm.build import build_map
from geosense.signs.config import SignConfig
from geosense.signs.from_photos import too_little_text
from geosense.signs.locate import locate_signs
from geosense.signs.results import Estimate

CITIES = EXTRACTS
"""Munich and Helsinki are reported; Vancouver and Moscow are the held-out cities on which
settings are chosen."""


PREVIOUS = NO_HONESTY
"""Settings that turn the default back into the previous one (no honesty rules)."""


BEFORE_CALIBRATION: dict[str, Any] = {
    "support_as_read": False,
    "min_text_image_fraction": 0.51,
    "radius_model": "floor",
    "radius_floor_m": 8.0,
}
"""Settings that turn the default back into the one before issue 14's calibration pass: a
spell-corrected word vouches for the name it was corrected to, the photo bridge refuses a
pose with text in exactly half of its photos, and the radius has a fixed 8 m floor."""


def configs() -> dict[str, SignConfig]:
    """The configurations compared: the previous default (no honesty rules) first."""
    return {
        "previous default": SignConfig().replace(**PREVIOUS),
        "default": SignConfig(),
        "no look-alike letters (before)": SignConfig(lookalike_cyrillic=False),
        "before the calibration pass": SignConfig().replace(**BEFORE_CALIBRATION),
        "support as corrected": SignConfig(support_as_read=False),
        "refuse half the photos": SignConfig(min_text_image_fraction=0.51),
        "floor radius (before)": SignConfig(radius_model="floor", radius_floor_m=8.0),
        "particles' radius": SignConfig(radius_model="floor", radius_floor_m=0.0),
        "default + veto fallback": SignConfig(veto_fallback=True),
        "mixture (previous)": SignConfig(visibility="mixture").replace(**PREVIOUS),
        "mixture": SignConfig(visibility="mixture"),
        "geometry": SignConfig(visibility="geometry"),
        "geometry + all": SignConfig(visibility="geometry", weighting="all"),
        "geometry + balance": SignConfig(visibility="geometry", weighting="balance"),
        "geometry legible + all": SignConfig(
            visibility="geometry", weighting="all", outline_legibility=2
        ),
        "geometry + all + street prior": SignConfig(
            visibility="geometry", weighting="all", street_prior=True
        ),
        "default + street prior": SignConfig(street_prior=True),
        "default + balance": SignConfig(weighting="balance"),
        **SWITCH_CONFIGS,
        **RADIUS_CONFIGS,
        **FAR_OFF_CONFIGS,
    }


def walk_cases(
    city: str, poses: int, seed: int, work: Path
) -> tuple[LandmarkMap, Path, list[dict[str, Any]]]:
    """One city's image walk under ``WORK/CITY-POSES-SEED``: its map, the dataset folder
    (simulated once) and the OCR'd cases (:func:`ocr_words`, cached in ``words.json``)."""
    from geosense.sim.scenarios import simulate_signs

    root = work / f"{city}-{poses}-{seed}"
    root.mkdir(parents=True, exist_ok=True)
    m = build_map(shared_data() / "osm" / CITIES[city])
    ds = root / "ds"
    if not (ds / "manifest.json").exists():
        simulate_signs(m, ds, poses=poses, seed=seed, progress=False)
    cache = root / "words.json"
    if not cache.exists():
        t0 = time.time()
        cache.write_text(json.dumps(ocr_words(m, ds)))
        print(f"{city}: OCR of {poses} poses in {time.time() - t0:.0f} s", flush=True)
    return m, ds, json.loads(cache.read_text())


def ocr_words(m: LandmarkMap, ds_root: Path) -> list[dict[str, Any]]:
    """Per pose: the readings the images pipeline sends to the engine, ``n_images``, the GPS
    fix and the truth (one RapidOCR pass over every photo of the dataset)."""
    from geosense.eval.datasets import load_signs_dataset
    from geosense.signs.from_photos import locate_images

    ds = load_signs_dataset(ds_root)
    out = []
    for pose in ds.poses:
        images = [ds.root / ph["image"] for ph in pose["photos"]]
        heads = [float(ph["heading_deg"]) for ph in pose["photos"]]
        hfovs = {ph.get("hfov_deg") for ph in pose["photos"]}
        kw: dict[str, Any] = {"rng": 0}
        if len(hfovs) == 1 and None not in hfovs:
            kw["hfov_deg"] = float(hfovs.pop())
        res = locate_images(m, images, heads, **kw)
        empty = sum(1 for s in res.spots if not s.words)
        out.append(
            {
                "pose_id": int(pose["pose_id"]),
                "lat": float(pose["lat"]),
                "lon": float(pose["lon"]),
                "gps": pose.get("gps"),
                "n_images": len(images),
                "empty_images": empty,
                "words": [
                    {k: w[k] for k in ("text", "bearing_deg", "confidence", "image")}
                    for w in res.words
                ],
            }
        )
    return out


def solve(m: LandmarkMap, case: dict[str, Any], cfg: SignConfig, gps: bool) -> Estimate:
    """The images pipeline's engine call on cached words (``locate_images``' last lines)."""
    rng = np.random.default_rng([0, case["pose_id"]])
    words = case["words"]
    n = case["n_images"]
    if not words or too_little_text(n - case["empty_images"], n, cfg):
        return Estimate(status="unknown", reason="not enough data")
    fix = case["gps"] if gps else None
    return locate_signs(m, words, rng=rng, config=cfg, gps=fix, n_images=case["n_images"])


def _err(m: LandmarkMap, est: Estimate, case: dict[str, Any]) -> float:
    if not est.located or est.xy is None:
        return float("nan")
    truth = np.asarray(m.frame.xy(case["lat"], case["lon"]), np.float64)
    return float(np.hypot(*(est.xy - truth)))


def run(
    m: LandmarkMap, cases: list[dict[str, Any]], cfg: SignConfig, gps: bool
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Solve every case; the row's figures and the per-pose records."""
    per = []
    cpu = []
    for c in cases:
        c0 = time.process_time()
        est = solve(m, c, cfg, gps)
        cpu.append(time.process_time() - c0)
        per.append(
            {
                "pose_id": c["pose_id"],
                "status": est.status,
                "error_m": _err(m, est, c),
                "radius_m": float(est.radius_m) if est.radius_m is not None else float("nan"),
                "detail": est.detail,
                "est": est,
            }
        )
    e = np.asarray([p["error_m"] for p in per])
    r = np.asarray([p["radius_m"] for p in per])
    st = np.asarray([p["status"] for p in per])
    gps_err = []
    for c in cases:
        if c["gps"]:
            g = np.asarray(m.frame.xy(c["gps"]["lat"], c["gps"]["lon"]))
            t = np.asarray(m.frame.xy(c["lat"], c["lon"]))
            gps_err.append(float(np.hypot(*(g - t))))
    row = {
        "poses": len(cases),
        **answer_summary(e, r, st),
        "gps_mean_error_m": float(np.mean(gps_err)) if gps_err else None,
        "cpu_ms_median": float(np.median(cpu) * 1000),
    }
    return row, per


def diagnose(m: LandmarkMap, case: dict[str, Any], est: Estimate, err: float) -> None:
    """Why a located pose is far off: words, associations, the best mode's support, the
    hypotheses' mass and distance."""
    print(f"    pose {case['pose_id']}: {est.status} err {err:.0f} m radius {est.radius_m:.1f} m")
    words = [(w["text"], round(w["bearing_deg"]), w["image"]) for w in case["words"]]
    print(f"      words: {words}")
    for a in est.associations:
        if a.status == "matched":
            print(f"      {a.text!r} -> {a.name!r} ({a.landmark_id}) p={a.probability:.2f}")
    res = est.result
    if res is None:
        return
    for k, md in enumerate(res.modes):
        lms = [i for i in md.landmarks if i >= 0]
        sep = float(np.hypot(*(md.xy - res.modes[0].xy)))
        truth = np.asarray(m.frame.xy(case["lat"], case["lon"]))
        print(
            f"      mode {k}: p={md.probability:.2f} n={md.n_particles} r={md.radius_m:.1f} "
            f"sep {sep:.0f} m, truth {float(np.hypot(*(md.xy - truth))):.0f} m, "
            f"{len(set(lms))} landmarks {[str(m.names[i]) for i in lms]}"
        )


def diagnose_unlocated(est: Estimate, case: dict[str, Any], visible: list[str]) -> None:
    """Why a pose is not located (or only "ambiguous"): each reading's fate (dropped by a
    filter, no candidate, unexplained, matched) beside the texts the photos showed."""
    print(f"    pose {case['pose_id']}: {est.status} ({est.reason}: {est.detail})")
    print(f"      visible: {visible}")
    for a in est.associations:
        extra = f" -> {a.name!r}" if a.name else ""
        print(f"      {a.text!r} [{a.cleaned!r}] {a.status} ({a.n_candidates} cand){extra}")
    if not est.associations:
        print(f"      words: {[w['text'] for w in case['words']]}")


def _visible(ds_root: Path) -> dict[int, list[str]]:
    """Per pose id: the texts its photos showed (the dataset's truth)."""
    from geosense.eval.datasets import load_signs_dataset

    ds = load_signs_dataset(ds_root)
    return {
        int(p["pose_id"]): sorted({v["text"] for ph in p["photos"] for v in ph.get("visible", [])})
        for p in ds.poses
    }


def world_points_map(m: LandmarkMap, ds_root: Path) -> tuple[LandmarkMap, int]:
    """A copy of ``m`` whose places (not streets) sit where the rendered world of the dataset
    hung their signs; and how many were moved."""
    import dataclasses

    idx = {str(i): k for k, i in enumerate(m.ids)}
    xy = np.array(m.xy, dtype=np.float64, copy=True)
    moved = 0
    for line in (ds_root / "world_signs.jsonl").read_text().splitlines():
        w = json.loads(line)
        k = idx.get(w["landmark_id"])
        if k is not None and not m.is_street[k]:
            xy[k] = m.frame.xy(w["lat"], w["lon"])
            moved += 1
    return dataclasses.replace(m, xy=xy), moved


def _print(label: str, r: dict[str, Any]) -> None:
    def f(v: float | None, spec: str) -> str:
        return "-" if v is None else format(v, spec)

    print(
        f"  {label:34s} mean {f(r['mean_error_m'], '7.1f')} med {f(r['median_error_m'], '5.1f')}"
        f" <=10m {r['within_10m']:4.0%} unk {r['unknown']:4.0%} amb {r['ambiguous']:4.0%} "
        f"in-r {f(r['inside_radius'], '4.0%')} far-ok {r['ok_far_confident']} max "
        f"{f(r['max_error_m'], '6.0f')} demoted {r.get('demoted_good', 0)} | gps "
        f"{f(r['gps_mean_error_m'], '5.1f')} | cpu {r['cpu_ms_median']:.1f} ms",
        flush=True,
    )


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cities", default="munich,helsinki")
    ap.add_argument("--poses", type=int, default=30)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--work", type=Path, default=None, help="datasets and OCR caches")
    ap.add_argument("--diagnose", action="store_true")
    ap.add_argument("--name", default="signs_honest")
    ap.add_argument("--configs", default="", help="comma-separated subset of the configs")
    ap.add_argument("--world-points", action="store_true", help="also solve on the world's points")
    args = ap.parse_args(argv)
    work = args.work or Path(tempfile.mkdtemp(prefix="geosense-honest-"))
    results: dict[str, Any] = {"poses": args.poses, "seed": args.seed, "cities": {}}
    for city in args.cities.split(","):
        m, ds, cases = walk_cases(city, args.poses, args.seed, work)
        print(f"{city}: {len(m)} landmarks, {len(cases)} poses")
        results["cities"][city] = {}
        for gps in (False, True):
            first: list[dict[str, Any]] | None = None
            cfgs = configs()
            if args.configs:
                cfgs = {k: cfgs[k] for k in args.configs.split(",")}
            for name, cfg in cfgs.items():
                label = f"{name}{' + gps' if gps else ''}"
                row, per = run(m, cases, cfg, gps)
                if first is None:
                    first = per
                else:
                    row["demoted_good"] = sum(
                        1
                        for a, b in zip(first, per, strict=True)
                        if a["status"] == "ok" and a["error_m"] <= 20 and b["status"] != "ok"
                    )
                results["cities"][city][label] = row
                _print(label, row)
                if args.world_points:
                    mw, moved = world_points_map(m, ds)
                    wrow, _ = run(mw, cases, cfg, gps)
                    wrow["moved_points"] = moved
                    results["cities"][city][f"{label} [world points]"] = wrow
                    _print(f"{label} [world points]", wrow)
                if args.diagnose:
                    vis = _visible(ds)
                    for c, p in zip(cases, per, strict=True):
                        if np.isfinite(p["error_m"]) and p["error_m"] > 50:
                            diagnose(m, c, p["est"], p["error_m"])
                        elif p["status"] != "ok":
                            diagnose_unlocated(p["est"], c, vis[c["pose_id"]])
    save(args.name, results)
    return results


if __name__ == "__main__":
    main()

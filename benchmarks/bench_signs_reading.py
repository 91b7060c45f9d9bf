"""What the reading loses on simulated image walks: every sign in view, stage by stage.

For every pose of a cached image walk (``bench_signs_honest.walk_cases``: the dataset and the
OCR'd words in ``WORK/CITY-POSES-SEED``) and every map landmark its photos truly showed (the
dataset's ``visible`` lists: sign faces and street plates with a map id), the stage where it
was lost:

* ``not detected``: no reading of that photo falls inside the sign's box (the reading's
  bearing turned back into a column with the photo's measured heading, +- ``--slack-px``);
* ``misread``: a reading falls in the box but shares no normalized word with the painted text,
  as read or after the word clean-up (spell correction, look-alike letters);
* ``partly read``: it shares some words but not all (still useful: association matches words);
* ``refused``: the pose was refused before the engine (text in fewer than half its photos);
* ``filtered``: the reading was dropped by the word filters (its association's status);
* ``no candidate`` / ``unexplained``: it survived but found no candidate, or the answer's best
  mode did not use it;
* ``mis-associated``: the best mode matched it to another landmark;
* ``matched``: matched to its own landmark.

Each landmark is filed under the band of its widest view (box width per painted character,
px) and whether that photo had motion blur; a legible sign (>= 4 px per character) counts as
read when it got past ``misread``.

Per pose the *first* stage at which fewer than two of its landmarks survive is the pose's cause
(a fix needs two signs): ``too few in view`` when fewer than two were ever visible. A pose
with two or more correctly matched landmarks that is still "unknown" or > ``--far-m`` off is
``mis-associated`` when its best mode matched any reading to a wrong landmark, else
``position``. The table counts causes over the poses that are "unknown" or > ``--far-m`` off
(the default config, no GPS) and the landmark fates over every pose.

``--ocr-probe N`` instead re-reads the photos of the first ``N`` poses of each walk with every
``--spotting`` profile (``NAME:k=v,...`` settings of :class:`SpottingConfig`; ``tiles=G`` adds
a detection pass on ``G x G`` overlapping tiles, each enlarged to ``det_limit_side_px``) and
counts, per legibility band (the sign's box width per painted character), the map signs in
view that one of the photo's lines reads (a shared normalized word, line centre in the box),
with the median CPU seconds per photo.

Run: ``.venv/bin/python benchmarks/bench_signs_reading.py --work DIR --walks
vancouver-30-5,moscow-30-6 [--configs default] [--per-pose] [--ocr-probe 5 --spotting
'default:' --spotting 'x2048:det_extra_sides_px=[2048]']``; writes
``benchmarks/results/signs_reading.json`` (or ``--name``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import save
from bench_signs_honest import _err, configs, solve, walk_cases
from bench_signs_sweep import parse_spec

from geosense.maps import LandmarkMap
from geosense.signs.config import SignConfig
from geosense.signs.results import Estimate
from geosense.text import normalize_text

STAGES = (
    "not detected",
    "misread",
    "refused",
    "filtered",
    "no candidate",
    "unexplained",
    "mis-associated",
    "matched",
)
"""Landmark fates, upstream first (``partly read`` counts as read)."""

BANDS = ("<2", "2-4", "4-6", ">=6")
"""Legibility bands: a sign's box width in the photo per painted character, pixels."""


CAUSES = ("too few in view", *STAGES[:-2], "mis-associated", "position")


def column_px(bearing_deg: float, heading_deg: float, width: int, hfov_deg: float) -> float:
    """Image column (px) where a bearing (degrees) falls in a photo with ``heading_deg`` and
    horizontal field of view ``hfov_deg`` (pinhole, centred principal point; the inverse of
    :func:`geosense.spotting.camera.bearing`)."""
    f = (width / 2) / math.tan(math.radians(hfov_deg) / 2)
    d = (bearing_deg - heading_deg + 180.0) % 360.0 - 180.0
    if abs(d) >= 89.0:
        return float("nan")
    return width / 2 + f * math.tan(math.radians(d))


def _tokens(text: str) -> set[str]:
    return set(normalize_text(text).split())


def landmark_fates(
    m: LandmarkMap,
    pose: dict[str, Any],
    case: dict[str, Any],
    est: Estimate,
    slack_px: float = 6.0,
) -> dict[str, dict[str, Any]]:
    """Per map landmark id truly in view of the pose: its best fate over the pose's photos
    (the most downstream stage any of its readings reached) and the readings found in its box.
    """
    ids = {str(i) for i in m.ids}
    by_text_bearing = {(a.text, round(a.bearing_deg, 6)): a for a in est.associations}
    out: dict[str, dict[str, Any]] = {}
    for k, ph in enumerate(pose["photos"]):
        words = [w for w in case["words"] if w["image"] == k]
        for v in ph.get("visible", []):
            lid = v.get("landmark_id")
            if lid is None or lid not in ids:
                continue
            x0, _, x1, _ = v["box"]
            truth = _tokens(v["text"])
            fate, read = "not detected", []
            for w in words:
                u = column_px(w["bearing_deg"], ph["heading_deg"], ph["width"], ph["hfov_deg"])
                if not (x0 - slack_px <= u <= x1 + slack_px):
                    continue
                read.append(w["text"])
                f = "misread"
                a = by_text_bearing.get((w["text"], round(w["bearing_deg"], 6)))
                cleaned = set(a.cleaned.split()) if a is not None else set()
                if (_tokens(w["text"]) | cleaned) & truth:
                    if a is None and est.reason == "not enough data":
                        f = "refused"  # text in fewer than half the photos: never solved
                    elif a is None:
                        f = "filtered"  # not among the associations: never reached the engine
                    elif a.status == "matched":
                        f = "matched" if a.landmark_id == lid else "mis-associated"
                    elif a.status in ("no candidate", "unexplained"):
                        f = a.status
                    else:
                        f = "filtered"
                if STAGES.index(f) > STAGES.index(fate):
                    fate = f
            prev = out.get(lid)
            width = (x1 - x0) / max(1, len(v["text"]))
            blurred = float(ph.get("photometric", {}).get("motion_blur_px", 0.0)) > 0
            if prev is None or STAGES.index(fate) > STAGES.index(prev["fate"]):
                wider = prev is None or width > prev["px_per_char"]
                out[lid] = {
                    "text": v["text"],
                    "kind": v["kind"],
                    "letter_px": v.get("letter_px"),
                    "px_per_char": width if wider else prev["px_per_char"],
                    "blurred": blurred if wider else prev["blurred"],
                    "distance_m": v.get("distance_m"),
                    "fate": fate,
                    "read": read,
                }
            elif width > prev["px_per_char"]:
                prev["px_per_char"], prev["blurred"] = width, blurred
    return out


def pose_cause(fates: dict[str, dict[str, Any]], est: Estimate) -> str:
    """The first stage at which fewer than two of the pose's landmarks survive (see the
    module docstring)."""
    if len(fates) < 2:
        return "too few in view"
    alive = len(fates)
    for stage in STAGES[:-2]:
        alive -= sum(1 for f in fates.values() if f["fate"] == stage)
        if alive < 2:
            return stage
    wrong = any(
        a.status == "matched" and a.landmark_id not in fates for a in est.associations
    ) or any(f["fate"] == "mis-associated" for f in fates.values())
    if sum(1 for f in fates.values() if f["fate"] == "matched") < 2:
        return "mis-associated"
    return "mis-associated" if wrong else "position"


def config_named(spec: str) -> SignConfig:
    """A configuration of ``bench_signs_honest.configs()`` by name, or ``"NAME:k=v,k=v"``
    (settings on the default, as ``bench_signs_sweep.parse_spec`` reads them)."""
    if ":" not in spec:
        return configs()[spec]
    return SignConfig().replace(**parse_spec(spec)[1])


def walk_losses(
    work: Path, walk: str, cfg_name: str, far_m: float, per_pose: bool
) -> dict[str, Any]:
    """The fates and causes of one cached walk ``CITY-POSES-SEED`` under one configuration."""
    city, poses, seed = walk.split("-")
    m, ds, cases = walk_cases(city, int(poses), int(seed), work)
    truth = {
        int(p["pose_id"]): p for p in map(json.loads, (ds / "poses.jsonl").read_text().splitlines())
    }
    cfg = config_named(cfg_name)
    fates_all: Counter[str] = Counter()
    causes: Counter[str] = Counter()
    by_px: dict[str, Counter[str]] = {}
    legible: Counter[str] = Counter()
    legible_read: Counter[str] = Counter()
    rows = []
    for c in cases:
        est = solve(m, c, cfg, gps=False)
        err = _err(m, est, c)
        fates = landmark_fates(m, truth[c["pose_id"]], c, est)
        for f in fates.values():
            fates_all[f["fate"]] += 1
            band = BANDS[int(np.searchsorted([2.0, 4.0, 6.0], f["px_per_char"], side="right"))]
            by_px.setdefault(band, Counter())[f["fate"]] += 1
            if f["px_per_char"] >= 4.0:  # legible: read (at least as far as the filters)?
                key = "blurred" if f["blurred"] else "sharp"
                legible[key] += 1
                legible_read[key] += STAGES.index(f["fate"]) > STAGES.index("misread")
        bad = est.status == "unknown" or (math.isfinite(err) and err > far_m)
        cause = pose_cause(fates, est) if bad else None
        if cause:
            causes[cause] += 1
        rows.append(
            {
                "pose_id": c["pose_id"],
                "status": est.status,
                "error_m": err,
                "cause": cause,
                "landmarks": fates,
            }
        )
        if per_pose and bad:
            print(f"  pose {c['pose_id']}: {est.status} err {err:.1f} -> {cause}")
            for f in sorted(fates.values(), key=lambda f: STAGES.index(f["fate"])):
                print(
                    f"      {f['fate']:15s} {f['kind']:5s} {f['letter_px']:5.1f}px "
                    f"{f['distance_m']:5.0f}m {f['text']!r} read {f['read']}"
                )
            others = [
                (a.text, a.status, a.name)
                for a in est.associations
                if a.status == "matched" and a.landmark_id not in fates
            ]
            if others:
                print(f"      matched to landmarks not in view: {others}")
    e = np.asarray([r["error_m"] for r in rows])
    ok = np.isfinite(e)
    return {
        "walk": walk,
        "config": cfg_name,
        "poses": len(rows),
        "mean_error_m": float(np.mean(e[ok])) if ok.any() else None,
        "median_error_m": float(np.median(e[ok])) if ok.any() else None,
        "unknown": sum(1 for r in rows if r["status"] == "unknown"),
        "far": int(np.sum(e[ok] > far_m)),
        "causes": dict(causes),
        "fates": dict(fates_all),
        "fates_by_px_per_char": {k: dict(v) for k, v in by_px.items()},
        "legible_read": {k: [legible_read[k], legible[k]] for k in ("sharp", "blurred")},
        "per_pose": [{k: r[k] for k in ("pose_id", "status", "error_m", "cause")} for r in rows],
    }


def _band(box: list[float], text: str) -> str:
    w = (box[2] - box[0]) / max(1, len(text))
    return BANDS[int(np.searchsorted([2.0, 4.0, 6.0], w, side="right"))]


def tiled_lines(rgb: Any, engine: Any, grid: int, side_px: int, overlap: float = 0.15) -> list:
    """Lines read on ``grid x grid`` tiles of ``rgb`` (overlapping by ``overlap``), each
    enlarged so its longer side is ``side_px``; quads in ``rgb``'s pixels."""
    import dataclasses

    from geosense.spotting.pipeline import _resize

    h, w = rgb.shape[:2]
    tw, th = w / (grid - (grid - 1) * overlap), h / (grid - (grid - 1) * overlap)
    out = []
    for i in range(grid):
        for j in range(grid):
            x0, y0 = round(i * tw * (1 - overlap)), round(j * th * (1 - overlap))
            crop = np.ascontiguousarray(
                rgb[y0 : min(h, round(y0 + th)), x0 : min(w, round(x0 + tw))]
            )
            sc = side_px / max(crop.shape[:2])
            off = np.array([x0, y0], np.float64)
            for ln in engine.read_lines(_resize(crop, sc)):
                ln = ln.scaled(sc)
                pieces = tuple((t, c, q + off) for t, c, q in ln.pieces)
                out.append(dataclasses.replace(ln, quad=ln.quad + off, pieces=pieces))
    return out


def ocr_probe(work: Path, walks: list[str], n_poses: int, spec: str) -> dict[str, Any]:
    """Per legibility band, the map signs in view of the first ``n_poses`` poses' photos that
    the spotting profile ``spec`` reads, and its median CPU seconds per photo."""
    import time

    from geosense.spotting import SpottingConfig
    from geosense.spotting.assembly import assemble, clean_text, merge_lines
    from geosense.spotting.camera import camera_view
    from geosense.spotting.engines import get_engine
    from geosense.spotting.images import load_image
    from geosense.spotting.pipeline import detect_lines

    name, settings = parse_spec(spec)
    tiles = int(settings.pop("tiles", 0))
    if "det_extra_sides_px" in settings:
        settings["det_extra_sides_px"] = tuple(settings["det_extra_sides_px"])
    cfg = SpottingConfig(**settings)
    eng = get_engine(cfg)
    read: Counter[str] = Counter()
    seen: Counter[str] = Counter()
    cpu = []
    for walk in walks:
        ds = work / walk / "ds"
        poses = [json.loads(x) for x in (ds / "poses.jsonl").read_text().splitlines()]
        for p in poses[:n_poses]:
            for ph in p["photos"]:
                img = load_image(ds / ph["image"])
                c0 = time.process_time()
                raw = detect_lines(img.rgb, eng, cfg)
                if tiles:
                    extra = tiled_lines(img.rgb, eng, tiles, cfg.det_limit_side_px)
                    raw = merge_lines([raw, [ln for ln in extra if clean_text(ln.text)]])
                cpu.append(time.process_time() - c0)
                view = camera_view(img.width, img.height, img.exif, heading_deg=0.0, hfov_deg=65)
                _, lines = assemble(
                    raw,
                    width=img.width,
                    height=img.height,
                    view=view,
                    min_confidence=cfg.min_confidence,
                )
                for v in ph["visible"]:
                    if v["landmark_id"] is None:
                        continue
                    band = _band(v["box"], v["text"])
                    seen[band] += 1
                    x0, y0, x1, y1 = v["box"]
                    truth = _tokens(v["text"])
                    read[band] += any(
                        x0 - 6 <= (ln.box[0] + ln.box[2]) / 2 <= x1 + 6
                        and y0 - 6 <= (ln.box[1] + ln.box[3]) / 2 <= y1 + 6
                        and _tokens(ln.text) & truth
                        for ln in lines
                    )
    out = {
        "profile": name,
        "settings": spec,
        "photos": len(cpu),
        "read": {b: read[b] for b in BANDS},
        "in_view": {b: seen[b] for b in BANDS},
        "cpu_s_median": float(np.median(cpu)),
    }
    print(
        f"  {name:12s} read "
        + ", ".join(f"{b} px/char {read[b]}/{seen[b]}" for b in BANDS)
        + f" | all {sum(read.values())}/{sum(seen.values())} | cpu {out['cpu_s_median']:.2f} s",
        flush=True,
    )
    return out


def _print(r: dict[str, Any]) -> None:
    n = sum(r["fates"].values())
    print(
        f"{r['walk']} [{r['config']}]: mean {r['mean_error_m']:.1f} med "
        f"{r['median_error_m']:.1f} unknown {r['unknown']}/{r['poses']} far {r['far']}"
    )
    print("  causes of the bad poses: " + ", ".join(f"{k} {v}" for k, v in r["causes"].items()))
    print(f"  {n} landmarks in view: " + ", ".join(f"{s} {r['fates'].get(s, 0)}" for s in STAGES))
    lr = r["legible_read"]
    print(
        "  signs >= 4 px/char read: "
        + ", ".join(f"{k} photos {lr[k][0]}/{lr[k][1]}" for k in ("sharp", "blurred"))
    )
    for band in BANDS:
        c = r["fates_by_px_per_char"].get(band, {})
        print(f"    {band:3s} px/char " + ", ".join(f"{s} {c.get(s, 0)}" for s in STAGES))


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--work", type=Path, required=True, help="cached walks (a copy)")
    ap.add_argument("--walks", default="vancouver-30-5,vancouver-30-6,moscow-30-5,moscow-30-6")
    ap.add_argument(
        "--configs", default="default", help="names of bench_signs_honest's configs or NAME:k=v"
    )
    ap.add_argument("--far-m", type=float, default=10.0)
    ap.add_argument("--per-pose", action="store_true")
    ap.add_argument("--name", default="signs_reading")
    ap.add_argument("--ocr-probe", type=int, default=0, help="re-read N poses' photos per walk")
    ap.add_argument("--spotting", action="append", default=[], help="NAME:k=v (--ocr-probe)")
    args = ap.parse_args(argv)
    if args.ocr_probe:
        walks = args.walks.split(",")
        print(f"OCR probe: first {args.ocr_probe} poses of {walks}")
        probe = [ocr_probe(args.work, walks, args.ocr_probe, sp) for sp in args.spotting]
        save(args.name, {"walks": walks, "poses_per_walk": args.ocr_probe, "profiles": probe})
        return {"profiles": probe}
    out: dict[str, Any] = {"far_m": args.far_m, "walks": []}
    for walk in args.walks.split(","):
        for cfg in args.configs.split(";"):
            r = walk_losses(args.work, walk, cfg, args.far_m, args.per_pose)
            _print(r)
            out["walks"].append(r)
    save(args.name, out)
    return out


if __name__ == "__main__":
    main()

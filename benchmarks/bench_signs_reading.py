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

Per pose the *first* stage at which fewer than two of its landmarks survive is the pose's cause
(a fix needs two signs): ``too few in view`` when fewer than two were ever visible. A pose
with two or more correctly matched landmarks that is still "unknown" or > ``--far-m`` off is
``mis-associated`` when its best mode matched any reading to a wrong landmark, else
``position``. The table counts causes over the poses that are "unknown" or > ``--far-m`` off
(the default config, no GPS) and the landmark fates over every pose.

Run: ``.venv/bin/python benchmarks/bench_signs_reading.py --work DIR --walks
vancouver-30-5,moscow-30-6 [--configs default] [--per-pose]``; writes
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
            if prev is None or STAGES.index(fate) > STAGES.index(prev["fate"]):
                out[lid] = {
                    "text": v["text"],
                    "kind": v["kind"],
                    "letter_px": v.get("letter_px"),
                    "distance_m": v.get("distance_m"),
                    "fate": fate,
                    "read": read,
                }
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
    rows = []
    for c in cases:
        est = solve(m, c, cfg, gps=False)
        err = _err(m, est, c)
        fates = landmark_fates(m, truth[c["pose_id"]], c, est)
        for f in fates.values():
            fates_all[f["fate"]] += 1
            px = f["letter_px"] or 0
            band = "<6 px" if px < 6 else "6-9 px" if px < 9 else ">=9 px"
            by_px.setdefault(band, Counter())[f["fate"]] += 1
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
        "fates_by_letter_px": {k: dict(v) for k, v in by_px.items()},
        "per_pose": [{k: r[k] for k in ("pose_id", "status", "error_m", "cause")} for r in rows],
    }


def _print(r: dict[str, Any]) -> None:
    n = sum(r["fates"].values())
    print(
        f"{r['walk']} [{r['config']}]: mean {r['mean_error_m']:.1f} med "
        f"{r['median_error_m']:.1f} unknown {r['unknown']}/{r['poses']} far {r['far']}"
    )
    print("  causes of the bad poses: " + ", ".join(f"{k} {v}" for k, v in r["causes"].items()))
    print(f"  {n} landmarks in view: " + ", ".join(f"{s} {r['fates'].get(s, 0)}" for s in STAGES))
    for band in ("<6 px", "6-9 px", ">=9 px"):
        c = r["fates_by_letter_px"].get(band, {})
        print(f"    {band:7s} " + ", ".join(f"{s} {c.get(s, 0)}" for s in STAGES))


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
    args = ap.parse_args(argv)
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

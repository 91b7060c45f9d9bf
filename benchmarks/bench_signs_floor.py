"""The independent protocol's information floor: the localizer given the TRUE associations.

Issue 14's target for the independent protocol (mean <= 5 m, >= 90 % within 10 m) is only
reachable if the protocol's observations carry that much information. Here every sighting
keeps exactly one candidate, its true landmark (the one with the sighting's OSM id; for a
street, the street-sign landmark of that name whose span (:mod:`geosense.signs.spans`) is
nearest to the read point), so no association can fail. Rows:

* ``read points``: the landmark placed at the protocol's actual read point (truth +
  distance along the true bearing: the node, the nearest point of an area's outline, the
  nearest point of the street), reading range 40 m (the protocol's own limit), the default
  point likelihood: the floor if the localizer knew where each sign was read (8 deg compass
  noise, 2-3 signs within 40 m). It does not: an area or a street is read at its point
  nearest to the walker, which moves with the walker; a SPEC modelling that rule on the map
  (``outline_nearest_share=1``, ...) is the fairer floor (``docs/signs.md``).
* ``map points``: the map's point of the true landmark, with the map's reading ranges (the
  default config, no veto: the candidate is given) and with 40 m.
* ``geometry``, ``geometry + all + street prior``: the map's outlines
  (``visibility="geometry"``) with the true candidates only.

Poses whose true landmarks leave fewer than 2 observations count as unknown. Also per
landmark class (:mod:`geosense.signs.outlines` source; a host building split at
``--small-m2``): how many true associations obey the map's facing rule (view angle within
``view_limit_deg + 2 compass sigmas``), the closed-form ML facing weight (``(s - L/180) / (1 -
L/180)``, ``s`` that share) and the median distance from the map point to the read point.

Run: ``.venv/bin/python benchmarks/bench_signs_floor.py [--cities vancouver,moscow] [--poses
80] [--seed 101] [--name signs_floor] [SPEC ...]`` (``NAME:key=value,...`` as
``bench_signs_sweep.py``: more true-association rows); writes
``benchmarks/results/NAME.json``.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import answer_summary, independent_poses, save, shared_data, true_landmarks
from bench_signs_protocols import CITIES, HELD_OUT
from bench_signs_sweep import parse_spec

from geosense.geo import angle_diff_deg
from geosense.maps import LandmarkMap
from geosense.osm.build import build_map
from geosense.signs.association import Observation
from geosense.signs.config import SignConfig
from geosense.signs.locate import _filter
from geosense.signs.outlines import HOST, NONE, OWN, STREET, outlines_for_map
from geosense.signs.particles import estimate_pose
from geosense.signs.sight import Sight, SightView
from geosense.signs.spans import spans_for_map
from geosense.signs.words import CleanReading, Reading

READ_RANGE_M = 40.0
"""The independent protocol's ``max_distance_m``."""


def _obs(text: str, bearing: float, k: int) -> Observation:
    r = Reading(text, bearing)
    return Observation(CleanReading(r, (text,)), bearing, np.array([k]), np.array([1.0]))


def _span_distance(spans: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``(K,)`` distance (m) from point ``p`` ``(2,)`` to spans ``(K, 2, 2)`` (a place's span
    is its point)."""
    a, ab = spans[:, 0], spans[:, 1] - spans[:, 0]
    t = np.clip(((p - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0.0, 1.0)
    return np.hypot(*(a + t[:, None] * ab - p).T)


def sightings(m: LandmarkMap, osm: Path, poses: int, seed: int) -> list[dict[str, Any]]:
    """Per pose: truth ``xy`` (map frame, m) and its sightings (text, noisy bearing, true
    landmark index or -1, read point ``(2,)`` m)."""
    spans = spans_for_map(m)
    candidates = true_landmarks(m)
    out = []
    for xy, r in independent_poses(m, osm, poses, seed):
        seen = []
        for ph in r["photos"]:
            v = ph["visible"][0]
            idx = candidates(v)
            b = math.radians(float(v["true_bearing_deg"]))
            read = xy + float(v["distance_m"]) * np.array([math.sin(b), math.cos(b)])
            j = -1
            if idx:
                ia = np.asarray(idx)
                j = int(ia[np.argmin(_span_distance(spans[ia], read))])
            seen.append(
                {"text": v["text"], "bearing": float(ph["heading_deg"]), "lm": j, "read": read}
            )
        out.append({"xy": xy, "seen": seen})
    return out


def _summary(errs: list[float]) -> dict[str, Any]:
    e = np.asarray(errs, np.float64)
    st = np.where(np.isfinite(e), "ok", "unknown")
    s = answer_summary(e, np.full(len(e), np.inf), st)
    return {k: s[k] for k in ("mean_error_m", "median_error_m", "within_10m", "unknown")} | {
        "max_error_m": s["max_error_m"],
        "poses": len(e),
    }


def floors(
    m: LandmarkMap, cases: list[dict[str, Any]], extra: dict[str, SignConfig] | None = None
) -> dict[str, Any]:
    """The rows of the module docstring over ``cases``, plus one per ``extra`` config (the
    filter of :mod:`geosense.signs.locate` with the true candidates only)."""
    cfg = SignConfig()
    full = Sight.for_map(m, cfg.sight_cell_m)
    sight = SightView(full, check_views=False) if full is not None else None
    rows: dict[str, list[float]] = defaultdict(list)
    geo = SignConfig(visibility="geometry")
    geo_all = SignConfig(visibility="geometry", weighting="all", street_prior=True)
    models = {"geometry": geo, "geo+all+sp": geo_all, **(extra or {})}
    for i, c in enumerate(cases):
        known = [s for s in c["seen"] if s["lm"] >= 0]
        if len(known) < 2:
            for k in ("read points", "map points", "map points, 40 m", *models):
                rows[k].append(math.nan)
            continue

        def err(xy: np.ndarray, truth: np.ndarray = c["xy"]) -> float:
            return float(np.hypot(*(np.asarray(xy) - truth)))

        # (b) the protocol's read points, range 40 m
        pts = np.stack([s["read"] for s in known])
        obs = [_obs(s["text"], s["bearing"], k) for k, s in enumerate(known)]
        res = estimate_pose(
            obs,
            pts,
            np.full(len(known), READ_RANGE_M),
            np.random.default_rng(10_000 + i),
            cfg,
            sight=sight,
        )
        rows["read points"].append(err(res.xy))
        # (a) the map's points of the true landmarks
        mobs = [_obs(s["text"], s["bearing"], s["lm"]) for s in known]
        for label, rng_m in (
            ("map points", np.asarray(m.range_m, np.float64)),
            ("map points, 40 m", np.full(len(m), READ_RANGE_M)),
        ):
            res = estimate_pose(
                mobs, m.xy, rng_m, np.random.default_rng(10_000 + i), cfg, sight=sight
            )
            rows[label].append(err(res.xy))
        for label, g in models.items():
            res = _filter(m, mobs, np.random.default_rng(10_000 + i), g, None, None)
            rows[label].append(err(res.xy))
    return {k: _summary(v) for k, v in rows.items()}


def classes(m: LandmarkMap, cases: list[dict[str, Any]], small_m2: float) -> dict[str, Any]:
    """Per landmark class: pairs, share obeying the facing rule, ML facing weight, median
    distance map point -> read point (m)."""
    cfg = SignConfig()
    limit = min(180.0, cfg.view_limit_deg + cfg.view_noise_sigmas * cfg.compass_sigma_deg)
    ol = outlines_for_map(m)
    v = ol.vertices
    area = 0.5 * np.abs(
        (v[:, :, 0] * np.roll(v[:, :, 1], -1, axis=1)).sum(1)
        - (np.roll(v[:, :, 0], -1, axis=1) * v[:, :, 1]).sum(1)
    )
    names = {OWN: "own outline", STREET: "street", NONE: "free point"}
    acc: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for c in cases:
        for s in c["seen"]:
            j = s["lm"]
            if j < 0:
                continue
            src = int(ol.source[j])
            if src == HOST:
                name = "host, small" if area[j] <= small_m2 else "host, large"
            else:
                name = names[src]
            f = float(m.facing_deg[j])
            view = abs(float(angle_diff_deg(f, s["bearing"] + 180.0))) if math.isfinite(f) else 0.0
            acc[name].append((view, float(np.hypot(*(m.xy[j] - s["read"])))))
    out = {}
    frac = limit / 180.0
    for name, vals in sorted(acc.items()):
        a = np.asarray(vals)
        share = float(np.mean(a[:, 0] <= limit))
        out[name] = {
            "pairs": len(a),
            "share_facing": share,
            "facing_weight": max(0.0, (share - frac) / (1.0 - frac)),
            "median_point_to_read_m": float(np.median(a[:, 1])),
        }
    return {"limit_deg": limit, "small_m2": small_m2, "classes": out}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--poses", type=int, default=80)
    ap.add_argument("--seed", type=int, default=101)
    ap.add_argument("--cities", default="vancouver,moscow")
    ap.add_argument("--small-m2", type=float, default=400.0, help="small host footprint, m^2")
    ap.add_argument("--name", default="signs_floor", help="results/NAME.json")
    ap.add_argument(
        "specs", nargs="*", help="more rows, NAME:key=value,... (bench_signs_sweep's specs)"
    )
    args = ap.parse_args(argv)
    files = {**CITIES, **HELD_OUT}
    extra = {n: SignConfig().replace(**kv) for n, kv in map(parse_spec, args.specs)}
    results: dict[str, Any] = {
        "poses": args.poses,
        "seed": args.seed,
        "specs": {n: c.to_dict() for n, c in extra.items()},
        "cities": {},
    }
    for city in args.cities.split(","):
        osm = shared_data() / "osm" / files[city]
        m = build_map(osm)
        cases = sightings(m, osm, args.poses, args.seed)
        fl = floors(m, cases, extra)
        cl = classes(m, cases, args.small_m2)
        results["cities"][city] = {"floors": fl, "facing_by_class": cl}
        print(f"{city}: {args.poses} poses, seed {args.seed}, true associations only")
        for k, r in fl.items():
            print(
                f"  {k[:24]:24s} mean {r['mean_error_m']:6.2f} med {r['median_error_m']:5.2f} "
                f"<=10m {r['within_10m']:4.0%} unk {r['unknown']:4.0%} max {r['max_error_m']:6.1f}"
            )
        for k, r in cl["classes"].items():
            print(
                f"  class {k:12s} pairs {r['pairs']:4d} facing {r['share_facing']:4.0%} "
                f"weight {r['facing_weight']:.2f} point->read {r['median_point_to_read_m']:5.1f} m"
            )
    save(args.name, results)
    return results


if __name__ == "__main__":
    main()

"""Tracking across poses (``signs track``) against single-pose localization on the same poses.

Simulated walks (``simulate signs --walk-steps K``: stops 6-12 m apart along the streets,
pedometer and compass odometry with the simulator's drift, the world with map errors) on the
Munich Altstadt and Helsinki maps built from ``../shared/data/osm``. Every stop's observations
are its ground-truth texts with compass-noisy bearings (what ``eval signs --mode text`` reads).
For each stop: ``locate_signs`` on the stop's observation set alone (the single-pose engine,
default config) and ``track_signs`` on the whole walk (default :class:`TrackConfig`), both with
the stop's phone GPS fix as a prior (the commands' defaults) and both without it
(``use_gps=False``); the tracker's forward-only estimates (``Track.filtered``) are reported
too. Reported per map and setting, side by side: mean / median error of the located poses, the
share of poses located, the errors on the poses both located, and the share of located poses
whose truth lies inside ``radius_m``.

Also per method: the confident far-off answers (``ok_far_confident``: "ok", > 50 m from the
truth, radius < 50 m; target 0) and the share of "ambiguous" poses.

Run: ``.venv/bin/python benchmarks/bench_track.py [--walks N] [--steps K] [--seed S]
[--set KEY=VALUE ...] [--sign-set KEY=VALUE ...]``; writes
``benchmarks/results/track.json`` (``--name``).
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
from _common import save, shared_data

from geosense.maps import LandmarkMap
from geosense.osm.build import build_map
from geosense.signs.config import SignConfig
from geosense.signs.locate import locate_signs
from geosense.signs.track import TrackConfig, track_signs
from geosense.signs.walk_file import load_walk
from geosense.sim.scenarios import SignWalkConfig, simulate_signs
from geosense.sim.walks import WalkConfig

CITIES = {"munich": "munich_altstadt.osm.pbf", "helsinki": "helsinki.osm.pbf"}


def _stats(
    err: list[float], n: int, radius: list[float] | None = None, status: list[str] | None = None
) -> dict[str, Any]:
    """Errors of the located ("ok") poses (NaN: not located) over ``n`` poses; with
    ``radius`` and ``status``: the confident far-off answers ("ok", > 50 m off, radius < 50 m)
    and the share of "ambiguous" poses."""
    e = np.asarray([v for v in err if np.isfinite(v)])
    extra: dict[str, Any] = {}
    if radius is not None:
        ea, ra = np.asarray(err, float), np.asarray(radius, float)
        ok = np.isfinite(ea)
        extra["ok_far_confident"] = int(np.sum(ok & (ea > 50) & (ra < 50)))
    if status is not None:
        extra["ambiguous_share"] = sum(s == "ambiguous" for s in status) / n if n else 0.0
    return {
        **extra,
        "n_poses": n,
        "n_located": len(e),
        "located_share": len(e) / n if n else 0.0,
        "mean_m": float(e.mean()) if len(e) else None,
        "median_m": float(np.median(e)) if len(e) else None,
        "p90_m": float(np.quantile(e, 0.9)) if len(e) else None,
        "within_10m_share_of_all": float((e <= 10).sum() / n) if n else 0.0,
    }


def _inside(err: list[float], radius: list[float]) -> float | None:
    pairs = [(e, r) for e, r in zip(err, radius, strict=True) if np.isfinite(e)]
    return sum(e <= r for e, r in pairs) / len(pairs) if pairs else None


def run_city(
    name: str,
    osm: Path,
    walks: int,
    steps: int,
    seed: int,
    work: Path,
    overrides: dict[str, Any] | None = None,
    sign_overrides: dict[str, Any] | None = None,
) -> dict:
    m_dir = work / f"{name}-map"
    build_map(osm).save(m_dir)
    m = LandmarkMap.load(m_dir)
    ds = work / f"{name}-walks"
    cfg = SignWalkConfig(width=640, height=480, walk=WalkConfig(steps=steps))
    t0 = time.perf_counter()
    simulate_signs(m, ds, poses=walks * steps, seed=seed, config=cfg, progress=False)
    sim_s = time.perf_counter() - t0
    truth = {}
    for line in (ds / "poses.jsonl").read_text().splitlines():
        r = json.loads(line)
        truth[r["pose_id"]] = np.array([r["x_m"], r["y_m"]])
    out: dict[str, Any] = {"walks": walks, "steps": steps, "seed": seed, "simulate_s": sim_s}
    for use_gps in (True, False):
        single_e, single_r, track_e, track_r, fwd_e, fwd_r = [], [], [], [], [], []
        single_s, track_s, fwd_s = [], [], []
        one_sign = {"single": 0, "track": 0, "n": 0}
        t_single = t_track = 0.0
        scfg = SignConfig(use_gps=use_gps).replace(**(sign_overrides or {}))
        tcfg = TrackConfig(use_gps=use_gps, sign=scfg).replace(**(overrides or {}))
        for wf in sorted((ds / "walks").glob("walk_*.json")):
            walk = load_walk(wf)
            t0 = time.process_time()
            tr = track_signs(walk, m, tcfg, np.random.default_rng([seed, walk.walk_id or 0]))
            t_track += time.process_time() - t0
            for step, tp, fp in zip(walk.steps, tr.poses, tr.filtered, strict=True):
                xy = truth[step.pose_id]
                t0 = time.process_time()
                if step.observations.readings:
                    est = locate_signs(
                        m, step.observations, rng=np.random.default_rng([seed, 7, step.pose_id]),
                        config=scfg,
                    )  # fmt: skip
                    e1 = float(np.hypot(*(est.xy - xy))) if est.ok else np.nan
                    r1 = float(est.radius_m) if est.ok else np.nan
                    single_s.append(est.status)
                else:
                    e1 = r1 = np.nan
                    single_s.append("unknown")
                t_single += time.process_time() - t0
                e2 = float(np.hypot(*(tp.xy - xy))) if tp.ok else np.nan
                r2 = float(tp.radius_m) if tp.ok else np.nan
                fwd_e.append(float(np.hypot(*(fp.xy - xy))) if fp.ok else np.nan)
                fwd_r.append(float(fp.radius_m) if fp.ok else np.nan)
                track_s.append(tp.status)
                fwd_s.append(fp.status)
                single_e.append(e1)
                single_r.append(r1)
                track_e.append(e2)
                track_r.append(r2)
                if tp.n_matched == 1:
                    one_sign["n"] += 1
                    one_sign["single"] += int(np.isfinite(e1))
                    one_sign["track"] += int(np.isfinite(e2))
        n = len(single_e)
        both = [i for i in range(n) if np.isfinite(single_e[i]) and np.isfinite(track_e[i])]
        res = {
            "single": _stats(single_e, n, single_r, single_s),
            "track": _stats(track_e, n, track_r, track_s),
            "track_forward_only": _stats(fwd_e, n, fwd_r, fwd_s),
            "both_located": {
                "n": len(both),
                "single_mean_m": float(np.mean([single_e[i] for i in both])) if both else None,
                "track_mean_m": float(np.mean([track_e[i] for i in both])) if both else None,
                "single_median_m": float(np.median([single_e[i] for i in both])) if both else None,
                "track_median_m": float(np.median([track_e[i] for i in both])) if both else None,
            },
            "truth_inside_radius": {
                "single": _inside(single_e, single_r),
                "track": _inside(track_e, track_r),
                "track_forward_only": _inside(fwd_e, fwd_r),
            },
            "poses_with_one_matched_sign": one_sign,
            "cpu_s": {"single_all_poses": t_single, "track_all_walks": t_track},
        }
        s, t = res["single"], res["track"]
        if s["mean_m"] and t["mean_m"]:
            res["mean_error_reduction"] = 1.0 - t["mean_m"] / s["mean_m"]
        out["gps" if use_gps else "no_gps"] = res
    return out


def _print(name: str, r: dict) -> None:
    for key in ("gps", "no_gps"):
        x = r[key]
        s, t, b = x["single"], x["track"], x["both_located"]

        def f(v: float | None) -> str:
            return "-" if v is None else f"{v:.1f}"

        print(
            f"{name:9s} {key:6s} single: mean {f(s['mean_m'])} median {f(s['median_m'])} "
            f"located {s['located_share']:.0%} | track: mean {f(t['mean_m'])} median "
            f"{f(t['median_m'])} located {t['located_share']:.0%} | both ({b['n']}): "
            f"{f(b['single_mean_m'])} vs {f(b['track_mean_m'])} | forward-only: mean "
            f"{f(x['track_forward_only']['mean_m'])} located "
            f"{x['track_forward_only']['located_share']:.0%} | ok > 50 m off: single "
            f"{s['ok_far_confident']} track {t['ok_far_confident']} | ambiguous: single "
            f"{s['ambiguous_share']:.0%} track {t['ambiguous_share']:.0%} | inside radius "
            f"{x['truth_inside_radius']}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--walks", type=int, default=5, help="walks per map [5]")
    ap.add_argument("--steps", type=int, default=12, help="stops per walk [12]")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--cities", default="munich,helsinki")
    ap.add_argument("--no-save", action="store_true")
    ap.add_argument("--name", default="track", help="results/<name>.json [track]")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a TrackConfig setting for the tracker (e.g. init_rule=texts); repeatable",
    )
    ap.add_argument(
        "--sign-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a SignConfig setting for both the single-pose engine and the tracker; repeatable",
    )
    a = ap.parse_args()
    from geosense import config as cfgload

    overrides = cfgload.settings(a.set)
    sign_overrides = cfgload.settings(a.sign_set)
    osm = shared_data() / "osm"
    results: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in a.cities.split(","):
            results[name] = run_city(
                name, osm / CITIES[name], a.walks, a.steps, a.seed, Path(tmp), overrides,
                sign_overrides,
            )  # fmt: skip
            _print(name, results[name])
    results["track_overrides"] = overrides
    results["sign_overrides"] = sign_overrides
    if not a.no_save:
        save(a.name, results)


if __name__ == "__main__":
    main()

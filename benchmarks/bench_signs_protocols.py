"""Sign localization under two protocols, in one process: the independent one and the current one.

* **independent** (:mod:`geosense.sim.independent`): walkers on the streets of the *raw* OSM
  extract, up to three named places within 40 m whose sight line crosses no other building,
  exact names, compass noise 8 deg; nothing of the map's facing or range model.
* **current** (:func:`geosense.sim.sign_observations.generate_poses`): observers on the map's
  streets reading signs that face them within their map reading range.

Both on Munich Altstadt and Helsinki (ground-truth text), for each configuration of
:func:`configs` (the default, with street spans, the paper preset, and the previous default:
hard facing veto, plain GPS prior, 1000 particles, no "ambiguous"), with
and without the pose's phone GPS fix as a prior (``geosense.sim.gps_error.PHONE``). The map is
built once per city and the protocol's extract read once; each solve is timed in-process
(CPU and wall), after the map's indexes are built.

Per row: mean / median error over located poses (``"ok"`` and ``"ambiguous"``), share within
10 m over all poses (unknown counts as a miss), unknown and ambiguous shares, the share of
located poses whose truth lies inside ``radius_m``, and the count of ``"ok"`` answers more than
50 m off with a radius under 50 m (confident far-off answers).

Run: ``.venv/bin/python benchmarks/bench_signs_protocols.py [--poses N] [--seed S]
[--cities munich,helsinki] [--configs A,B] [--name NAME]``; writes
``benchmarks/results/signs_protocols.json`` (or ``NAME.json``). The ``"geometry
visibility"`` row is issue 14's map-as-anchor option (:mod:`geosense.signs.outlines`).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import EXTRACTS, answer_summary, independent_poses, save, shared_data

from geosense.maps import LandmarkMap
from geosense.osm.build import build_map
from geosense.signs.association import MatchIndex
from geosense.signs.config import SignConfig
from geosense.signs.locate import locate_signs
from geosense.signs.sight import Sight
from geosense.sim.gps_error import PHONE
from geosense.sim.sign_observations import generate_poses

CITIES = {c: EXTRACTS[c] for c in ("munich", "helsinki")}
HELD_OUT = {c: EXTRACTS[c] for c in ("vancouver", "moscow")}
"""Cities for choosing settings (never reported as results)."""


def configs() -> dict[str, SignConfig]:
    """The configurations compared (the old default's facing veto is reachable by settings)."""
    return {
        "default": SignConfig(),
        "previous default": SignConfig().replace(**NO_HONESTY),
        "mixture visibility": SignConfig(visibility="mixture"),
        "default + veto fallback": SignConfig(veto_fallback=True),
        "mixture (previous)": SignConfig(visibility="mixture").replace(**NO_HONESTY),
        "support match 0.3": SignConfig(support_min_match=0.3),
        "support match 0.5": SignConfig(support_min_match=0.5),
        "support match 0.7": SignConfig(support_min_match=0.7),
        "default + far ambiguous": SignConfig(
            flag_ambiguous=True, ambiguous_below=0.0, ambiguous_separation_m=50.0
        ),
        "support 0.5 + far ambiguous": SignConfig(
            support_min_match=0.5,
            flag_ambiguous=True,
            ambiguous_below=0.0,
            ambiguous_separation_m=50.0,
        ),
        "support 0.5 + far ambiguous 0.7": SignConfig(
            support_min_match=0.5,
            flag_ambiguous=True,
            ambiguous_below=0.0,
            ambiguous_ratio=0.7,
            ambiguous_separation_m=50.0,
        ),
        "geometry visibility": SignConfig(visibility="geometry"),
        "geometry + all weighting": SignConfig(visibility="geometry", weighting="all"),
        "geometry + balance weighting": SignConfig(visibility="geometry", weighting="balance"),
        "geometry legible + all": SignConfig(
            visibility="geometry", weighting="all", outline_legibility=2
        ),
        "geometry + all + street prior": SignConfig(
            visibility="geometry", weighting="all", street_prior=True
        ),
        "default + street prior": SignConfig(street_prior=True),
        "default + balance weighting": SignConfig(weighting="balance"),
        "default + street spans": SignConfig(street_spans=True),
        "default + ambiguous": SignConfig(flag_ambiguous=True),
        "floor radius (before)": SignConfig(radius_model="floor", radius_floor_m=8.0),
        **RADIUS_CONFIGS,
        "paper": SignConfig.paper(),
        "veto (old default)": SignConfig().replace(**OLD_DEFAULT),
        **SWITCH_CONFIGS,
        **FAR_OFF_CONFIGS,
    }


CO = {"cooccurrence_pairwise": True, "cooccurrence_weighted": True}
GAS = {"visibility": "geometry", "weighting": "all", "street_prior": True}
NEAREST = {"outline_nearest_share": 1.0, "street_nearest_share": 1.0, "outline_min_range_m": 40.0}
CLASS_FACING = {"host_facing_weight": 0.44, "own_facing_weight": 0.35}
SWITCH_CONFIGS: dict[str, SignConfig] = {
    "default + weighted co-occurrence": SignConfig(cooccurrence_weighted=True),
    "default + co-occurrence pair rule + weighted": SignConfig(**CO),
    "geometry + all + street prior + co": SignConfig(**GAS, **CO),
    "geometry + all + sp + co + nearest": SignConfig(**GAS, **CO, **NEAREST),
    "geometry + all + sp + co + nearest + class facing": SignConfig(
        **GAS, **CO, **NEAREST, **CLASS_FACING
    ),
}
"""Issue 14's per-landmark switch session (``docs/signs.md``, "The map as the anchor: the
information floor"): the co-occurrence options, the outline's nearest point with a 40 m
range floor, and the facing rule per landmark class (weights from
``benchmarks/bench_signs_floor.py`` on the held-out cities)."""


BEFORE_FAR_OFF: dict[str, Any] = {
    "flag_unexplained": False,
    "support_by_name": False,
    "support_relative_match": 0.0,
    "weak_gps_fallback": False,
}
"""Settings that turn the default back into the one before issue 14's far-off pass (an
association counts towards support by its absolute match alone, plates of one street count
as distinct signs, a word explained only far away says nothing, and a one-sign answer far
from the GPS fix stays where the signs put it)."""

FAR_OFF_CONFIGS: dict[str, SignConfig] = {
    "before the far-off pass": SignConfig().replace(**BEFORE_FAR_OFF),
    "far-off pass: relative match only": SignConfig().replace(
        **{**BEFORE_FAR_OFF, "support_relative_match": 0.99}
    ),
    "far-off pass: by name only": SignConfig().replace(
        **{**BEFORE_FAR_OFF, "support_by_name": True}
    ),
    "far-off pass: unexplained only": SignConfig().replace(
        **{**BEFORE_FAR_OFF, "flag_unexplained": True}
    ),
    "far-off pass: GPS fallback only": SignConfig().replace(
        **{**BEFORE_FAR_OFF, "weak_gps_fallback": True}
    ),
    "default + second place": SignConfig(flag_alternative=True),
    "default + far GPS fallback": SignConfig(far_gps_fallback=True),
}
"""Issue 14's far-off pass (``docs/signs.md``, "No confident far-off answer, on every
protocol"): the default before it, each of its four rules alone on top of that, and the two
options it left off."""


NO_HONESTY: dict[str, Any] = {
    **BEFORE_FAR_OFF,
    "min_mode_support": 0,
    "gps_consistency_sigmas": 0.0,
    "flag_ambiguous": False,
    "radius_floor_m": 0.0,
    "radius_model": "floor",
    "veto_fallback": False,
}
"""Settings that turn the honesty rules of issue 14 off (the default before them): a mode
resting on one sign can be the answer, an answer far from the GPS fix or with a distant
hypothesis of comparable mass can be "ok", and the radius is the particles' alone."""

OLD_DEFAULT: dict[str, Any] = {
    "visibility": "veto",
    "temper_same_text": False,
    "n_particles": 1000,
    "gps_outlier_prob": 0.0,
}
"""Settings that turn the default back into the previous default (1000 particles, plain GPS
prior, no tempering of repeated text; the brand-word filter change has no switch). The default
visibility is the veto again, so ``"visibility": "veto"`` is a no-op kept for clarity."""


BEFORE_GPS_RADIUS: dict[str, Any] = {
    "radius_counts_gps": False,
    "radius_misfit_m": 16.0,
    "ambiguous_cover_min": 0.0,
}
"""Settings that turn the radius back into the one before the GPS fix counted in the misfit
(16 m of map-error scale) and an ambiguous answer's radius reached its hypotheses."""

RADIUS_CONFIGS: dict[str, SignConfig] = {
    "radius before the fix counted": SignConfig().replace(**BEFORE_GPS_RADIUS),
    "co-occurrence as read": SignConfig(cooccurrence_as_read=True),
    "radius without the fix": SignConfig(radius_counts_gps=False),
    "radius per photo": SignConfig(radius_per_photo=True),
    "ambiguous quantile only": SignConfig(ambiguous_cover_min=0.0),
    "ambiguous covers 0.2": SignConfig(ambiguous_cover_min=0.2),
}
"""The radius pass's configurations (issue 14, calibration with a GPS fix), in both sign benches."""


def _case(m: LandmarkMap, xy: np.ndarray, readings: list, gps: dict | None) -> dict[str, Any]:
    return {"xy": xy, "readings": readings, "gps": gps}


def independent_cases(m: LandmarkMap, osm: Path, n: int, seed: int) -> list[dict[str, Any]]:
    """``n`` poses of the independent protocol, truths in the map's frame."""
    out = []
    for xy, r in independent_poses(m, osm, n, seed):
        readings = [
            {"text": ph["visible"][0]["text"], "bearing_deg": ph["heading_deg"], "image": j}
            for j, ph in enumerate(r["photos"])
        ]
        out.append(_case(m, xy, readings, r["gps"]))
    return out


def current_cases(m: LandmarkMap, n: int, seed: int) -> list[dict[str, Any]]:
    """``n`` poses of the current protocol with a phone GPS fix each."""
    rng = np.random.default_rng(seed)
    poses = generate_poses(m, n, rng)
    off, acc = PHONE.sample(len(poses), np.random.default_rng([seed, 1]))
    out = []
    for i, p in enumerate(poses):
        lat, lon = m.frame.to_latlon(p.xy[0] + off[i, 0], p.xy[1] + off[i, 1])
        gps = {"lat": float(lat), "lon": float(lon), "accuracy_m": float(acc[i])}
        readings = [{"text": r.text, "bearing_deg": r.bearing_deg} for r in p.readings]
        out.append(_case(m, np.asarray(p.xy, np.float64), readings, gps))
    return out


def city_protocols(
    city: str, poses: int, seed: int
) -> tuple[LandmarkMap, dict[str, list[dict[str, Any]]]]:
    """The map of ``city`` (its indexes built) and both protocols' ``poses`` cases of ``seed``."""
    osm = shared_data() / "osm" / {**CITIES, **HELD_OUT}[city]
    m = build_map(osm)
    MatchIndex.for_map(m)
    Sight.for_map(m, SignConfig().sight_cell_m)
    return m, {
        "independent": independent_cases(m, osm, poses, seed),
        "current": current_cases(m, poses, seed),
    }


def run(m: LandmarkMap, cases: list[dict[str, Any]], cfg: SignConfig, gps: bool) -> dict[str, Any]:
    """Solve every case; accuracy, calibration and in-process time per solve."""
    errs, radii, status, wall, cpu = [], [], [], [], []
    for i, c in enumerate(cases):
        kw = {"gps": c["gps"]} if gps else {}
        w0, c0 = time.perf_counter(), time.process_time()
        est = locate_signs(
            m, c["readings"], rng=np.random.default_rng(10_000 + i), config=cfg, **kw
        )
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
        status.append(est.status)
        located = est.located and est.xy is not None
        errs.append(float(np.hypot(*(est.xy - c["xy"]))) if located else np.nan)
        radii.append(float(est.radius_m) if located else np.nan)
    e, rad = np.asarray(errs), np.asarray(radii)
    st = np.asarray(status)
    ok = np.isfinite(e)
    gps_err = [
        float(np.hypot(*(np.asarray(m.frame.xy(c["gps"]["lat"], c["gps"]["lon"])) - c["xy"])))
        for c in cases
    ]
    return {
        "poses": len(cases),
        **answer_summary(e, rad, st),
        "ok_within_20m": int(np.sum((st == "ok") & ok & (e <= 20))),
        "gps_mean_error_m": float(np.mean(gps_err)),
        "cpu_ms_median": float(np.median(cpu) * 1000),
        "cpu_ms_mean": float(np.mean(cpu) * 1000),
        "wall_ms_median": float(np.median(wall) * 1000),
        "per_pose": {  # for calibration and for counting demoted answers between rows
            "error_m": [None if not np.isfinite(v) else round(float(v), 2) for v in e],
            "radius_m": [None if not np.isfinite(v) else round(float(v), 2) for v in rad],
            "status": [str(v) for v in st],
        },
    }


def demoted(a: dict[str, Any], b: dict[str, Any]) -> int:
    """Poses that row ``a`` answered "ok" within 20 m of the truth and row ``b`` did not
    answer "ok" (good answers a rule turned into "ambiguous" or "unknown")."""
    pa, pb = a["per_pose"], b["per_pose"]
    return sum(
        1
        for sa, ea, sb in zip(pa["status"], pa["error_m"], pb["status"], strict=True)
        if sa == "ok" and ea is not None and ea <= 20 and sb != "ok"
    )


def timing(
    m: LandmarkMap,
    cases: list[dict[str, Any]],
    reps: int,
    extra: dict[str, SignConfig] | None = None,
) -> dict[str, Any]:
    """CPU ms per solve of the default, the previous default (before the honesty rules) and
    the old default (and the ``extra`` configurations), alternating ``reps`` times over the
    same cases (side by side in one run: shared machines make single timings noisy)."""
    cfgs = {
        "default": SignConfig(),
        "previous default": SignConfig().replace(**NO_HONESTY),
        "old default": SignConfig().replace(**OLD_DEFAULT),
        "geometry": SignConfig(visibility="geometry"),
        "geometry + all": SignConfig(visibility="geometry", weighting="all"),
        **(extra or {}),
    }
    out: dict[str, list[float]] = {k: [] for k in cfgs}
    for _ in range(reps):
        for name, cfg in cfgs.items():
            c0 = time.process_time()
            for i, c in enumerate(cases):
                locate_signs(m, c["readings"], rng=np.random.default_rng(i), config=cfg)
            out[name].append((time.process_time() - c0) / len(cases) * 1000)
    ratio = [a / b for a, b in zip(out["default"], out["old default"], strict=True)]
    prev = [a / b for a, b in zip(out["default"], out["previous default"], strict=True)]
    geo = [a / b for a, b in zip(out["geometry"], out["default"], strict=True)]
    geo_all = [a / b for a, b in zip(out["geometry + all"], out["default"], strict=True)]
    over = {k: [a / b for a, b in zip(out[k], out["default"], strict=True)] for k in (extra or {})}
    return {
        "ratio_over_default": over,
        "cpu_ms_per_solve": out,
        "ratio_default_over_old": ratio,
        "ratio_default_over_previous": prev,
        "ratio_geometry_over_default": geo,
        "ratio_geometry_all_over_default": geo_all,
    }


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def _print(label: str, r: dict[str, Any]) -> None:
    print(
        f"  {label:38s} mean {_fmt(r['mean_error_m'], '6.2f')} med "
        f"{_fmt(r['median_error_m'], '5.2f')} <=10m {r['within_10m']:5.0%} unk "
        f"{r['unknown']:4.0%} amb {r['ambiguous']:4.0%} in-r {_fmt(r['inside_radius'], '4.0%')} "
        f"far-ok {r['ok_far_confident']:2d} ok<=20m {r['ok_within_20m']:3d} demoted "
        f"{r.get('demoted_vs_first', 0):2d} | cpu {r['cpu_ms_median']:5.1f} ms"
    )


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--poses", type=int, default=80)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--cities", default="munich,helsinki")
    ap.add_argument("--configs", default="", help="comma-separated subset of the configs")
    ap.add_argument("--timing", type=int, default=3, help="alternating timing repetitions")
    ap.add_argument("--name", default="signs_protocols", help="results/NAME.json")
    ap.add_argument(
        "--timing-configs", default="", help="comma-separated configs added to the timing"
    )
    args = ap.parse_args(argv)
    cfgs = configs()
    if args.configs:
        cfgs = {k: cfgs[k] for k in args.configs.split(",")}
    results: dict[str, Any] = {"poses": args.poses, "seed": args.seed, "cities": {}}
    for city in args.cities.split(","):
        m, protocols = city_protocols(city, args.poses, args.seed)
        print(f"{city}: {len(m)} landmarks, {args.poses} poses per protocol")
        for cfg in cfgs.values():  # warm each configuration's cached indexes
            locate_signs(m, protocols["current"][0]["readings"], rng=0, config=cfg)
        results["cities"][city] = {}
        for pname, cases in protocols.items():
            for gps in (False, True):
                first: dict[str, Any] | None = None
                for name, cfg in cfgs.items():
                    label = f"{pname} {name}{' + gps' if gps else ''}"
                    r = run(m, cases, cfg, gps)
                    if first is None:
                        first = r
                    else:
                        r["demoted_vs_first"] = demoted(first, r)
                    results["cities"][city][label] = r
                    _print(label, r)
        if args.timing:
            extra = {k: configs()[k] for k in filter(None, args.timing_configs.split(","))}
            t = timing(m, protocols["independent"] + protocols["current"], args.timing, extra)
            results["cities"][city]["timing"] = t
            print(
                f"  timing (CPU ms per solve, alternating): default "
                f"{[round(v, 2) for v in t['cpu_ms_per_solve']['default']]}, old default "
                f"{[round(v, 2) for v in t['cpu_ms_per_solve']['old default']]}, ratio "
                f"{[round(v, 2) for v in t['ratio_default_over_old']]}; previous default "
                f"{[round(v, 2) for v in t['cpu_ms_per_solve']['previous default']]}, ratio "
                f"{[round(v, 2) for v in t['ratio_default_over_previous']]}; geometry "
                f"{[round(v, 2) for v in t['cpu_ms_per_solve']['geometry']]}, over the default "
                f"{[round(v, 2) for v in t['ratio_geometry_over_default']]}; geometry + all "
                f"over the default {[round(v, 2) for v in t['ratio_geometry_all_over_default']]}"
            )
            for k, v in t["ratio_over_default"].items():
                print(
                    f"  timing {k}: {[round(x, 2) for x in t['cpu_ms_per_solve'][k]]} ms, "
                    f"over the default {[round(x, 2) for x in v]}"
                )
    save(args.name, results)
    return results


if __name__ == "__main__":
    main()

"""Where a sign hangs relative to its map node: configurations on image walks and both protocols.

Issue 14's sign-position model (``frontage_share``, :mod:`geosense.signs.outlines`'
:func:`~geosense.signs.outlines.frontage_for_map`) and any other settings, compared on

* **walks**: simulated image walks (the perturbed world, RapidOCR once per pose and cached:
  :mod:`bench_signs_honest`'s ``WORK/CITY-POSES-SEED/words.json``; the same solve and the same
  generators as ``eval signs --mode images``), with and without the phone GPS fix;
* **protocols**: the independent protocol (raw geometry, ground-truth text) and the current
  one (:mod:`bench_signs_protocols`), with the GPS fix.

Configurations are named on the command line, ``--config "NAME:key=value,key=value"``
(repeatable; ``default`` is always the first row), so a sweep needs no code change. Rows print
the same figures as the two benches (mean / median over located poses, within 10 m, unknown,
ambiguous, truth inside ``radius_m``, confident far-off answers, largest error, GPS ratio,
median CPU ms per solve). ``--where`` adds, per walk, where the rendered world hung the
places' signs against the map's nodes and the model's facade feet (:func:`where_signs_hang`);
``--timing N`` the CPU per solve of each configuration, alternating pose by pose N times
(:func:`alternating_cpu`).

Run: ``.venv/bin/python benchmarks/bench_signs_frontage.py --cities vancouver,moscow
--seeds 5,6 --work /tmp/walks [--protocols 80] [--no-walks] [--where]
--config "front:frontage_share=0.5" --name NAME``; writes ``benchmarks/results/NAME.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_signs_honest as walks
import bench_signs_protocols as protocols
from _common import EXTRACTS, save, shared_data
from bench_signs_sweep import parse_spec

from geosense.osm.build import build_map
from geosense.signs.config import SignConfig


def parse_configs(specs: list[str]) -> dict[str, SignConfig]:
    """``{"default": SignConfig(), NAME: SignConfig with the settings}`` from ``NAME:k=v,k=v``
    specs (checked by the project's loader: unknown keys are errors)."""
    out = {"default": SignConfig()}
    out.update({n: SignConfig().replace(**kv) for n, kv in map(parse_spec, specs)})
    return out


def _row(label: str, r: dict[str, Any]) -> None:
    def f(v: float | None, spec: str) -> str:
        return "-" if v is None else format(v, spec)

    g = r.get("gps_mean_error_m")
    ratio = "" if g is None or r["mean_error_m"] is None else f" x{r['mean_error_m'] / g:.2f}"
    print(
        f"  {label:40s} mean {f(r['mean_error_m'], '6.1f')} med {f(r['median_error_m'], '5.1f')}"
        f" <=10m {r['within_10m']:4.0%} unk {r['unknown']:4.0%} amb {r['ambiguous']:4.0%} "
        f"in-r {f(r['inside_radius'], '4.0%')} far-ok {r['ok_far_confident']} max "
        f"{f(r['max_error_m'], '6.0f')}{ratio} | cpu {r['cpu_ms_median']:.1f} ms",
        flush=True,
    )


def walk_rows(
    city: str, poses: int, seed: int, work: Path, cfgs: dict[str, SignConfig]
) -> dict[str, Any]:
    """Every configuration on one city's image walk (simulated and OCR'd once, cached)."""
    m, _, cases = walks.walk_cases(city, poses, seed, work)
    print(f"walks {city} seed {seed}: {len(cases)} poses", flush=True)
    out: dict[str, Any] = {}
    for gps in (False, True):
        for name, cfg in cfgs.items():
            label = f"{name}{' + gps' if gps else ''}"
            row, per = walks.run(m, cases, cfg, gps)
            row["per_pose"] = [
                {k: p[k] for k in ("pose_id", "status", "error_m", "radius_m")} for p in per
            ]
            out[label] = row
            _row(label, row)
    return out


def alternating_cpu(
    city: str, poses: int, seed: int, work: Path, cfgs: dict[str, SignConfig], reps: int
) -> dict[str, Any]:
    """CPU seconds per solve of every configuration on one walk's cached words (with the GPS
    fix), the configurations alternating pose by pose ``reps`` times so that the machine's
    load falls on all alike; and each one's ratio to the default."""
    import time

    m = build_map(shared_data() / "osm" / EXTRACTS[city])
    cases = json.loads((work / f"{city}-{poses}-{seed}" / "words.json").read_text())
    for cfg in cfgs.values():  # warm the map's cached indexes
        walks.solve(m, cases[0], cfg, True)
    total = dict.fromkeys(cfgs, 0.0)
    for _ in range(reps):
        for c in cases:
            for name, cfg in cfgs.items():
                c0 = time.process_time()
                walks.solve(m, c, cfg, True)
                total[name] += time.process_time() - c0
    n = reps * len(cases)
    out = {
        k: {"cpu_ms_per_solve": 1000 * v / n, "over_default": v / total["default"]}
        for k, v in total.items()
    }
    for k, v in out.items():
        print(
            f"  cpu {city}-{seed} {k:30s} {v['cpu_ms_per_solve']:.1f} ms per solve, "
            f"{v['over_default']:.2f}x the default",
            flush=True,
        )
    return out


def where_signs_hang(city: str, poses: int, seed: int, work: Path) -> dict[str, Any]:
    """Where the rendered world hung each place's sign against the map: per frontage class
    (:func:`~geosense.signs.outlines.frontage_for_map`) the median distance from the sign to
    the map's node, and the share within 3 m of the node, of the node's foot on the
    building's edge with the largest prior, and of the nearest of its feet on the edges with
    a share (a diagnostic of the model's premise: the dataset's ``world_signs.jsonl``)."""
    import numpy as np

    from geosense.signs.outlines import HOST, NEAR, OWN, frontage_for_map

    m = build_map(shared_data() / "osm" / EXTRACTS[city])
    cfg = SignConfig()
    fr = frontage_for_map(m, cfg.frontage_scale_m, cfg.frontage_reach_m, cfg.frontage_street_m)
    idx = {str(i): k for k, i in enumerate(m.ids)}
    rows: dict[int, list[tuple[float, float, float]]] = {HOST: [], OWN: [], NEAR: [], 0: []}
    ds = work / f"{city}-{poses}-{seed}" / "ds" / "world_signs.jsonl"
    for line in ds.read_text().splitlines():
        w = json.loads(line)
        k = idx.get(w["landmark_id"])
        if k is None or m.is_street[k]:
            continue
        sign = np.array([w["x_m"], w["y_m"]])
        d_node = float(np.hypot(*(sign - m.xy[k])))
        ok = np.isfinite(fr.log_prior[k])
        if not ok.any():
            rows[0].append((d_node, np.nan, np.nan))
            continue
        d_feet = np.hypot(*(fr.feet[k][ok] - sign).T)
        top = int(np.argmax(fr.log_prior[k][ok]))
        rows[int(fr.kind[k])].append((d_node, float(d_feet[top]), float(d_feet.min())))
    out: dict[str, Any] = {}
    for kind, name in ((HOST, "host"), (OWN, "own building"), (NEAR, "near"), (0, "none")):
        r = np.asarray(rows[kind], float).reshape(-1, 3)
        if not len(r):
            continue
        out[name] = {
            "signs": len(r),
            "median_to_node_m": float(np.median(r[:, 0])),
            "within_3m_node": float(np.mean(r[:, 0] < 3)),
            "within_3m_top_foot": float(np.mean(r[:, 1] < 3)) if kind else None,
            "within_3m_some_foot": float(np.mean(r[:, 2] < 3)) if kind else None,
        }
        o = out[name]
        feet = (
            f", top foot {o['within_3m_top_foot']:.0%}, some foot {o['within_3m_some_foot']:.0%}"
            if kind
            else ""
        )
        print(
            f"  where {city}-{seed} {name:12s} {o['signs']:4d} signs, to node median "
            f"{o['median_to_node_m']:.1f} m; within 3 m: node {o['within_3m_node']:.0%}{feet}",
            flush=True,
        )
    return out


def protocol_rows(city: str, poses: int, seed: int, cfgs: dict[str, SignConfig]) -> dict[str, Any]:
    """Every configuration on both protocols of one city (with the phone GPS fix)."""
    if city not in {**protocols.CITIES, **protocols.HELD_OUT}:
        raise SystemExit(f"no protocol extract for {city}")
    m, cases = protocols.city_protocols(city, poses, seed)
    print(f"protocols {city} seed {seed}: {poses} poses each", flush=True)
    out: dict[str, Any] = {}
    for pname, cs in cases.items():
        for gps in (False, True):
            for name, cfg in cfgs.items():
                label = f"{pname} {name}{' + gps' if gps else ''}"
                r = protocols.run(m, cs, cfg, gps)
                out[label] = r
                _row(label, r)
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cities", default="vancouver,moscow")
    ap.add_argument("--seeds", default="5")
    ap.add_argument("--poses", type=int, default=30)
    ap.add_argument("--work", type=Path, required=True, help="walk datasets and OCR caches")
    ap.add_argument("--protocols", type=int, default=0, help="poses per protocol (0: none)")
    ap.add_argument("--protocol-seed", type=int, default=7)
    ap.add_argument("--no-walks", action="store_true")
    ap.add_argument("--config", action="append", default=[], help="NAME:key=value,...")
    ap.add_argument("--where", action="store_true", help="where the world hung the signs")
    ap.add_argument("--timing", type=int, default=0, help="alternating CPU repetitions")
    ap.add_argument("--name", default="signs_frontage")
    args = ap.parse_args(argv)
    cfgs = parse_configs(args.config)
    results: dict[str, Any] = {
        "poses": args.poses,
        "seeds": args.seeds,
        "configs": {k: v.to_dict() for k, v in cfgs.items() if k != "default"},
        "walks": {},
        "protocols": {},
        "where": {},
    }
    for city in args.cities.split(","):
        if not args.no_walks:
            for seed in (int(s) for s in args.seeds.split(",")):
                rows = walk_rows(city, args.poses, seed, args.work, cfgs)
                results["walks"][f"{city}-{seed}"] = rows
                if args.timing:
                    t = alternating_cpu(city, args.poses, seed, args.work, cfgs, args.timing)
                    results.setdefault("timing", {})[f"{city}-{seed}"] = t
                if args.where:
                    w = where_signs_hang(city, args.poses, seed, args.work)
                    results["where"][f"{city}-{seed}"] = w
        if args.protocols:
            rows = protocol_rows(city, args.protocols, args.protocol_seed, cfgs)
            results["protocols"][city] = rows
    save(args.name, results)
    return results


if __name__ == "__main__":
    main()

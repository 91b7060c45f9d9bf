"""Sign localization engine: per-pose latency and accuracy.

* Munich Altstadt and Helsinki centre (real OSM maps): ground-truth text from true positions
  (3 visible signs within 40 m, buildings blocking the view, 8 deg compass noise, chains and
  duplicated street names kept), with our default engine and with the paper's method
  (``SignConfig.paper()``); and with 30 % of the words misspelled.
* A 10^6-landmark map: Munich replicated on a grid (names duplicated in every copy, so the poses
  are truly ambiguous without GPS: accuracy is reported with a GPS prior), and the same with
  every copy's words mutated (one random edit per word, half of the words): a vocabulary of
  ~10^5-10^6 distinct words for the string prefilter.

Latency is in-process, per pose, after the map's indexes are built (their one-off build time is
reported separately); wall-clock and CPU time (``time.process_time``) are both given, with the
load average, because shared machines make wall-clock noisy.

Run: ``.venv/bin/python benchmarks/bench_signs.py [--poses N] [--quick]``; writes
``benchmarks/results/signs.json``. Goals: <= 10 ms per pose at city scale, <= 50 ms at 10^6.

``--observations``: instead, the cost of one ``geosense signs locate`` run (a child process:
wall time and peak memory) against the number of observations in the file, distinct names
(random Munich landmarks at random bearings) and copies of one word; writes
``benchmarks/results/signs_observations.json``. With ``--against SRC`` (the ``src`` folder of
another version, e.g. ``git archive COMMIT src | tar -x -C /tmp/old``), every case also runs
with that version, alternating in the same run, and the ratios are reported.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import save, shared_data

from geosense.maps import LandmarkMap
from geosense.osm.build import build_map
from geosense.signs.association import MatchIndex
from geosense.signs.config import SignConfig
from geosense.signs.locate import locate_signs
from geosense.signs.sight import Sight
from geosense.sim.sign_observations import generate_poses, replicate_map, typo

CITIES = {"munich": "munich_altstadt.osm.pbf", "helsinki": "helsinki.osm.pbf"}


def _run(m: LandmarkMap, poses: list, cfg: SignConfig, gps: list | None = None) -> dict[str, Any]:
    errs, wall, cpu = [], [], []
    for i, p in enumerate(poses):
        kw = {"gps": gps[i]} if gps is not None else {}
        w0, c0 = time.perf_counter(), time.process_time()
        est = locate_signs(m, p.readings, rng=np.random.default_rng(10_000 + i), config=cfg, **kw)
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
        errs.append(float(np.hypot(*(est.xy - p.xy))) if est.ok else np.nan)
    e = np.asarray(errs)
    ok = np.isfinite(e)
    w, c = 1000 * np.asarray(wall), 1000 * np.asarray(cpu)
    return {
        "poses": len(poses),
        "located": float(ok.mean()),
        "mean_error_m": float(np.nanmean(e)) if ok.any() else None,
        "median_error_m": float(np.nanmedian(e)) if ok.any() else None,
        "p90_error_m": float(np.nanpercentile(e, 90)) if ok.any() else None,
        "within_10m": float(np.mean(np.where(ok, e, np.inf) <= 10.0)),
        "latency_ms_median": float(np.median(w)),
        "latency_ms_p95": float(np.percentile(w, 95)),
        "cpu_ms_median": float(np.median(c)),
        "cpu_ms_p95": float(np.percentile(c, 95)),
    }


def _warm(m: LandmarkMap, cfg: SignConfig) -> dict[str, float]:
    t0 = time.perf_counter()
    MatchIndex.for_map(m)
    t1 = time.perf_counter()
    if cfg.avoid_buildings or cfg.line_of_sight:
        Sight.for_map(m, cfg.sight_cell_m)
    t2 = time.perf_counter()
    return {"match_index_s": t1 - t0, "building_raster_s": t2 - t1}


def _print(label: str, r: dict[str, Any]) -> None:
    err = "-" if r["mean_error_m"] is None else f"{r['mean_error_m']:.2f}"
    print(
        f"  {label:34s} mean {err:>6s} m  <=10 m {r['within_10m']:5.0%}  located "
        f"{r['located']:4.0%} | wall {r['latency_ms_median']:6.1f} / p95 "
        f"{r['latency_ms_p95']:6.1f} ms | cpu {r['cpu_ms_median']:6.1f} / p95 "
        f"{r['cpu_ms_p95']:6.1f} ms"
    )


def _mutated_copy_names(m: LandmarkMap, copies: int, rng: np.random.Generator) -> list:
    """Texts of ``copies`` copies of ``m``; copy 0 as is, the others with half of their words
    changed by one random edit (a large vocabulary of distinct words)."""
    out = list(m.texts)
    for _ in range(1, copies):
        for ts in m.texts:
            out.append(
                tuple(
                    " ".join(
                        typo(w, rng) if len(w) > 3 and rng.random() < 0.5 else w for w in t.split()
                    )
                    for t in ts
                )
            )
    return out


def _gps_fixes(m: LandmarkMap, poses: list, rng: np.random.Generator, sigma_m: float) -> list:
    fixes = []
    for p in poses:
        xy = p.xy + rng.normal(0.0, sigma_m, 2)
        lat, lon = m.frame.to_latlon(xy[0], xy[1])
        fixes.append({"lat": float(lat), "lon": float(lon), "accuracy_m": sigma_m})
    return fixes


def _child(args: list[str], src: Path | None = None) -> dict[str, Any]:
    """Run ``python -m geosense.cli ARGS`` (from the ``src`` folder ``src`` when given); its
    exit code, wall time and peak memory."""
    import subprocess

    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src)
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-m", "geosense.cli", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=env,
    )
    assert proc.stderr is not None
    err = proc.stderr.read().decode("utf-8", "replace").strip()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return {
        "exit_code": proc.returncode,
        "wall_s": time.perf_counter() - t0,
        "max_rss_mb": usage.ru_maxrss / 1024.0,
        "stderr": err.splitlines()[-1] if err else "",
    }


AGAINST_MAX_OBS = 3000
"""``--against`` runs only the cases with at most this many entries."""


def _show(label: str, r: dict[str, Any]) -> None:
    print(
        f"  {label:34s} exit {r['exit_code']}  {r['wall_s']:7.2f} s  "
        f"{r['max_rss_mb']:7.0f} MB  {r['stderr'][:60]}"
    )


def observations_scaling(against: Path | None) -> None:
    """``signs locate`` cost against the number of observations (see the module docstring)."""
    import json
    import tempfile

    results: dict[str, Any] = {"load_average_start": list(os.getloadavg())}
    m = build_map(shared_data() / "osm" / CITIES["munich"])
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        m.save(root / "map")
        cases: dict[str, list[dict[str, Any]]] = {}
        for n in (10, 50, 100, 200, 1000):
            idx = rng.choice(len(m), n)
            cases[f"{n} distinct"] = [
                {"text": str(m.names[i]), "bearing_deg": float(rng.uniform(0, 360))} for i in idx
            ]
        for n in (1000, 3000, 10_000):
            cases[f"{n} copies of one word"] = [{"text": str(m.names[10]), "bearing_deg": 42.0}] * n
        for label, obs in cases.items():
            f = root / "obs.json"
            f.write_text(json.dumps({"observations": obs}), encoding="utf-8")
            args = ["signs", "locate", "--map", str(root / "map"), str(f), "--seed", "1"]
            results[label] = r = _child(args)
            _show(label, r)
            # the unbounded version needed ~8 GB for 10 000 copies: not on a shared machine
            if against is not None and len(obs) <= AGAINST_MAX_OBS:
                results[f"{label} (against)"] = o = _child(args, against)
                _show(f"{label} (against)", o)
                r["wall_ratio_to_against"] = r["wall_s"] / o["wall_s"]
                r["rss_ratio_to_against"] = r["max_rss_mb"] / o["max_rss_mb"]
                print(
                    f"  {'':34s} ratio: {r['wall_ratio_to_against']:.2f}x time, "
                    f"{r['rss_ratio_to_against']:.2f}x memory"
                )
    results["load_average_end"] = list(os.getloadavg())
    save("signs_observations", results)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=200, help="poses per city (default 200)")
    ap.add_argument("--quick", action="store_true", help="60 poses, no 10^6 mutated map")
    ap.add_argument(
        "--observations", action="store_true", help="signs locate cost vs observation count"
    )
    ap.add_argument("--against", type=Path, help="with --observations: another version's src")
    args = ap.parse_args()
    if args.observations:
        observations_scaling(args.against)
        return
    n = 60 if args.quick else args.poses
    results: dict[str, Any] = {"load_average_start": list(os.getloadavg())}
    default, paper = SignConfig(), SignConfig.paper()

    maps = {}
    for city, fname in CITIES.items():
        t0 = time.perf_counter()
        m = build_map(shared_data() / "osm" / fname)
        build_s = time.perf_counter() - t0
        maps[city] = m
        poses = generate_poses(m, n, np.random.default_rng(42))
        typo_poses = generate_poses(m, n, np.random.default_rng(43), typo_rate=0.3)
        print(f"{city}: {len(m)} landmarks, {len(m.buildings)} buildings, {n} poses")
        res: dict[str, Any] = {
            "landmarks": len(m),
            "buildings": len(m.buildings),
            "map_build_s": build_s,
            "index_build": _warm(m, default),
        }
        locate_signs(m, poses[0].readings, rng=0)  # first call: imports, caches
        for label, cfg, ps in (
            ("default", default, poses),
            ("paper", paper, poses),
            ("default_30pct_misspelled", default, typo_poses),
            ("paper_30pct_misspelled", paper, typo_poses),
            ("default_line_of_sight", default.replace(line_of_sight=True), poses),
        ):
            res[label] = r = _run(m, ps, cfg)
            _print(label, r)
        results[city] = res

    # ------------------------------------------------------------------ 10^6 landmarks
    base = maps["munich"]
    copies = int(np.ceil(1_000_000 / len(base)))
    poses = generate_poses(base, n, np.random.default_rng(44))
    gps = _gps_fixes(base, poses, np.random.default_rng(45), 30.0)
    variants = [("replicated", None)]
    if not args.quick:
        variants.append(("mutated", _mutated_copy_names(base, copies, np.random.default_rng(46))))
    for label, texts in variants:
        t0 = time.perf_counter()
        big = replicate_map(base, copies)
        if texts is not None:
            big = LandmarkMap.from_arrays(
                frame=big.frame, ids=list(big.ids), names=[t[0] for t in texts], texts=texts,
                kinds=list(big.kinds), is_street=big.is_street, xy=big.xy,
                facing_deg=big.facing_deg, range_m=big.range_m, streets=big.streets,
                buildings=big.buildings,
            )  # fmt: skip
        make_s = time.perf_counter() - t0
        idx_t = _warm(big, default)
        vocab = len(MatchIndex.for_map(big).vocab)
        print(f"1M {label}: {len(big)} landmarks, {vocab} distinct words")
        locate_signs(big, poses[0].readings, rng=0)
        res = {
            "landmarks": len(big),
            "copies": copies,
            "distinct_words": vocab,
            "make_s": make_s,
            "index_build": idx_t,
        }
        res["default_no_gps"] = r = _run(big, poses, default)
        _print("default, no GPS (ambiguous copies)", r)
        res["default_gps_30m"] = r = _run(big, poses, default, gps)
        _print("default, GPS prior 30 m", r)
        res["paper"] = r = _run(big, poses, paper)
        _print("paper (no GPS)", r)
        results[f"million_{label}"] = res
        del big
    results["load_average_end"] = list(os.getloadavg())
    save("signs", results)


if __name__ == "__main__":
    main()

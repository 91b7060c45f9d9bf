"""Issue #15: anchoring variants on cached scenes, one city and one seed at a time.

``bench_photos.py``'s anchoring ablation locates every query once per configuration through
the whole pipeline (retrieval, verification, registration): ~2 s of work per query and
configuration before the anchoring stage runs. Here each query goes through the pipeline
once with the ``--map`` default, the anchoring stage's inputs are kept (the scene, the
query's registration, the tags, the AMIGO fit, the compass readings), and every variant is
the anchoring stage alone on those inputs (``anchor_on_map`` with other
:class:`~geosense.photos.anchor.AnchorSettings`), placed as ``geotag_photo`` places it. So
the variants see identical scenes and registrations, and the comparison is the anchoring's.

Per query and variant: the user error (the anchored similarity at the query's levelled
camera centre, AMIGO's when the status is not anchored / rotation only), the heading error,
the scale found over the oracle's (the 2-D similarity from the model's registered collection
cameras to their true positions), the anchor status and the stage's CPU time. Summary per
variant: located, median user error and the phone fix's over the same queries, their
ratio, median heading error, median anchoring CPU seconds.

``--work DIR`` keeps the map, the simulated dataset (``simulate photos --photos N
--queries Q --seed S``) and its index (scenes cached inside), built when missing; the same
layout as ``bench_photos.py --anchor-work`` (``DIR/<city>_map``, ``DIR/<city>_sim``), so
one DIR per seed.

Run: ``.venv/bin/python benchmarks/bench_photos_variants.py --work /tmp/ph-s6 --city munich
--seed 6 --name photos_variants_munich_s6``.
"""

from __future__ import annotations

import json
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import EXTRACTS, cached_photo_case, save, shared_data

CITIES = EXTRACTS

# AnchorSettings overrides per variant (``{}`` = the default)
VARIANTS: dict[str, dict[str, Any]] = {
    "default": {},
    # free space along the lines of sight (camera -> each point it observes)
    "sight1": {"sight_samples": 1},
    "sight3": {"sight_samples": 3},
    # a wider scale search around the camera height's scale
    "hscale3x13": {"height_scale_range": 3.0, "scale_steps": 13},
    # no camera-height scale: AMIGO's scale +-4x
    "amigo_scale4x13": {"height_scale": False, "scale_range": 4.0, "scale_steps": 13},
}


def _ang(a: float) -> float:
    return abs((a + 180.0) % 360.0 - 180.0)


def prepare(data: Path, work: Path, city: str, photos: int, queries: int, seed: int) -> Any:
    """The map, dataset and index of ``city`` under ``work`` (built when missing)."""
    return cached_photo_case(data / "osm" / CITIES[city], work, city, photos, queries, seed)


def capture(
    m: Any, ds: Any, idx: Any, *, signs: bool = False, config: dict[str, Any] | None = None
) -> list[dict[str, Any]]:
    """Each query through ``geotag_photo`` with the map, keeping the anchoring stage's inputs
    and the query's registration. ``signs``: captured with ``anchor_signs=True``, so the
    scene's words are read (cached per scene) and kept; without it ``anchor_signs=False`` (set
    explicitly: the pipeline's default is on since issue 15's eighth session), so no word is
    read. The variants run without the signs unless they set ``signs=true`` (see
    :func:`run_variant`).
    ``config``: more :class:`PhotoConfig` fields for the pipeline (e.g. ``query_expansion``);
    each row keeps the pipeline's CPU seconds (``pipeline_cpu_s``) and, when it ran, the
    query expansion's report."""
    import geosense.photos.locate as locate_mod
    from geosense.geo import haversine_m
    from geosense.photos.config import PhotoConfig
    from geosense.photos.georegister import fit_similarity
    from geosense.photos.locate import geotag_photo

    extra = {"anchor_signs": signs, **(config or {})}
    config = PhotoConfig(**extra)

    truth_coll = {
        r["name"]: r
        for r in map(json.loads, (ds.root / "collection_truth.jsonl").read_text().splitlines())
    }
    seen: dict[str, Any] = {}
    real_on_map, real_place = locate_mod.anchor_on_map, locate_mod.place_query

    def spy_on_map(scene: Any, **kw: Any) -> Any:
        seen.setdefault("scene", scene)
        seen.setdefault("kw", kw)
        return real_on_map(scene, **kw)

    def spy_place(scene: Any, registration: Any, *a: Any, **kw: Any) -> Any:
        seen.setdefault("reg", registration)
        return real_place(scene, registration, *a, **kw)

    locate_mod.anchor_on_map, locate_mod.place_query = spy_on_map, spy_place
    out = []
    try:
        for q in ds.queries:
            seen.clear()
            truth = ds.truth[q["name"]]
            phone = haversine_m(q["gps"]["lat"], q["gps"]["lon"], truth["lat"], truth["lon"])
            cpu0 = time.process_time()
            r = geotag_photo(idx, ds.root / q["name"], lmap=m, config=config)
            row: dict[str, Any] = {"query": q["name"], "phone_error_m": float(phone),
                                   "status": r.status, "reason": r.reason,
                                   "pipeline_cpu_s": time.process_time() - cpu0}  # fmt: skip
            if "query_expansion" in r.details:
                row["query_expansion"] = r.details["query_expansion"]
            if r.ok and "kw" in seen:
                scene, reg, kw = seen["scene"], seen["reg"], seen["kw"]
                frame = kw["frame"]
                names = [n for n in scene.registered if n in truth_coll]
                mxy = scene.camera_centres(names)[:, :2]
                txy = np.array([np.ravel(frame.xy(truth_coll[n]["lat"], truth_coll[n]["lon"]))
                                for n in names])  # fmt: skip
                fits = []
                for refl in (False, True):
                    s = fit_similarity(mxy, txy, reflect=refl)
                    fits.append((float(np.sqrt(((s.apply(mxy) - txy) ** 2).sum(1).mean())),
                                 refl, s))  # fmt: skip
                oracle = min(fits, key=lambda f: f[0])[2]
                qm = scene.level(reg.centre)[:2]
                qv = scene.level(reg.view_dir)[:2]
                qt = np.ravel(frame.xy(truth["lat"], truth["lon"]))
                row.update(scene=scene, kw=kw, qm=qm, qv=qv, qt=qt, oracle=oracle,
                           truth_heading=float(truth["heading_deg"]),
                           oracle_error_m=float(np.linalg.norm(oracle.apply(qm) - qt)))  # fmt: skip
            out.append(row)
            print(f"  {q['name']}: {r.status} {r.reason or ''}", flush=True)
    finally:
        locate_mod.anchor_on_map, locate_mod.place_query = real_on_map, real_place
    return out


def run_variant(rows: list[dict[str, Any]], overrides: dict[str, Any]) -> dict[str, Any]:
    """The anchoring stage alone with ``overrides`` on every captured query."""
    from dataclasses import asdict, fields

    from geosense.photos.anchor import AnchorSettings, anchor_on_map
    from geosense.photos.georegister import heading_from_vector

    per = []
    for row in rows:
        kept = {k: row[k] for k in ("pipeline_cpu_s", "query_expansion", "reason") if k in row}
        if "kw" not in row:
            per.append({"query": row["query"], "status": row["status"], **kept})
            continue
        kw = dict(row["kw"])
        known = {f.name for f in fields(AnchorSettings)}
        base = {k: v for k, v in asdict(kw["settings"]).items() if k in known}
        base["signs"] = False  # off unless a variant sets it; words only with capture(signs=True)
        kw["settings"] = AnchorSettings(**{**base, **overrides})
        kw["rng"] = np.random.default_rng(0)
        cpu = time.process_time()
        res = anchor_on_map(row["scene"], **kw)
        cpu = time.process_time() - cpu
        sim = res.sim if res.ok and res.sim is not None else kw["amigo"]
        user = sim.apply(row["qm"])
        head = heading_from_vector(sim.apply_vector(row["qv"]))
        o = row["oracle"]
        per.append({
            "query": row["query"], "status": "ok", "anchor_status": res.status,
            "user_error_m": float(np.linalg.norm(user - row["qt"])),
            "heading_error_deg": _ang(head - row["truth_heading"]),
            "scale_over_oracle": sim.scale / o.scale,
            "rotation_error_deg": _ang(sim.rotation_deg - o.rotation_deg)
            if sim.reflect == o.reflect else None,
            "oracle_error_m": row["oracle_error_m"],
            "phone_error_m": row["phone_error_m"],
            "anchor_cpu_s": cpu,
            **kept,
        })  # fmt: skip
    ok = [p for p in per if p["status"] == "ok"]
    med = statistics.median
    user = med(p["user_error_m"] for p in ok) if ok else math.nan
    phone = med(p["phone_error_m"] for p in ok) if ok else math.nan
    return {
        "overrides": overrides,
        "located": len(ok),
        "queries": len(per),
        "user_error_m_median": user,
        "phone_error_m_median_same_queries": phone,
        "user_over_phone": user / phone if ok else None,
        "heading_error_deg_median": med(p["heading_error_deg"] for p in ok) if ok else None,
        "anchor_cpu_s_median": med(p["anchor_cpu_s"] for p in ok) if ok else None,
        "per_query": per,
    }


def main() -> None:
    import argparse

    from geosense.config import settings

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True, help="maps, dataset, index (reused)")
    ap.add_argument("--city", choices=sorted(CITIES), default="munich")
    ap.add_argument("--seed", type=int, default=6, help="simulate photos --seed [6]")
    ap.add_argument("--photos", type=int, default=120)
    ap.add_argument("--queries", type=int, default=10)
    ap.add_argument("--variant", action="append", default=[],
                    help="NAME:key=value,key=value (AnchorSettings); repeatable; "
                         "default: the built-in list")  # fmt: skip
    ap.add_argument(
        "--signs",
        action="store_true",
        help="read the scenes' words when capturing (variants: signs=true)",
    )
    ap.add_argument(
        "--config",
        action="append",
        default=[],
        help="PhotoConfig key=value for the pipeline (capture); repeatable",
    )
    ap.add_argument("--prepare-only", action="store_true", help="build and cache, no variants")
    ap.add_argument("--name", default=None, help="results/<name>.json (default: not saved)")
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    m, ds, idx = prepare(shared_data(), args.work, args.city, args.photos, args.queries,
                         args.seed)  # fmt: skip
    print(f"{args.city} seed {args.seed}: prepared in {time.perf_counter() - t0:.0f} s",
          flush=True)  # fmt: skip
    pipeline = settings(args.config) if args.config else {}
    rows = capture(m, ds, idx, signs=args.signs, config=pipeline)
    if args.prepare_only:
        return
    variants = dict(VARIANTS)
    if args.variant:
        variants = {"default": {}}
        for v in args.variant:
            name, _, body = v.partition(":")
            variants[name] = settings([kv for kv in body.split(",") if kv])
    out: dict[str, Any] = {"city": args.city, "seed": args.seed, "photos": args.photos,
                           "queries": args.queries, "pipeline_config": pipeline,
                           "signs": args.signs, "variants": {}}  # fmt: skip
    for name, ov in variants.items():
        r = run_variant(rows, ov)
        out["variants"][name] = r
        errs = " ".join(
            f"{p['user_error_m']:5.1f}" if "user_error_m" in p else "  -  " for p in r["per_query"]
        )
        print(f"{name:24s} {r['located']}/{r['queries']} user {r['user_error_m_median']:5.2f} m "
              f"phone {r['phone_error_m_median_same_queries']:5.2f} m ratio "
              f"{r['user_over_phone'] or math.nan:5.3f} head "
              f"{r['heading_error_deg_median'] or math.nan:5.1f} cpu "
              f"{r['anchor_cpu_s_median'] or math.nan:5.3f} | {errs}", flush=True)  # fmt: skip
    if args.name:
        save(args.name, out)


if __name__ == "__main__":
    main()

"""Issue #15 diagnosis: where a located query's user error comes from, per query.

For each query of a simulated crowd collection (``bench_photos.py``'s anchoring datasets,
reused from ``--work``), located with the default settings on the map:

* **oracle**: the 2-D similarity (least squares, mirror allowed when it fits better) from the
  levelled model's registered collection cameras to their *true* positions
  (``collection_truth.jsonl``): the best any placement of this model could do;
* ``oracle_error_m``: the query placed through the oracle vs its truth = the query's
  registration in the model and the model's own distortion (no placement can remove it);
* ``placement_error_m``: the anchored similarity vs the oracle at the query's model position,
  split into the translation at the cameras' centroid, the rotation (deg, and metres at the
  query's distance from the centroid) and the scale (ratio);
* ``cost_at_oracle`` vs ``cost_at_best``: the anchoring cost (same terms, same raster) at the
  oracle and at the chosen hypothesis; the oracle costing less means the search missed it,
  costing more means the cost prefers a wrong placement;
* ``perfect_map_error_m``: the same anchoring against the *world's* outlines (the map the
  simulator built its street from, after its map errors): what the map's error model costs;
* ``map_offset_m``: the world-minus-map offset of the mapped buildings near the scene (median
  vector length), the map error's floor on a facade fit;
* the phone fix's error on the same query.

The anchoring stage is observed, not changed: ``anchor_scene`` and ``place_query`` are wrapped
to keep their inputs while ``geotag_photo`` runs as usual.

Run: ``.venv/bin/python benchmarks/bench_photos_diagnose.py --work DIR`` (DIR as
``bench_photos.py --anchor-work DIR``, which builds the maps, datasets and indexes).
"""

from __future__ import annotations

import json
import math
import statistics
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import save


def _world_rings(world: Any) -> list[np.ndarray]:
    """The world's building outlines (closed rings, map frame metres), posts left out."""
    rings = []
    for b in range(len(world.pole)):
        if world.pole[b]:
            continue
        lo = int(world.first_wall[b])
        hi = int(world.first_wall[b + 1]) if b + 1 < len(world.first_wall) else len(world.p0)
        if hi - lo < 3:
            continue
        r = world.p0[lo:hi]
        rings.append(np.vstack([r, r[:1]]))
    return rings


def _to_frame(rings: list[np.ndarray], src: Any, dst: Any) -> list[np.ndarray]:
    out = []
    for r in rings:
        lat, lon = src.to_latlon(r[:, 0], r[:, 1])
        out.append(np.asarray(dst.xy(lat, lon), dtype=np.float64).reshape(-1, 2))
    return out


def _ang(a: float) -> float:
    return abs((a + 180.0) % 360.0 - 180.0)


def diagnose_city(
    city: str, work: Path, config_opts: dict[str, Any], anchor_opts: dict[str, Any]
) -> dict[str, Any]:
    import geosense.photos.anchor as anchor_mod
    import geosense.photos.locate as locate_mod
    from geosense.eval.datasets import load_photos_dataset
    from geosense.geo import haversine_m
    from geosense.maps import LandmarkMap
    from geosense.photos.anchor import (
        AnchorSettings,
        _Problem,
        anchor_scene,
        outline_raster,
    )
    from geosense.photos.georegister import fit_similarity
    from geosense.photos.index import PhotoIndex
    from geosense.photos.locate import PhotoConfig, geotag_photo
    from geosense.sim.world import build_world

    m = LandmarkMap.load(work / f"{city}_map")
    ds = load_photos_dataset(work / f"{city}_sim")
    idx = PhotoIndex.load(work / f"{city}_sim" / "index")
    manifest = json.loads((ds.root / "manifest.json").read_text())
    world = build_world(m, seed=int(manifest["world_seed"]))
    wrings_map = _world_rings(world)
    truth_coll = {
        r["name"]: r
        for r in map(json.loads, (ds.root / "collection_truth.jsonl").read_text().splitlines())
    }

    seen: dict[str, Any] = {}
    real_anchor, real_place = anchor_mod.anchor_scene, locate_mod.place_query
    real_on_map = locate_mod.anchor_on_map
    real_settings = locate_mod.AnchorSettings

    def settings_with(**kw: Any) -> Any:  # the stage's settings with --anchor overrides
        return real_settings(**{**kw, **anchor_opts})

    def spy_on_map(*a: Any, **kw: Any) -> Any:
        seen["frame"] = kw["frame"]
        return real_on_map(*a, **kw)

    def spy_anchor(geom: Any, **kw: Any) -> Any:
        res = real_anchor(geom, **kw)
        if "geom" not in seen:  # the outer call (a no-facade fallback calls it again)
            seen.update(geom=geom, kw=kw, res=res)
        return res

    def spy_place(scene: Any, registration: Any, *a: Any, **kw: Any) -> Any:
        seen.setdefault("scene", scene)
        seen.setdefault("reg", registration)
        return real_place(scene, registration, *a, **kw)

    anchor_mod.anchor_scene = spy_anchor
    locate_mod.place_query = spy_place
    locate_mod.anchor_on_map = spy_on_map
    locate_mod.AnchorSettings = settings_with  # type: ignore[misc]
    rows = []
    try:
        for q in ds.queries:
            seen.clear()
            truth = ds.truth[q["name"]]
            phone = haversine_m(q["gps"]["lat"], q["gps"]["lon"], truth["lat"], truth["lon"])
            cfg = PhotoConfig(**config_opts)
            fix = (q["gps"]["lat"], q["gps"]["lon"], q["gps"]["accuracy_m"])  # the phone's
            r = geotag_photo(idx, ds.root / q["name"], config=cfg, lmap=m, query_gps=fix)
            row: dict[str, Any] = {"query": q["name"], "status": r.status,
                                   "phone_error_m": phone}  # fmt: skip
            rows.append(row)
            if not r.ok or "geom" not in seen:
                print(f"  {city} {q['name']}: {r.status} {r.reason}", flush=True)
                continue
            row["user_error_m"] = haversine_m(r.lat, r.lon, truth["lat"], truth["lon"])
            am = r.details.get("amigo")
            if am:
                row["amigo_error_m"] = haversine_m(am["lat"], am["lon"], truth["lat"],
                                                   truth["lon"])  # fmt: skip
            row["anchor_status"] = (r.details.get("anchor") or {}).get("status")
            scene, reg = seen["scene"], seen["reg"]
            r_frame = seen["frame"]  # the cluster's, which the tags and outlines are in
            names = [n for n in scene.registered if n in truth_coll]
            mxy = scene.camera_centres(names)[:, :2]
            txy = np.array([np.ravel(r_frame.xy(truth_coll[n]["lat"], truth_coll[n]["lon"]))
                            for n in names])  # fmt: skip
            fits = []
            for refl in (False, True):
                s = fit_similarity(mxy, txy, reflect=refl)
                fits.append((float(np.sqrt(((s.apply(mxy) - txy) ** 2).sum(1).mean())), refl, s))
            rms, refl, oracle = min(fits, key=lambda f: f[0])
            qm = scene.level(reg.centre)[:2]
            qt = np.ravel(r_frame.xy(truth["lat"], truth["lon"]))
            row["model_cameras"] = len(names)
            row["oracle_rms_m"] = rms
            row["oracle_error_m"] = float(np.linalg.norm(oracle.apply(qm) - qt))
            res = seen["res"]
            geom, kw = seen["geom"], seen["kw"]
            ref = geom.ref_xy
            used = res.sim if res.ok else kw["amigo"]
            p_used = used.apply(qm)
            row["placement_error_m"] = float(np.linalg.norm(p_used - oracle.apply(qm)))
            row["translation_at_ref_m"] = float(np.linalg.norm(used.apply(ref) - oracle.apply(ref)))
            dth = _ang(used.rotation_deg - oracle.rotation_deg)
            row["rotation_error_deg"] = dth if used.reflect == oracle.reflect else None
            row["mirror_wrong"] = bool(used.reflect != oracle.reflect)
            row["scale_ratio"] = used.scale / oracle.scale
            hs = geom.height_scale
            row["height_scale_ratio"] = None if hs is None else hs / oracle.scale
            row["amigo_scale_ratio"] = kw["amigo"].scale / oracle.scale
            dist = float(np.linalg.norm(oracle.apply(qm) - oracle.apply(ref)))
            row["query_from_ref_m"] = dist
            row["rotation_error_m_at_query"] = (
                2 * dist * math.sin(math.radians(dth) / 2) if row["rotation_error_deg"] is not None
                else None
            )  # fmt: skip
            row["scale_error_m_at_query"] = abs(row["scale_ratio"] - 1.0) * dist
            # the cost at the oracle vs at the chosen hypothesis
            s: AnchorSettings = kw["settings"]
            pb = _Problem(geom, kw["tag_model_xy"], kw["tag_xy"], kw["tag_sigma_m"], s)
            rings = kw.get("rings") or []
            pb.use_facades = pb.use_facades and bool(rings)
            c0 = kw["amigo"].apply(ref)
            fine = (outline_raster(rings, c0, 140.0, s.fine_res_m, s.facade_trunc_m)
                    if pb.use_facades else None)  # fmt: skip
            at_oracle = pb.exact(oracle.rotation_deg, oracle.scale, oracle.reflect,
                                 oracle.apply(ref), fine)  # fmt: skip
            row["cost_at_oracle"] = at_oracle.cost
            row["terms_at_oracle"] = at_oracle.terms
            if res.best is not None:
                b = pb.exact(res.best.theta_deg, res.best.scale, res.best.reflect,
                             res.best.centre_xy, fine)  # fmt: skip
                row["cost_at_best"] = b.cost
                row["terms_at_best"] = b.terms
            # the same anchoring against the world's own outlines (a perfect map)
            wr = _to_frame(wrings_map, m.frame, r_frame)
            near = [w for w in wr if np.min(np.linalg.norm(w - c0, axis=1)) < 150.0]
            pm = anchor_scene(geom, tag_model_xy=kw["tag_model_xy"], tag_xy=kw["tag_xy"],
                              tag_sigma_m=kw["tag_sigma_m"], amigo=kw["amigo"], rings=near,
                              settings=s)  # fmt: skip
            # the aperture problem: how much the facade and free-space terms (world outlines,
            # the oracle's rotation and scale) rise when the oracle is shifted 5 m, in the
            # flattest direction (a straight street) and the steepest
            wfine = outline_raster(near, c0, 140.0, s.fine_res_m, s.facade_trunc_m)
            pbw = _Problem(geom, kw["tag_model_xy"], kw["tag_xy"], kw["tag_sigma_m"], s)

            def geo_cost(c: np.ndarray, pb_: Any = pbw, o: Any = oracle, f: Any = wfine) -> float:
                h = pb_.exact(o.rotation_deg, o.scale, o.reflect, c, f)
                return h.terms.get("facade", 0.0) + h.terms.get("free", 0.0)

            base_c = geo_cost(oracle.apply(ref))
            rises = [geo_cost(oracle.apply(ref) + 5.0 * np.array([math.cos(a), math.sin(a)]))
                     - base_c for a in np.radians(np.arange(0.0, 180.0, 15.0))]  # fmt: skip
            rises2 = [geo_cost(oracle.apply(ref) - 5.0 * np.array([math.cos(a), math.sin(a)]))
                      - base_c for a in np.radians(np.arange(0.0, 180.0, 15.0))]  # fmt: skip
            both = np.minimum(rises, rises2)
            row["facade_rise_5m_flattest"] = float(np.min(both))
            row["facade_rise_5m_steepest"] = float(np.max(both))
            pm_sim = pm.sim if pm.ok else kw["amigo"]
            row["perfect_map_status"] = pm.status
            row["perfect_map_error_m"] = float(np.linalg.norm(pm_sim.apply(qm) - qt))
            # the query's own phone fix as one more tag (its stated accuracy), same search
            gxy = np.ravel(r_frame.xy(q["gps"]["lat"], q["gps"]["lon"]))
            for label, geo, rr in (("phone_prior", geom, rings), ("phone_prior_perfect_map",
                                                                  geom, near)):  # fmt: skip
                pr = anchor_scene(
                    geo, tag_model_xy=np.vstack([kw["tag_model_xy"], qm]),
                    tag_xy=np.vstack([kw["tag_xy"], gxy]),
                    tag_sigma_m=np.append(kw["tag_sigma_m"], float(q["gps"]["accuracy_m"])),
                    amigo=kw["amigo"], rings=rr or None, settings=s,
                )  # fmt: skip
                row[f"{label}_status"] = pr.status
                row[f"{label}_error_m"] = float(np.linalg.norm(
                    (pr.sim if pr.ok else used).apply(qm) - qt))  # fmt: skip
            row["phone_accuracy_m"] = float(q["gps"]["accuracy_m"])
            # the map's offset near the scene: world minus map centroids of mapped buildings
            ctr = oracle.apply(ref)
            offs = []
            for k, b in enumerate(world.map_index.tolist()):
                if b < 0 or world.pole[k]:
                    continue
                mr = _to_frame([m.buildings.rings[b]], m.frame, r_frame)[0]
                if np.min(np.linalg.norm(mr - ctr, axis=1)) > 40.0:
                    continue
                wring = _to_frame([_world_rings_one(world, k)], m.frame, r_frame)[0]
                offs.append(wring[:-1].mean(0) - mr[:-1].mean(0))
            if offs:
                o = np.array(offs)
                row["map_offset_m"] = float(np.median(np.linalg.norm(o, axis=1)))
                row["map_offset_mean_vec_m"] = float(np.linalg.norm(o.mean(0)))
            print(f"  {city} {q['name']}: user {row['user_error_m']:.1f} (amigo "
                  f"{row.get('amigo_error_m', float('nan')):.1f}, phone {phone:.1f}) | oracle "
                  f"{row['oracle_error_m']:.1f} (rms {rms:.1f}) | placement "
                  f"{row['placement_error_m']:.1f} = trans {row['translation_at_ref_m']:.1f}, rot "
                  f"{dth:.1f} deg{' MIRROR' if row['mirror_wrong'] else ''} @ {dist:.0f} m, "
                  f"scale {row['scale_ratio']:.3f} (height {row['height_scale_ratio'] or 0:.3f}) | "
                  f"cost oracle {at_oracle.cost:.1f} vs best "
                  f"{row.get('cost_at_best', float('nan')):.1f} | perfect map "
                  f"{row['perfect_map_error_m']:.1f} ({pm.status}) | rise@5m "
                  f"{row['facade_rise_5m_flattest']:.2f}/{row['facade_rise_5m_steepest']:.1f} | "
                  f"map offset "
                  f"{row.get('map_offset_m', float('nan')):.1f} m | {row['anchor_status']} | "
                  f"+phone {row['phone_prior_error_m']:.1f} ({row['phone_prior_status']}), "
                  f"+phone perfect map {row['phone_prior_perfect_map_error_m']:.1f}",
                  flush=True)  # fmt: skip
    finally:
        anchor_mod.anchor_scene, locate_mod.place_query = real_anchor, real_place
        locate_mod.anchor_on_map = real_on_map
        locate_mod.AnchorSettings = real_settings  # type: ignore[misc]

    ok = [r for r in rows if "user_error_m" in r]

    def med(k: str) -> float | None:
        v = [r[k] for r in ok if r.get(k) is not None]
        return statistics.median(v) if v else None

    summary = {k: med(k) for k in ("user_error_m", "amigo_error_m", "phone_error_m",
                                   "oracle_error_m", "oracle_rms_m", "placement_error_m",
                                   "translation_at_ref_m", "rotation_error_deg",
                                   "rotation_error_m_at_query", "scale_error_m_at_query",
                                   "perfect_map_error_m", "map_offset_m",
                                   "phone_prior_error_m", "phone_prior_perfect_map_error_m",
                                   "facade_rise_5m_flattest", "facade_rise_5m_steepest",
                                   "map_offset_mean_vec_m")}  # fmt: skip
    summary["located"] = len(ok)
    summary["queries"] = len(rows)
    summary["oracle_cheaper_than_best"] = sum(
        r["cost_at_oracle"] < r["cost_at_best"] for r in ok if "cost_at_best" in r
    )
    return {"summary": summary, "per_query": rows, "config": config_opts,
            "anchor_settings": anchor_opts}  # fmt: skip


def _world_rings_one(world: Any, b: int) -> np.ndarray:
    lo = int(world.first_wall[b])
    hi = int(world.first_wall[b + 1]) if b + 1 < len(world.first_wall) else len(world.p0)
    r = world.p0[lo:hi]
    return np.vstack([r, r[:1]])


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True, help="bench_photos --anchor-work DIR")
    ap.add_argument("--cities", default="munich", help="comma-separated [munich]")
    ap.add_argument("--set", action="append", default=[], help="PhotoConfig key=value")
    ap.add_argument("--anchor", action="append", default=[],
                    help="AnchorSettings key=value (an experiment)")  # fmt: skip
    ap.add_argument("--name", default="photos_diagnose", help="results/<name>.json")
    args = ap.parse_args()
    from geosense.config import settings

    opts = settings(args.set)
    aopts = settings(args.anchor)
    out = {c: diagnose_city(c, args.work, opts, aopts) for c in args.cities.split(",")}
    for c, d in out.items():
        print(c, json.dumps(d["summary"], indent=1))
    save(args.name, out)


if __name__ == "__main__":
    main()

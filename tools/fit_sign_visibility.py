"""Measure the sign visibility model's weights on a held-out city (not a reported one).

For every sighting of the independent protocol (:mod:`geosense.sim.independent`, walkers on the
raw extract's streets, exact names, 8 deg compass noise) on ``--cities`` (default Vancouver and
Moscow, pooled; no benchmark reports them), the true association in the landmark map built
from the same extract is the landmark with the sighting's OSM id (places) or, for streets, the
street-sign landmark of that name whose span (:mod:`geosense.signs.spans`) the sight line
crosses (else the nearest). Streets are fitted twice: with residuals and distances to the
plate point (``streets``: the ``street_*`` settings) and to the span (``street_spans``: the
``span_*`` settings of ``street_spans``). From those pairs:

* ``facing_weight``: the share of true associations that obey the facing rule beyond chance.
  With the view angle ``a = |facing - (bearing + 180)|`` modelled as a mixture of
  ``U(0, L)`` (facing-consistent, ``L = view_limit + 2 compass sigmas``) and ``U(0, 180)``
  (any direction), the maximum-likelihood weight of the first term is
  ``(s - L / 180) / (1 - L / 180)`` with ``s`` the share of ``a <= L``.
* ``off_point_share`` and ``position_sigma_m`` (places; streets likewise): how many signs hang
  away from the map's point, and how far. The bearing residual ``r`` (measured bearing minus
  bearing to the map's point, seen from the truth) is modelled as ``(1 - q) N(0, sigma_c) +
  q N(0, sigma_c^2 + atan(s / d)^2)`` (``sigma_c`` the engine's compass sigma, ``d`` the
  distance to the map point) with a 5 % outlier share; ``(q, s)`` is the maximum-likelihood
  pair on a grid.
* ``range_tail_m``: beyond the map's reading range ``R`` the distance likelihood falls as
  ``exp(-((d - R) / tail)^2 / 2)``; ``tail`` is the maximum-likelihood half-normal scale of the
  overshoots up to 60 m (the share beyond ``R`` reported).

Run: ``.venv/bin/python tools/fit_sign_visibility.py [--cities vancouver,moscow] [--poses 300]``;
writes ``benchmarks/results/sign_visibility_fit.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
from _common import EXTRACTS, independent_poses, save, shared_data, true_landmarks  # noqa: E402

from geosense.geo import angle_diff_deg, bearing_deg  # noqa: E402
from geosense.osm.build import build_map  # noqa: E402
from geosense.signs.config import SignConfig  # noqa: E402
from geosense.signs.spans import span_residual, spans_for_map  # noqa: E402

FILES = EXTRACTS


def pairs(city: str, poses: int, seed: int) -> dict[str, np.ndarray]:
    """Per true association: view angle (deg), bearing residual (deg), distance to the map
    point (m), map range (m), is-street."""
    osm = shared_data() / "osm" / FILES[city]
    m = build_map(osm)
    spans = spans_for_map(m)
    candidates = true_landmarks(m)
    rows = []
    for xy, r in independent_poses(m, osm, poses, seed):
        for ph in r["photos"]:
            v = ph["visible"][0]
            street = v["kind"] == "highway"
            idx = candidates(v)
            if not idx:
                continue
            idx_a = np.asarray(idx)
            seen = float(ph["heading_deg"])
            d = np.hypot(*(m.xy[idx_a] - xy).T)
            j = int(idx_a[np.argmin(d)])
            res = float(angle_diff_deg(seen, bearing_deg(xy, m.xy[j])))
            dist = float(d.min())
            res_s, dist_s = res, dist
            if street:  # with spans: the span the sight line crosses, or the nearest
                r, ds = span_residual(
                    xy[None],
                    spans[idx_a, 0],
                    spans[idx_a, 1],
                    np.full(len(idx_a), math.radians(seen)),
                )
                k = int(np.argmin(np.abs(r) * 100.0 + ds))
                res_s, dist_s = math.degrees(float(r[k])), float(ds[k])
            view = abs(float(angle_diff_deg(m.facing_deg[j], seen + 180.0)))
            rows.append((view, res, dist, float(m.range_m[j]), street, res_s, dist_s))
    a = np.asarray(rows, dtype=np.float64)
    return {
        "view": a[:, 0],
        "res": a[:, 1],
        "dist": a[:, 2],
        "range": a[:, 3],
        "street": a[:, 4].astype(bool),
        "res_span": a[:, 5],
        "dist_span": a[:, 6],
    }


def facing_weight(view: np.ndarray, limit_deg: float) -> tuple[float, float]:
    """(ML weight of the facing-consistent term, share inside ``limit_deg``)."""
    s = float(np.mean(view <= limit_deg))
    f = limit_deg / 180.0
    return max(0.0, (s - f) / (1.0 - f)), s


def position_model(res: np.ndarray, dist: np.ndarray, sigma_c_deg: float) -> tuple[float, float]:
    """ML ``(share off the point q, spread s in m)`` of the bearing residuals ``res`` (deg) at
    distances ``dist`` (m): ``(1 - q) N(0, sigma_c) + q N(0, sigma_c^2 + atan(s / d)^2)``,
    with a 5 % uniform outlier share."""
    grid_s = np.concatenate(
        [np.arange(1.0, 10.0, 0.5), np.arange(10.0, 80.0, 2.0), np.arange(80.0, 201.0, 10.0)]
    )
    grid_q = np.linspace(0.0, 1.0, 21)
    r = np.radians(res)
    sc2 = math.radians(sigma_c_deg) ** 2
    sharp = np.exp(-0.5 * r**2 / sc2) / np.sqrt(2 * math.pi * sc2)
    best, best_ll = (0.0, 0.0), -np.inf
    for s in grid_s:
        var = sc2 + np.arctan(s / np.maximum(dist, 1.0)) ** 2
        wide = np.exp(-0.5 * r**2 / var) / np.sqrt(2 * math.pi * var)
        for q in grid_q:
            dens = (1.0 - q) * sharp + q * wide
            ll = float(np.log(0.95 * dens + 0.05 / (2 * math.pi)).sum())
            if ll > best_ll:
                best, best_ll = (float(q), float(s)), ll
    return best


def range_tail(dist: np.ndarray, rng_m: np.ndarray) -> tuple[float, float]:
    """(ML half-normal scale of the overshoots ``0 < d - R <= 60`` m, share beyond R); larger
    overshoots (the point of a park or a square hundreds of metres inside it) are left to the
    outlier component."""
    over = dist - rng_m
    beyond = over[(over > 0) & (over <= 60.0)]
    if not len(beyond):
        return 0.0, 0.0
    return float(np.sqrt(np.mean(beyond**2))), float(np.mean(over > 0))


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cities", default="vancouver,moscow", help="pooled, comma-separated")
    ap.add_argument("--poses", type=int, default=300)
    ap.add_argument("--seed", type=int, default=101)
    args = ap.parse_args(argv)
    cfg = SignConfig()
    limit = min(180.0, cfg.view_limit_deg + cfg.view_noise_sigmas * cfg.compass_sigma_deg)
    cities = args.cities.split(",")
    bad = [c for c in cities if c not in FILES]
    if bad:
        sys.exit(f"unknown city {bad[0]!r} (one of {', '.join(sorted(FILES))})")
    each = [pairs(c, args.poses, args.seed) for c in cities]
    p = {k: np.concatenate([e[k] for e in each]) for k in each[0]}
    out: dict = {"cities": cities, "poses": args.poses, "seed": args.seed, "limit_deg": limit}
    for kind, sel, sfx in (
        ("places", ~p["street"], ""),
        ("streets", p["street"], ""),
        ("street_spans", p["street"], "_span"),
    ):
        w, s = facing_weight(p["view"][sel], limit)
        q, sig = position_model(p["res" + sfx][sel], p["dist" + sfx][sel], cfg.compass_sigma_deg)
        tail, share = range_tail(p["dist" + sfx][sel], p["range"][sel])
        out[kind] = {
            "pairs": int(sel.sum()),
            "share_facing": s,
            "facing_weight": w,
            "off_point_share": q,
            "position_sigma_m": sig,
            "share_beyond_range": share,
            "range_tail_m": tail,
        }
    ws = np.asarray([out["places"]["facing_weight"], out["streets"]["facing_weight"]])
    ns = np.asarray([out["places"]["pairs"], out["streets"]["pairs"]])
    out["facing_weight_all"] = float((ws * ns).sum() / ns.sum())
    print(json.dumps(out, indent=1))
    save("sign_visibility_fit", out)
    return out


if __name__ == "__main__":
    main()

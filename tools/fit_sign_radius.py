"""Choose the misfit radius' constants (``radius_prior_factor``, ``radius_prior_dof``,
``radius_misfit_m``) on held-out cities (not reported ones).

Per city: both protocols of ``benchmarks/bench_signs_protocols.py`` (independent and current,
with and without the phone GPS fix, ``--poses``, ``--seed``) and, when ``bench_signs_honest.py``
has cached them under ``--walks DIR`` (``DIR/CITY-30-5/words.json``), the image walks. Every
pose is solved once with the default engine; what the radius rule needs is kept per located
pose: the error, the particles' radius ``r`` of the answer's mode, the radius of its doubt
(``"ambiguous"``: covering the hypotheses or reaching the fix), and the bearing residuals of
the observations the mode explains, and with a GPS prior the answer's distance from the fix in
accuracies. Then the rule of :mod:`geosense.signs.misfit`,
``max(sqrt((F r)^2 + m^2 max(F^2 - c, 0)), doubt)``, is applied offline over a grid of ``k``,
``nu0``, ``m``, the excess threshold ``c`` (the default is ``c = 1``), ``g``, whether the GPS
fix counts in ``F`` (``SignConfig.radius_counts_gps``), and ``d``, whether the particles'
radius is widened for words sharing a photo's compass error (``SignConfig.radius_per_photo``),
and the settings are
ranked by how far each row's share of truths inside the radius is from 60-80 % (plus a fifth
of the distance from 70 %). Vancouver's independent protocol is left out by default
(``--skip``): its answers are mostly wrong associations that no radius should cover.

Run: ``.venv/bin/python tools/fit_sign_radius.py [--cities vancouver,moscow] [--poses 80]
[--seed 7] [--walks /tmp/honest] [--check munich,helsinki] [--name NAME]``; ``--check`` prints
the chosen setting's shares on other cities (measured after the choice). Writes
``benchmarks/results/sign_radius_fit.json`` (or ``NAME.json``).
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from _common import save, shared_data  # noqa: E402
from bench_signs_honest import solve  # noqa: E402
from bench_signs_protocols import (  # noqa: E402
    CITIES,
    HELD_OUT,
    current_cases,
    independent_cases,
)

from geosense.osm.build import build_map  # noqa: E402
from geosense.signs.config import SignConfig  # noqa: E402
from geosense.signs.locate import locate_signs  # noqa: E402
from geosense.signs.misfit import bearing_residuals_deg, photo_design_factor  # noqa: E402

GRID = {
    "k": [1.25, 1.5, 2.0, 2.5, 3.0],
    "nu0": [0.1, 0.25, 0.5, 1.0],
    "m": [2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 16.0, 20.0, 25.0],
    "c": [0.5, 1.0, 1.5, 2.0],
    "g": [False, True],
    "d": [False, True],
}


def record(
    m: Any, est: Any, truth: np.ndarray, gps: dict[str, Any] | None = None
) -> dict[str, Any] | None:
    """What the radius rule needs of one located answer (None: not located); ``gps``: the fix
    the filter used as a prior."""
    if not est.located or est.result is None:
        return None
    res = est.result
    live = [o for o in est.observations if len(o)]
    explained = [(o, li) for o, li in zip(live, res.modes[0].landmarks, strict=True) if li >= 0]
    pairs = [(o.bearing_deg, li) for o, li in explained]
    resid = (
        bearing_residuals_deg(
            res.xy, np.asarray(m.xy)[[li for _, li in pairs]], [b for b, _ in pairs]
        )
        if pairs
        else np.zeros(0)
    )
    return {
        "err": float(np.hypot(*(est.xy - truth))),
        "r": float(res.radius_m),
        # with the particles' radius alone, an "ambiguous" answer's radius is its doubt's
        "doubt": float(est.radius_m) if est.status != "ok" else 0.0,
        "resid": [float(v) for v in resid],
        "gps_z": _gps_z(m, res.xy, gps),
        "photo_factor": photo_design_factor([o.reading.reading.image for o, _ in explained]),
    }


def _gps_z(m: Any, xy: np.ndarray, gps: dict[str, Any] | None) -> float | None:
    """The estimate's distance from the fix in accuracies, capped at the filter's GPS gate
    (what :func:`geosense.signs.locate.radius_factor` counts), or None without a fix."""
    if gps is None:
        return None
    d = float(np.hypot(*(np.asarray(xy) - np.asarray(m.frame.xy(gps["lat"], gps["lon"])))))
    return min(d / float(gps["accuracy_m"]), SignConfig().gps_gate_sigmas)


def city_rows(city: str, poses: int, seed: int, walks: Path | None) -> dict[str, list[dict]]:
    """Per protocol row (``"independent"``, ``"current + gps"``, ``"walks"``, ...): the
    records of the located poses, solved with the default engine and the particles' radius."""
    osm = shared_data() / "osm" / {**CITIES, **HELD_OUT}[city]
    m = build_map(osm)
    cfg = SignConfig(radius_model="floor", radius_floor_m=0.0)  # the radius, before any rule
    out: dict[str, list[dict]] = {}
    protocols = {
        "independent": independent_cases(m, osm, poses, seed),
        "current": current_cases(m, poses, seed),
    }
    for name, cases in protocols.items():
        for gps in (False, True):
            rows = []
            for i, c in enumerate(cases):
                kw = {"gps": c["gps"]} if gps else {}
                est = locate_signs(
                    m, c["readings"], rng=np.random.default_rng(10_000 + i), config=cfg, **kw
                )
                rows.append(record(m, est, c["xy"], c["gps"] if gps else None))
            out[f"{name}{' + gps' if gps else ''}"] = [r for r in rows if r is not None]
    cache = walks / f"{city}-30-5" / "words.json" if walks else None
    if cache is not None and cache.exists():
        cases = json.loads(cache.read_text())
        for gps in (False, True):
            rows = []
            for c in cases:
                est = solve(m, c, cfg, gps)
                truth = np.asarray(m.frame.xy(c["lat"], c["lon"]), np.float64)
                rows.append(record(m, est, truth, c["gps"] if gps else None))
            out[f"walks{' + gps' if gps else ''}"] = [r for r in rows if r is not None]
    return out


def inside(
    rows: list[dict], k: float, nu0: float, mm: float, c: float, g: bool, d: bool, sigma: float
) -> float:
    """Share of ``rows`` whose truth lies inside the rule's radius."""
    hits = 0
    for r in rows:
        rp = r["r"] * (r["photo_factor"] if d else 1.0)
        res = np.asarray(r["resid"])
        dof = max(len(res) - 2, 0)
        z = r.get("gps_z") if g else None
        chi2 = float(np.sum((res / sigma) ** 2)) if dof else 0.0
        if z is not None:  # the fix: a 2-D observation (misfit.variance_factor)
            dof = len(res)
            chi2 = float(np.sum((res / sigma) ** 2)) + z**2 if dof else 0.0
        f2 = (nu0 * k**2 + chi2) / (nu0 + dof)
        rad = max(np.sqrt(f2 * rp**2 + mm**2 * max(f2 - c, 0.0)), r["doubt"])
        hits += r["err"] <= rad
    return hits / len(rows) if rows else float("nan")


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cities", default="vancouver,moscow")
    ap.add_argument("--check", default="", help="cities to report the chosen setting on")
    ap.add_argument("--poses", type=int, default=80)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--walks", type=Path, default=None, help="bench_signs_honest.py --work DIR")
    ap.add_argument("--skip", default="vancouver independent,vancouver independent + gps")
    ap.add_argument("--name", default="sign_radius_fit", help="benchmarks/results/NAME.json")
    args = ap.parse_args(argv)
    sigma = SignConfig().compass_sigma_deg
    skip = set(args.skip.split(",")) if args.skip else set()
    held = {
        f"{c} {k}": v
        for c in args.cities.split(",")
        for k, v in city_rows(c, args.poses, args.seed, args.walks).items()
        if f"{c} {k}" not in skip
    }
    ranked = []
    for k, nu0, mm, c, g, d in itertools.product(*GRID.values()):
        vals = [inside(rows, k, nu0, mm, c, g, d, sigma) for rows in held.values()]
        dev = sum(max(0.0, 0.6 - v) + max(0.0, v - 0.8) + 0.2 * abs(v - 0.7) for v in vals)
        ranked.append(
            {"k": k, "nu0": nu0, "m": mm, "c": c, "g": g, "d": d, "score": dev, "inside": vals}
        )
    ranked.sort(key=lambda r: r["score"])
    print("rows:", list(held))
    for r in ranked[:8]:
        head = f"  k {r['k']} nu0 {r['nu0']} m {r['m']} c {r['c']} g {r['g']} d {r['d']}"
        print(f"{head}: score {r['score']:.3f}", [round(100 * v) for v in r["inside"]])
    d = SignConfig()
    now = (d.radius_prior_factor, d.radius_prior_dof, d.radius_misfit_m, 1.0)
    now += (d.radius_counts_gps, d.radius_per_photo)
    at = next(i for i, r in enumerate(ranked) if tuple(r[x] for x in GRID) == now)
    print(f"  the default {now}: rank {at + 1}, score {ranked[at]['score']:.3f}",
          [round(100 * v) for v in ranked[at]["inside"]])  # fmt: skip
    best = ranked[0]
    out: dict[str, Any] = {
        "rows": list(held),
        "best": best,
        "default": ranked[at],
        "top": ranked[:20],
        "check": {},
    }
    for city in [c for c in args.check.split(",") if c]:
        for k, rows in city_rows(city, args.poses, args.seed, args.walks).items():
            v = inside(rows, *(best[x] for x in GRID), sigma)
            out["check"][f"{city} {k}"] = v
            print(f"  check {city} {k}: {v:.0%} of {len(rows)}")
    save(args.name, out)
    return out


if __name__ == "__main__":
    main()

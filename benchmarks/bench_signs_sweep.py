"""A quick sweep of sign-engine settings on both protocols of one city, in one process.

The held-out choices of ``docs/signs.md`` ("The map as the anchor, continued") on 200 poses:
for each ``NAME:key=value,key=value`` spec (JSON values; an empty spec is the default) the
independent and the current protocol's poses (``bench_signs_protocols.independent_cases`` /
``current_cases``, the same poses for every spec), with ``--gps`` also with the phone fix.
Per row: mean / median error, within 10 m, unknown, confident far-off answers, truth inside
the radius, CPU ms per solve (median).

Run: ``.venv/bin/python benchmarks/bench_signs_sweep.py vancouver --poses 200 --seed 101
[--gps] --name NAME 'geo:visibility="geometry"' 'geo all:visibility="geometry",weighting="all"'``;
writes ``benchmarks/results/NAME.json``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import save
from bench_signs_protocols import CITIES, HELD_OUT, city_protocols, run

from geosense.config import settings as set_strings
from geosense.signs.config import SignConfig


def parse_spec(spec: str) -> tuple[str, dict[str, Any]]:
    """``"name:k=v,k=v"`` -> ``(name, {k: json(v)})``.

    >>> parse_spec('geo all:visibility="geometry",weighting="all"')
    ('geo all', {'visibility': 'geometry', 'weighting': 'all'})
    """
    name, _, kv = spec.partition(":")
    return name, set_strings(list(filter(None, kv.split(","))))


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("city", choices=sorted({**CITIES, **HELD_OUT}))
    ap.add_argument("specs", nargs="+")
    ap.add_argument("--poses", type=int, default=200)
    ap.add_argument("--seed", type=int, default=101)
    ap.add_argument("--gps", action="store_true")
    ap.add_argument("--name", default="signs_sweep")
    args = ap.parse_args(argv)
    specs = [parse_spec(s) for s in args.specs]
    m, protocols = city_protocols(args.city, args.poses, args.seed)
    rows: dict[str, Any] = {}
    for name, settings in specs:
        cfg = SignConfig().replace(**settings)
        line = f"{args.city[:4]} {name:24s}"
        rows[name] = {"settings": settings}
        for pname, cases in protocols.items():
            for gps in (False, True) if args.gps else (False,):
                r = run(m, cases, cfg, gps)
                r.pop("per_pose")
                label = pname + (" + gps" if gps else "")
                rows[name][label] = r
                line += (
                    f" | {label} {r['mean_error_m']:6.1f} {r['median_error_m']:4.1f} "
                    f"{r['within_10m']:4.0%} u{r['unknown']:3.0%} f{r['ok_far_confident']} "
                    f"in{r['inside_radius']:4.0%} {r['cpu_ms_median']:4.1f}ms"
                )
        print(line, flush=True)
    res = {"city": args.city, "poses": args.poses, "seed": args.seed, "rows": rows}
    save(args.name, res)
    return res


if __name__ == "__main__":
    main()

"""Issue #15: the anchoring stage's CPU cost on cached scenes, this tree against a reference.

Each query of a simulated crowd collection goes through ``geotag_photo`` once with the map
(``bench_photos_variants.capture``: the scene, registration, tags, AMIGO fit and compass
readings the anchoring stage gets), then ``anchor_on_map`` runs on those inputs with this
tree's ``geosense.photos.anchor`` and with each reference module (an older ``anchor.py``
written to a file, e.g. ``git show REV:src/geosense/photos/anchor.py > /tmp/ref.py``),
interleaved ``--reps`` times (the least CPU time per call is kept: the machine is shared).
Every answer (status, reason, similarity, best and runner-up hypotheses with their cost
terms, the ``details.anchors`` report) is compared with this tree's: a speed-up must not
change any of them.

Run: ``.venv/bin/python benchmarks/bench_photos_anchor_cost.py --work /tmp/ph-s6 --city munich
--seed 6 --ref /tmp/ref.py --name photos_anchor_cost_munich_s6`` (``--work`` as
``bench_photos_variants.py``'s, built when missing).
"""

from __future__ import annotations

import importlib.util
import json
import statistics
import sys
import time
from dataclasses import asdict, fields
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import save, shared_data
from bench_photos_variants import capture, prepare


def load_module(path: Path, name: str) -> ModuleType:
    """Import ``path`` as module ``name`` (a reference copy of ``photos/anchor.py``)."""
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        sys.exit(f"cannot import {path}")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def answer_key(res: Any) -> str:
    """Everything an :class:`Anchoring` answers, as exact text (floats by ``repr``)."""

    def hyp(h: Any) -> Any:
        if h is None:
            return None
        centre = [repr(float(v)) for v in h.centre_xy]
        terms = sorted((k, repr(v)) for k, v in h.terms.items())
        return [repr(h.theta_deg), repr(h.scale), h.reflect, centre, repr(h.cost), terms]

    sim = res.sim
    return json.dumps([
        res.status, res.reason,
        None if sim is None else [repr(sim.u), repr(sim.v), repr(sim.tx), repr(sim.ty),
                                  sim.reflect],
        hyp(res.best), hyp(res.second), res.anchors,
    ], sort_keys=True, default=str)  # fmt: skip


def run(rows: list[dict[str, Any]], mods: dict[str, ModuleType], reps: int,
        overrides: dict[str, Any]) -> dict[str, Any]:  # fmt: skip
    """CPU seconds per query and module, and the queries whose answer differs from
    ``mods["tree"]``'s."""
    per = []
    for row in rows:
        if "kw" not in row:
            continue
        cpu: dict[str, float] = {}
        key: dict[str, str] = {}
        status = ""
        for _ in range(reps):
            for name, mod in mods.items():
                kw = dict(row["kw"])
                known = {f.name for f in fields(mod.AnchorSettings)}
                base = {k: v for k, v in asdict(kw["settings"]).items() if k in known}
                base.update({k: v for k, v in overrides.items() if k in known})
                kw["settings"] = mod.AnchorSettings(**base)
                kw["rng"] = np.random.default_rng(0)
                t = time.process_time()
                res = mod.anchor_on_map(row["scene"], **kw)
                t = time.process_time() - t
                cpu[name] = min(cpu.get(name, float("inf")), t)
                key[name] = answer_key(res)
                status = res.status if name == "tree" else status
        same = {n: key[n] == key["tree"] for n in mods}
        per.append({"query": row["query"], "status": status, "cpu_s": cpu, "same_answer": same})
        cols = [f"{n} {cpu[n]:.3f} s{'' if same[n] else ' DIFFERENT'}" for n in mods]
        print(f"  {row['query']}: {status:13s} " + " | ".join(cols), flush=True)
    summary = {
        n: {
            "cpu_s_median": statistics.median(p["cpu_s"][n] for p in per) if per else None,
            "cpu_s_max": max(p["cpu_s"][n] for p in per) if per else None,
            "cpu_s_total": sum(p["cpu_s"][n] for p in per),
            "answers_different": sum(not p["same_answer"][n] for p in per),
        }
        for n in mods
    }
    return {"overrides": overrides, "queries": len(per), "summary": summary, "per_query": per}


def main() -> None:
    import argparse

    import geosense.photos.anchor as tree

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True, help="maps, dataset, index (reused)")
    ap.add_argument("--city", default="munich")
    ap.add_argument("--seed", type=int, default=6)
    ap.add_argument("--photos", type=int, default=120)
    ap.add_argument("--queries", type=int, default=10)
    ap.add_argument("--ref", type=Path, action="append", default=[],
                    help="a reference anchor.py (repeatable)")  # fmt: skip
    ap.add_argument("--reps", type=int, default=2, help="interleaved runs per call [2]")
    ap.add_argument("--set", action="append", default=[],
                    help="AnchorSettings key=value for every module (a variant)")  # fmt: skip
    ap.add_argument("--signs", action="store_true",
                    help="capture with anchor_signs=True (the default); else off")  # fmt: skip
    ap.add_argument("--name", default=None, help="results/<name>.json (default: not saved)")
    args = ap.parse_args()
    from geosense.config import settings

    mods: dict[str, ModuleType] = {"tree": tree}
    for i, r in enumerate(args.ref):
        mods[f"ref{i}:{r.name}"] = load_module(r, f"_anchor_ref{i}")
    m, ds, idx = prepare(shared_data(), args.work, args.city, args.photos, args.queries,
                         args.seed)  # fmt: skip
    rows = capture(m, ds, idx, signs=args.signs)
    out = {"city": args.city, "seed": args.seed, "signs": args.signs,
           "refs": [str(r) for r in args.ref],
           **run(rows, mods, args.reps, settings(args.set))}  # fmt: skip
    for n, s in out["summary"].items():
        print(f"{n}: median {s['cpu_s_median']:.3f} s CPU per query, total "
              f"{s['cpu_s_total']:.2f} s, answers different from the tree's: "
              f"{s['answers_different']} / {out['queries']}")  # fmt: skip
    if args.name:
        save(args.name, out)


if __name__ == "__main__":
    main()

"""Map build time and peak memory on real extracts (Munich Altstadt, Helsinki, Vancouver).

Each build runs in its own process so its peak resident memory (``ru_maxrss``) is its own.
Run: ``.venv/bin/python benchmarks/bench_maps.py``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import save, shared_data

CHILD = r"""
import json, resource, sys, tempfile, time
t0 = time.perf_counter()
from geosense.osm.build import build_map
t1 = time.perf_counter()
m = build_map(sys.argv[1])
t2 = time.perf_counter()
with tempfile.TemporaryDirectory() as d:
    m.save(d + "/m")
    t3 = time.perf_counter()
    from geosense.maps import LandmarkMap
    LandmarkMap.load(d + "/m")
    t4 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "build_s": t2 - t1, "save_s": t3 - t2, "load_s": t4 - t3,
                  "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "landmarks": len(m), "streets": len(m.streets), "buildings": len(m.buildings)}))
"""


def main() -> None:
    osm = shared_data() / "osm"
    rows = {}
    for name in ("munich_altstadt", "helsinki", "vancouver"):
        f = osm / f"{name}.osm.pbf"
        out = subprocess.run(
            [sys.executable, "-c", CHILD, str(f)], capture_output=True, text=True, check=True
        )
        r = json.loads(out.stdout.strip().splitlines()[-1])
        r["file_mib"] = f.stat().st_size / 2**20
        r["build_s_per_file_mib"] = r["build_s"] / r["file_mib"]
        rows[name] = r
    print(
        f"{'extract':18s} {'MiB':>6s} {'build s':>8s} {'s/MiB':>6s} {'save s':>7s} {'load s':>7s} "
        f"{'peak MiB':>9s} {'landmarks':>9s}"
    )
    for name, r in rows.items():
        print(
            f"{name:18s} {r['file_mib']:6.2f} {r['build_s']:8.2f} {r['build_s_per_file_mib']:6.2f} "
            f"{r['save_s']:7.2f} {r['load_s']:7.2f} {r['peak_rss_mib']:9.0f} {r['landmarks']:9d}"
        )
    base = rows["munich_altstadt"]
    for r in rows.values():
        r["build_time_ratio_vs_munich"] = r["build_s"] / base["build_s"]
    save("maps", rows)


if __name__ == "__main__":
    main()

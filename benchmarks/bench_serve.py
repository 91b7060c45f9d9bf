"""``geosense serve``: latency and throughput of the HTTP API, side by side in one run with the
command line per pose and with the in-process solve, and the memory of a loaded server.

* Requests: distinct sign poses on the Munich Altstadt map (``generate_poses``: three visible
  signs within 40 m, 8 deg compass noise), each with its own seed; no two bodies alike, and
  the server caches no answers.
* ``in_process``: what the server does inside its sign lane (parse, solve, serialize), called
  directly in this process on the same requests: the floor any server could reach.
* ``http``: ``POST /v1/signs/locate`` against a real ``geosense serve`` process on 127.0.0.1,
  1 client and 8 concurrent clients (``httpx.AsyncClient``, one keep-alive connection each,
  running on the same 2 cores as the server), with ``--workers 1`` and ``--workers 2``;
  p50/p95 round trip, requests/s, and the server's own queue and solve time per request
  (its ``Server-Timing`` header).
  The CPU time the server's processes and the client spend per request is measured too
  (``/proc``): on a shared machine it is steadier than wall-clock time, and the server's CPU
  per request minus the in-process CPU per request is what HTTP adds.
* ``cli``: ``geosense signs locate --map MAP OBS.json --json`` as a process per pose.
* ``photos``: ``POST /v1/photos/locate`` on a cached scene of the Strecha fountain (indexed
  here, as ``bench_photos.py`` does): distinct queries (cropped re-encodings of collection
  photos), sequential p50, and 4 sent at once.
* ``memory``: resident memory of a server with the Munich and Helsinki maps and the fountain
  index loaded (after start, and its peak after the load), per process.

Run: ``.venv/bin/python benchmarks/bench_serve.py`` (about 5 min on 2 cores); writes
``benchmarks/results/serve.json``. The load average is recorded before and after.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import save, shared_data


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def _summary_ms(values_s: list[float]) -> dict[str, float]:
    ms = [1000 * v for v in values_s]
    return {"p50_ms": _pct(ms, 50), "p95_ms": _pct(ms, 95), "mean_ms": float(np.mean(ms))}


def _rss_kb(pid: int, field: str = "VmRSS") -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    return 0


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of one process so far (``/proc/PID/stat``)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        out.extend(int(x) for x in text)
    return out


# ------------------------------------------------------------------------------- data
def build_maps(data: Path, work: Path) -> dict[str, Path]:
    from geosense.osm.build import build_map

    out = {}
    for name, pbf in (("munich", "munich_altstadt.osm.pbf"), ("helsinki", "helsinki.osm.pbf")):
        out[name] = work / name
        build_map(data / "osm" / pbf).save(out[name])
    return out


def sign_requests(map_dir: Path, n: int, seed: int) -> list[dict[str, Any]]:
    from geosense.maps import LandmarkMap
    from geosense.sim.sign_observations import generate_poses

    m = LandmarkMap.load(map_dir)
    poses = generate_poses(m, n, np.random.default_rng(seed))
    return [
        {
            "map": map_dir.name,
            "observations": [
                {"text": r.text, "bearing_deg": r.bearing_deg, "confidence": r.confidence}
                for r in p.readings
            ],
            "gps": None,
            "seed": 100_000 + k,
        }
        for k, p in enumerate(poses)
    ]


def fountain_index(data: Path, work: Path) -> dict[str, Any]:
    """The fountain indexed as in bench_photos.py, its scene cached by one query, and distinct
    query photos that are not in the collection."""
    from PIL import Image

    from geosense.photos.groundtruth import load_ground_truth, noisy_tags, write_tagged_copies
    from geosense.photos.index import IndexConfig, build_index
    from geosense.photos.locate import PhotoConfig, geotag_photo

    ds = data / "multiview" / "strecha_fountain_P11"
    gt = load_ground_truth(ds)
    tags = noisy_tags(gt, 1.0, np.random.default_rng(2026))
    photos = write_tagged_copies(ds, gt, tags, work / "photos", accuracy_m=1.0, max_size=1024)
    t = time.perf_counter()
    build_index(
        photos, work / "index", config=IndexConfig(max_image_size=1024, max_num_features=2048)
    )
    index_s = time.perf_counter() - t
    queries = []
    for k, name in enumerate(gt.names):
        crop = 4 + 2 * k
        with Image.open(photos / name) as im:
            w, h = im.size
            q = work / f"query-{k:02d}-{name}"
            im.crop((crop, crop, w - crop, h - crop)).save(q, quality=90)
        queries.append(q)
    t = time.perf_counter()
    first = geotag_photo(work / "index", queries[0], config=PhotoConfig())
    return {
        "index": work / "index",
        "queries": queries[1:],
        "index_s": index_s,
        "first_query_s": time.perf_counter() - t,
        "first_query_status": first.status,
    }


# ------------------------------------------------------------------------------- measures
def in_process(map_dir: Path, bodies: list[dict[str, Any]]) -> dict[str, Any]:
    """The server's own sign-lane work (engine.locate + the JSON document + bytes), in this
    process, after the same warm-up the server does."""
    from geosense.serve.app import json_bytes
    from geosense.serve.engines import MapEngine, estimate_document

    engine = MapEngine.open(map_dir.name, map_dir)
    wall, cpu, ok = [], [], 0
    for b in bodies:
        w0, c0 = time.perf_counter(), time.process_time()
        doc = estimate_document(engine.locate(b, seed=b["seed"]), "json")
        json_bytes(doc)
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
        ok += doc["status"] == "ok"
    return {
        "requests": len(bodies),
        "located": ok,
        **_summary_ms(wall),
        "cpu_p50_ms": 1000 * _pct(cpu, 50),
        "cpu_mean_ms": 1000 * float(np.mean(cpu)),
    }


def cli_per_pose(map_dir: Path, bodies: list[dict[str, Any]], work: Path) -> dict[str, Any]:
    wall = []
    for k, b in enumerate(bodies):
        obs = work / f"obs-{k}.json"
        obs.write_text(json.dumps({"observations": b["observations"], "gps": None}))
        cmd = [sys.executable, "-m", "geosense.cli", "signs", "locate", "--map", str(map_dir),
               str(obs), "--json", "--seed", str(b["seed"])]  # fmt: skip
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        wall.append(time.perf_counter() - t)
    return {"poses": len(bodies), **_summary_ms(wall)}


class Server:
    def __init__(self, args: list[str], log: Path, workers: int = 1) -> None:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = open(log, "wb")
        cmd = [sys.executable, "-m", "geosense.cli", "serve", *args, "--port", str(self.port)]
        t = time.perf_counter()
        self.proc = subprocess.Popen(cmd, stdout=self.log, stderr=subprocess.STDOUT)
        ready: set[int] = set()  # every worker answers (each loads its own maps)
        while len(ready) < workers:
            if self.proc.poll() is not None:
                sys.exit(f"server exited {self.proc.returncode}; see {log}")
            try:
                r = httpx.get(self.url + "/healthz", timeout=2)  # a new connection each time
                if r.status_code == 200:
                    ready.add(r.json()["pid"])
                    continue
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        self.start_s = time.perf_counter() - t

    def pids(self) -> list[int]:
        return [self.proc.pid, *_children(self.proc.pid)]

    def memory_mb(self, field: str = "VmRSS") -> dict[str, float]:
        per = {str(p): _rss_kb(p, field) / 1024 for p in self.pids()}
        return {"per_process_mb": per, "total_mb": sum(per.values())}

    def cpu_s(self) -> float:
        return sum(_cpu_s(p) for p in self.pids())

    def stop(self) -> int:
        self.proc.send_signal(signal.SIGTERM)
        code = self.proc.wait(timeout=120)
        self.log.close()
        return code


def signs_load(
    srv: Server, bodies: list[dict[str, Any]], clients: int, client: str = "httpx"
) -> dict[str, Any]:
    """:func:`_signs_load` (with the ``client`` library) plus the CPU
    time per request of the server's processes and of the client (this process), which share
    the machine's cores."""
    pids = srv.pids()
    s0, c0 = {p: _cpu_s(p) for p in pids}, time.process_time()
    res = asyncio.run(_signs_load(srv.url, bodies, clients, client))
    res["client"] = client
    used = {p: _cpu_s(p) - s0[p] for p in pids}
    res["server_cpu_ms_per_request"] = 1000 * sum(used.values()) / len(bodies)
    # how the work split between the processes (the kernel hands connections to workers)
    res["server_cpu_s_per_process"] = {str(p): round(v, 3) for p, v in used.items()}
    res["client_cpu_ms_per_request"] = 1000 * (time.process_time() - c0) / len(bodies)
    return res


class _Tally:
    """Round trips, statuses and the server's own ``Server-Timing`` of one load run."""

    def __init__(self) -> None:
        self.rtt: list[float] = []
        self.solve: list[float] = []
        self.wait: list[float] = []
        self.statuses: dict[int, int] = {}

    def add(self, rtt_s: float, status: int, server_timing: str) -> None:
        self.rtt.append(rtt_s)
        self.statuses[status] = self.statuses.get(status, 0) + 1
        parts = dict(p.strip().split(";dur=") for p in server_timing.split(","))
        self.wait.append(float(parts["queue"]) / 1000)
        self.solve.append(float(parts["solve"]) / 1000)

    def summary(self, clients: int, total_s: float) -> dict[str, Any]:
        return {
            "clients": clients,
            "requests": len(self.rtt),
            "statuses": {str(k): v for k, v in self.statuses.items()},
            "requests_per_s": len(self.rtt) / total_s,
            **_summary_ms(self.rtt),
            "server_solve_p50_ms": 1000 * _pct(self.solve, 50),
            "server_queue_p50_ms": 1000 * _pct(self.wait, 50),
            "server_queue_p95_ms": 1000 * _pct(self.wait, 95),
        }


async def _signs_load(
    url: str, bodies: list[dict[str, Any]], clients: int, client: str = "httpx"
) -> dict[str, Any]:
    """Every body sent once by ``clients`` concurrent clients, each on its own keep-alive
    connection: ``httpx.AsyncClient``, or aiohttp's client (``client="aiohttp"``: the same
    requests for a fifth of httpx's client CPU per request, which on a 2-core machine is CPU
    the server does not get)."""
    queue: asyncio.Queue[int] = asyncio.Queue()
    for i in range(len(bodies)):
        queue.put_nowait(i)
    tally = _Tally()

    async def with_httpx() -> None:
        async with httpx.AsyncClient(base_url=url, timeout=120.0) as c:
            await c.get("/healthz")  # open the connection outside the timing
            while not queue.empty():
                body = bodies[queue.get_nowait()]
                t = time.perf_counter()
                r = await c.post("/v1/signs/locate", json=body)
                tally.add(time.perf_counter() - t, r.status_code, r.headers["server-timing"])

    async def with_aiohttp() -> None:
        import aiohttp

        conn = aiohttp.TCPConnector(limit=1)
        timeout = aiohttp.ClientTimeout(total=120.0)
        async with aiohttp.ClientSession(url, connector=conn, timeout=timeout) as c:
            async with c.get("/healthz") as r:  # open the connection outside the timing
                await r.read()
            while not queue.empty():
                body = bodies[queue.get_nowait()]
                t = time.perf_counter()
                async with c.post("/v1/signs/locate", json=body) as r:
                    await r.read()
                    tally.add(time.perf_counter() - t, r.status, r.headers["server-timing"])

    one = with_httpx if client == "httpx" else with_aiohttp
    t0 = time.perf_counter()
    await asyncio.gather(*(one() for _ in range(clients)))
    return tally.summary(clients, time.perf_counter() - t0)


async def _photos(url: str, queries: list[Path], concurrent: int) -> dict[str, Any]:
    async with httpx.AsyncClient(base_url=url, timeout=600.0) as c:

        async def one(q: Path) -> tuple[float, int, str, bool]:
            t = time.perf_counter()
            r = await c.post(
                "/v1/photos/locate",
                data={"index": "fountain"},
                files={"photo": (q.name, q.read_bytes(), "image/jpeg")},
            )
            d = r.json()
            cached = bool(d.get("details", {}).get("scene_cached"))
            return time.perf_counter() - t, r.status_code, d.get("status", "?"), cached

        if concurrent == 1:
            res = [await one(q) for q in queries]
            total = sum(r[0] for r in res)
        else:
            t0 = time.perf_counter()
            res = await asyncio.gather(*(one(q) for q in queries[:concurrent]))
            total = time.perf_counter() - t0
    return {
        "queries": len(res),
        "concurrent": concurrent,
        "answered_200": sum(r[1] == 200 for r in res),
        "status_ok": sum(r[2] == "ok" for r in res),
        "scene_cached": sum(r[3] for r in res),
        "p50_s": statistics.median(r[0] for r in res),
        "max_s": max(r[0] for r in res),
        "wall_s": total,
    }


# ------------------------------------------------------------------------------- main
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--requests", type=int, default=600, help="sign requests per load run")
    ap.add_argument("--cli-poses", type=int, default=10)
    args = ap.parse_args()
    data = shared_data()
    out: dict[str, Any] = {"load_before": _load()}
    with tempfile.TemporaryDirectory(prefix="geosense-bench-serve-") as tmp_s:
        tmp = Path(tmp_s)
        maps = build_maps(data, tmp)
        bodies = sign_requests(maps["munich"], args.requests, seed=20)
        fountain = fountain_index(data, tmp / "fountain")
        out["fountain_index"] = {k: fountain[k] for k in ("index_s", "first_query_s",
                                                          "first_query_status")}  # fmt: skip
        print("in-process solve ...", flush=True)
        out["in_process"] = in_process(maps["munich"], bodies)
        print("command line per pose ...", flush=True)
        out["cli"] = cli_per_pose(maps["munich"], bodies[: args.cli_poses], tmp)
        serve_args = [
            "--map", f"munich={maps['munich']}", "--map", f"helsinki={maps['helsinki']}",
            "--index", f"fountain={fountain['index']}",
        ]  # fmt: skip
        runs: dict[str, Any] = {}
        setups = [
            ("workers_1", ["--workers", "1"], 1),
            ("workers_2", ["--workers", "2"], 2),
            ("sign_processes_2", ["--workers", "1", "--sign-processes", "2"], 1),
        ]
        for name, extra, workers in setups:
            print(f"server, {' '.join(extra)} ...", flush=True)
            srv = Server([*serve_args, *extra], tmp / f"server-{name}.log", workers)
            run: dict[str, Any] = {"start_s": srv.start_s, "memory_at_start": srv.memory_mb()}
            half = len(bodies) // 2
            if name != "workers_2":
                run["signs_1_client"] = signs_load(srv, bodies[:half], 1)
            run["signs_8_clients"] = signs_load(srv, bodies, 8)
            run["signs_8_clients_aiohttp"] = signs_load(srv, bodies, 8, client="aiohttp")
            if name == "workers_1":
                run["photos_sequential"] = asyncio.run(_photos(srv.url, fountain["queries"][:6], 1))
                run["photos_4_at_once"] = asyncio.run(_photos(srv.url, fountain["queries"][6:], 4))
            run["memory_peak"] = srv.memory_mb("VmHWM")
            run["exit_code"] = srv.stop()
            runs[name] = run
        print("server, 1 worker, no access log ...", flush=True)
        srv = Server([*serve_args, "--no-access-log"], tmp / "server-quiet.log")
        runs["workers_1_no_access_log"] = {
            "signs_1_client": signs_load(srv, bodies[: len(bodies) // 2], 1),
            "exit_code": srv.stop(),
        }
        out["http"] = runs
    one = out["http"]["workers_1"]["signs_1_client"]
    out["summary_8_clients_p50_ms"] = {
        f"{name} / {client}": round(run[key]["p50_ms"], 2)
        for name, run in out["http"].items()
        for key, client in (("signs_8_clients", "httpx"), ("signs_8_clients_aiohttp", "aiohttp"))
        if key in run
    }
    out["ratios"] = {
        "cli_over_http_1_client_p50": out["cli"]["p50_ms"] / one["p50_ms"],
        "http_1_client_over_in_process_p50": one["p50_ms"] / out["in_process"]["p50_ms"],
        "http_overhead_ms_p50": one["p50_ms"] - out["in_process"]["p50_ms"],
        "http_overhead_over_server_solve_ms_p50": one["p50_ms"] - one["server_solve_p50_ms"],
        "server_cpu_overhead_ms_per_request": one["server_cpu_ms_per_request"]
        - out["in_process"]["cpu_mean_ms"],
        "server_cpu_overhead_ms_per_request_no_access_log": out["http"]["workers_1_no_access_log"][
            "signs_1_client"
        ]["server_cpu_ms_per_request"]
        - out["in_process"]["cpu_mean_ms"],
    }
    out["load_after"] = _load()
    save("serve", out)
    print(
        json.dumps(
            {
                "8_clients_p50_ms": out["summary_8_clients_p50_ms"],
                "ratios": out["ratios"],
                "load": [out["load_before"], out["load_after"]],
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()

"""``geosense serve`` as a real process on 127.0.0.1: answers, a bounded load, concurrent photo
queries, graceful SIGTERM (requests in flight finish, exit 0), worker processes, and the
command line's one-line errors."""

from __future__ import annotations

import asyncio
import os
import socket
import threading
import time

import httpx
import numpy as np
import pytest
from cli_harness import assert_user_error, run_cli, run_inprocess
from serve_helpers import HELSINKI_OBS, LiveServer, free_port

pytestmark = pytest.mark.slow


def _jittered(n: int, seed: int) -> list[dict]:
    """``n`` distinct requests: the Helsinki trio with bearings moved by up to 3 degrees and
    a seed each (no two bodies alike, so nothing could be answered from a cache)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        obs = [
            {**o, "bearing_deg": float((o["bearing_deg"] + rng.uniform(-3, 3)) % 360)}
            for o in HELSINKI_OBS
        ]
        out.append({"map": "helsinki", "observations": obs, "seed": k})
    return out


async def _load(url: str, bodies: list[dict], clients: int) -> list[httpx.Response]:
    """Send every body once, ``clients`` at a time, each client on its own connection."""
    queue: asyncio.Queue[int] = asyncio.Queue()
    for i in range(len(bodies)):
        queue.put_nowait(i)
    answers: list[httpx.Response | None] = [None] * len(bodies)

    async def client() -> None:
        async with httpx.AsyncClient(base_url=url, timeout=60.0) as c:
            while not queue.empty():
                i = queue.get_nowait()
                answers[i] = await c.post("/v1/signs/locate", json=bodies[i])

    await asyncio.gather(*(client() for _ in range(clients)))
    return [a for a in answers if a is not None]


def test_bounded_load_against_the_live_server(live):
    assert live.url.startswith("http://127.0.0.1:")  # loopback only
    bodies = _jittered(240, seed=1)
    answers = asyncio.run(_load(live.url, bodies, clients=8))
    assert len(answers) == len(bodies)
    assert all(a.status_code == 200 for a in answers), {a.status_code for a in answers}
    docs = [a.json() for a in answers]
    assert all(d["status"] == "ok" for d in docs)
    info = httpx.get(live.url + "/v1/maps/helsinki").json()
    x0, y0, x1, y1 = info["bbox"]
    assert all(x0 <= d["lon"] <= x1 and y0 <= d["lat"] <= y1 for d in docs)
    # distinct requests got distinct answers
    assert len({(d["lat"], d["lon"]) for d in docs}) == len(docs)
    assert httpx.get(live.url + "/healthz").json()["lanes"]["signs"]["in_flight"] == 0


@pytest.mark.shared_data
def test_four_concurrent_photo_queries_all_answered(live):
    if live.fountain is None:
        pytest.skip("the fountain index needs ../shared/data")
    queries = live.fountain["queries"][1:5]

    async def main():
        async with httpx.AsyncClient(base_url=live.url, timeout=300.0) as c:
            return await asyncio.gather(
                *(
                    c.post(
                        "/v1/photos/locate",
                        data={"index": "fountain"},
                        files={"photo": (q.name, q.read_bytes(), "image/jpeg")},
                    )
                    for q in queries
                )
            )

    answers = asyncio.run(main())
    assert [a.status_code for a in answers] == [200] * 4
    docs = [a.json() for a in answers]
    assert [d["status"] for d in docs] == ["ok"] * 4
    assert all(d["details"]["scene_cached"] for d in docs)


def test_sigterm_lets_the_request_in_flight_finish_then_exits_0(
    helsinki_dir, sign_photos, tmp_path
):
    server = LiveServer(["--map", f"h={helsinki_dir}"], tmp_path / "log").start()
    pose = sign_photos[2]
    files = [
        ("photo", (p["path"].name, p["path"].read_bytes(), "image/jpeg")) for p in pose["photos"]
    ]
    heads = [str(p["heading_deg"]) for p in pose["photos"]]
    got: dict = {}

    def slow_request() -> None:  # text spotting of 4 photos: seconds
        got["r"] = httpx.post(
            server.url + "/v1/signs/locate-images",
            data={"heading_deg": heads, "seed": "1"},
            files=files,
            timeout=120.0,
        )

    t = threading.Thread(target=slow_request)
    t.start()
    try:
        deadline = time.monotonic() + 60
        while httpx.get(server.url + "/healthz").json()["lanes"]["ocr"]["in_flight"] == 0:
            assert time.monotonic() < deadline, "the photo request never started"
            time.sleep(0.05)
        code = server.stop()
    finally:
        t.join(timeout=120)
        server.kill()
    assert code == 0, server.output()
    assert got["r"].status_code == 200 and got["r"].json()["status"] == "ok"
    assert "Traceback" not in server.output()


def test_workers_share_the_port_and_stop_together(helsinki_dir, tmp_path):
    server = LiveServer(["--map", f"helsinki={helsinki_dir}", "--workers", "2"], tmp_path / "log")
    server.start()
    try:
        pids = set()
        for body in _jittered(40, seed=2):
            # a new connection each time: the kernel hands them to either worker
            pids.add(httpx.get(server.url + "/healthz").json()["pid"])
            r = httpx.post(server.url + "/v1/signs/locate", json=body)
            assert r.status_code == 200 and r.json()["status"] == "ok"
            if len(pids) == 2:
                break
        assert len(pids) == 2, pids
    finally:
        code = server.stop()
    assert code == 0, server.output()
    for pid in pids:  # no worker outlives the supervisor
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    assert "Traceback" not in server.output()


def test_sign_processes_answer_as_the_thread_does_and_spread_the_work(helsinki_dir, tmp_path):
    """``--sign-processes 2``: the same answers as the in-thread server for the same requests,
    concurrent ones solved by both solver processes; a solver killed between
    requests costs a 503 at most, then the pool answers again; SIGTERM stops everything."""
    bodies = _jittered(24, seed=3)
    plain = LiveServer(["--map", f"helsinki={helsinki_dir}"], tmp_path / "plain.log")
    plain.start()
    try:
        want = [httpx.post(plain.url + "/v1/signs/locate", json=b).json() for b in bodies]
    finally:
        assert plain.stop() == 0
    server = LiveServer(
        ["--map", f"helsinki={helsinki_dir}", "--sign-processes", "2"], tmp_path / "log"
    )
    server.start()
    try:
        lanes = httpx.get(server.url + "/healthz").json()["lanes"]
        assert lanes["signs"]["processes"] == 2
        solvers = lanes["signs"]["pids"]
        assert len(solvers) == 2 and set(solvers) <= set(_children(server.proc.pid)), solvers
        before = {p: _cpu_ticks(p) for p in solvers}
        answers = asyncio.run(_load(server.url, bodies, clients=4))
        assert [a.json() for a in answers] == want
        busy = [p for p in solvers if _cpu_ticks(p) > before[p]]
        assert len(busy) == 2, "concurrent solves should run in both solver processes"
        os.kill(solvers[0], 9)
        codes = []
        for b in bodies[:6]:
            r = httpx.post(server.url + "/v1/signs/locate", json=b)
            codes.append(r.status_code)
            assert r.status_code in (200, 503), r.text
            if r.status_code == 503:
                assert "restarted" in r.json()["error"]
        assert codes[-1] == 200, codes
    finally:
        code = server.stop()
    assert code == 0, server.output()
    assert "Traceback" not in server.output()


def _children(pid: int) -> list[int]:
    out = []
    for task in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{task}/children") as f:
            out += [int(c) for c in f.read().split()]
    return out


def _cpu_ticks(pid: int) -> int:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])


def test_port_in_use_is_one_line(helsinki_dir):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        res = run_cli(["serve", "--map", f"h={helsinki_dir}", "--port", str(port)], timeout=120)
    assert_user_error(res, contains="cannot listen on 127.0.0.1")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([], "nothing to serve"),
        (["--map", "helsinki"], "--map expects NAME=PATH"),
        (["--map", "=x"], "name '' must be 1-64 letters"),
        (["--map", "a b=x"], "must be 1-64 letters"),
        (["--map", "../x=y"], "must be 1-64 letters"),
        (["--map", "a=MAP", "--map", "a=MAP"], "given twice"),
        (["--map", "a=/nonexistent/map"], "map not found"),
        (["--map", "a=TMP"], "not a geosense map or tile folder"),
        (["--index", "p=TMP"], "not a photo index"),
        (["--map", "a=MAP", "--host", "example.org"], "--host must be an IP address"),
        (["--map", "a=MAP", "--port", "0"], "--port must be in [1, 65535]"),
        (["--map", "a=MAP", "--port", "70000"], "--port must be in [1, 65535]"),
        (["--map", "a=MAP", "--workers", "0"], "--workers must be in [1, 64]"),
        (["--map", "a=MAP", "--sign-processes", "-1"], "sign_processes must be in [0, 64]"),
        (["--map", "a=MAP", "--sign-processes", "65"], "sign_processes must be in [0, 64]"),
        (["--map", "a=MAP", "--sign-processes", "two"], "--sign-processes"),
        (["--map", "a=MAP", "--set", "sign_processes=1.5"], "sign_processes"),
        (["--map", "a=MAP", "--set", "max_fotos=3"], "max_fotos"),
        (["--map", "a=MAP", "--set", "max_photos=-1"], "max_photos must be >= 1"),
        (["--map", "a=MAP", "--set", "oops"], "--set expects key=value"),
        (["--map", "a=MAP", "--limits", "/nonexistent.json"], "config file not found"),
        (["--map", "a=MAP", "--root-path", "geosense/"], "--root-path must start with '/'"),
    ],
)
def test_command_line_errors_are_one_line(helsinki_dir, tmp_path, args, message):
    args = [str(a).replace("MAP", str(helsinki_dir)).replace("TMP", str(tmp_path)) for a in args]
    port = str(free_port())
    res = run_inprocess(
        ["serve", *args, "--port", port] if "--port" not in args else ["serve", *args]
    )
    assert_user_error(res, contains=message)

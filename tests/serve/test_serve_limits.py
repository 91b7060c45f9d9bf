"""The configurable limits: each one refuses the request that passes it, with a 4xx naming the
limit; the lanes answer 503 when full; the photo-query lock holds across processes."""

from __future__ import annotations

import subprocess
import sys
import threading

import pytest
from bad_images import jpeg
from fastapi.testclient import TestClient
from serve_helpers import HELSINKI_OBS

from geosense.errors import InputError
from geosense.serve.app import create_app
from geosense.serve.limits import ServeConfig, load_serve_config
from geosense.serve.runtime import Busy, IndexLock, Lane, Runtime


@pytest.fixture(scope="module")
def strict(helsinki_dir):
    cfg = ServeConfig(
        max_features=10,
        max_image_bytes=2_000,
        max_upload_bytes=20_000,
        max_photos=2,
        max_observations=2,
        max_image_pixels=100_000,
        max_json_bytes=5_000,
    )
    with TestClient(create_app(Runtime.load({"helsinki": helsinki_dir}, {}, cfg))) as c:
        yield c


def _error(r, status: int, fragment: str) -> None:
    assert r.status_code == status, (r.status_code, r.text[:200])
    body = r.json()
    assert set(body) == {"error"} and fragment in body["error"], body


def test_config_is_checked_by_the_project_loader():
    assert load_serve_config({"max_photos": 4}).max_photos == 4
    with pytest.raises(InputError, match="max_fotos"):
        load_serve_config({"max_fotos": 4})
    with pytest.raises(InputError, match="max_photos"):
        load_serve_config({"max_photos": "many"})
    with pytest.raises(InputError, match="max_photos must be >= 1"):
        load_serve_config({"max_photos": 0})
    with pytest.raises(InputError, match="thumbnail_px"):
        load_serve_config({"thumbnail_px": 5})


def test_features_limit(strict):
    _error(strict.get("/v1/maps/helsinki/features"), 400, "limit of 10")


def test_observation_limit(strict):
    _error(
        strict.post("/v1/signs/locate", json={"observations": HELSINKI_OBS}),
        400,
        "too many observations: 3 (this server's limit is 2)",
    )
    ok = strict.post("/v1/signs/locate", json={"observations": HELSINKI_OBS[:2], "seed": 1})
    assert ok.status_code == 200


def test_json_body_limit(strict):
    big = {"observations": HELSINKI_OBS[:2], "pad": "x" * 6000}
    _error(strict.post("/v1/signs/locate", json=big), 413, "limit is 5000 bytes")


def test_photo_count_limit(strict):
    files = [("photo", (f"p{i}.jpg", jpeg(40, 30), "image/jpeg")) for i in range(3)]
    _error(strict.post("/v1/signs/locate-images", files=files), 400, "Too many files")


def test_photo_bytes_limit(strict):
    big = jpeg(400, 300)
    assert len(big) > 2_000
    r = strict.post("/v1/signs/locate-images", files={"photo": ("big.jpg", big, "image/jpeg")})
    _error(r, 413, "limit is 2000 bytes per photo")


def test_upload_body_limit(strict):
    files = [("photo", (f"p{i}.jpg", b"x" * 15_000, "image/jpeg")) for i in range(2)]
    _error(strict.post("/v1/signs/locate-images", files=files), 413, "limit is 20000 bytes")


def test_pixel_limit(helsinki_dir):
    cfg = ServeConfig(max_image_pixels=100_000)
    with TestClient(create_app(Runtime.load({"helsinki": helsinki_dir}, {}, cfg))) as c:
        r = c.post(
            "/v1/signs/locate-images",
            data={"heading_deg": "10"},
            files={"photo": ("wide.jpg", jpeg(400, 300), "image/jpeg")},
        )
        _error(r, 400, "wide.jpg is 400x300 px (this server's limit is 0.1 megapixels)")


def test_full_lane_answers_503(helsinki_dir):
    rt = Runtime.load({"helsinki": helsinki_dir}, {}, ServeConfig(sign_queue=1))
    app = create_app(rt)
    with TestClient(app) as c:
        lane = app.state.lanes["signs"]
        lane.pending = lane.threads + lane.queue  # as if two solves were running and waiting
        r = c.post("/v1/signs/locate", json={"observations": HELSINKI_OBS})
        _error(r, 503, "server busy")
        assert r.headers["retry-after"] == "1"
        lane.pending = 0
        assert c.post("/v1/signs/locate", json={"observations": HELSINKI_OBS}).status_code == 200


def test_lane_bounds_waiting_requests():
    import asyncio

    release = threading.Event()
    lane = Lane("test", threads=1, queue=1)

    async def main():
        first = asyncio.ensure_future(lane.run(release.wait))
        second = asyncio.ensure_future(lane.run(release.wait))
        await asyncio.sleep(0)
        with pytest.raises(Busy, match="1 test requests already waiting"):
            await lane.run(release.wait)
        release.set()
        assert await first and await second
        assert lane.pending == 0 and lane.served == 2

    asyncio.run(main())
    lane.shutdown()


def test_index_lock_holds_across_processes(tmp_path):
    lock = IndexLock(str(tmp_path / "some-index"))
    probe = (
        "import fcntl, sys\n"
        "f = open(sys.argv[1], 'a+b')\n"
        "try:\n"
        "    fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)\n"
        "    print('free')\n"
        "except BlockingIOError:\n"
        "    print('held')\n"
    )

    def other_process() -> str:
        out = subprocess.run(
            [sys.executable, "-c", probe, str(lock.path)],
            capture_output=True,
            text=True,
            check=True,
        )
        return out.stdout.strip()

    with lock.hold():
        assert other_process() == "held"
    assert other_process() == "free"

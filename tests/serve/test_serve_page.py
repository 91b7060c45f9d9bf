"""The map page in a real headless Chromium (Debian's ``chromium``, driven by Playwright for
Python) against a real ``geosense serve`` process: the map's own layers draw, typed words and
photos of signs give the estimate the API gives, a photo is geotagged, errors are shown, and
nothing is fetched from anywhere but the server.

Where Chromium is missing these tests skip with the reason, except under ``CI`` (set by
``.ci/run``), where they fail. ``GEOSENSE_SCREENSHOT_DIR`` also copies the screenshots there
(``docs/serve.md`` shows them).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import httpx
import pytest

pytestmark = pytest.mark.slow

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
WORDS = [("Arkadiankatu", 213.3), ("Mannerheimintie", 164.8), ("Mannerheimintie", 314.3)]


def _unavailable(reason: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"{reason}; CI must run the browser tests (.ci/sysdeps.sh installs chromium)")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def browser():
    exe = shutil.which("chromium")
    if exe is None:
        _unavailable("Chromium is not installed (Debian package chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("Playwright for Python is not installed (pip install -e '.[dev]')")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS, headless=True)
        yield b
        b.close()


@pytest.fixture
def page(browser, live):
    ctx = browser.new_context(viewport={"width": 1360, "height": 860})
    pg = ctx.new_page()
    pg.set_default_timeout(60_000)
    hosts: set[str] = set()
    errors: list[str] = []
    pg.on("request", lambda r: hosts.add(r.url.split("/")[2]))
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(live.url + "/")
    pg.wait_for_selector("body[data-ready='1']")
    yield pg
    assert not errors, errors
    assert hosts == {live.url.split("/")[2]}, hosts  # nothing but this server
    ctx.close()


def _shoot(pg, tmp_path: Path, name: str) -> Path:
    out = tmp_path / name
    pg.screenshot(path=str(out))
    assert out.stat().st_size > 10_000
    extra = os.environ.get("GEOSENSE_SCREENSHOT_DIR")
    if extra:
        Path(extra).mkdir(parents=True, exist_ok=True)
        shutil.copyfile(out, Path(extra) / name)
    return out


def _marker(pg, selector: str) -> tuple[float, float]:
    el = pg.wait_for_selector(selector)
    return float(el.get_attribute("data-lat")), float(el.get_attribute("data-lon"))


def test_the_maps_own_layers_draw(page, live):
    info = httpx.get(live.url + "/v1/maps/helsinki").json()
    drawn = page.evaluate("window.geosense.state.features")
    assert drawn == {
        "buildings": info["buildings"],
        "streets": info["streets"],
        "landmarks": info["landmarks"],
    }
    # Leaflet holds one layer per feature
    n_landmarks = page.evaluate("window.geosense.base.landmarks.getLayers().length")
    assert n_landmarks == info["landmarks"]


def test_typed_words_show_the_apis_estimate(page, live, tmp_path):
    rows = page.locator("#obs-table tbody tr")
    page.click("#add-obs")
    for i, (text, bearing) in enumerate(WORDS):
        rows.nth(i).locator(".obs-text").fill(text)
        rows.nth(i).locator(".obs-bearing").fill(str(bearing))
    page.fill("#seed", "5")
    with page.expect_response(lambda r: "/v1/signs/locate" in r.url) as resp:
        page.click("#locate-words")
    lat, lon = _marker(page, ".gs-estimate")
    body = {
        "map": "helsinki",
        "observations": [{"text": t, "bearing_deg": b} for t, b in WORDS],
        "seed": 5,
    }
    api = httpx.post(live.url + "/v1/signs/locate", json=body).json()
    assert api["status"] == "ok"
    assert (lat, lon) == (api["lat"], api["lon"])
    assert resp.value.json()["estimate"] == api
    leaflet = page.evaluate(
        "(() => { const s = window.geosense.state; return [s.estimate.lat, s.estimate.lon]; })()"
    )
    assert tuple(leaflet) == (api["lat"], api["lon"])
    matched = [a for a in api["associations"] if a["status"] == "matched"]
    assert page.locator(".gs-matched").count() == len(matched) == 3
    assert page.evaluate("window.geosense.state.bearingLines") == 3
    assert page.locator("#hypotheses li").count() == len(api["hypotheses"])
    assert "ok:" in page.text_content("#estimate-text")
    _shoot(page, tmp_path, "serve-page-words.png")


def test_photos_of_signs_show_the_apis_estimate(page, live, sign_photos, tmp_path):
    pose = sign_photos[1]
    paths = [str(p["path"]) for p in pose["photos"]]
    page.click("#tabs button[data-tab='signs']")
    page.set_input_files("#signs-files", paths)
    heads = page.locator("#signs-table .heading")
    assert heads.count() == len(paths)
    for i, p in enumerate(pose["photos"]):
        heads.nth(i).fill(str(p["heading_deg"]))
    page.fill("#seed", "3")
    with page.expect_response(lambda r: "/v1/signs/locate-images" in r.url) as resp:
        page.click("#locate-signs")
    lat, lon = _marker(page, ".gs-estimate")
    answer = resp.value.json()["estimate"]
    assert answer["status"] == "ok"
    assert (lat, lon) == (answer["lat"], answer["lon"])
    assert [im["image"] for im in answer["images"]] == [Path(p).name for p in paths]
    assert page.locator(".gs-matched").count() >= 2
    _shoot(page, tmp_path, "serve-page-sign-photos.png")


@pytest.mark.shared_data
def test_a_photo_is_geotagged(page, live, tmp_path):
    if live.fountain is None:
        pytest.skip("the fountain index needs ../shared/data")
    query = live.fountain["queries"][2]
    page.click("#tabs button[data-tab='photo']")
    page.set_input_files("#photo-file", str(query))
    with page.expect_response(lambda r: "/v1/photos/locate" in r.url) as resp:
        page.click("#locate-photo")
    lat, lon = _marker(page, ".gs-user")
    ctx = resp.value.json()
    assert ctx["status"] == "ok"
    assert (lat, lon) == (ctx["lat"], ctx["lon"])
    slat, slon = _marker(page, ".gs-scene")
    assert (slat, slon) == (ctx["scene"]["lat"], ctx["scene"]["lon"])
    assert page.evaluate("window.geosense.state.bearingLines") == 1  # the heading arrow
    used = [c for c in ctx["candidates"] if c["in_cluster"]]
    thumbs = page.locator("img.gs-thumb")
    assert thumbs.count() == len(used) >= 6
    page.wait_for_function(
        "() => Array.from(document.querySelectorAll('img.gs-thumb'))"
        ".every(i => i.complete && i.naturalWidth > 0)"
    )
    _shoot(page, tmp_path, "serve-page-photo.png")


def test_a_bad_request_shows_the_servers_message(page):
    row = page.locator("#obs-table tbody tr").first
    row.locator(".obs-text").fill("Arkadiankatu")  # and no bearing
    page.click("#locate-words")
    page.wait_for_selector("#error:not(.hidden)")
    assert "bearing_deg is missing" in page.text_content("#error")
    assert page.locator(".gs-estimate").count() == 0


def test_the_api_docs_render_from_vendored_files(browser, live, tmp_path):
    ctx = browser.new_context(viewport={"width": 1200, "height": 900})
    pg = ctx.new_page()
    hosts: set[str] = set()
    pg.on("request", lambda r: hosts.add(r.url.split("/")[2]))
    pg.goto(live.url + "/docs")
    pg.wait_for_selector(".swagger-ui .opblock", timeout=60_000)
    assert pg.locator(".swagger-ui .opblock").count() >= 10
    assert hosts == {live.url.split("/")[2]}, hosts
    _shoot(pg, tmp_path, "serve-docs.png")
    ctx.close()

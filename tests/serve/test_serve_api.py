"""Every endpoint on real maps with FastAPI's test client; answers compared with the command
line's own JSON for the same input and seed (the same result types behind both)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from bad_images import png, png_header, truncated_jpeg
from serve_helpers import HELSINKI_OBS, cli_json

from geosense.serve.app import STATIC

REPO = Path(__file__).resolve().parents[2]


def test_healthz_lists_what_is_loaded(client):
    r = client.get("/healthz")
    assert r.status_code == 200
    d = r.json()
    assert d["status"] == "ok"
    assert d["maps"] == ["helsinki", "tiles"] and d["indexes"] == []
    assert set(d["lanes"]) == {"signs", "ocr", "photos", "files"}


def test_maps_and_map_info_match_map_info_json(client, helsinki_dir):
    maps = client.get("/v1/maps").json()["maps"]
    assert [m["name"] for m in maps] == ["helsinki", "tiles"]
    info = client.get("/v1/maps/helsinki").json()
    cli = cli_json(["map", "info", helsinki_dir, "--json"])
    for key in ("landmarks", "streets", "buildings", "street_signs", "bbox", "source_sha256"):
        assert info[key] == cli[key], key
    assert info["kind"] == "map"
    # the source is named, the server's folders are not
    assert info["source"] == Path(cli["source"]).name
    assert str(helsinki_dir) not in json.dumps(maps)
    tiles = client.get("/v1/maps/tiles").json()
    assert tiles["kind"] == "tiles" and tiles["tiles"] >= 2
    # every landmark of the map is drawn once, whatever tile overlaps hold it
    assert tiles["landmarks"] == info["landmarks"]


def test_features_whole_map_and_box(client):
    info = client.get("/v1/maps/helsinki").json()
    fc = client.get("/v1/maps/helsinki/features").json()
    assert fc["type"] == "FeatureCollection"
    layers = [f["properties"]["layer"] for f in fc["features"]]
    assert layers.count("building") == info["buildings"]
    assert layers.count("street") == info["streets"]
    assert layers.count("landmark") == info["landmarks"]
    # a small box: fewer features, each touching the box
    x0, y0, x1, y1 = info["bbox"]
    box = (x0 + 0.3 * (x1 - x0), y0 + 0.3 * (y1 - y0), x0 + 0.5 * (x1 - x0), y0 + 0.5 * (y1 - y0))
    q = ",".join(f"{v:.6f}" for v in box)
    sub = client.get(f"/v1/maps/helsinki/features?bbox={q}&layers=landmarks,buildings").json()
    feats = sub["features"]
    assert 0 < len(feats) < len(fc["features"])
    assert {f["properties"]["layer"] for f in feats} == {"landmark", "building"}
    for f in feats:
        g = f["geometry"]
        pts = [g["coordinates"]] if g["type"] == "Point" else g["coordinates"][0]
        lons = [p[0] for p in pts]
        lats = [p[1] for p in pts]
        assert min(lons) <= box[2] + 1e-6 and max(lons) >= box[0] - 1e-6
        assert min(lats) <= box[3] + 1e-6 and max(lats) >= box[1] - 1e-6


def test_limits_endpoint(client, runtime):
    d = client.get("/v1/limits").json()
    assert d["max_observations"] == runtime.config.max_observations
    assert d["max_photos"] == runtime.config.max_photos


@pytest.mark.parametrize("map_name", ["helsinki", "tiles"])
def test_signs_locate_is_the_command_line_json(
    client, tmp_path, helsinki_dir, helsinki_tiles, map_name
):
    obs = tmp_path / "obs.json"
    obs.write_text(json.dumps({"observations": HELSINKI_OBS, "gps": None}))
    folder = helsinki_dir if map_name == "helsinki" else helsinki_tiles
    body = {"map": map_name, "observations": HELSINKI_OBS, "gps": None, "seed": 7}
    r = client.post("/v1/signs/locate", json=body)
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/json"
    cli = cli_json(["signs", "locate", "--map", folder, obs, "--json", "--seed", "7"])
    assert r.json() == cli
    assert cli["status"] == "ok" and len(cli["hypotheses"]) >= 1
    geo = client.post("/v1/signs/locate?format=geojson", json=body).json()
    assert geo == cli_json(["signs", "locate", "--map", folder, obs, "--geojson", "--seed", "7"])
    both = client.post("/v1/signs/locate?format=both", json=body).json()
    assert both == {"estimate": cli, "geojson": geo}


def test_seed_reproduces_and_no_seed_is_fresh(client):
    body = {"map": "helsinki", "observations": HELSINKI_OBS}
    a = client.post("/v1/signs/locate", json={**body, "seed": 11}).json()
    b = client.post("/v1/signs/locate", json={**body, "seed": 11}).json()
    assert a == b and a["status"] == "ok"
    fresh = [client.post("/v1/signs/locate", json=body).json() for _ in range(3)]
    assert all(f["status"] == "ok" for f in fresh)
    assert len({(f["lat"], f["lon"]) for f in fresh}) > 1  # distinct requests, no answer cache


def test_unknown_answer_is_200_with_reason(client):
    r = client.post(
        "/v1/signs/locate",
        json={"map": "helsinki", "observations": [{"text": "Zzyzx Qwrtp", "bearing_deg": 10}]},
    )
    assert r.status_code == 200
    d = r.json()
    assert d["status"] == "unknown" and d["reason"] == "not enough data" and d["lat"] is None


def test_map_may_be_omitted_when_the_server_has_one(helsinki_dir):
    from fastapi.testclient import TestClient

    from geosense.serve.app import create_app
    from geosense.serve.runtime import Runtime

    with TestClient(create_app(Runtime.load({"only": helsinki_dir}, {}))) as c:
        r = c.post("/v1/signs/locate", json={"observations": HELSINKI_OBS, "seed": 1})
        assert r.status_code == 200 and r.json()["status"] == "ok"


# ------------------------------------------------------------------------------ sign photos
def _pose_files(pose):
    files = [
        ("photo", (Path(ph["path"]).name, Path(ph["path"]).read_bytes(), "image/jpeg"))
        for ph in pose["photos"]
    ]
    heads = [("heading_deg", str(ph["heading_deg"])) for ph in pose["photos"]]
    return files, heads


@pytest.mark.slow
def test_locate_images_is_the_command_line_json(client, sign_photos, helsinki_dir):
    pose = sign_photos[1]
    files, heads = _pose_files(pose)
    r = client.post(
        "/v1/signs/locate-images",
        data={"map": "helsinki", "seed": "3", "heading_deg": [h for _, h in heads]},
        files=files,
    )
    assert r.status_code == 200, r.text
    api = r.json()
    args = ["signs", "locate", "--map", helsinki_dir, "--json", "--seed", "3"]
    for ph in pose["photos"]:
        args += ["--image", ph["path"], "--heading", str(ph["heading_deg"])]
    cli = cli_json(args)
    # photos are named by their upload names, never by the server's temporary files
    assert [im["image"] for im in api["images"]] == [Path(p["path"]).name for p in pose["photos"]]
    for a, c in zip(api["images"], cli["images"], strict=True):
        c["image"] = Path(c["image"]).name
        assert a == c
    assert api == cli
    assert api["status"] == "ok"
    assert "geosense-serve-" not in r.text


@pytest.mark.slow
def test_locate_images_reads_the_heading_from_exif(client, sign_photos, tmp_path):
    import piexif

    pose = sign_photos[2]
    heads = [round(float(ph["heading_deg"]), 2) for ph in pose["photos"]]
    files = []
    for ph, h in zip(pose["photos"], heads, strict=True):
        # the same pixels, with the compass heading written into EXIF
        out = tmp_path / Path(ph["path"]).name
        exif = piexif.load(str(ph["path"]))
        exif["GPS"][piexif.GPSIFD.GPSImgDirection] = (round(h * 100), 100)
        exif["GPS"][piexif.GPSIFD.GPSImgDirectionRef] = b"T"
        piexif.insert(piexif.dump(exif), str(ph["path"]), str(out))
        files.append(("photo", (out.name, out.read_bytes(), "image/jpeg")))
    typed = client.post(
        "/v1/signs/locate-images",
        data={"map": "helsinki", "seed": "4", "heading_deg": [str(h) for h in heads]},
        files=files,
    ).json()
    from_exif = client.post(
        "/v1/signs/locate-images",
        data={"map": "helsinki", "seed": "4", "heading_deg": [""] * len(files)},
        files=files,
    ).json()
    no_fields = client.post(
        "/v1/signs/locate-images", data={"map": "helsinki", "seed": "4"}, files=files
    ).json()
    assert [im["heading_deg"] for im in from_exif["images"]] == heads
    assert typed["status"] == "ok"
    assert typed == from_exif == no_fields
    # without EXIF and without a typed heading: told which field to give
    plain = Path(pose["photos"][0]["path"])
    bare = client.post(
        "/v1/signs/locate-images",
        data={"map": "helsinki"},
        files={"photo": (plain.name, plain.read_bytes(), "image/jpeg")},
    )
    assert bare.status_code == 400
    assert "heading_deg" in bare.json()["error"] and "geosense-serve-" not in bare.text


@pytest.mark.slow
def test_locate_images_on_a_tile_set_is_a_clean_error(client, sign_photos):
    files, _ = _pose_files(sign_photos[0])
    r = client.post("/v1/signs/locate-images", data={"map": "tiles"}, files=files[:1])
    assert r.status_code == 400 and "tile set" in r.json()["error"]


# ------------------------------------------------------------------------------ photos
@pytest.fixture(scope="module")
def photo_client(request):
    fountain = request.getfixturevalue("fountain")
    from fastapi.testclient import TestClient

    from geosense.serve.app import create_app
    from geosense.serve.runtime import Runtime

    rt = Runtime.load({}, {"fountain": fountain["index"]})
    with TestClient(create_app(rt)) as c:
        yield c, fountain


@pytest.mark.slow
@pytest.mark.shared_data
def test_photos_locate_is_the_command_line_json(photo_client):
    c, fountain = photo_client
    q = fountain["queries"][1]
    r = c.post(
        "/v1/photos/locate",
        data={"index": "fountain"},
        files={"photo": (q.name, q.read_bytes(), "image/jpeg")},
    )
    assert r.status_code == 200, r.text
    api = r.json()
    cli = cli_json(["photos", "locate", "--index", fountain["index"], q, "--json"])
    for d in (api, cli):
        d["details"].pop("timing")
    assert api == cli
    assert api["status"] == "ok" and api["details"]["scene_cached"] is True
    assert api["heading_deg"] is not None and api["cluster"]["photos"] >= 6


@pytest.mark.slow
@pytest.mark.shared_data
@pytest.mark.parametrize(
    ("name", "make", "fragment"),
    [
        ("empty.jpg", lambda: b"", "empty"),
        ("strip.png", lambda: png(5000, 1), "too small"),
        ("bomb.png", lambda: png_header(20000, 20000), "too large"),
        ("cut.jpg", truncated_jpeg, "not a readable image"),
    ],
)
def test_bad_query_photos_never_reach_pycolmap(photo_client, name, make, fragment):
    c, _ = photo_client
    r = c.post("/v1/photos/locate", files={"photo": (name, make(), "image/jpeg")})
    assert r.status_code == 400, r.text
    msg = r.json()["error"]
    assert fragment in msg and name in msg and "geosense-serve-" not in msg
    assert c.get("/healthz").status_code == 200  # the server is still up


@pytest.mark.slow
@pytest.mark.shared_data
def test_index_info_and_thumbnails(photo_client):
    from io import BytesIO

    from PIL import Image

    c, fountain = photo_client
    info = c.get("/v1/indexes/fountain").json()
    assert info["n_photos"] == len(fountain["names"]) == len(info["photos"])
    assert "index" not in info and "photo_dir" not in info
    assert str(fountain["index"]) not in json.dumps(info)
    listed = c.get("/v1/indexes").json()["indexes"]
    assert [d["name"] for d in listed] == ["fountain"]
    r = c.get("/v1/indexes/fountain/photos/0003.jpg")
    assert r.status_code == 200 and r.headers["content-type"] == "image/jpeg"
    with Image.open(BytesIO(r.content)) as im:
        assert max(im.size) <= 320 and min(im.size) > 100
    for bad in ("nope.jpg", "../index.json", "..%2F..%2Findex.json", "%2Fetc%2Fpasswd"):
        r = c.get(f"/v1/indexes/fountain/photos/{bad}")
        assert r.status_code == 404, bad
        assert set(r.json()) == {"error"}


# ------------------------------------------------------------------------------ docs, page
def test_openapi_documents_every_endpoint(client):
    spec = client.get("/openapi.json").json()
    paths = set(spec["paths"])
    assert {
        "/healthz",
        "/v1/maps",
        "/v1/maps/{name}",
        "/v1/maps/{name}/features",
        "/v1/signs/locate",
        "/v1/signs/locate-images",
        "/v1/indexes",
        "/v1/indexes/{name}",
        "/v1/photos/locate",
    } <= paths
    body = spec["paths"]["/v1/signs/locate"]["post"]["requestBody"]["content"]
    assert "observations" in body["application/json"]["schema"]["properties"]
    form = spec["paths"]["/v1/photos/locate"]["post"]["requestBody"]["content"]
    assert "photo" in form["multipart/form-data"]["schema"]["properties"]


def test_page_and_docs_load_only_this_servers_files(client):
    page = client.get("/")
    assert page.status_code == 200 and "text/html" in page.headers["content-type"]
    assert "default-src 'self'" in page.headers["content-security-policy"]
    docs = client.get("/docs")
    assert docs.status_code == 200
    for html in (page.text, docs.text):
        srcs = re.findall(r'(?:src|href)="([^"]+)"', html)
        assert srcs
        external = [s for s in srcs if re.match(r"^(https?:)?//", s)]
        assert not external, external
        for s in srcs:
            if s.startswith("static/"):
                assert client.get("/" + s).status_code == 200, s
    js = (STATIC / "app.js").read_text()
    assert not re.search(r"https?://", js.replace("http://www.w3.org", ""))


def test_vendored_libraries_match_their_manifest():
    res = subprocess.run(
        [sys.executable, REPO / "tools" / "vendor_js.py", "--check"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    manifest = json.loads((STATIC / "vendor" / "vendor.json").read_text())
    assert manifest["leaflet"]["version"] and manifest["leaflet"]["license"] == "BSD-2-Clause"
    for name in manifest:
        assert (STATIC / "vendor" / name / "LICENSE").is_file()


def test_behind_a_reverse_proxy_prefix(runtime):
    """A proxy that keeps the prefix (/geo/...) and one that strips it both reach the routes;
    the docs' API calls carry the prefix."""
    from fastapi.testclient import TestClient

    from geosense.serve.app import create_app

    with TestClient(create_app(runtime), root_path="/geo") as c:
        assert c.get("/geo/healthz").status_code == 200
        assert c.get("/healthz").status_code == 200
        assert c.get("/geo/static/app.js").status_code == 200
        assert c.get("/geo/openapi.json").json()["servers"] == [{"url": "/geo"}]


@pytest.mark.slow
@pytest.mark.shared_data
def test_photos_are_anchored_on_the_indexs_recorded_map(fountain, tmp_path):
    """An index that recorded its map (``photos index --map``) is anchored on it by the server
    as by ``photos locate`` without ``--map``; a recorded map that went missing stops the
    server before it listens (one line, exit 2), never a silent AMIGO-only answer."""
    import shutil

    import numpy as np
    from cli_harness import assert_user_error, run_inprocess
    from fastapi.testclient import TestClient

    from geosense.errors import MapError
    from geosense.geo import LocalFrame
    from geosense.maps import Buildings, LandmarkMap, object_array
    from geosense.photos.index import PhotoIndex, build_index
    from geosense.serve.app import create_app
    from geosense.serve.runtime import Runtime

    idx = tmp_path / "index"
    shutil.copytree(fountain["index"], idx)
    photos = [p for p in PhotoIndex.load(idx).photos if p.has_gps]
    lat = float(np.median([p.lat for p in photos]))
    lon = float(np.median([p.lon for p in photos]))
    ring = np.array([[-10.0, 5.0], [10, 5], [10, 20], [-10, 20], [-10, 5]])
    LandmarkMap.from_arrays(
        frame=LocalFrame(lat, lon), ids=["node/1"], names=["Fontaine"],
        xy=np.array([[0.0, -10.0]]), facing_deg=np.array([0.0]), range_m=np.array([30.0]),
        buildings=Buildings(object_array(["way/1"]), [ring], np.array([np.nan]),
                            np.array([np.nan])),
    ).save(tmp_path / "map")  # fmt: skip
    build_index(fountain["photos"], idx, map_dir=tmp_path / "map")  # records it, adds nothing

    q = fountain["queries"][2]
    rt = Runtime.load({}, {"f": idx})
    assert rt.indexes["f"].lmap is not None
    with TestClient(create_app(rt)) as c:
        r = c.post("/v1/photos/locate", files={"photo": (q.name, q.read_bytes(), "image/jpeg")})
        info = c.get("/v1/indexes/f").json()
    assert r.status_code == 200, r.text
    api = r.json()
    cli = cli_json(["photos", "locate", "--index", idx, q, "--json"])
    plain = cli_json(["photos", "locate", "--index", fountain["index"], q, "--json"])
    for d in (api, cli, plain):
        d["details"].pop("timing")
    # the sign anchors (on by default) read the scene's photos once: the server's query read
    # what the index lacked, the command line's finds them all; only that count and time differ
    read = [d["details"]["scene_words"] for d in (api, cli)]
    assert read[1]["read_now"] == 0 and read[0]["photos"] == read[1]["photos"] > 0
    for w in read:
        del w["read_now"], w["s"]
    assert api == cli  # the same answer as the command line's, which anchors on the record
    assert "anchor" in api["details"] and "anchor" not in plain["details"]
    assert info["map"]["sha256"] and "path" not in info["map"]  # no server path

    shutil.rmtree(tmp_path / "map")
    with pytest.raises(MapError, match="which is missing"):
        Runtime.load({}, {"f": idx})
    res = run_inprocess(["serve", "--index", f"f={idx}", "--port", "1"])
    assert_user_error(res, contains="which is missing")

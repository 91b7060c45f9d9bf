"""Every bad request gets a 4xx with exactly ``{"error": "<one line>"}``: never a 500, never a
traceback, never a path of the server. The table below is the list of bad inputs tried; its
length is the count the docs report."""

from __future__ import annotations

import json

import pytest
from bad_images import jpeg, png, png_header, truncated_jpeg
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

OK_OBS = [
    {"text": "Arkadiankatu", "bearing_deg": 213.3},
    {"text": "Mannerheimintie", "bearing_deg": 164.8},
]


def obs(**over):
    return {"map": "helsinki", "observations": OK_OBS, **over}


def one(**fields):
    return {"map": "helsinki", "observations": [{"text": "Arkadiankatu", **fields}]}


def raw(body: bytes | str, ctype: str = "application/json"):
    return {"content": body, "headers": {"content-type": ctype}}


def photo(data: bytes, name: str = "p.jpg", **fields):
    return {"files": [("photo", (name, data, "image/jpeg"))], "data": {"map": "helsinki", **fields}}


LOC = "/v1/signs/locate"
IMG = "/v1/signs/locate-images"
PHO = "/v1/photos/locate"
FEAT = "/v1/maps/helsinki/features"

# (id, method, url, request kwargs, status, fragment of the message)
CASES = [
    # ---------------------------------------------------------------- POST /v1/signs/locate
    ("text-plain", "POST", LOC, raw("{}", "text/plain"), 415, "application/json"),
    ("form-encoded", "POST", LOC, {"data": {"map": "x"}}, 415, "application/json"),
    ("no-content-type", "POST", LOC, {"content": b"{}"}, 415, "application/json"),
    ("empty-body", "POST", LOC, raw(b""), 400, "empty"),
    ("blank-body", "POST", LOC, raw(b"  \n"), 400, "empty"),
    ("bad-json", "POST", LOC, raw(b"{"), 400, "not valid JSON"),
    ("trailing-garbage", "POST", LOC, raw(b'{"observations": []} x'), 400, "not valid JSON"),
    ("not-utf8", "POST", LOC, raw(b'{"observations": "\xff\xfe"}'), 400, "UTF-8"),
    ("top-array", "POST", LOC, raw(b"[1, 2]"), 400, "JSON object"),
    ("top-string", "POST", LOC, raw(b'"hello"'), 400, "JSON object"),
    ("top-null", "POST", LOC, raw(b"null"), 400, "JSON object"),
    ("deep-nesting", "POST", LOC, raw(b"[" * 100_000 + b"]" * 100_000), 400, "JSON"),
    ("huge-integer", "POST", LOC, raw(b'{"seed": ' + b"9" * 5000 + b"}"), 400, "JSON"),
    ("no-observations", "POST", LOC, {"json": {"map": "helsinki"}}, 400, "observations"),
    ("observations-object", "POST", LOC, {"json": obs(observations={"a": 1})}, 400, "list"),
    ("observations-empty", "POST", LOC, {"json": obs(observations=[])}, 400, "empty"),
    ("observation-number", "POST", LOC, {"json": obs(observations=[5])}, 400, "object"),
    ("missing-text", "POST", LOC, {"json": obs(observations=[{"bearing_deg": 3}])}, 400, "text"),
    ("missing-bearing", "POST", LOC, {"json": one()}, 400, "bearing_deg"),
    ("bearing-null", "POST", LOC, {"json": one(bearing_deg=None)}, 400, "bearing_deg"),
    ("bearing-360", "POST", LOC, {"json": one(bearing_deg=360)}, 400, "[0, 360)"),
    ("bearing-negative", "POST", LOC, {"json": one(bearing_deg=-1)}, 400, "[0, 360)"),
    ("bearing-string", "POST", LOC, {"json": one(bearing_deg="north")}, 400, "number"),
    ("bearing-bool", "POST", LOC, {"json": one(bearing_deg=True)}, 400, "number"),
    ("bearing-list", "POST", LOC, {"json": one(bearing_deg=[1])}, 400, "number"),
    (
        "bearing-nan",
        "POST",
        LOC,
        raw(b'{"map": "helsinki", "observations": [{"text": "a", "bearing_deg": NaN}]}'),
        400,
        "finite",
    ),
    (
        "bearing-infinity",
        "POST",
        LOC,
        raw(b'{"map": "helsinki", "observations": [{"text": "a", "bearing_deg": Infinity}]}'),
        400,
        "finite",
    ),
    (
        "bearing-1e999",
        "POST",
        LOC,
        raw(b'{"map": "helsinki", "observations": [{"text": "a", "bearing_deg": 1e999}]}'),
        400,
        "finite",
    ),
    (
        "text-number",
        "POST",
        LOC,
        {"json": obs(observations=[{"text": 5, "bearing_deg": 1}])},
        400,
        "string",
    ),
    ("confidence-2", "POST", LOC, {"json": one(bearing_deg=1, confidence=2)}, 400, "[0, 1]"),
    (
        "confidence-text",
        "POST",
        LOC,
        {"json": one(bearing_deg=1, confidence="high")},
        400,
        "number",
    ),
    ("image-negative", "POST", LOC, {"json": one(bearing_deg=1, image=-1)}, 400, "image"),
    ("image-float", "POST", LOC, {"json": one(bearing_deg=1, image=0.5)}, 400, "image"),
    ("n-images-0", "POST", LOC, {"json": obs(n_images=0)}, 400, "n_images"),
    ("n-images-without-image", "POST", LOC, {"json": obs(n_images=2)}, 400, "image index"),
    ("gps-string", "POST", LOC, {"json": obs(gps="here")}, 400, "gps"),
    (
        "gps-no-accuracy",
        "POST",
        LOC,
        {"json": obs(gps={"lat": 60.1, "lon": 24.9})},
        400,
        "accuracy_m",
    ),
    (
        "gps-lat-200",
        "POST",
        LOC,
        {"json": obs(gps={"lat": 200, "lon": 24.9, "accuracy_m": 5})},
        400,
        "range",
    ),
    (
        "gps-accuracy-0",
        "POST",
        LOC,
        {"json": obs(gps={"lat": 60.1, "lon": 24.9, "accuracy_m": 0})},
        400,
        "accuracy_m",
    ),
    ("map-unknown", "POST", LOC, {"json": obs(map="paris")}, 404, "no map named 'paris'"),
    ("map-path", "POST", LOC, {"json": obs(map="../../etc/passwd")}, 404, "no map named"),
    ("map-number", "POST", LOC, {"json": obs(map=3)}, 400, "map name"),
    ("map-missing", "POST", LOC, {"json": {"observations": OK_OBS}}, 400, "say which map"),
    ("seed-negative", "POST", LOC, {"json": obs(seed=-1)}, 400, "seed"),
    ("seed-text", "POST", LOC, {"json": obs(seed="abc")}, 400, "seed"),
    ("seed-float", "POST", LOC, {"json": obs(seed=1.5)}, 400, "seed"),
    ("seed-bool", "POST", LOC, {"json": obs(seed=True)}, 400, "seed"),
    ("seed-2**64", "POST", LOC, {"json": obs(seed=2**64)}, 400, "seed"),
    (
        "too-many-observations",
        "POST",
        LOC,
        {"json": obs(observations=OK_OBS * 101)},
        400,
        "too many observations",
    ),
    ("format-xml", "POST", LOC + "?format=xml", {"json": obs()}, 400, "format"),
    ("body-over-limit", "POST", LOC, raw(b" " * 1_000_001), 413, "too large"),
    # ---------------------------------------------------------------- methods and routes
    ("get-locate", "GET", LOC, {}, 405, "not allowed"),
    ("put-locate", "PUT", LOC, {"json": obs()}, 405, "not allowed"),
    ("delete-maps", "DELETE", "/v1/maps", {}, 405, "not allowed"),
    ("post-healthz", "POST", "/healthz", {}, 405, "not allowed"),
    ("unknown-route", "GET", "/v2/signs/locate", {}, 404, "no such route"),
    ("unknown-static", "GET", "/static/nope.js", {}, 404, "no such route"),
    ("static-traversal", "GET", "/static/..%2F..%2F..%2Fpyproject.toml", {}, 404, ""),
    ("map-info-unknown", "GET", "/v1/maps/paris", {}, 404, "no map named"),
    ("map-info-traversal", "GET", "/v1/maps/..%2F..%2Fetc", {}, 404, ""),
    ("features-unknown-map", "GET", "/v1/maps/paris/features", {}, 404, "no map named"),
    ("index-unknown", "GET", "/v1/indexes/paris", {}, 404, "no photo index"),
    ("thumbnail-unknown-index", "GET", "/v1/indexes/paris/photos/a.jpg", {}, 404, "no photo index"),
    # ---------------------------------------------------------------- GET features
    ("bbox-3-numbers", "GET", FEAT + "?bbox=1,2,3", {}, 400, "four numbers"),
    ("bbox-words", "GET", FEAT + "?bbox=a,b,c,d", {}, 400, "number"),
    ("bbox-nan", "GET", FEAT + "?bbox=nan,0,1,1", {}, 400, "finite"),
    ("bbox-inverted", "GET", FEAT + "?bbox=25,60,24,61", {}, 400, "min before max"),
    ("bbox-lat-100", "GET", FEAT + "?bbox=24,0,25,100", {}, 400, "out of range"),
    ("layers-unknown", "GET", FEAT + "?layers=rivers", {}, 400, "layers"),
    ("layers-empty", "GET", FEAT + "?layers=,", {}, 400, "layers"),
    # ---------------------------------------------------------------- POST locate-images
    ("images-json", "POST", IMG, {"json": obs()}, 415, "multipart"),
    (
        "images-no-photo",
        "POST",
        IMG,
        {"files": [("x", ("a.txt", b"a", "text/plain"))], "data": {"map": "helsinki"}},
        400,
        "",
    ),
    ("images-only-fields", "POST", IMG, {"files": {"map": (None, "helsinki")}}, 400, "no photo"),
    (
        "images-photo-as-text",
        "POST",
        IMG,
        {"files": {"photo": (None, "hello"), "map": (None, "helsinki")}},
        400,
        "file upload",
    ),
    ("images-unknown-field", "POST", IMG, photo(jpeg(), color="red"), 400, "unknown form field"),
    (
        "images-map-unknown",
        "POST",
        IMG,
        {"files": [("photo", ("p.jpg", jpeg(), "image/jpeg"))], "data": {"map": "paris"}},
        404,
        "no map named",
    ),
    (
        "images-map-missing",
        "POST",
        IMG,
        {"files": [("photo", ("p.jpg", jpeg(), "image/jpeg"))]},
        400,
        "say which map",
    ),
    (
        "images-map-twice",
        "POST",
        IMG,
        {
            "files": [("photo", ("p.jpg", jpeg(), "image/jpeg"))],
            "data": {"map": ["helsinki", "tiles"]},
        },
        400,
        "given 2 times",
    ),
    (
        "images-too-many",
        "POST",
        IMG,
        {
            "files": [("photo", (f"p{i}.jpg", jpeg(), "image/jpeg")) for i in range(9)],
            "data": {"map": "helsinki"},
        },
        400,
        "Too many files",
    ),
    (
        "images-heading-count",
        "POST",
        IMG,
        photo(jpeg(), heading_deg=["1", "2"]),
        400,
        "heading_deg field(s)",
    ),
    ("images-heading-text", "POST", IMG, photo(jpeg(), heading_deg="east"), 400, "number"),
    ("images-heading-nan", "POST", IMG, photo(jpeg(), heading_deg="nan"), 400, "finite"),
    ("images-heading-400", "POST", IMG, photo(jpeg(), heading_deg="400"), 400, "[0, 360]"),
    ("images-heading-negative", "POST", IMG, photo(jpeg(), heading_deg="-5"), 400, "[0, 360]"),
    (
        "images-fov-0",
        "POST",
        IMG,
        photo(jpeg(), heading_deg="10", fov_deg="0"),
        400,
        "field of view",
    ),
    (
        "images-fov-text",
        "POST",
        IMG,
        photo(jpeg(), heading_deg="10", fov_deg="wide"),
        400,
        "number",
    ),
    (
        "images-bearing-bad",
        "POST",
        IMG,
        photo(jpeg(), heading_deg="10", bearing="side"),
        400,
        "bearing",
    ),
    ("images-seed-text", "POST", IMG, photo(jpeg(), heading_deg="10", seed="x"), 400, "seed"),
    ("images-gps-not-json", "POST", IMG, photo(jpeg(), heading_deg="10", gps="here"), 400, "gps"),
    (
        "images-gps-out-of-range",
        "POST",
        IMG,
        photo(jpeg(), heading_deg="10", gps='{"lat": 999, "lon": 0, "accuracy_m": 5}'),
        400,
        "range",
    ),
    ("images-empty-file", "POST", IMG, photo(b"", heading_deg="10"), 400, "empty"),
    (
        "images-not-an-image",
        "POST",
        IMG,
        photo(b"hello world " * 10, heading_deg="10"),
        400,
        "not a readable image",
    ),
    (
        "images-truncated",
        "POST",
        IMG,
        photo(truncated_jpeg(), heading_deg="10"),
        400,
        "not a readable image",
    ),
    (
        "images-5000x1",
        "POST",
        IMG,
        photo(png(5000, 1), "strip.png", heading_deg="10"),
        400,
        "image too small: strip.png is 5000x1 px",
    ),
    (
        "images-10x10",
        "POST",
        IMG,
        photo(png(10, 10), "dot.png", heading_deg="10"),
        400,
        "too small",
    ),
    (
        "images-4000x100",
        "POST",
        IMG,
        photo(png(4000, 100), "thin.png", heading_deg="10"),
        400,
        "elongated",
    ),
    (
        "images-56-megapixels",
        "POST",
        IMG,
        photo(png_header(8000, 7000), "big.png", heading_deg="10"),
        400,
        "megapixels",
    ),
    (
        "images-decompression-bomb",
        "POST",
        IMG,
        photo(png_header(20000, 20000), "bomb.png", heading_deg="10"),
        400,
        "too large",
    ),
    ("images-no-boundary", "POST", IMG, raw(b"--x\r\n", "multipart/form-data"), 400, "multipart"),
    (
        "images-garbage-multipart",
        "POST",
        IMG,
        raw(b"garbage", "multipart/form-data; boundary=zz"),
        400,
        "",
    ),
    (
        "images-tile-set",
        "POST",
        IMG,
        {
            "files": [("photo", ("p.jpg", jpeg(), "image/jpeg"))],
            "data": {"map": "tiles", "heading_deg": "1"},
        },
        400,
        "tile set",
    ),
    # ---------------------------------------------------------------- POST photos/locate
    ("photo-json", "POST", PHO, {"json": {}}, 415, "multipart"),
    (
        "photo-no-index-on-server",
        "POST",
        PHO,
        {"files": [("photo", ("p.jpg", jpeg(), "image/jpeg"))]},
        404,
        "no photo index",
    ),
    (
        "photo-index-unknown",
        "POST",
        PHO,
        {"files": [("photo", ("p.jpg", jpeg(), "image/jpeg"))], "data": {"index": "paris"}},
        404,
        "no photo index",
    ),
    (
        "photo-two-photos",
        "POST",
        PHO,
        {
            "files": [
                ("photo", ("a.jpg", jpeg(), "image/jpeg")),
                ("photo", ("b.jpg", jpeg(), "image/jpeg")),
            ]
        },
        400,
        "Too many files",
    ),
    ("photo-no-photo", "POST", PHO, {"files": {"index": (None, "x")}}, 400, "no photo"),
    (
        "photo-map-field",
        "POST",
        PHO,
        {"files": [("photo", ("p.jpg", jpeg(), "image/jpeg"))], "data": {"map": "helsinki"}},
        400,
        "unknown form field(s): 'map'",
    ),
    (
        "images-index-field",
        "POST",
        IMG,
        photo(jpeg(), heading_deg="10", index="fountain"),
        400,
        "unknown form field(s): 'index'",
    ),
]


def _check_error(r, status: int, fragment: str) -> str:
    assert r.status_code == status, (r.status_code, r.text[:300])
    assert r.headers["content-type"].startswith("application/json")
    body = r.json()
    assert set(body) == {"error"} and isinstance(body["error"], str), body
    msg = body["error"]
    assert msg and "\n" not in msg and "Traceback" not in msg
    assert "geosense-serve-" not in msg and "/tmp" not in msg, msg  # no server paths
    assert fragment.lower() in msg.lower(), (fragment, msg)
    return msg


@pytest.mark.parametrize(
    ("method", "url", "kwargs", "status", "fragment"),
    [c[1:] for c in CASES],
    ids=[c[0] for c in CASES],
)
def test_bad_request_gets_one_json_error(client, method, url, kwargs, status, fragment):
    _check_error(client.request(method, url, **kwargs), status, fragment)


def test_the_table_is_long_and_every_case_is_a_4xx():
    ids = [c[0] for c in CASES]
    assert len(ids) == len(set(ids)) >= 100
    assert all(400 <= c[4] < 500 for c in CASES)


def test_chunked_body_over_the_limit(client):
    """No Content-Length: the body is counted as it streams."""

    def chunks():
        for _ in range(20):
            yield b" " * 100_000

    r = client.post(LOC, content=chunks(), headers={"content-type": "application/json"})
    _check_error(r, 413, "too large")


def test_chunked_upload_over_the_limit(client):
    """A multipart body without Content-Length is cut off at the upload limit too."""
    boundary = "zzgeosense"
    head = (
        f'--{boundary}\r\nContent-Disposition: form-data; name="photo"; filename="a.jpg"\r\n'
        "Content-Type: image/jpeg\r\n\r\n"
    ).encode()

    def chunks():
        yield head
        for _ in range(70):
            yield b"\xff" * 1_000_000

    r = client.post(
        IMG,
        content=chunks(),
        headers={"content-type": f"multipart/form-data; boundary={boundary}"},
    )
    _check_error(r, 413, "this server's limit is 64000000 bytes")


# ------------------------------------------------------------------------- fuzzing the JSON
KEYS = [
    "map",
    "observations",
    "text",
    "bearing_deg",
    "confidence",
    "image",
    "gps",
    "lat",
    "lon",
    "accuracy_m",
    "n_images",
    "seed",
]
scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["helsinki", "tiles", "Arkadiankatu", "Mannerheimintie"]),
)


def _nested(inner: st.SearchStrategy) -> st.SearchStrategy:
    """Lists and objects of ``inner`` (objects keyed mostly by the fields the API reads)."""
    keys = st.one_of(st.sampled_from(KEYS), st.text(max_size=5))
    return st.one_of(st.lists(inner, max_size=4), st.dictionaries(keys, inner, max_size=5))


values = st.recursive(scalars, _nested, max_leaves=20)
observation = st.fixed_dictionaries(
    {
        "text": st.one_of(st.sampled_from(["Arkadiankatu", "Mannerheimintie", ""]), values),
        "bearing_deg": st.one_of(st.floats(-10, 400), values),
    },
    optional={"confidence": values, "image": values},
)
documents = st.one_of(
    values,
    st.fixed_dictionaries(
        {
            "map": st.one_of(st.just("helsinki"), values),
            "observations": st.one_of(st.lists(observation, max_size=5), values),
        },
        optional={"gps": values, "n_images": values, "seed": values},
    ),
)


@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(doc=documents)
def test_any_json_document_gets_an_answer_or_a_4xx(lenient_client, doc):
    body = json.dumps(doc, allow_nan=True).encode()
    r = lenient_client.post(LOC, content=body, headers={"content-type": "application/json"})
    assert r.status_code in (200, 400, 404), (r.status_code, r.text[:300], doc)
    d = r.json()
    if r.status_code == 200:
        assert d["status"] in ("ok", "ambiguous", "unknown")  # geosense.signs.results.STATUSES
    else:
        assert set(d) == {"error"} and "\n" not in d["error"]

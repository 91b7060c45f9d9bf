"""The HTTP API and the map page (FastAPI).

Every answer is JSON (the page and the docs aside). A bad request gets a 4xx with one JSON
object ``{"error": "..."}``: the library's own one-line message for bad observations or
photos, and the same shape for FastAPI's validation errors, unknown routes and methods, bodies
over the limits and wrong content types. A full lane answers 503 with ``Retry-After``.
Nothing a request sends is ever used as a path: maps and indexes are named from the server's
own lists, uploads are written to a private temporary folder under sanitized names.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import math
import os
import re
import shutil
import tempfile
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any, Literal

from fastapi import FastAPI, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.datastructures import UploadFile
from starlette.exceptions import HTTPException

from geosense.serve import schemas
from geosense.serve.engines import (
    LAYERS,
    GeosenseError,
    InputError,
    MapEngine,
    PhotoEngine,
    __version__,
    check_gps,
    check_image_file,
    config_dict,
    images_document,
    json_bytes,
    photo_document,
)
from geosense.serve.limits import BodyLimit, ServeConfig
from geosense.serve.runtime import Busy, Runtime, make_lanes
from geosense.serve.solvers import SolverRestarted, parent_death_signal

log = logging.getLogger(__name__)

STATIC = Path(__file__).resolve().parent / "static"
SPEC_ENV = "GEOSENSE_SERVE_SPEC"
"""Environment variable through which ``geosense serve --workers N`` hands the maps, indexes
and limits to its worker processes (JSON)."""

PAGE_CSP = (
    "default-src 'self'; img-src 'self' data: blob:; style-src 'self' 'unsafe-inline'; "
    "script-src 'self'; connect-src 'self'; object-src 'none'; base-uri 'self'; "
    "frame-ancestors 'none'"
)
DOCS_CSP = (
    "default-src 'self'; img-src 'self' data:; style-src 'self' 'unsafe-inline'; "
    "script-src 'self' 'unsafe-inline'; connect-src 'self'; object-src 'none'"
)
Format = Literal["json", "geojson", "both"]
MAX_FORM_FIELDS = 32
MAX_FIELD_BYTES = 16_000
NAME_RE = re.compile(r"[^A-Za-z0-9._-]+")


# ------------------------------------------------------------------------------ JSON answers
def json_response(body: bytes | Any, status: int = 200, **headers: str) -> Response:
    data = body if isinstance(body, bytes) else json_bytes(body)
    return Response(data, status_code=status, media_type="application/json", headers=headers)


def error_response(status: int, message: str, **headers: str) -> Response:
    return json_response({"error": message}, status, **headers)


# ----------------------------------------------------------------------------- input helpers
def _scrub(message: str, folder: Path | None) -> str:
    """A library message about an upload, with the server's temporary folder taken out."""
    if folder is None:
        return message
    return re.sub(re.escape(str(folder)) + r"(/\d+)?/?", "", message)


def _int_field(value: Any, what: str, *, minimum: int = 0, maximum: int = 2**63 - 1) -> int:
    if isinstance(value, str):
        try:
            value = int(value.strip())
        except ValueError:
            raise InputError(f"{what} must be an integer, got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(f"{what} must be an integer, got {json.dumps(value)[:40]}")
    if not minimum <= value <= maximum:
        raise InputError(f"{what} must be in [{minimum}, {maximum}], got {value}")
    return value


def _float_field(value: str, what: str) -> float:
    try:
        f = float(value.strip())
    except ValueError:
        raise InputError(f"{what} must be a number, got {value[:40]!r}") from None
    if not math.isfinite(f):
        raise InputError(f"{what} must be a finite number, got {value[:40]!r}")
    return f


def _safe_name(filename: str | None, i: int) -> str:
    """The upload's base name with anything but letters, digits, ``._-`` replaced (for the
    answer and the temporary file), never empty, at most 80 characters."""
    base = (filename or "").replace("\\", "/").rsplit("/", 1)[-1]
    base = NAME_RE.sub("_", base).strip("._")[:80]
    return base or f"photo-{i}"


async def _read_json(request: Request) -> dict[str, Any]:
    ctype = request.headers.get("content-type", "")
    if ctype.split(";")[0].strip().lower() != "application/json":
        raise HTTPException(415, "send the observations as JSON (Content-Type: application/json)")
    raw = await request.body()
    if not raw.strip():
        raise InputError("empty request body: send the observation JSON")
    try:
        doc = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise InputError("request body is not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"request body is not valid JSON: {exc.msg} (line {exc.lineno})") from None
    except (ValueError, RecursionError) as exc:
        raise InputError(f"request body is not usable JSON: {type(exc).__name__}") from None
    if not isinstance(doc, dict):
        raise InputError('the body must be a JSON object with an "observations" list')
    return doc


async def _read_form(request: Request, max_files: int) -> Any:
    ctype = request.headers.get("content-type", "")
    if ctype.split(";")[0].strip().lower() != "multipart/form-data":
        raise HTTPException(415, "send the photos as multipart/form-data")
    try:
        return await request.form(
            max_files=max_files, max_fields=MAX_FORM_FIELDS, max_part_size=MAX_FIELD_BYTES
        )
    except HTTPException as exc:
        if exc.status_code == 413:  # the body passed its limit while streaming
            raise
        raise HTTPException(exc.status_code, f"malformed multipart body: {exc.detail}") from None


def _text_fields(form: Any, name: str) -> list[str]:
    values = form.getlist(name)
    for v in values:
        if not isinstance(v, str):
            raise InputError(f"form field {name!r} must be text, not a file")
    return values


def _one_text(form: Any, name: str) -> str | None:
    values = _text_fields(form, name)
    if len(values) > 1:
        raise InputError(f"form field {name!r} given {len(values)} times")
    return values[0] if values else None


IMAGES_FIELDS = {"photo", "map", "heading_deg", "fov_deg", "bearing", "gps", "seed"}
PHOTO_FIELDS = {"photo", "index"}


def _uploads(form: Any, limit: int, config: ServeConfig, fields: set[str]) -> list[UploadFile]:
    files = form.getlist("photo")
    for f in files:
        if not isinstance(f, UploadFile):
            raise InputError("form field 'photo' must be a file upload")
    if not files:
        raise InputError("no photo: send the image in a form field named 'photo'")
    if len(files) > limit:
        raise InputError(f"too many photos: {len(files)} (this server's limit is {limit})")
    unknown = sorted(set(form.keys()) - fields)
    if unknown:
        raise InputError(f"unknown form field(s): {', '.join(map(repr, unknown))}")
    for f in files:
        if f.size is not None and f.size > config.max_image_bytes:
            raise HTTPException(
                413,
                f"photo {_safe_name(f.filename, 0)} is {f.size} bytes "
                f"(this server's limit is {config.max_image_bytes} bytes per photo)",
            )
    return files


def _save_upload(upload: UploadFile, folder: Path, i: int, config: ServeConfig) -> tuple[Path, str]:
    """Write one upload into ``folder`` and check it as an image before any native library
    sees it; returns ``(file, display name)``."""
    name = _safe_name(upload.filename, i)
    path = folder / f"{i:02d}" / name  # a folder per photo: two uploads may share a name
    path.parent.mkdir()
    upload.file.seek(0)
    with open(path, "wb") as out:
        shutil.copyfileobj(upload.file, out, 1 << 20)
    info = check_image_file(path)
    if info.width * info.height > config.max_image_pixels:
        raise InputError(
            f"image too large: {name} is {info.width}x{info.height} px (this server's limit is "
            f"{config.max_image_pixels / 1e6:g} megapixels)"
        )
    check_image_file(path, decode=True)  # truncated or corrupt pixel data
    return path, name


@contextlib.contextmanager
def _upload_folder() -> Any:
    folder = Path(tempfile.mkdtemp(prefix="geosense-serve-"))
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _parse_bbox(text: str | None, engine: MapEngine) -> tuple[float, float, float, float]:
    if text is None:
        if engine.features.bbox is None:
            return (-180.0, -90.0, 180.0, 90.0)
        return engine.features.bbox
    parts = text.split(",")
    if len(parts) != 4:
        raise InputError("bbox must be min_lon,min_lat,max_lon,max_lat (four numbers)")
    x0, y0, x1, y1 = (_float_field(p, "bbox") for p in parts)
    if not (-180 <= x0 <= 180 and -180 <= x1 <= 180 and -90 <= y0 <= 90 and -90 <= y1 <= 90):
        raise InputError("bbox out of range: longitudes in [-180, 180], latitudes in [-90, 90]")
    if x0 > x1 or y0 > y1:
        raise InputError("bbox must be min_lon,min_lat,max_lon,max_lat (min before max)")
    return (x0, y0, x1, y1)


def _parse_layers(text: str | None) -> list[str]:
    if text is None:
        return list(LAYERS)
    layers = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in layers if t not in LAYERS]
    if bad or not layers:
        raise InputError(f"layers must be a comma list of {', '.join(LAYERS)}")
    return list(dict.fromkeys(layers))


# -------------------------------------------------------------------------------- the app
def create_app(runtime: Runtime) -> FastAPI:
    """The FastAPI application serving ``runtime``'s maps and photo indexes.

    Parameters
    ----------
    runtime:
        Loaded maps, indexes, limits and lanes (:meth:`Runtime.load`).

    The page and the docs use relative URLs only, so the app works under any path prefix a
    reverse proxy gives it (uvicorn's ``root_path``, ``geosense serve --root-path``).
    """
    cfg = runtime.config
    lanes = make_lanes(cfg, runtime.maps)

    @contextlib.asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        # solver processes (--sign-processes) load their maps before the first request; started
        # from this thread, which lives as long as the server (their parent-death signal
        # follows the thread that started them)
        solvers = lanes["signs"].start()
        if solvers:
            log.info("sign solver processes ready: %s", ", ".join(map(str, solvers)))
        try:
            yield
        finally:
            for lane in lanes.values():
                lane.shutdown()

    app = FastAPI(
        title="geosense",
        version=__version__,
        description=(
            "Where am I? Sign localization on OpenStreetMap (words + compass bearings) and "
            'photo geotagging (AMIGO). Every error is `{"error": "..."}` with a 4xx status '
            "(503 when busy)."
        ),
        docs_url=None,
        redoc_url=None,
        lifespan=lifespan,
    )
    app.state.runtime = runtime
    app.state.lanes = lanes
    app.add_middleware(BodyLimit, config=cfg)

    # ------------------------------------------------------------------------ errors
    @app.exception_handler(GeosenseError)
    async def _user_error(_request: Request, exc: GeosenseError) -> Response:
        if isinstance(exc, InputError):
            return error_response(400, str(exc).strip().splitlines()[0] or "bad input")
        log.error("server data error: %s", exc)
        return error_response(500, "the server could not read its own map or index data")

    @app.exception_handler(Busy)
    @app.exception_handler(SolverRestarted)
    async def _busy(_request: Request, exc: Exception) -> Response:
        return error_response(503, str(exc), **{"Retry-After": "1"})

    @app.exception_handler(HTTPException)
    async def _http_error(request: Request, exc: HTTPException) -> Response:
        if exc.status_code == 404 and exc.detail == "Not Found":
            message = f"no such route: {request.method} {request.url.path}"
        elif exc.status_code == 405:
            message = f"method {request.method} is not allowed on {request.url.path}"
        else:
            message = str(exc.detail)
        headers = dict(exc.headers or {})
        return error_response(exc.status_code, message, **headers)

    @app.exception_handler(RequestValidationError)
    async def _validation(_request: Request, exc: RequestValidationError) -> Response:
        errs = exc.errors()
        first = errs[0] if errs else {}
        where = ".".join(str(x) for x in first.get("loc", ()) if x not in ("query", "path"))
        msg = first.get("msg", "invalid request")
        return error_response(400, f"{where}: {msg}" if where else msg)

    @app.exception_handler(Exception)
    async def _bug(_request: Request, exc: Exception) -> Response:
        log.exception("internal error", exc_info=exc)
        return error_response(500, "internal server error (logged on the server)")

    # ------------------------------------------------------------------------ lookups
    def map_for(name: Any) -> MapEngine:
        if name is None:
            if len(runtime.maps) == 1:
                return next(iter(runtime.maps.values()))
            known = ", ".join(runtime.maps) or "none"
            raise InputError(f'say which map: "map" is one of {known}')
        if not isinstance(name, str):
            raise InputError('"map" must be a map name (a string)')
        engine = runtime.maps.get(name)
        if engine is None:
            known = ", ".join(runtime.maps) or "none"
            raise HTTPException(404, f"no map named {name[:64]!r} (this server has: {known})")
        return engine

    def index_for(name: str | None) -> tuple[str, PhotoEngine]:
        if not runtime.indexes:
            raise HTTPException(404, "this server has no photo index (geosense serve --index)")
        if name is None:
            if len(runtime.indexes) == 1:
                return next(iter(runtime.indexes.items()))
            known = ", ".join(runtime.indexes) or "none"
            raise InputError(f"say which photo index: 'index' is one of {known}")
        engine = runtime.indexes.get(name)
        if engine is None:
            known = ", ".join(runtime.indexes) or "none"
            raise HTTPException(
                404, f"no photo index named {name[:64]!r} (this server has: {known})"
            )
        return name, engine

    # ------------------------------------------------------------------------ service
    @app.get("/healthz", tags=["service"], summary="Liveness and what is loaded")
    async def healthz() -> Response:
        return json_response(
            {
                "status": "ok",
                "version": __version__,
                "pid": os.getpid(),
                "maps": list(runtime.maps),
                "indexes": list(runtime.indexes),
                "lanes": {k: v.stats() for k, v in lanes.items()},
            }
        )

    @app.get("/v1/limits", tags=["service"], summary="This server's request limits")
    async def limits() -> Response:
        return json_response(config_dict(cfg))

    # ------------------------------------------------------------------------ maps
    @app.get("/v1/maps", tags=["maps"], summary="The maps this server loaded")
    async def list_maps() -> Response:
        return json_response({"maps": [e.info() for e in runtime.maps.values()]})

    @app.get("/v1/maps/{name}", tags=["maps"], summary="One map's counts, box, provenance",
             responses=schemas.ERRORS)  # fmt: skip
    async def map_info(name: str) -> Response:
        return json_response(map_for(name).info())

    @app.get(
        "/v1/maps/{name}/features",
        tags=["maps"],
        summary="The map's buildings, streets and landmarks in a box (GeoJSON)",
        responses=schemas.ERRORS,
    )
    async def map_features(
        name: str,
        bbox: str | None = Query(None, description="min_lon,min_lat,max_lon,max_lat"),
        layers: str | None = Query(None, description="comma list of buildings,streets,landmarks"),
    ) -> Response:
        engine = map_for(name)
        box = _parse_bbox(bbox, engine)
        chosen = _parse_layers(layers)
        hits = engine.features.select(box, chosen)
        total = sum(len(v) for v in hits.values())
        if total > cfg.max_features:
            raise InputError(
                f"the box holds {total} features, more than this server's limit of "
                f"{cfg.max_features}: ask for a smaller box or fewer layers"
            )
        parts = [engine.features.features[layer][i] for layer in chosen for i in hits[layer]]
        body = '{"type":"FeatureCollection","features":[' + ",".join(parts) + "]}"
        return json_response(body.encode("utf-8"))

    # ------------------------------------------------------------------------ signs
    @app.post(
        "/v1/signs/locate",
        tags=["signs"],
        summary="Locate from words read on signs and their compass bearings",
        openapi_extra={"requestBody": schemas.LOCATE_BODY},
        responses=schemas.ERRORS,
    )
    async def signs_locate(
        request: Request,
        fmt: Format = Query("json", alias="format", description="json | geojson | both"),
    ) -> Response:
        doc = await _read_json(request)
        engine = map_for(doc.get("map"))
        seed = None if doc.get("seed") is None else _int_field(doc["seed"], "seed")
        obs = doc.get("observations")
        if isinstance(obs, list) and len(obs) > cfg.max_observations:
            raise InputError(
                f"too many observations: {len(obs)} (this server's limit is {cfg.max_observations})"
            )

        queued = time.perf_counter()
        body, started, done = await lanes["signs"].solve(engine, doc, seed, fmt)
        timing = f"queue;dur={1e3 * (started - queued):.2f}, solve;dur={1e3 * (done - started):.2f}"
        return json_response(body, **{"Server-Timing": timing})

    @app.post(
        "/v1/signs/locate-images",
        tags=["signs"],
        summary="Locate from photos of signs (headings typed or from EXIF)",
        openapi_extra={"requestBody": schemas.LOCATE_IMAGES_BODY},
        responses=schemas.ERRORS,
    )
    async def signs_locate_images(
        request: Request,
        fmt: Format = Query("json", alias="format", description="json | geojson | both"),
    ) -> Response:
        form = await _read_form(request, cfg.max_photos)
        try:
            files = _uploads(form, cfg.max_photos, cfg, IMAGES_FIELDS)
            engine = map_for(_one_text(form, "map"))
            heads_raw = _text_fields(form, "heading_deg")
            if heads_raw and len(heads_raw) != len(files):
                raise InputError(
                    f"{len(files)} photo(s) but {len(heads_raw)} heading_deg field(s): give one "
                    "per photo (empty for EXIF), or none"
                )
            heads = [
                None if not h.strip() else _float_field(h, f"heading_deg of photo {i}")
                for i, h in enumerate(heads_raw)
            ] or [None] * len(files)
            fov_s = _one_text(form, "fov_deg")
            fov = None if fov_s is None or not fov_s.strip() else _float_field(fov_s, "fov_deg")
            bearing = _one_text(form, "bearing") or "word"
            if bearing not in ("word", "photo"):
                raise InputError(f"bearing must be word or photo, got {bearing[:20]!r}")
            seed_s = _one_text(form, "seed")
            seed = None if seed_s is None or not seed_s.strip() else _int_field(seed_s, "seed")
            gps_s = _one_text(form, "gps")
            gps = None
            if gps_s is not None and gps_s.strip() and gps_s.strip() != "null":
                try:
                    gps = json.loads(gps_s)
                except (ValueError, RecursionError):
                    raise InputError("gps must be JSON: {lat, lon, accuracy_m}") from None
                check_gps(gps)

            def run() -> bytes:
                with _upload_folder() as folder:
                    try:
                        saved = [_save_upload(f, folder, i, cfg) for i, f in enumerate(files)]
                        res = engine.locate_images(
                            saved, heads, seed=seed, hfov_deg=fov, bearing=bearing, gps=gps
                        )
                    except InputError as exc:
                        raise InputError(_scrub(str(exc), folder)) from None
                    return json_bytes(images_document(res, fmt))

            return json_response(await lanes["ocr"].run(run))
        finally:
            await form.close()

    # ------------------------------------------------------------------------ photos
    @app.get("/v1/indexes", tags=["photos"], summary="The photo indexes this server opened")
    async def list_indexes() -> Response:
        out = []
        for e in runtime.indexes.values():
            d = e.info()
            d.pop("photos", None)
            out.append(d)
        return json_response({"indexes": out})

    @app.get("/v1/indexes/{name}", tags=["photos"], summary="One index: counts, settings, photos",
             responses=schemas.ERRORS)  # fmt: skip
    async def index_info(name: str) -> Response:
        return json_response(index_for(name)[1].info())

    @app.get(
        "/v1/indexes/{name}/photos/{photo:path}",
        tags=["photos"],
        summary="A thumbnail (JPEG) of one collection photo",
        responses=schemas.ERRORS,
    )
    async def index_photo(name: str, photo: str) -> Response:
        _, engine = index_for(name)
        path = engine.photo_file(photo)
        if path is None:
            raise HTTPException(404, f"no photo named {photo[:80]!r} in index {name!r}")

        def thumb() -> bytes:
            from PIL import Image, ImageOps

            with Image.open(path) as im:
                im.draft("RGB", (cfg.thumbnail_px, cfg.thumbnail_px))
                im = ImageOps.exif_transpose(im) or im
                im = im.convert("RGB")
                im.thumbnail((cfg.thumbnail_px, cfg.thumbnail_px))
                buf = io.BytesIO()
                im.save(buf, "JPEG", quality=80)
            return buf.getvalue()

        data = await lanes["files"].run(thumb)
        return Response(data, media_type="image/jpeg", headers={"Cache-Control": "max-age=3600"})

    @app.post(
        "/v1/photos/locate",
        tags=["photos"],
        summary="Geotag a photo: where it was taken, the heading, the scene (AMIGO)",
        openapi_extra={"requestBody": schemas.PHOTO_BODY},
        responses=schemas.ERRORS,
    )
    async def photos_locate(request: Request) -> Response:
        form = await _read_form(request, 1)
        try:
            files = _uploads(form, 1, cfg, PHOTO_FIELDS)
            name, engine = index_for(_one_text(form, "index"))

            def run() -> bytes:
                with _upload_folder() as folder:
                    try:
                        path, _ = _save_upload(files[0], folder, 0, cfg)
                        with runtime.photo_lock(name):
                            ctx = engine.locate(path)
                    except InputError as exc:
                        raise InputError(_scrub(str(exc), folder)) from None
                    return json_bytes(photo_document(ctx))

            return json_response(await lanes["photos"].run(run))
        finally:
            await form.close()

    # ------------------------------------------------------------------------ page, docs
    @app.get("/", include_in_schema=False)
    async def page() -> Response:
        return FileResponse(
            STATIC / "index.html",
            media_type="text/html",
            headers={"Content-Security-Policy": PAGE_CSP, "Cache-Control": "no-cache"},
        )

    @app.get("/docs", include_in_schema=False)
    async def docs() -> HTMLResponse:
        html = get_swagger_ui_html(
            openapi_url="openapi.json",
            title="geosense API",
            swagger_js_url="static/vendor/swagger-ui-dist/swagger-ui-bundle.js",
            swagger_css_url="static/vendor/swagger-ui-dist/swagger-ui.css",
            swagger_favicon_url="static/favicon.svg",
        )
        html.headers["Content-Security-Policy"] = DOCS_CSP
        return html

    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    return app


def _detach_worker() -> None:
    """In a ``--workers`` process: leave the terminal's process group (so Ctrl-C reaches only
    the supervisor, which stops the workers gracefully with SIGTERM) and ask Linux for a
    SIGTERM should the supervisor die (so no orphan keeps serving)."""
    with contextlib.suppress(OSError):
        os.setpgid(0, 0)
    parent_death_signal()


def app_from_env() -> FastAPI:
    """The app of one ``--workers`` process: maps, indexes and limits from
    :data:`SPEC_ENV` (set by ``geosense serve``), each loaded in this process."""
    from geosense.serve.limits import load_serve_config

    _detach_worker()
    spec = json.loads(os.environ[SPEC_ENV])
    runtime = Runtime.load(spec["maps"], spec["indexes"], load_serve_config(spec["config"]))
    return create_app(runtime)

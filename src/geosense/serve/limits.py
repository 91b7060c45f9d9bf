"""The server's limits and settings, and the middleware that enforces the body-size limits.

Every limit is a field of :class:`ServeConfig` with a documented default; ``geosense serve
--limits FILE.json`` and ``--set key=value`` change them (through the project's one config
loader, so unknown keys and wrong types are one-line errors).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

MULTIPART_PATHS = ("/v1/signs/locate-images", "/v1/photos/locate")
"""Routes that take multipart uploads (photos); every other route gets the JSON body limit."""


@dataclass(frozen=True)
class ServeConfig:
    """Limits and settings of ``geosense serve``.

    Attributes
    ----------
    max_json_bytes:
        Largest JSON request body (observations), bytes. Default 1 MB: a phone sends tens of
        words, a few kB.
    max_upload_bytes:
        Largest multipart request body (all photos and fields together), bytes. Default 64 MB.
    max_image_bytes:
        Largest single uploaded photo, bytes. Default 25 MB (a 48-megapixel phone JPEG is
        ~12-20 MB).
    max_image_pixels:
        Largest uploaded photo, pixels (width x height, from its header, before any decoding).
        Default 50 megapixels; the library's own ceiling (200 megapixels) stays behind it.
    max_photos:
        Photos per ``POST /v1/signs/locate-images`` request. Default 8.
    max_observations:
        Observations per ``POST /v1/signs/locate`` request. Default 200 (a phone sends tens).
    max_features:
        Features per ``GET /v1/maps/{name}/features`` answer; a larger box is refused with the
        count, so the page asks for a smaller one. Default 50 000.
    sign_queue:
        Sign solves waiting per worker process before the server answers 503 (busy).
        Default 64.
    sign_processes:
        Solver processes for the sign solves (``--sign-processes``), each with its own copy of
        the maps, fed by the server process: solves spread evenly over the cores whatever
        connection they arrive on. Default 0: solves run in one thread of the server process
        (parallelism then comes from ``--workers`` only).
    heavy_queue:
        Photo requests (text spotting, photo geotagging) waiting per worker process before 503.
        Default 8.
    serialize_photo_queries:
        Run one photo query at a time per index, across all worker processes (a file lock).
        Default True: concurrent ``geotag_photo`` calls on one index are not safe in this
        version of the library (they share a scratch database). Set False once they are.
    graceful_timeout_s:
        On SIGTERM / Ctrl-C, how long requests in flight may take to finish, seconds.
        Default 30.
    thumbnail_px:
        Longer side of the collection-photo thumbnails the page shows, pixels. Default 320.
    """

    max_json_bytes: int = 1_000_000
    max_upload_bytes: int = 64_000_000
    max_image_bytes: int = 25_000_000
    max_image_pixels: int = 50_000_000
    max_photos: int = 8
    max_observations: int = 200
    max_features: int = 50_000
    sign_queue: int = 64
    sign_processes: int = 0
    heavy_queue: int = 8
    serialize_photo_queries: bool = True
    graceful_timeout_s: float = 30.0
    thumbnail_px: int = 320

    def __post_init__(self) -> None:
        from geosense.serve.engines import InputError

        for name in (
            "max_json_bytes",
            "max_upload_bytes",
            "max_image_bytes",
            "max_image_pixels",
            "max_photos",
            "max_observations",
            "max_features",
            "sign_queue",
            "heavy_queue",
        ):
            if getattr(self, name) < 1:
                raise InputError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not 0 <= self.sign_processes <= 64:
            raise InputError(f"sign_processes must be in [0, 64], got {self.sign_processes}")
        if not 16 <= self.thumbnail_px <= 2048:
            raise InputError(f"thumbnail_px must be in [16, 2048], got {self.thumbnail_px}")
        if not self.graceful_timeout_s > 0:
            raise InputError(f"graceful_timeout_s must be > 0, got {self.graceful_timeout_s}")


class Busy(Exception):
    """A lane's queue is full: the request is refused with 503 and ``Retry-After``."""

    def __init__(self, lane: str, waiting: int) -> None:
        super().__init__(f"server busy: {waiting} {lane} requests already waiting; retry shortly")
        self.lane = lane


def load_serve_config(mapping: dict[str, Any] | None) -> ServeConfig:
    """A :class:`ServeConfig` from a mapping (keys and types checked; InputError otherwise)."""
    from geosense.serve.engines import load_config

    return load_config(ServeConfig, mapping)


SECURITY_HEADERS = [(b"x-content-type-options", b"nosniff"), (b"referrer-policy", b"no-referrer")]


class BodyLimit:
    """ASGI middleware: refuse a request body larger than the route's limit with 413, and add
    two security headers to every answer.

    A declared ``Content-Length`` over the limit is refused before the body is read; a body
    without one (chunked) is counted as it streams and refused as soon as it passes the limit,
    so no route ever holds more than the limit in memory.
    """

    def __init__(self, app: ASGIApp, config: ServeConfig) -> None:
        self.app = app
        self.config = config

    def limit_for(self, path: str) -> int:
        if path.endswith(MULTIPART_PATHS):
            return self.config.max_upload_bytes
        return self.config.max_json_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = self.limit_for(scope["path"])
        for key, value in scope.get("headers", ()):
            if key == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    declared = -1
                if declared < 0:
                    await _error(send, 400, "invalid Content-Length header")
                    return
                if declared > limit:
                    await _error(send, 413, _too_large(declared, limit))
                    return
        seen = 0

        async def limited_receive() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    raise HTTPException(413, _too_large(seen, limit, at_least=True))
            return message

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                message["headers"] = [*message.get("headers", ()), *SECURITY_HEADERS]
            await send(message)

        await self.app(scope, limited_receive, send_with_headers)


def _too_large(n: int, limit: int, *, at_least: bool = False) -> str:
    more = "more than " if at_least else ""
    return f"request body too large: {more}{n} bytes (this server's limit is {limit} bytes)"


async def _error(send: Send, status: int, message: str) -> None:
    import json

    body = json.dumps({"error": message}).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
                (b"connection", b"close"),
                *SECURITY_HEADERS,
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})

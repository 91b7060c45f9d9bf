"""OpenAPI descriptions of the request bodies.

Requests are validated by the library itself (``parse_observations``, the image checks), so a
bad field gets the same one-line message as on the command line; these schemas only document
the bodies in ``/openapi.json`` and ``/docs``.
"""

from __future__ import annotations

from typing import Any

OBSERVATION = {
    "type": "object",
    "required": ["text", "bearing_deg"],
    "properties": {
        "text": {"type": "string", "description": "Words read on one sign."},
        "bearing_deg": {
            "type": "number",
            "minimum": 0,
            "exclusiveMaximum": 360,
            "description": "Compass bearing the sign was seen at, degrees clockwise from north.",
        },
        "confidence": {"type": "number", "minimum": 0, "maximum": 1, "default": 1},
        "image": {"type": "integer", "minimum": 0, "description": "Photo the word was read in."},
    },
}

GPS = {
    "type": ["object", "null"],
    "required": ["lat", "lon", "accuracy_m"],
    "properties": {
        "lat": {"type": "number"},
        "lon": {"type": "number"},
        "accuracy_m": {"type": "number", "exclusiveMinimum": 0},
    },
    "description": "Optional GPS prior (1-sigma accuracy in metres).",
}

LOCATE_BODY: dict[str, Any] = {
    "required": True,
    "content": {
        "application/json": {
            "schema": {
                "type": "object",
                "required": ["observations"],
                "properties": {
                    "map": {
                        "type": "string",
                        "description": "A map name from GET /v1/maps (optional when the "
                        "server has one map).",
                    },
                    "observations": {"type": "array", "items": OBSERVATION},
                    "gps": GPS,
                    "n_images": {"type": ["integer", "null"], "minimum": 1},
                    "seed": {
                        "type": ["integer", "null"],
                        "minimum": 0,
                        "description": "Random seed: the same request and seed give the "
                        "same answer.",
                    },
                },
            },
            "example": {
                "map": "helsinki",
                "observations": [
                    {"text": "Stockmann", "bearing_deg": 80.0, "confidence": 0.9},
                    {"text": "Aleksanterinkatu", "bearing_deg": 170.0},
                ],
                "gps": None,
                "seed": 1,
            },
        }
    },
}

LOCATE_IMAGES_BODY: dict[str, Any] = {
    "required": True,
    "content": {
        "multipart/form-data": {
            "schema": {
                "type": "object",
                "required": ["photo"],
                "properties": {
                    "map": {"type": "string"},
                    "photo": {
                        "type": "array",
                        "items": {"type": "string", "format": "binary"},
                        "description": "Photos of signs (JPEG, PNG, ...).",
                    },
                    "heading_deg": {
                        "type": "array",
                        "items": {"type": "string"},
                        "description": "One compass heading per photo, in order; an empty "
                        "value (or none at all) reads EXIF GPSImgDirection.",
                    },
                    "fov_deg": {"type": "number", "description": "Field of view if no EXIF."},
                    "bearing": {"type": "string", "enum": ["word", "photo"], "default": "word"},
                    "gps": {"type": "string", "description": "JSON {lat, lon, accuracy_m}."},
                    "seed": {"type": "integer", "minimum": 0},
                },
            }
        }
    },
}

PHOTO_BODY: dict[str, Any] = {
    "required": True,
    "content": {
        "multipart/form-data": {
            "schema": {
                "type": "object",
                "required": ["photo"],
                "properties": {
                    "index": {
                        "type": "string",
                        "description": "An index name from GET /v1/indexes (optional when "
                        "the server has one).",
                    },
                    "photo": {"type": "string", "format": "binary"},
                },
            }
        }
    },
}

ERROR = {
    "description": "Bad request: one line saying what is wrong.",
    "content": {
        "application/json": {
            "schema": {
                "type": "object",
                "required": ["error"],
                "properties": {"error": {"type": "string"}},
            },
            "example": {"error": "observation 0: bearing_deg must be in [0, 360), got 400"},
        }
    },
}
ERRORS = {400: ERROR, 404: ERROR, 413: ERROR, 415: ERROR, 503: ERROR}

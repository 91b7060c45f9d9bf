"""``geosense serve``: the localization server both papers assume, and a map page for people.

* :mod:`~geosense.serve.engines`: the one module that imports the geosense library (maps,
  sign engine, text spotting, photo geotagging) and turns its result types into JSON;
* :mod:`~geosense.serve.runtime`: what a server process holds (maps and indexes loaded once,
  bounded lanes for the work, the photo-query lock);
* :mod:`~geosense.serve.app`: the FastAPI routes, the one error shape, the page and the docs;
* :mod:`~geosense.serve.limits`: the documented, configurable limits and the body-size guard;
* :mod:`~geosense.serve.run`: binding, uvicorn, worker processes, graceful shutdown.

Importing this package loads nothing heavy.
"""

from __future__ import annotations

__all__ = ["create_app", "serve"]


def __getattr__(name: str):  # lazy: the CLI imports geosense.serve only to run it
    if name == "create_app":
        from geosense.serve.app import create_app

        return create_app
    if name == "serve":
        from geosense.serve.run import serve

        return serve
    raise AttributeError(f"module 'geosense.serve' has no attribute {name!r}")

"""Deprecated: the scene stage is split by job (kept for one release).

Use :mod:`geosense.photos.cluster` (``gps_clusters``), :mod:`geosense.photos.sfm`
(``upright_vector``, ``level_rotation``, ``camera_axes``, ``SceneModel``, ``scene_key``,
``reconstruct``, ``build_scene``, ``query_image_name``), :mod:`geosense.photos.cache`
(``save_scene``, ``cached_scenes``, ``find_cached_scene``, ``load_scene``, ``SCENE_FORMAT``,
``SCENE_VERSION``), :mod:`geosense.photos.retrieve` (``match_query``) and
:mod:`geosense.photos.register` (``Registration``, ``register_query``). Every name imported from
here warns once with a :class:`DeprecationWarning` naming its new home.
"""

from __future__ import annotations

import importlib
import warnings
from typing import Any

_MOVED = {
    "gps_clusters": "geosense.photos.cluster",
    "upright_vector": "geosense.photos.sfm",
    "level_rotation": "geosense.photos.sfm",
    "camera_axes": "geosense.photos.sfm",
    "SceneModel": "geosense.photos.sfm",
    "scene_key": "geosense.photos.sfm",
    "query_image_name": "geosense.photos.sfm",
    "SCENE_FORMAT": "geosense.photos.cache",
    "SCENE_VERSION": "geosense.photos.cache",
    "save_scene": "geosense.photos.cache",
    "cached_scenes": "geosense.photos.cache",
    "find_cached_scene": "geosense.photos.cache",
    "load_scene": "geosense.photos.cache",
    "match_query": "geosense.photos.retrieve",
    "Registration": "geosense.photos.register",
    "register_query": "geosense.photos.register",
}

__all__ = sorted([*_MOVED, "build_scene", "build_scene_with_query", "reconstruct"])


def _warn(name: str, where: str) -> None:
    warnings.warn(
        f"geosense.photos.scene.{name} moved to {where}.{name}",
        DeprecationWarning,
        stacklevel=3,
    )


def __getattr__(name: str) -> Any:
    where = _MOVED.get(name)
    if where is None:
        raise AttributeError(f"module 'geosense.photos.scene' has no attribute {name!r}")
    _warn(name, where)
    return getattr(importlib.import_module(where), name)


def reconstruct(idx: Any, names: list[str], *, num_threads: int = 1, seed: int = 0) -> Any:
    """Deprecated: :func:`geosense.photos.sfm.reconstruct` (``num_threads`` is now
    ``mapper_threads``)."""
    from geosense.photos import sfm

    _warn("reconstruct", "geosense.photos.sfm")
    return sfm.reconstruct(idx, names, seed=seed, mapper_threads=num_threads)


def build_scene(idx: Any, names: list[str], *, cache: bool = True, seed: int = 0) -> Any:
    """Deprecated: :func:`geosense.photos.sfm.build_scene`, then
    :func:`geosense.photos.cache.save_scene` when ``cache``."""
    from geosense.photos import cache as scene_cache
    from geosense.photos import sfm

    _warn("build_scene", "geosense.photos.sfm")
    scene = sfm.build_scene(idx, names, seed=seed)
    if scene is not None and cache:
        scene_cache.save_scene(idx, scene)
    return scene


def build_scene_with_query(
    idx: Any,
    names: list[str],
    query: Any,
    query_name: str,
    *,
    cache: bool = True,
    seed: int = 0,
) -> tuple[Any, Any]:
    """Deprecated: :func:`geosense.photos.sfm.build_scene` with the query, then
    :func:`geosense.photos.register.registration_in_model`. Returns ``(scene, registration)``."""
    from geosense.photos import cache as scene_cache
    from geosense.photos import register, sfm

    _warn("build_scene_with_query", "geosense.photos.sfm.build_scene")
    scene = sfm.build_scene(idx, names, query=query, query_name=query_name, seed=seed)
    if scene is None:
        return None, None
    if cache:
        scene_cache.save_scene(idx, scene)
    return scene, register.registration_in_model(scene.rec, query_name)

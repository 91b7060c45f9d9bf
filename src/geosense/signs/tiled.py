"""Sign localization over a tile set (:mod:`geosense.tiles`): route, solve, keep the best.

The router of a tile folder names the tiles that explain the most of the words read *at one
place*; each chosen tile is a self-contained map solved by
:func:`~geosense.signs.locate.locate_signs` as an independent job (its own child generator, so
the answer does not depend on the order or the worker), and the best answer wins: solved, most
observations explained, best router score, tightest radius.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from geosense.parallel import runtime
from geosense.signs.config import SignConfig
from geosense.signs.locate import as_generator, locate_signs
from geosense.signs.observations import GpsFix, parse_gps, parse_observations
from geosense.signs.results import Estimate
from geosense.signs.words import Reading
from geosense.tiles import TileSet

__all__ = ["locate_tiled"]


def _rank_key(est: Estimate, router_score: float) -> tuple[float, float, float, float]:
    """Best answer first: solved ("ok" before "ambiguous"), most observations explained, best
    router score, tightest radius."""
    if not est.located or not est.hypotheses:
        return (1.0, 0.0, 0.0, math.inf)
    explained = sum(x is not None for x in est.hypotheses[0].landmarks)
    solved = 0.0 if est.ok else 0.5
    return (solved, -float(explained), -router_score, float(est.radius_m or math.inf))


@dataclass(frozen=True)
class _TileJob:
    """One tile to solve (a Ray task's argument): the tile's map folder, the readings, the
    tile's own child generator and ``locate_signs``'s keyword arguments."""

    tile_dir: str
    readings: tuple[Reading, ...]
    rng: np.random.Generator
    kwargs: dict[str, Any]


def _solve_tile(job: _TileJob) -> Estimate:
    from geosense.tiles import load_tile

    return locate_signs(load_tile(job.tile_dir), list(job.readings), rng=job.rng, **job.kwargs)


def locate_tiled(
    tiles: TileSet,
    readings: Iterable[Reading | Mapping[str, Any]],
    *,
    rng: np.random.Generator | int | None,
    config: SignConfig | None = None,
    gps: GpsFix | Mapping[str, Any] | None = None,
    n_images: int | None = None,
    max_tiles: int = 3,
    tie_margin: float = 0.5,
    workers: int | None = 1,
    ray_address: str | None = None,
) -> tuple[Estimate, str | None]:
    """Sign localization over a tile set: route, solve each chosen tile, keep the best.

    ``readings`` are :class:`~geosense.signs.words.Reading` objects or dicts with ``text`` and
    ``bearing_deg`` (checked and merged as an observation file); ``gps`` a
    :class:`~geosense.signs.observations.GpsFix` or a dict with ``lat``, ``lon``,
    ``accuracy_m`` (it also restricts the tiles to 3 sigma around it). Tiles whose router
    score is within ``tie_margin`` of the best (at most ``max_tiles``) are solved. Returns
    ``(estimate, tile name or None)``. Every tile is solved with its own child generator
    spawned from ``rng``, so the result does not depend on the order tiles are solved in (they
    may be solved by different workers): ``workers`` / ``ray_address``
    (:func:`geosense.parallel.runtime`) solve the chosen tiles as Ray tasks, each loading its
    tile from the folder (which every node must see), with the same answer as in-process.

    Raises
    ------
    InputError
        Malformed readings, GPS fix or seed (as :func:`~geosense.signs.locate.locate_signs`).
    """
    obs = parse_observations({"observations": list(readings), "n_images": n_images})
    fix = parse_gps(gps)
    gen = as_generator(rng)
    texts = [r.text for r in obs.readings]
    near = None if fix is None else (fix.lat, fix.lon, 3.0 * fix.accuracy_m)
    scored = tiles.route(texts, max_tiles=max_tiles, near=near)
    chosen = [(t, sc) for t, sc in scored if sc >= scored[0][1] - tie_margin]
    children = gen.spawn(max(1, len(chosen)))
    kwargs: dict[str, Any] = {"config": config, "gps": fix, "n_images": n_images}
    jobs = [
        _TileJob(str(tiles.path / tiles.tiles[k].name), tuple(obs.readings), child, kwargs)
        for (k, _), child in zip(chosen, children, strict=False)
    ]
    with runtime(workers, ray_address) as rt:
        solved = rt.map_ordered(_solve_tile, jobs, progress=False)
    results = [
        (_rank_key(est, sc), est, tiles.tiles[k].name)
        for (k, sc), est in zip(chosen, solved, strict=True)
    ]
    if not results:
        # no tile knows any of the words: let one tile produce the engine's own "unknown" answer
        est = locate_signs(tiles.tile_map(0), obs.readings, rng=children[0], **kwargs)
        return est, None
    best = min(results, key=lambda r: r[0])
    return best[1], best[2]

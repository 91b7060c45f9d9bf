"""Walks for tracking: consecutive sign-walk poses along the street network, with the
odometry a phone measures between them.

A walk starts on a random walkable street (weighted by length), follows the street graph (the
map's centre lines, joined where they share a vertex; at a junction a random onward street,
back only at a dead end) on one sidewalk, and stops every ``spacing_m`` metres (uniform) to
take photos. Every stop is snapped to the nearest sidewalk point of the world (outside every
building, at least 0.8 m from any wall) within 4 m. Between stops the phone measures each leg
with a pedometer and a compass (:mod:`geosense.sim.sensors`). File format:
``docs/simulator.md``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from geosense.errors import InputError
from geosense.geo import angle_diff_deg, bearing_deg
from geosense.maps import LandmarkMap
from geosense.sim.sensors import PedometerModel, WalkHeadingModel

WALK_FORMAT = "geosense-walk"
WALK_VERSION = 1
SNAP_M = 4.0
"""Largest distance from a planned stop to the sidewalk point it is snapped to."""


@dataclass(frozen=True)
class WalkConfig:
    """Walk mode of ``simulate signs``.

    Attributes
    ----------
    steps : poses per walk [0: no walks, independent poses as in the paper]; ``--walk-steps``.
    spacing_m : distance walked between two poses [(6, 12)] m (uniform).
    pedometer : step counting and step-length error [PedometerModel()].
    heading : compass course error while walking [WalkHeadingModel()].
    """

    steps: int = 0
    spacing_m: tuple[float, float] = (6.0, 12.0)
    pedometer: PedometerModel = field(default_factory=PedometerModel)
    heading: WalkHeadingModel = field(default_factory=WalkHeadingModel)

    def __post_init__(self) -> None:
        if self.steps < 0 or self.steps == 1:
            raise InputError(f"walk steps must be 0 (no walks) or >= 2, got {self.steps}")
        lo, hi = self.spacing_m
        if not 0.5 <= lo <= hi <= 100.0:
            raise InputError(f"walk spacing_m must be 0.5 <= lo <= hi <= 100, got {(lo, hi)}")


@dataclass(frozen=True)
class Walk:
    """One walk: true stops and what the phone measured on each leg.

    ``xy (K, 2)`` m true positions; for leg ``k`` (from stop ``k-1`` to stop ``k``; entry 0
    is unused): ``true_distance_m (K,)``, ``true_course_deg (K,)``, ``step_count (K,)``,
    ``distance_m (K,)`` (pedometer), ``heading_deg (K,)`` (compass course). ``stride_m`` and
    ``scale`` are the walker's true step length and the pedometer's scale error.
    """

    walk_id: int
    xy: NDArray[np.float64]
    true_distance_m: NDArray[np.float64]
    true_course_deg: NDArray[np.float64]
    step_count: NDArray[np.int64]
    distance_m: NDArray[np.float64]
    heading_deg: NDArray[np.float64]
    stride_m: float
    scale: float

    def __len__(self) -> int:
        return len(self.xy)

    def odometry(self, k: int) -> dict[str, Any] | None:
        """What the phone measured on the leg into stop ``k`` (``None`` at the start)."""
        if k == 0:
            return None
        turn = (
            None if k == 1 else float(angle_diff_deg(self.heading_deg[k], self.heading_deg[k - 1]))
        )
        return {
            "distance_m": round(float(self.distance_m[k]), 3),
            "heading_deg": round(float(self.heading_deg[k]), 3),
            "turn_deg": None if turn is None else round(turn, 3),
            "step_count": int(self.step_count[k]),
            "step_length_m": round(self.stride_m * (1 + self.scale), 4),
        }

    def true_odometry(self, k: int) -> dict[str, Any] | None:
        """The true leg into stop ``k``: straight-line distance and course."""
        if k == 0:
            return None
        return {
            "distance_m": round(float(self.true_distance_m[k]), 3),
            "course_deg": round(float(self.true_course_deg[k]), 3),
        }


@dataclass(frozen=True)
class StreetGraph:
    """Walkable street centre lines as a graph: ``nodes (V, 2)`` m, ``adjacency[v]`` the
    neighbours of node ``v``, ``half_width_m[v]`` half the widest street through ``v``."""

    nodes: NDArray[np.float64]
    adjacency: list[list[int]]
    half_width_m: NDArray[np.float64]
    edges: NDArray[np.intp]
    """``(E, 2)`` node pairs, each undirected edge once."""


def street_graph(m: LandmarkMap, exclude: frozenset[str]) -> StreetGraph:
    """The graph of the map's streets whose ``highway`` is not in ``exclude``; vertices closer
    than 1 cm are one node (OSM ways share their junction nodes)."""
    st = m.streets
    key_to_id: dict[tuple[int, int], int] = {}
    nodes: list[NDArray[np.float64]] = []
    half: list[float] = []
    edges: set[tuple[int, int]] = set()
    for j in range(len(st)):
        line = np.asarray(st.lines[j], np.float64)
        if str(st.highway[j]) in exclude or len(line) < 2:
            continue
        ids = []
        for p in line:
            key = (round(float(p[0]) * 100), round(float(p[1]) * 100))
            if key not in key_to_id:
                key_to_id[key] = len(nodes)
                nodes.append(p)
                half.append(0.0)
            v = key_to_id[key]
            half[v] = max(half[v], float(st.width_m[j]) / 2)
            ids.append(v)
        for a, b in itertools.pairwise(ids):
            if a != b:
                edges.add((min(a, b), max(a, b)))
    adjacency: list[list[int]] = [[] for _ in nodes]
    for a, b in sorted(edges):
        adjacency[a].append(b)
        adjacency[b].append(a)
    return StreetGraph(
        nodes=np.asarray(nodes, np.float64).reshape(-1, 2),
        adjacency=adjacency,
        half_width_m=np.asarray(half, np.float64),
        edges=np.asarray(sorted(edges), np.intp).reshape(-1, 2),
    )


def plan_walk(
    graph: StreetGraph,
    sidewalk_xy: NDArray[np.float64],
    sidewalk_tree: cKDTree,
    walk_id: int,
    cfg: WalkConfig,
    rng: np.random.Generator,
    *,
    tries: int = 200,
) -> Walk:
    """A walk of ``cfg.steps`` stops (module docstring) with its measured odometry.

    ``sidewalk_xy (S, 2)`` are the world's sidewalk points (``World.walk_xy``) and
    ``sidewalk_tree`` a ``cKDTree`` over them.

    Raises
    ------
    InputError
        No walk of that many stops fits the street network in ``tries`` attempts.
    """
    if not len(graph.edges) or not len(sidewalk_xy):
        raise InputError("the map has no walkable streets for a walk")
    for _ in range(tries):
        stops = _stops(graph, sidewalk_xy, sidewalk_tree, cfg, rng)
        if stops is not None:
            return _measure(walk_id, stops, cfg, rng)
    raise InputError(f"could not fit a walk of {cfg.steps} stops on this map's streets")


def _stops(
    graph: StreetGraph,
    sidewalk_xy: NDArray[np.float64],
    sidewalk_tree: cKDTree,
    cfg: WalkConfig,
    rng: np.random.Generator,
) -> NDArray[np.float64] | None:
    """True stop positions ``(K, 2)``, or ``None`` when this attempt leaves the sidewalks."""
    nodes, adj = graph.nodes, graph.adjacency
    e = graph.edges
    length = np.hypot(*(nodes[e[:, 1]] - nodes[e[:, 0]]).T)
    a, b = e[int(rng.choice(len(e), p=length / length.sum()))]
    path = [int(a), int(b)] if rng.random() < 0.5 else [int(b), int(a)]
    lo, hi = cfg.spacing_m
    gaps = rng.uniform(lo, hi, cfg.steps - 1)
    start = float(rng.uniform(0.0, 2.0))
    need = start + float(gaps.sum()) + 1.0
    walked = float(np.hypot(*(nodes[path[1]] - nodes[path[0]])))
    while walked < need:
        here, came = path[-1], path[-2]
        onward = [v for v in adj[here] if v != came] or [came]
        nxt = onward[int(rng.integers(len(onward)))]
        walked += float(np.hypot(*(nodes[nxt] - nodes[here])))
        path.append(nxt)
        if len(path) > 10_000:
            return None
    side = 1.0 if rng.random() < 0.5 else -1.0
    kerb = float(rng.uniform(0.5, 2.5))
    pts = nodes[path]
    seg = np.diff(pts, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.r_[0.0, np.cumsum(seg_len)]
    at = start + np.r_[0.0, np.cumsum(gaps)]
    k = np.clip(np.searchsorted(cum, at, side="right") - 1, 0, len(seg) - 1)
    frac = (at - cum[k]) / np.maximum(seg_len[k], 1e-9)
    d = seg[k] / np.maximum(seg_len[k], 1e-9)[:, None]
    centre = pts[k] + d * (frac * seg_len[k])[:, None]
    half = np.maximum(
        graph.half_width_m[np.asarray(path)[k]], graph.half_width_m[np.asarray(path)[k + 1]]
    )
    off = np.where(half > 2.5, half + kerb, np.minimum(kerb, half + 1.0))
    want = centre + np.stack([d[:, 1], -d[:, 0]], axis=1) * (side * off)[:, None]
    dist, idx = sidewalk_tree.query(want)
    stops = sidewalk_xy[idx]
    legs = np.hypot(*np.diff(stops, axis=0).T)
    if np.any(dist > SNAP_M) or np.any(legs < 1.0):
        return None
    return stops


def _measure(
    walk_id: int, xy: NDArray[np.float64], cfg: WalkConfig, rng: np.random.Generator
) -> Walk:
    """The phone's odometry of the legs between the stops ``xy (K, 2)``."""
    legs = np.diff(xy, axis=0)
    true_d = np.r_[0.0, np.hypot(legs[:, 0], legs[:, 1])]
    course = np.r_[np.nan, bearing_deg(xy[:-1], xy[1:])]
    stride, scale = cfg.pedometer.draw_walker(rng)
    count, dist = cfg.pedometer.measure(true_d[1:], stride, scale, rng)
    heading = cfg.heading.measure(course[1:], rng)
    return Walk(
        walk_id=walk_id,
        xy=np.asarray(xy, np.float64),
        true_distance_m=true_d,
        true_course_deg=course,
        step_count=np.r_[0, count].astype(np.int64),
        distance_m=np.r_[0.0, dist],
        heading_deg=np.r_[np.nan, heading],
        stride_m=stride,
        scale=scale,
    )

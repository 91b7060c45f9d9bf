"""Synthetic sign observations generated from true positions on a landmark map (tests,
benchmarks, evaluation).

The protocol of the ground-truth-text experiments (docs/signs.md): an observer stands on a street
(never inside a building), reads ``n_visible`` signs it can actually see - within
``max_dist_m`` and the sign's own reading range, facing the observer (``view_limit_deg``),
line of sight not blocked by another building (exact shapely geometry) - and records each
sign's exact name with its bearing plus Gaussian compass noise. Duplicated names (chains,
street names) are kept, and ``typo_rate`` injects one random edit into a share of the words.

>>> m = three_sign_map()
>>> poses = generate_poses(m, 2, np.random.default_rng(0), max_dist_m=60)
>>> [len(p.readings) for p in poses]
[3, 3]
"""

from __future__ import annotations

import string
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from geosense.geo import angle_diff_deg, bearing_deg, wrap_deg
from geosense.signs.words import Reading

if TYPE_CHECKING:
    from geosense.maps import LandmarkMap

__all__ = [
    "SynthPose",
    "generate_poses",
    "replicate_map",
    "three_sign_map",
    "typo",
    "visible_landmarks",
]


@dataclass(frozen=True)
class SynthPose:
    """One synthetic pose: the truth and what the observer reported."""

    xy: NDArray[np.float64]
    lat: float
    lon: float
    landmarks: tuple[int, ...]
    """True landmark index of each reading."""
    readings: tuple[Reading, ...]
    true_bearings_deg: tuple[float, ...]

    def to_dict(self) -> dict[str, Any]:
        """The pose's observations as an ``OBS.json`` document."""
        return {
            "observations": [
                {"text": r.text, "bearing_deg": r.bearing_deg, "confidence": r.confidence}
                for r in self.readings
            ],
            "gps": None,
        }

    def to_json(self) -> dict[str, Any]:
        """Deprecated name of :meth:`to_dict`."""
        warnings.warn("SynthPose.to_json() is now to_dict()", DeprecationWarning, stacklevel=2)
        return self.to_dict()


def visible_landmarks(
    m: LandmarkMap,
    xy: NDArray[np.float64],
    *,
    max_dist_m: float = 40.0,
    view_limit_deg: float = 90.0,
    line_of_sight: bool = True,
    own_radius_m: float = 1.5,
    include_streets: bool = True,
) -> NDArray[np.intp]:
    """Landmarks an observer at ``xy`` can read: within ``min(max_dist_m, range_m)``, facing the
    observer within ``view_limit_deg``, and (``line_of_sight``) no building other than the
    sign's own (within ``own_radius_m`` of it) crossing the line of sight."""
    import shapely

    xy = np.asarray(xy, np.float64)
    near = m.near(xy, max_dist_m)
    if not len(near):
        return near
    d = np.hypot(*(m.xy[near] - xy).T)
    ok = d <= np.minimum(max_dist_m, m.range_m[near])
    if not include_streets:
        ok &= ~m.is_street[near]
    to_obs = bearing_deg(m.xy[near], xy)
    facing = m.facing_deg[near]
    ok &= np.isnan(facing) | (np.abs(angle_diff_deg(facing, to_obs)) <= view_limit_deg)
    near = near[ok]
    if not line_of_sight or not len(near) or not len(m.buildings):
        return near
    tree = m.buildings.tree
    segs = shapely.linestrings(np.stack([np.broadcast_to(xy, (len(near), 2)), m.xy[near]], axis=1))
    seg_i, bld_i = tree.query(segs, predicate="intersects")
    pts = shapely.points(m.xy[near])
    own_i, own_b = tree.query(pts, predicate="dwithin", distance=own_radius_m)
    own = set(zip(own_i.tolist(), own_b.tolist(), strict=True))
    blocked = np.zeros(len(near), dtype=bool)
    for s, b in zip(seg_i.tolist(), bld_i.tolist(), strict=True):
        if (s, b) not in own:
            blocked[s] = True
    return near[~blocked]


def typo(word: str, rng: np.random.Generator) -> str:
    """One random edit (substitute, delete, insert or swap a letter) in the longest word.

    >>> typo("Volksbank Freiburg", np.random.default_rng(1)) != "Volksbank Freiburg"
    True
    """
    parts = word.split(" ")
    j = int(np.argmax([len(p) for p in parts]))
    w = parts[j]
    if len(w) < 3:
        return word
    i = int(rng.integers(1, len(w) - 1))
    op = int(rng.integers(4))
    letter = str(rng.choice(list(string.ascii_lowercase)))
    if op == 0:
        w = w[:i] + (letter if letter != w[i].lower() else "x") + w[i + 1 :]
    elif op == 1:
        w = w[:i] + w[i + 1 :]
    elif op == 2:
        w = w[:i] + letter + w[i:]
    elif w[i] != w[i + 1]:
        w = w[:i] + w[i + 1] + w[i] + w[i + 2 :]
    else:
        w = w[:i] + "x" + w[i + 1 :]
    parts[j] = w
    return " ".join(parts)


def _street_points(m: LandmarkMap, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """``n`` points uniformly along the street centre lines, shifted sideways within the
    street's width."""
    lines = m.streets.lines
    if not lines:
        lo, hi = m.xy.min(0), m.xy.max(0)
        return rng.uniform(lo, hi, size=(n, 2))
    seg_a = np.concatenate([ln[:-1] for ln in lines])
    seg_b = np.concatenate([ln[1:] for ln in lines])
    width = np.concatenate(
        [np.full(len(ln) - 1, w) for ln, w in zip(lines, m.streets.width_m, strict=True)]
    )
    length = np.hypot(*(seg_b - seg_a).T)
    keep = length > 0
    seg_a, seg_b, width, length = seg_a[keep], seg_b[keep], width[keep], length[keep]
    k = rng.choice(len(length), size=n, p=length / length.sum())
    t = rng.random(n)
    p = seg_a[k] + t[:, None] * (seg_b[k] - seg_a[k])
    u = (seg_b[k] - seg_a[k]) / length[k][:, None]
    normal = np.stack([-u[:, 1], u[:, 0]], axis=1)
    w = np.nan_to_num(width[k], nan=6.0)
    return p + normal * (rng.uniform(-0.4, 0.4, n) * w)[:, None]


def generate_poses(
    m: LandmarkMap,
    n_poses: int,
    rng: np.random.Generator,
    *,
    n_visible: int = 3,
    max_dist_m: float = 40.0,
    bearing_sigma_deg: float = 8.0,
    typo_rate: float = 0.0,
    line_of_sight: bool = True,
    view_limit_deg: float = 90.0,
    include_streets: bool = True,
    max_tries: int = 200,
) -> list[SynthPose]:
    """``n_poses`` observers on the map's streets, each reading ``n_visible`` visible signs.

    Raises ``ValueError`` when fewer than ``n_poses`` such places are found in
    ``max_tries * n_poses`` random draws (a map with too few signs).
    """
    import shapely

    out: list[SynthPose] = []
    tries = 0
    while len(out) < n_poses:
        if tries > max_tries * n_poses:
            raise ValueError(f"found only {len(out)} of {n_poses} poses with {n_visible} signs")
        batch = _street_points(m, 64, rng)
        tries += len(batch)
        if len(m.buildings):
            inside, _ = m.buildings.tree.query(shapely.points(batch), predicate="intersects")
            batch = np.delete(batch, np.unique(inside), axis=0)
        for xy in batch:
            vis = visible_landmarks(
                m,
                xy,
                max_dist_m=max_dist_m,
                view_limit_deg=view_limit_deg,
                line_of_sight=line_of_sight,
                include_streets=include_streets,
            )
            if len(vis) < n_visible:
                continue
            pick = rng.choice(vis, size=n_visible, replace=False)
            true_b = bearing_deg(xy, m.xy[pick])
            noisy = wrap_deg(true_b + rng.normal(0.0, bearing_sigma_deg, n_visible))
            readings = []
            for li, b in zip(pick, noisy, strict=True):
                text = str(m.names[li])
                if typo_rate > 0 and rng.random() < typo_rate:
                    text = typo(text, rng)
                readings.append(Reading(text=text, bearing_deg=float(b)))
            lat, lon = m.frame.to_latlon(xy[0], xy[1])
            out.append(
                SynthPose(
                    xy=np.asarray(xy, np.float64),
                    lat=float(lat),
                    lon=float(lon),
                    landmarks=tuple(int(i) for i in pick),
                    readings=tuple(readings),
                    true_bearings_deg=tuple(float(b) for b in true_b),
                )
            )
            if len(out) == n_poses:
                break
    return out


def three_sign_map() -> LandmarkMap:
    """A tiny synthetic map: three shops around a square, a street, no buildings.

    ``Cafe Java`` (north side, facing south), ``Volksbank Freiburg`` (east side, facing west),
    ``Baeckerei Mueller`` (west side, facing east); the square's centre is the frame origin
    (48.0 N, 7.85 E, Freiburg).
    """
    from geosense.geo import LocalFrame
    from geosense.maps import LandmarkMap, Streets

    frame = LocalFrame(48.0, 7.85)
    street = Streets(
        ids=np.asarray(["way/1"], dtype=object),
        names=np.asarray(["Marktplatz"], dtype=object),
        highway=np.asarray(["pedestrian"], dtype=object),
        width_m=np.array([20.0]),
        lines=[np.array([[-30.0, 0.0], [30.0, 0.0]])],
    )
    return LandmarkMap.from_arrays(
        frame=frame,
        ids=["node/1", "node/2", "node/3"],
        names=["Cafe Java", "Volksbank Freiburg", "Baeckerei Mueller"],
        xy=np.array([[0.0, 20.0], [25.0, 0.0], [-25.0, 5.0]]),
        facing_deg=np.array([180.0, 270.0, 90.0]),
        range_m=np.array([50.0, 50.0, 50.0]),
        kinds=["amenity=cafe", "amenity=bank", "shop=bakery"],
        streets=street,
    )


def replicate_map(m: LandmarkMap, copies: int, *, spacing_m: float | None = None) -> LandmarkMap:
    """A large synthetic map: ``copies`` copies of ``m`` on a square grid (``spacing_m`` apart,
    default the map's extent + 500 m), names duplicated in every copy. Buildings and streets of
    the original are kept only in copy 0 (the one at the original position).

    Used by the benchmark for a 10^6-landmark map from a real city.
    """
    from geosense.maps import LandmarkMap

    ext = m.xy.max(0) - m.xy.min(0) if len(m) else np.zeros(2)
    step = float(spacing_m) if spacing_m is not None else float(ext.max()) + 500.0
    side = int(np.ceil(np.sqrt(copies)))
    offsets = np.asarray([(i % side, i // side) for i in range(copies)], dtype=np.float64) * step
    offsets -= offsets[0]
    xy = (m.xy[None, :, :] + offsets[:, None, :]).reshape(-1, 2)
    ids = [f"{i}#{c}" if c else str(i) for c in range(copies) for i in m.ids]
    frame = m.frame
    from geosense.geo import LocalFrame

    big = LocalFrame(frame.lat0, frame.lon0, max_extent_m=max(frame.max_extent_m, 2e6))
    return LandmarkMap.from_arrays(
        frame=big,
        ids=ids,
        names=list(m.names) * copies,
        texts=list(m.texts) * copies,
        kinds=list(m.kinds) * copies,
        is_street=np.tile(m.is_street, copies),
        xy=xy,
        facing_deg=np.tile(m.facing_deg, copies),
        range_m=np.tile(m.range_m, copies),
        streets=m.streets,
        buildings=m.buildings,
        meta={"replicated_from": m.meta.get("source"), "copies": copies},
    )

"""Simulated datasets: the sign-localization walk and the crowd-sourced photo collection.

``simulate_signs`` follows the paper's protocol: a walker stands on a sidewalk, turns in place
and takes 2-4 photos toward signs (about 3 on average), each with a noisy compass heading, plus
one phone GPS fix per pose; in walk mode (``SignWalkConfig.walk.steps``) the poses are
consecutive stops of walks along the streets, with the pedometer and compass odometry between
them. ``simulate_photos`` builds AMIGO's setting: a crowd-sourced collection concentrated
around popular places (each scene photographed from many positions) with noisy EXIF GPS tags
and, for a share of the photos, an EXIF compass heading, and query photos of the same scenes
from new positions, their truth kept apart. Both are rendered in a world that differs from the
map (:mod:`geosense.sim.map_error`). File formats: ``docs/simulator.md``.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import sys
import warnings
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree
from tqdm import tqdm

from geosense.atomic import output_dir
from geosense.errors import InputError
from geosense.geo import angle_diff_deg, bearing_deg, wrap_deg
from geosense.imagefile import check_size
from geosense.maps import LandmarkMap
from geosense.sim import exif, photometric
from geosense.sim.fonts import font_set
from geosense.sim.gps_error import CROWD, PHONE, GpsErrorModel
from geosense.sim.render import Camera, Frame, RenderConfig, render
from geosense.sim.sensors import CompassErrorModel
from geosense.sim.settings import (
    MAX_PHOTOS,
    MAX_POSES,
    MAX_QUERIES,
    check_count,
    check_output,
    check_seed,
    load_config,
)
from geosense.sim.walks import (
    WALK_FORMAT,
    WALK_VERSION,
    Walk,
    WalkConfig,
    plan_walk,
    street_graph,
)
from geosense.sim.world import WALK_EXCLUDE, World, WorldConfig, build_world

log = logging.getLogger(__name__)

SIGNS_FORMAT = "geosense-signs-dataset"
PHOTOS_FORMAT = "geosense-photos-dataset"
VERSION = 1
MAX_IMAGE_SIDE_PX = 8192
"""Largest simulated image side (the renderer holds a few float32 planes of the frame)."""


def _check_camera(width: int, height: int) -> None:
    check_size(int(width), int(height), name="the simulated camera")
    if max(width, height) > MAX_IMAGE_SIDE_PX:
        raise InputError(
            f"image too large: the simulated camera is {width}x{height} px "
            f"(each side must be <= {MAX_IMAGE_SIDE_PX} px)"
        )


@dataclass(frozen=True)
class SignWalkConfig:
    """The sign-walk protocol (defaults documented in docs/simulator.md).

    Attributes
    ----------
    width, height, hfov_deg: camera [1024, 768, 65].
    photos_per_pose: probabilities of taking 2, 3, 4 photos [(0.25, 0.5, 0.25)]: mean 3.
    compass_sigma_deg: Gaussian compass error [8].
    aim_jitter_deg: a photo's heading is the bearing to a sign +- this (uniform) [15].
    pitch_deg, pitch_sigma_deg, roll_sigma_deg: camera tilt [2, 2, 1].
    target_range_m: distance range of the signs a walker aims at [(5, 35)].
    min_targets: signs in view a pose needs [2] (walk stops take what they see).
    gps: the phone GPS error model [PHONE, mean 25.73 m].
    exif_gps: write the pose's GPS fix into each photo's EXIF [True].
    photometric: camera effects; world: how the world is built (map errors included).
    walk: walk mode [off: independent poses]; see :class:`~geosense.sim.walks.WalkConfig`.
    """

    width: int = 1024
    height: int = 768
    hfov_deg: float = 65.0
    photos_per_pose: tuple[float, float, float] = (0.25, 0.5, 0.25)
    compass_sigma_deg: float = 8.0
    aim_jitter_deg: float = 15.0
    pitch_deg: float = 2.0
    pitch_sigma_deg: float = 2.0
    roll_sigma_deg: float = 1.0
    target_range_m: tuple[float, float] = (5.0, 35.0)
    min_targets: int = 2
    gps: GpsErrorModel = field(default_factory=lambda: PHONE)
    exif_gps: bool = True
    photometric: photometric.PhotometricConfig = field(
        default_factory=photometric.PhotometricConfig
    )
    world: WorldConfig = field(default_factory=WorldConfig)
    walk: WalkConfig = field(default_factory=WalkConfig)

    def __post_init__(self) -> None:
        p = tuple(self.photos_per_pose)
        if len(p) != 3 or min(p) < 0 or abs(sum(p) - 1.0) > 1e-9:
            raise InputError(f"photos_per_pose must be 3 probabilities summing to 1, got {p}")
        _check_camera(self.width, self.height)
        if not 1.0 <= self.hfov_deg <= 150.0:
            raise InputError(f"hfov_deg must be in [1, 150], got {self.hfov_deg}")
        if not 0 < self.target_range_m[0] < self.target_range_m[1]:
            raise InputError(f"bad target_range_m {self.target_range_m}")
        if self.min_targets < 1 or self.compass_sigma_deg < 0:
            raise InputError("min_targets must be >= 1 and compass_sigma_deg >= 0")
        if min(self.aim_jitter_deg, self.pitch_sigma_deg, self.roll_sigma_deg) < 0:
            raise InputError("aim_jitter_deg, pitch_sigma_deg and roll_sigma_deg must be >= 0")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SignWalkConfig:
        """From a dict (:func:`geosense.sim.settings.load_config`: nested ``gps``,
        ``photometric``, ``world``, ``walk`` objects edit the defaults); bad keys or values
        raise :class:`InputError`."""
        return load_config(cls, d)


@dataclass(frozen=True)
class PhotoCollectionConfig:
    """The crowd-sourced collection (defaults documented in docs/simulator.md).

    Attributes
    ----------
    width, height: image size [1024, 768]; hfov_deg: field-of-view range [(55, 70)].
    photos_per_scene: collection photos per popular place [10].
    p_random: share of collection photos taken elsewhere (no scene) [0.1].
    scene_range_m: distance range of photos from their scene point [(8, 35)].
    max_view_angle_deg: largest angle between a view and the facade normal [65].
    heading_sigma_deg: aim error around the scene point [6].
    min_scene_separation_m: popular places are at least this far apart [60].
    min_query_separation_m: a query stands this far from every collection photo [3].
    gps: crowd-sourced EXIF tag model [CROWD, mean 44.68 m]; query_gps: phone fix [PHONE].
    compass_share: share of collection photos with an EXIF compass heading [0.5].
    query_compass_share: share of queries with one [0.5].
    compass: the phone compass error [CompassErrorModel(): mean 14.77 deg].
    """

    width: int = 1024
    height: int = 768
    hfov_deg: tuple[float, float] = (55.0, 70.0)
    photos_per_scene: int = 10
    p_random: float = 0.1
    scene_range_m: tuple[float, float] = (8.0, 35.0)
    max_view_angle_deg: float = 65.0
    heading_sigma_deg: float = 6.0
    pitch_sigma_deg: float = 2.0
    roll_sigma_deg: float = 1.5
    min_scene_separation_m: float = 60.0
    min_query_separation_m: float = 3.0
    gps: GpsErrorModel = field(default_factory=lambda: CROWD)
    query_gps: GpsErrorModel = field(default_factory=lambda: PHONE)
    photometric: photometric.PhotometricConfig = field(
        default_factory=photometric.PhotometricConfig
    )
    world: WorldConfig = field(default_factory=WorldConfig)
    compass_share: float = 0.5
    query_compass_share: float = 0.5
    compass: CompassErrorModel = field(default_factory=CompassErrorModel)

    def __post_init__(self) -> None:
        _check_camera(self.width, self.height)
        if self.photos_per_scene < 1 or not 0 <= self.p_random < 1:
            raise InputError("photos_per_scene must be >= 1 and p_random in [0, 1)")
        for name in ("hfov_deg", "scene_range_m"):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise InputError(f"bad {name} {(lo, hi)}")
        if not 1.0 <= self.hfov_deg[0] <= self.hfov_deg[1] <= 150.0:
            raise InputError(f"hfov_deg must lie in [1, 150], got {self.hfov_deg}")
        for name in ("compass_share", "query_compass_share"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise InputError(f"{name} must be in [0, 1], got {getattr(self, name)}")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PhotoCollectionConfig:
        """From a dict (nested ``gps``, ``query_gps``, ``photometric``, ``world``, ``compass``
        objects edit the defaults); bad keys or values raise :class:`InputError`."""
        return load_config(cls, d)


_DEPRECATED = {"SignsConfig": "SignWalkConfig", "PhotosConfig": "PhotoCollectionConfig"}


def __getattr__(name: str) -> Any:
    if name in _DEPRECATED:
        new = _DEPRECATED[name]
        warnings.warn(
            f"geosense.sim.scenarios.{name} is deprecated; use {new}",
            DeprecationWarning,
            stacklevel=2,
        )
        return globals()[new]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _date(seed: int, i: int) -> str:
    s = (seed * 7919 + i * 37) % (86400 * 30)
    return f"2024:06:{1 + s // 86400:02d} {s % 86400 // 3600:02d}:{s % 3600 // 60:02d}:{s % 60:02d}"


def _r(x: float, n: int = 3) -> float:
    return round(float(x), n)


def _params(cfg: Any) -> dict[str, Any]:
    return json.loads(json.dumps(asdict(cfg)))


def _write_jsonl(path: Path, rows: Iterable[dict[str, Any]]) -> None:
    path.write_text("".join(json.dumps(r, ensure_ascii=False) + "\n" for r in rows), "utf-8")


def _write_manifest(tmp: Path, manifest: dict[str, Any]) -> None:
    (tmp / "manifest.json").write_text(
        json.dumps(manifest, indent=2, ensure_ascii=False) + "\n", encoding="utf-8"
    )


# ------------------------------------------------------------------------------- geometry
def line_of_sight(
    world: World,
    origin: NDArray[np.float64],
    targets: NDArray[np.float64],
    walls: NDArray[np.intp],
    tol_m: float = 0.5,
) -> NDArray[np.bool_]:
    """Whether each target point (T, 2), lying on wall ``walls[t]``, is the first wall hit from
    ``origin`` (2,) and seen from the wall's outside."""
    if not len(targets):
        return np.zeros(0, bool)
    b = bearing_deg(origin, targets)
    dist, hit = world.cast(origin, np.atleast_1d(b))
    want = np.hypot(*(targets - origin).T)
    return (hit == walls) | (np.abs(dist - want) < tol_m)


def _front(
    world: World,
    pos: NDArray[np.float64],
    pts: NDArray[np.float64],
    walls: NDArray[np.intp],
    max_angle_deg: float,
) -> NDArray[np.bool_]:
    """Positions ``pos`` (P, 2) in front of a wall point within ``max_angle_deg`` of its normal."""
    v = pos - pts
    d = np.maximum(np.hypot(v[..., 0], v[..., 1]), 1e-9)
    cos = np.sum(v * world.normal[walls], axis=-1) / d
    return cos > np.cos(np.radians(max_angle_deg))


def scene_point(world: World, cam: Camera) -> tuple[NDArray[np.float64], float] | None:
    """Where the optical axis meets a facade (horizontal projection) and its distance."""
    dist, wall = world.cast(np.array([cam.x_m, cam.y_m]), np.array([cam.heading_deg]))
    if wall[0] < 0:
        return None
    h = np.radians(cam.heading_deg)
    p = np.array([cam.x_m, cam.y_m]) + dist[0] * np.array([np.sin(h), np.cos(h)])
    return p, float(dist[0])


def _shoot(
    world: World,
    cam: Camera,
    rng: np.random.Generator,
    pcfg: photometric.PhotometricConfig,
    exif_bytes: bytes,
) -> tuple[bytes, Frame, dict[str, float]]:
    frame = render(world, cam, RenderConfig())
    img, params = photometric.apply(frame.image, rng, pcfg)
    return photometric.encode_jpeg(img, params["jpeg_quality"], exif_bytes), frame, params


def world_signs(world: World) -> list[dict[str, Any]]:
    """One row per physical shop sign or street-name plate of ``world``: where it really
    hangs, how (``mount``), which way it faces, and how far it is from its map node.

    ``facing_deg`` lists the outward normals of the board's faces (one for a flat board, two
    for a blade); ``node_distance_m`` is the horizontal distance from the landmark's map
    position to the board's centre.
    """
    dc, m = world.decals, world.map
    rows = []
    sel = np.flatnonzero(np.isin(dc.kinds, ["sign", "plate"]))
    for board in np.unique(dc.board[sel]).tolist():
        faces = sel[dc.board[sel] == board]
        d = int(faces[0])
        c = dc.centre_xy[faces].mean(0)
        lat, lon = m.frame.to_latlon(c[0], c[1])
        li = int(dc.landmark_index[d])
        rows.append(
            {
                "landmark_id": dc.landmark_ids[d],
                "text": dc.texts[d],
                "kind": str(dc.kinds[d]),
                "mount": str(dc.mount[d]),
                "lat": _r(lat, 7),
                "lon": _r(lon, 7),
                "x_m": _r(c[0]),
                "y_m": _r(c[1]),
                "height_m": _r(dc.centre_z[d], 2),
                "facing_deg": [
                    _r(bearing_deg([0, 0], world.normal[dc.wall[f]]), 1) for f in faces.tolist()
                ],
                "node_distance_m": _r(np.hypot(*(c - m.xy[li])), 2),
            }
        )
    return rows


# ---------------------------------------------------------------------------------- signs
@dataclass(frozen=True)
class _Stop:
    """A planned walk stop: its walk and its index in it."""

    walk: Walk
    step: int


def simulate_signs(
    m: LandmarkMap,
    out: str | Path,
    *,
    poses: int,
    seed: int,
    config: SignWalkConfig | None = None,
    world: World | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Write a sign-walk dataset to ``out`` (must not exist or be empty); returns the manifest.

    In walk mode (``config.walk.steps = K``) the ``poses`` are ``poses / K`` walks of ``K``
    consecutive stops, and ``walks/walk_NNNNN.json`` holds each walk's observations and
    odometry.

    Raises
    ------
    InputError
        ``poses`` not in ``[1, MAX_POSES]`` (or not a multiple of the walk's steps), a bad
        seed, an output folder that is not empty, or a map without any sign walls.
    """
    cfg = config or SignWalkConfig()
    poses = check_count("--poses", poses, MAX_POSES)
    seed = check_seed(seed)
    steps = cfg.walk.steps
    if steps and poses % steps:
        raise InputError(f"--poses ({poses}) must be a multiple of the walk steps ({steps})")
    out = check_output(out)
    w = world or build_world(m, seed=seed, config=cfg.world, progress=progress)
    targets = np.flatnonzero(np.isin(w.decals.kinds, ["sign", "plate"]))
    if not len(targets) or not len(w.walk_xy):
        raise InputError("the map has no signs a walker could see (no landmarks near streets)")
    stops = _plan_walks(w, poses // steps, seed, cfg.walk) if steps else None
    with output_dir(out, kind="signs-dataset", overwrite=False) as tmp:
        (tmp / "images").mkdir()
        bar = tqdm(
            total=poses, desc="simulate signs", unit="pose", file=sys.stderr, disable=not progress
        )
        records = []
        for pid in range(poses):
            stop = stops[pid] if stops is not None else None
            records.append(_sign_pose_record(w, tmp, pid, seed, cfg, targets, stop))
            bar.update(1)
        bar.close()
        _write_jsonl(tmp / "poses.jsonl", records)
        _write_jsonl(tmp / "world_signs.jsonl", world_signs(w))
        if stops is not None:
            _write_walk_files(tmp, records, stops, cfg.walk)
        manifest = {
            "format": SIGNS_FORMAT,
            "version": VERSION,
            "map_sha256": m.meta.get("source_sha256"),
            "world_seed": int(w.seed),
            "seed": int(seed),
            "params": {"poses": int(poses), **_params(cfg)},
            "n_poses": int(poses),
            "n_photos": sum(len(r["photos"]) for r in records),
            "world": w.info(),
            "fonts": font_set(),
        }
        if stops is not None:
            manifest["n_walks"] = poses // steps
        _write_manifest(tmp, manifest)
    return manifest


def _sign_pose_record(
    w: World,
    tmp: Path,
    pid: int,
    seed: int,
    cfg: SignWalkConfig,
    targets: NDArray[np.intp],
    stop: _Stop | None,
) -> dict[str, Any]:
    """Pick (or take the walk's) position, aim, shoot and describe one pose."""
    m = w.map
    rng = np.random.default_rng([seed, 1, pid])
    if stop is None:
        pos, cands = _sign_pose(w, targets, rng, cfg)
    else:
        pos = stop.walk.xy[stop.step]
        cands = _visible_targets(w, pos, targets, *cfg.target_range_m)
    n = int(rng.choice([2, 3, 4], p=list(cfg.photos_per_pose)))
    aims = _aims(w, pos, cands, n, rng)
    off, acc = cfg.gps.sample(1, rng)
    lat, lon = m.frame.to_latlon(pos[0], pos[1])
    glat, glon = m.frame.to_latlon(pos[0] + off[0, 0], pos[1] + off[0, 1])
    gps = {"lat": _r(glat, 7), "lon": _r(glon, 7), "accuracy_m": float(acc[0])}
    photos = [
        _sign_photo(w, tmp, pos, pid, k, aim, gps, seed, cfg, rng) for k, aim in enumerate(aims)
    ]
    record: dict[str, Any] = {
        "pose_id": pid,
        "lat": _r(lat, 7),
        "lon": _r(lon, 7),
        "x_m": _r(pos[0]),
        "y_m": _r(pos[1]),
        "gps": gps,
        "photos": photos,
    }
    if stop is not None:
        record["walk"] = {
            "walk_id": stop.walk.walk_id,
            "step": stop.step,
            "odometry": stop.walk.odometry(stop.step),
            "true_odometry": stop.walk.true_odometry(stop.step),
        }
    return record


def _sign_photo(
    w: World,
    tmp: Path,
    pos: NDArray[np.float64],
    pid: int,
    k: int,
    aim: float,
    gps: dict[str, Any],
    seed: int,
    cfg: SignWalkConfig,
    rng: np.random.Generator,
) -> dict[str, Any]:
    """Render, write and describe photo ``k`` of pose ``pid`` aimed at ``aim`` degrees."""
    true_h = float(wrap_deg(aim + rng.uniform(-cfg.aim_jitter_deg, cfg.aim_jitter_deg)))
    cam = Camera(
        float(pos[0]),
        float(pos[1]),
        true_h,
        pitch_deg=float(rng.normal(cfg.pitch_deg, cfg.pitch_sigma_deg)),
        roll_deg=float(rng.normal(0, cfg.roll_sigma_deg)),
        hfov_deg=cfg.hfov_deg,
        width=cfg.width,
        height=cfg.height,
    )
    compass = float(wrap_deg(true_h + rng.normal(0, cfg.compass_sigma_deg)))
    ex = exif.make_exif(
        cfg.width,
        cfg.height,
        cfg.hfov_deg,
        datetime=_date(seed, pid * 8 + k),
        gps=(gps["lat"], gps["lon"], gps["accuracy_m"]) if cfg.exif_gps else None,
    )
    jpeg, frame, params = _shoot(
        w, cam, np.random.default_rng([seed, 2, pid, k]), cfg.photometric, ex
    )
    name = f"images/p{pid:05d}_{k}.jpg"
    (tmp / name).write_bytes(jpeg)
    return {
        "image": name,
        "heading_deg": _r(compass),
        "true_heading_deg": _r(true_h),
        "hfov_deg": cfg.hfov_deg,
        "width": cfg.width,
        "height": cfg.height,
        "pitch_deg": _r(cam.pitch_deg),
        "roll_deg": _r(cam.roll_deg),
        "photometric": params,
        "visible": [
            {
                "landmark_id": v.landmark_id,
                "text": v.text,
                "kind": v.kind,
                "true_bearing_deg": _r(v.true_bearing_deg),
                "distance_m": _r(v.distance_m, 2),
                "box": list(v.box),
                "visible_fraction": _r(v.visible_fraction),
                "letter_px": _r(v.letter_px, 1),
            }
            for v in frame.visible
        ],
    }


def _plan_walks(w: World, n_walks: int, seed: int, cfg: WalkConfig) -> list[_Stop]:
    """``n_walks`` walks of ``cfg.steps`` stops, flattened into pose order."""
    graph = street_graph(w.map, WALK_EXCLUDE)
    tree = cKDTree(w.walk_xy)
    stops = []
    for k in range(n_walks):
        walk = plan_walk(graph, w.walk_xy, tree, k, cfg, np.random.default_rng([seed, 5, k]))
        stops.extend(_Stop(walk, s) for s in range(len(walk)))
    return stops


def ground_truth_observations(pose: dict[str, Any]) -> list[dict[str, Any]]:
    """A pose's visible texts as ``OBS.json`` observations: bearing = compass heading of the
    photo + the exact in-image offset (what ``eval signs --mode text`` feeds the localizer).

    >>> pose = {"photos": [{"heading_deg": 95.0, "true_heading_deg": 90.0, "visible": [
    ...     {"text": "Cafe", "true_bearing_deg": 80.0}]}]}
    >>> ground_truth_observations(pose)
    [{'text': 'Cafe', 'bearing_deg': 85.0, 'confidence': 1.0, 'image': 0}]
    """
    obs = []
    for j, ph in enumerate(pose["photos"]):
        h, th = float(ph["heading_deg"]), float(ph["true_heading_deg"])
        for v in ph.get("visible", []):
            b = round((h + float(v["true_bearing_deg"]) - th) % 360.0, 3) % 360.0
            obs.append({"text": v["text"], "bearing_deg": b, "confidence": 1.0, "image": j})
    return obs


def _write_walk_files(
    tmp: Path, records: list[dict[str, Any]], stops: list[_Stop], cfg: WalkConfig
) -> None:
    """``walks/walk_NNNNN.json``: per walk, each stop's observations (``OBS.json`` fields),
    photos and the odometry of the leg into it."""
    (tmp / "walks").mkdir()
    by_walk: dict[int, list[dict[str, Any]]] = {}
    for rec, stop in zip(records, stops, strict=True):
        by_walk.setdefault(stop.walk.walk_id, []).append(_walk_step(rec))
    for walk_id, steps in by_walk.items():
        doc = {
            "format": WALK_FORMAT,
            "version": WALK_VERSION,
            "walk_id": walk_id,
            "odometry_model": _params(cfg),
            "steps": steps,
        }
        (tmp / "walks" / f"walk_{walk_id:05d}.json").write_text(
            json.dumps(doc, indent=1, ensure_ascii=False) + "\n", encoding="utf-8"
        )


def _walk_step(rec: dict[str, Any]) -> dict[str, Any]:
    """One stop of a walk file (image paths relative to the walk file)."""
    images = [
        {"image": "../" + ph["image"], "heading_deg": ph["heading_deg"], "hfov_deg": ph["hfov_deg"]}
        for ph in rec["photos"]
    ]
    return {
        "pose_id": rec["pose_id"],
        "observations": ground_truth_observations(rec),
        "n_images": len(rec["photos"]),
        "gps": rec["gps"],
        "images": images,
        "odometry": rec["walk"]["odometry"],
    }


def _sign_pose(
    w: World, targets: NDArray[np.intp], rng: np.random.Generator, cfg: SignWalkConfig
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """A sidewalk position with at least ``min_targets`` signs in range and in sight."""
    dc = w.decals
    lo, hi = cfg.target_range_m
    best: tuple[NDArray[np.float64], NDArray[np.intp]] | None = None
    for _ in range(60):
        d = targets[rng.integers(len(targets))]
        c = dc.centre_xy[d]
        dd = np.hypot(*(w.walk_xy - c).T)
        near = np.flatnonzero((dd > lo) & (dd < hi * 0.8))
        if not len(near):
            continue
        ok = near[_front(w, w.walk_xy[near], c, dc.wall[d], 70.0)]
        if not len(ok):
            continue
        pos = w.walk_xy[ok[rng.integers(len(ok))]] + rng.uniform(-0.5, 0.5, 2)
        cands = _visible_targets(w, pos, targets, lo, hi)
        if len(cands) >= cfg.min_targets:
            return pos, cands
        if best is None or len(cands) > len(best[1]):
            best = (pos, cands)
    if best is None:
        raise InputError("could not find a walker position with a sign in sight")
    return best


def _visible_targets(
    w: World,
    pos: NDArray[np.float64],
    targets: NDArray[np.intp],
    lo: float,
    hi: float,
    max_angle_deg: float = 60.0,
) -> NDArray[np.intp]:
    """Signs a walker at ``pos`` would aim at: in range, within ``max_angle_deg`` of facing
    them, in sight."""
    dc = w.decals
    c = dc.centre_xy[targets]
    dd = np.hypot(*(c - pos).T)
    sel = targets[(dd > lo) & (dd < hi)]
    if not len(sel):
        return sel
    sel = sel[_front(w, pos[None, :], dc.centre_xy[sel], dc.wall[sel], max_angle_deg)]
    if not len(sel):
        return sel
    return sel[line_of_sight(w, pos, dc.centre_xy[sel], dc.wall[sel])]


def _aims(
    w: World, pos: NDArray[np.float64], cands: NDArray[np.intp], n: int, rng: np.random.Generator
) -> list[float]:
    """``n`` bearings toward signs, as distinct (>= 20 deg apart) as the candidates allow."""
    if not len(cands):
        return list(rng.uniform(0, 360, n))
    b = bearing_deg(pos, w.decals.centre_xy[cands])
    order = rng.permutation(len(cands))
    chosen: list[float] = []
    for i in order:
        if all(abs(float(angle_diff_deg(b[i], x))) >= 20 for x in chosen):
            chosen.append(float(b[i]))
        if len(chosen) == n:
            break
    while len(chosen) < n:  # turn a little further from a sign already shot
        chosen.append(
            float(
                wrap_deg(
                    chosen[len(chosen) % max(1, len(chosen))]
                    + rng.choice([-1, 1]) * rng.uniform(20, 35)
                )
            )
        )
    return chosen


# --------------------------------------------------------------------------------- photos
@dataclass(frozen=True)
class _Scene:
    point: NDArray[np.float64]
    wall: int
    views: NDArray[np.float64]  # (V, 2) candidate positions


@dataclass(frozen=True)
class _Shot:
    """A planned photo: a collection photo or a query, of scene ``scene`` (``None``: taken
    elsewhere), from ``xy`` (2,) m toward ``heading_deg``."""

    query: bool
    scene: int | None
    xy: NDArray[np.float64]
    heading_deg: float


@dataclass(frozen=True)
class _Taken:
    """A photo as written: its JPEG, its GPS tag and the rows describing it."""

    name: str
    jpeg: bytes
    gps: dict[str, Any]
    truth: dict[str, Any]


def simulate_photos(
    m: LandmarkMap,
    out: str | Path,
    *,
    photos: int,
    queries: int,
    seed: int,
    config: PhotoCollectionConfig | None = None,
    world: World | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Write a crowd-sourced photo collection plus queries to ``out``; returns the manifest.

    Raises
    ------
    InputError
        ``photos`` not in ``[1, MAX_PHOTOS]`` or ``queries`` not in ``[1, MAX_QUERIES]``, a
        bad seed, an output folder that is not empty, or a map with no facade that can be
        photographed.
    """
    cfg = config or PhotoCollectionConfig()
    photos = check_count("--photos", photos, MAX_PHOTOS)
    queries = check_count("--queries", queries, MAX_QUERIES)
    seed = check_seed(seed)
    out = check_output(out)
    w = world or build_world(m, seed=seed, config=cfg.world, progress=progress)
    rng = np.random.default_rng([seed, 3])
    scenes, coll, qs = _plan_photos(w, photos, queries, rng, cfg, progress)
    with output_dir(out, kind="photos-dataset", overwrite=False) as tmp:
        (tmp / "collection").mkdir()
        (tmp / "queries").mkdir()
        bar = tqdm(
            total=len(coll) + len(qs),
            desc="simulate photos",
            unit="photo",
            file=sys.stderr,
            disable=not progress,
        )
        tags = cfg.gps.sample(len(coll), rng)
        qtags = cfg.query_gps.sample(len(qs), rng)
        taken = []
        for i, shot in enumerate(coll + qs):
            j = i - len(coll) if shot.query else i
            tag = (
                (qtags[0][j], float(qtags[1][j])) if shot.query else (tags[0][j], float(tags[1][j]))
            )
            taken.append(_take_photo(w, tmp, shot, i, j, tag, seed, cfg))
            bar.update(1)
        bar.close()
        _write_photo_tables(tmp, taken[: len(coll)], taken[len(coll) :])
        _write_jsonl(tmp / "world_signs.jsonl", world_signs(w))
        manifest = _photos_manifest(m, w, seed, photos, queries, cfg, scenes, coll, qs)
        _write_manifest(tmp, manifest)
    return manifest


def _plan_photos(
    w: World,
    photos: int,
    queries: int,
    rng: np.random.Generator,
    cfg: PhotoCollectionConfig,
    progress: bool,
) -> tuple[list[_Scene], list[_Shot], list[_Shot]]:
    """Popular places, the collection's shots (shuffled) and the queries' shots."""
    n_random = round(photos * cfg.p_random)
    n_scene_photos = photos - n_random
    n_scenes = max(1, round(n_scene_photos / cfg.photos_per_scene))
    per_scene_q = int(np.ceil(queries / n_scenes))
    scenes = _scenes(w, n_scenes, cfg.photos_per_scene + per_scene_q + 2, rng, cfg, progress)
    if not scenes:
        raise InputError("the map has no facade that can be photographed from a street")
    used: list[list[NDArray[np.float64]]] = [[] for _ in scenes]
    alloc = np.full(len(scenes), n_scene_photos // len(scenes))
    alloc[: n_scene_photos % len(scenes)] += 1
    shots: list[_Shot] = []
    for s, sc in enumerate(scenes):
        pick = rng.permutation(len(sc.views))
        for i in range(alloc[s]):
            p = sc.views[pick[i % len(pick)]] + rng.uniform(-0.4, 0.4, 2)
            used[s].append(p)
            shots.append(_Shot(False, s, p, _aim(sc.point, p, rng, cfg)))
    for _ in range(n_random):
        p, h = _random_view(w, rng)
        shots.append(_Shot(False, None, p, h))
    order = rng.permutation(len(shots))
    coll = [shots[i] for i in order]
    qs = []
    for q in range(queries):
        s = q % len(scenes)
        sc = scenes[s]
        far = [
            v
            for v in sc.views
            if min(np.hypot(*(np.asarray(used[s]) - v).T)) >= cfg.min_query_separation_m
        ]
        pool = np.asarray(far) if far else sc.views
        p = pool[rng.integers(len(pool))] + rng.uniform(-0.4, 0.4, 2)
        used[s].append(p)
        qs.append(_Shot(True, s, p, _aim(sc.point, p, rng, cfg)))
    return scenes, coll, qs


def _take_photo(
    w: World,
    tmp: Path,
    shot: _Shot,
    i: int,
    j: int,
    tag: tuple[NDArray[np.float64], float],
    seed: int,
    cfg: PhotoCollectionConfig,
) -> _Taken:
    """Render and write photo ``i`` (``j``-th of its kind) with its GPS tag (offset (2,) m,
    reported accuracy m) and, for a share of the photos, its compass heading."""
    m = w.map
    p, h = shot.xy, shot.heading_deg
    prng = np.random.default_rng([seed, 4, int(shot.query), j])
    hfov = float(prng.uniform(*cfg.hfov_deg))
    cam = Camera(
        float(p[0]),
        float(p[1]),
        float(h),
        pitch_deg=float(prng.normal(1.0, cfg.pitch_sigma_deg)),
        roll_deg=float(prng.normal(0, cfg.roll_sigma_deg)),
        hfov_deg=hfov,
        width=cfg.width,
        height=cfg.height,
    )
    lat, lon = m.frame.to_latlon(p[0], p[1])
    off, acc = tag
    glat, glon = m.frame.to_latlon(p[0] + off[0], p[1] + off[1])
    gps = {"lat": _r(glat, 7), "lon": _r(glon, 7), "accuracy_m": acc}
    compass = _compass(seed, shot.query, j, h, cfg)
    ex = exif.make_exif(
        cfg.width,
        cfg.height,
        hfov,
        datetime=_date(seed, i),
        gps=None if shot.query else (gps["lat"], gps["lon"], acc),
        heading_deg=compass,
    )
    jpeg, _, _ = _shoot(w, cam, prng, cfg.photometric, ex)
    truth: dict[str, Any] = {"lat": _r(lat, 7), "lon": _r(lon, 7), "heading_deg": _r(h)}
    if shot.query:
        name = f"queries/q{j:05d}.jpg"
        sp = scene_point(w, cam)
        spt, dist = sp if sp is not None else (p, 0.0)
        slat, slon = m.frame.to_latlon(spt[0], spt[1])
        truth["scene"] = {"lat": _r(slat, 7), "lon": _r(slon, 7)}
        truth["distance_m"] = _r(dist, 2)
    else:
        name = f"c{j:05d}.jpg"
    truth["scene_id"] = shot.scene
    truth["hfov_deg"] = _r(hfov)
    if compass is not None:
        truth["exif_heading_deg"] = compass
    (tmp / ("" if shot.query else "collection") / name).write_bytes(jpeg)
    return _Taken(name, jpeg, gps, {"name": name, **truth})


def _compass(
    seed: int, query: bool, j: int, heading_deg: float, cfg: PhotoCollectionConfig
) -> float | None:
    """The EXIF compass heading of photo ``j`` (a share of the photos has one), or ``None``;
    drawn from its own stream so the photos themselves do not depend on it."""
    crng = np.random.default_rng([seed, 7, int(query), j])
    share = cfg.query_compass_share if query else cfg.compass_share
    if not crng.random() < share:
        return None
    return _r(wrap_deg(heading_deg + float(cfg.compass.sample(1, crng)[0])), 2) % 360.0


def _write_photo_tables(tmp: Path, coll: list[_Taken], qs: list[_Taken]) -> None:
    """``collection.csv`` (the EXIF tags again), ``collection_truth.jsonl``, ``queries.jsonl``
    (the phone fix) and ``truth.jsonl``."""
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(["name", "lat", "lon", "accuracy_m"])
    for t in coll:
        wr.writerow([t.name, t.gps["lat"], t.gps["lon"], t.gps["accuracy_m"]])
    (tmp / "collection.csv").write_text(buf.getvalue(), encoding="utf-8")
    _write_jsonl(tmp / "collection_truth.jsonl", [t.truth for t in coll])
    _write_jsonl(tmp / "queries.jsonl", [{"name": t.name, "gps": t.gps} for t in qs])
    _write_jsonl(tmp / "truth.jsonl", [t.truth for t in qs])


def _photos_manifest(
    m: LandmarkMap,
    w: World,
    seed: int,
    photos: int,
    queries: int,
    cfg: PhotoCollectionConfig,
    scenes: list[_Scene],
    coll: list[_Shot],
    qs: list[_Shot],
) -> dict[str, Any]:
    def latlon(xy: NDArray[np.float64]) -> dict[str, float]:
        lat, lon = m.frame.to_latlon(xy[0], xy[1])
        return {"lat": _r(lat, 7), "lon": _r(lon, 7)}

    return {
        "format": PHOTOS_FORMAT,
        "version": VERSION,
        "map_sha256": m.meta.get("source_sha256"),
        "world_seed": int(w.seed),
        "seed": int(seed),
        "params": {"photos": int(photos), "queries": int(queries), **_params(cfg)},
        "n_photos": len(coll),
        "n_queries": len(qs),
        "n_scenes": len(scenes),
        "fonts": font_set(),
        "scene_sizes": [sum(s.scene == k for s in coll) for k in range(len(scenes))],
        "scenes": [latlon(sc.point) for sc in scenes],
        "world": w.info(),
    }


def _aim(
    point: NDArray[np.float64],
    p: NDArray[np.float64],
    rng: np.random.Generator,
    cfg: PhotoCollectionConfig,
) -> float:
    return float(wrap_deg(bearing_deg(p, point) + rng.normal(0, cfg.heading_sigma_deg)))


def _scenes(
    w: World,
    n: int,
    min_views: int,
    rng: np.random.Generator,
    cfg: PhotoCollectionConfig,
    progress: bool = False,
) -> list[_Scene]:
    """Popular places: shop-sign walls with many clear street views, spread out."""
    dc = w.decals
    cand = np.flatnonzero(dc.kinds == "sign")
    if not len(cand):
        cand = np.flatnonzero(w.street_facing & (w.length > 4))
        pts = (w.p0[cand] + w.p1[cand]) / 2
        walls = cand
    else:
        pts = dc.centre_xy[cand]
        walls = dc.wall[cand]
    out: list[_Scene] = []
    lo, hi = cfg.scene_range_m
    bar = tqdm(total=n, desc="find scenes", unit="scene", file=sys.stderr, disable=not progress)
    for i in rng.permutation(len(pts))[: 40 * n + 40]:
        if len(out) >= n:
            break
        c = pts[i]
        if any(np.hypot(*(s.point - c)) < cfg.min_scene_separation_m for s in out):
            continue
        dd = np.hypot(*(w.walk_xy - c).T)
        near = np.flatnonzero((dd > lo) & (dd < hi))
        if len(near) < min_views:
            continue
        near = near[_front(w, w.walk_xy[near], c, walls[i], cfg.max_view_angle_deg)]
        if len(near) < min_views:
            continue
        # nudge the target out of the wall so the line-of-sight test hits it
        c_out = c + w.normal[walls[i]] * 0.05
        los = np.array(
            [
                bool(line_of_sight(w, w.walk_xy[k], c_out[None, :], np.array([walls[i]]))[0])
                for k in near
            ]
        )
        views = w.walk_xy[near[los]]
        if len(views) < min_views:
            continue
        out.append(_Scene(point=c, wall=int(walls[i]), views=views))
        bar.update(1)
    bar.close()
    return out


def _random_view(w: World, rng: np.random.Generator) -> tuple[NDArray[np.float64], float]:
    """A photo of some facade 8-40 m away from a random sidewalk point."""
    for _ in range(100):
        p = w.walk_xy[rng.integers(len(w.walk_xy))]
        h = float(rng.uniform(0, 360))
        dist, wall = w.cast(p, np.array([h]))
        if wall[0] >= 0 and 8 <= dist[0] <= 40:
            return p, h
    return p, h

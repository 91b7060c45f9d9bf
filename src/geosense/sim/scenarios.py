"""Simulated datasets: the sign-localization walk and the crowd-sourced photo collection.

``simulate_signs`` follows the paper's protocol: a walker stands on a sidewalk, turns in place
and takes 2-4 photos toward signs (about 3 on average), each with a noisy compass heading, plus
one phone GPS fix per pose. ``simulate_photos`` builds AMIGO's setting: a crowd-sourced
collection concentrated around popular places (each scene photographed from many positions)
with noisy EXIF GPS tags, and query photos of the same scenes from new positions, their truth
kept apart. File formats: ``docs/simulator.md``.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from geosense.atomic import output_dir
from geosense.config import from_dict
from geosense.errors import InputError
from geosense.geo import angle_diff_deg, bearing_deg, wrap_deg
from geosense.maps import LandmarkMap
from geosense.sim import exif, photometric
from geosense.sim.gps_error import CROWD, PHONE, GpsErrorModel
from geosense.sim.render import Camera, Frame, RenderConfig, render
from geosense.sim.world import World, WorldConfig, build_world

log = logging.getLogger(__name__)

SIGNS_FORMAT = "geosense-signs-dataset"
PHOTOS_FORMAT = "geosense-photos-dataset"
VERSION = 1


def _from_dict(cls: type, d: dict[str, Any]) -> Any:
    return from_dict(cls, d, what=f"{cls.__name__} keys")


@dataclass(frozen=True)
class SignsConfig:
    """The sign-walk protocol (defaults documented in docs/simulator.md).

    Attributes
    ----------
    width, height, hfov_deg: camera [1024, 768, 65].
    photos_per_pose: probabilities of taking 2, 3, 4 photos [(0.25, 0.5, 0.25)]: mean 3.
    compass_sigma_deg: Gaussian compass error [8].
    aim_jitter_deg: a photo's heading is the bearing to a sign +- this (uniform) [15].
    pitch_deg, pitch_sigma_deg, roll_sigma_deg: camera tilt [2, 2, 1].
    target_range_m: distance range of the signs a walker aims at [(5, 35)].
    min_targets: signs in view a pose needs [2].
    gps: the phone GPS error model [PHONE, mean ~25.7 m].
    exif_gps: write the pose's GPS fix into each photo's EXIF [True].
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

    def __post_init__(self) -> None:
        p = tuple(self.photos_per_pose)
        if len(p) != 3 or min(p) < 0 or abs(sum(p) - 1.0) > 1e-9:
            raise InputError(f"photos_per_pose must be 3 probabilities summing to 1, got {p}")
        _check_camera(self.width, self.height)
        if not 0 < self.target_range_m[0] < self.target_range_m[1]:
            raise InputError(f"bad target_range_m {self.target_range_m}")
        if self.min_targets < 1 or self.compass_sigma_deg < 0:
            raise InputError("min_targets must be >= 1 and compass_sigma_deg >= 0")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SignsConfig:
        """From a dict (nested ``gps``/``photometric``/``world`` dicts); unknown keys raise."""
        return _nested(cls, d)


@dataclass(frozen=True)
class PhotosConfig:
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
    gps: crowd-sourced EXIF tag model [CROWD, mean ~44.7 m]; query_gps: phone fix [PHONE].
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

    def __post_init__(self) -> None:
        _check_camera(self.width, self.height)
        if self.photos_per_scene < 1 or not 0 <= self.p_random < 1:
            raise InputError("photos_per_scene must be >= 1 and p_random in [0, 1)")
        for name in ("hfov_deg", "scene_range_m"):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise InputError(f"bad {name} {(lo, hi)}")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PhotosConfig:
        """From a dict (nested gps, query_gps, photometric, world); unknown keys raise."""
        return _nested(cls, d)


_NESTED = {
    "gps": GpsErrorModel,
    "query_gps": GpsErrorModel,
    "photometric": photometric.PhotometricConfig,
    "world": WorldConfig,
}


def _nested(cls: type, d: dict[str, Any]) -> Any:
    d = dict(d)
    for k, sub in _NESTED.items():
        if k in d and isinstance(d[k], dict):
            d[k] = _from_dict(sub, d[k])
    return _from_dict(cls, d)


def _check_camera(width: int, height: int) -> None:
    if int(width) < 8 or int(height) < 8:
        raise InputError(f"image size too small: {width}x{height}")


def _check_n(name: str, n: int) -> None:
    if not isinstance(n, int | np.integer) or n < 1:
        raise InputError(f"{name} must be an integer >= 1, got {n}")


def _date(seed: int, i: int) -> str:
    s = (seed * 7919 + i * 37) % (86400 * 30)
    return f"2024:06:{1 + s // 86400:02d} {s % 86400 // 3600:02d}:{s % 3600 // 60:02d}:{s % 60:02d}"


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


def _r(x: float, n: int = 3) -> float:
    return round(float(x), n)


# ---------------------------------------------------------------------------------- signs
def simulate_signs(
    m: LandmarkMap,
    out: str | Path,
    *,
    poses: int,
    seed: int,
    config: SignsConfig | None = None,
    world: World | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Write a sign-walk dataset to ``out`` (must not exist or be empty); returns the manifest.

    Raises
    ------
    InputError
        ``poses < 1``, an output folder that is not empty, or a map without any sign walls.
    """
    cfg = config or SignsConfig()
    _check_n("--poses", poses)
    out = Path(out)
    if out.is_dir() and any(out.iterdir()):
        raise InputError(f"output folder exists and is not empty: {out}")
    w = world or build_world(m, seed=seed, config=cfg.world, progress=progress)
    dc = w.decals
    targets = np.flatnonzero(np.isin(dc.kinds, ["sign", "plate"]))
    if not len(targets) or not len(w.walk_xy):
        raise InputError("the map has no signs a walker could see (no landmarks near streets)")
    _lo, _hi = cfg.target_range_m
    with output_dir(out, kind="signs-dataset", overwrite=False) as tmp:
        (tmp / "images").mkdir()
        lines: list[str] = []
        n_photos = 0
        bar = tqdm(
            total=poses, desc="simulate signs", unit="pose", file=sys.stderr, disable=not progress
        )
        for pid in range(poses):
            rng = np.random.default_rng([seed, 1, pid])
            pos, cands = _sign_pose(w, targets, rng, cfg)
            n = int(rng.choice([2, 3, 4], p=list(cfg.photos_per_pose)))
            aims = _aims(w, pos, cands, n, rng)
            off, acc = cfg.gps.sample(1, rng)
            lat, lon = m.frame.to_latlon(pos[0], pos[1])
            glat, glon = m.frame.to_latlon(pos[0] + off[0, 0], pos[1] + off[0, 1])
            gps = {"lat": _r(glat, 7), "lon": _r(glon, 7), "accuracy_m": float(acc[0])}
            photos = []
            for k, aim in enumerate(aims):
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
                prng = np.random.default_rng([seed, 2, pid, k])
                jpeg, frame, params = _shoot(w, cam, prng, cfg.photometric, ex)
                name = f"images/p{pid:05d}_{k}.jpg"
                (tmp / name).write_bytes(jpeg)
                n_photos += 1
                photos.append(
                    {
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
                )
            lines.append(
                json.dumps(
                    {
                        "pose_id": pid,
                        "lat": _r(lat, 7),
                        "lon": _r(lon, 7),
                        "x_m": _r(pos[0]),
                        "y_m": _r(pos[1]),
                        "gps": gps,
                        "photos": photos,
                    },
                    ensure_ascii=False,
                )
            )
            bar.update(1)
        bar.close()
        (tmp / "poses.jsonl").write_text("\n".join(lines) + "\n", encoding="utf-8")
        manifest = {
            "format": SIGNS_FORMAT,
            "version": VERSION,
            "map_sha256": m.meta.get("source_sha256"),
            "world_seed": int(w.seed),
            "seed": int(seed),
            "params": {"poses": int(poses), **_params(cfg)},
            "n_poses": int(poses),
            "n_photos": n_photos,
            "world": w.info(),
        }
        (tmp / "manifest.json").write_text(
            json.dumps(manifest, indent=2, ensure_ascii=False) + "\n", encoding="utf-8"
        )
    return manifest


def _params(cfg: Any) -> dict[str, Any]:
    d = asdict(cfg)
    return json.loads(json.dumps(d))


def _sign_pose(
    w: World, targets: NDArray[np.intp], rng: np.random.Generator, cfg: SignsConfig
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


def simulate_photos(
    m: LandmarkMap,
    out: str | Path,
    *,
    photos: int,
    queries: int,
    seed: int,
    config: PhotosConfig | None = None,
    world: World | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Write a crowd-sourced photo collection plus queries to ``out``; returns the manifest.

    Raises
    ------
    InputError
        ``photos < 1`` or ``queries < 1``, an output folder that is not empty, or a map with no
        facade that can be photographed.
    """
    cfg = config or PhotosConfig()
    _check_n("--photos", photos)
    _check_n("--queries", queries)
    out = Path(out)
    if out.is_dir() and any(out.iterdir()):
        raise InputError(f"output folder exists and is not empty: {out}")
    w = world or build_world(m, seed=seed, config=cfg.world, progress=progress)
    rng = np.random.default_rng([seed, 3])
    n_random = round(photos * cfg.p_random)
    n_scene_photos = photos - n_random
    n_scenes = max(1, round(n_scene_photos / cfg.photos_per_scene))
    per_scene_q = int(np.ceil(queries / n_scenes))
    scenes = _scenes(w, n_scenes, cfg.photos_per_scene + per_scene_q + 2, rng, cfg)
    if not scenes:
        raise InputError("the map has no facade that can be photographed from a street")
    n_scenes = len(scenes)
    jobs: list[tuple[str, int | None, NDArray[np.float64], float]] = []
    used: list[list[NDArray[np.float64]]] = [[] for _ in scenes]
    alloc = np.full(n_scenes, n_scene_photos // n_scenes)
    alloc[: n_scene_photos % n_scenes] += 1
    for s, sc in enumerate(scenes):
        pick = rng.permutation(len(sc.views))
        for i in range(alloc[s]):
            p = sc.views[pick[i % len(pick)]] + rng.uniform(-0.4, 0.4, 2)
            used[s].append(p)
            jobs.append(("c", s, p, _aim(sc.point, p, rng, cfg)))
    for _ in range(n_random):
        p, h = _random_view(w, rng)
        jobs.append(("c", None, p, h))
    order = rng.permutation(len(jobs))
    coll_jobs = [jobs[i] for i in order]
    q_jobs = []
    for q in range(queries):
        s = q % n_scenes
        sc = scenes[s]
        far = [
            v
            for v in sc.views
            if min(np.hypot(*(np.asarray(used[s]) - v).T)) >= cfg.min_query_separation_m
        ]
        pool = np.asarray(far) if far else sc.views
        p = pool[rng.integers(len(pool))] + rng.uniform(-0.4, 0.4, 2)
        used[s].append(p)
        q_jobs.append(("q", s, p, _aim(sc.point, p, rng, cfg)))

    with output_dir(out, kind="photos-dataset", overwrite=False) as tmp:
        (tmp / "collection").mkdir()
        (tmp / "queries").mkdir()
        bar = tqdm(
            total=len(coll_jobs) + len(q_jobs),
            desc="simulate photos",
            unit="photo",
            file=sys.stderr,
            disable=not progress,
        )
        csv_buf = io.StringIO()
        wr = csv.writer(csv_buf, lineterminator="\n")
        wr.writerow(["name", "lat", "lon", "accuracy_m"])
        ctruth, qlines, tlines = [], [], []
        offs, accs = cfg.gps.sample(len(coll_jobs), rng)
        qoffs, qaccs = cfg.query_gps.sample(len(q_jobs), rng)
        for i, (kind, s, p, h) in enumerate(coll_jobs + q_jobs):
            is_q = kind == "q"
            j = i - len(coll_jobs) if is_q else i
            prng = np.random.default_rng([seed, 4, int(is_q), j])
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
            off = qoffs[j] if is_q else offs[j]
            acc = float(qaccs[j] if is_q else accs[j])
            glat, glon = m.frame.to_latlon(p[0] + off[0], p[1] + off[1])
            gps = {"lat": _r(glat, 7), "lon": _r(glon, 7), "accuracy_m": acc}
            ex = exif.make_exif(
                cfg.width,
                cfg.height,
                hfov,
                datetime=_date(seed, i),
                gps=None if is_q else (gps["lat"], gps["lon"], acc),
            )
            jpeg, _, _ = _shoot(w, cam, prng, cfg.photometric, ex)
            if is_q:
                name = f"queries/q{j:05d}.jpg"
                (tmp / name).write_bytes(jpeg)
                qlines.append(json.dumps({"name": name, "gps": gps}))
                sp = scene_point(w, cam)
                spt, dist = sp if sp is not None else (p, 0.0)
                slat, slon = m.frame.to_latlon(spt[0], spt[1])
                tlines.append(
                    json.dumps(
                        {
                            "name": name,
                            "lat": _r(lat, 7),
                            "lon": _r(lon, 7),
                            "heading_deg": _r(h),
                            "scene": {"lat": _r(slat, 7), "lon": _r(slon, 7)},
                            "distance_m": _r(dist, 2),
                            "scene_id": s,
                            "hfov_deg": _r(hfov),
                        }
                    )
                )
            else:
                name = f"c{j:05d}.jpg"
                (tmp / "collection" / name).write_bytes(jpeg)
                wr.writerow([name, gps["lat"], gps["lon"], acc])
                ctruth.append(
                    json.dumps(
                        {
                            "name": name,
                            "lat": _r(lat, 7),
                            "lon": _r(lon, 7),
                            "heading_deg": _r(h),
                            "scene_id": s,
                            "hfov_deg": _r(hfov),
                        }
                    )
                )
            bar.update(1)
        bar.close()
        (tmp / "collection.csv").write_text(csv_buf.getvalue(), encoding="utf-8")
        for fn, rows in (
            ("collection_truth.jsonl", ctruth),
            ("queries.jsonl", qlines),
            ("truth.jsonl", tlines),
        ):
            (tmp / fn).write_text("\n".join(rows) + "\n", encoding="utf-8")
        sizes = [int(np.sum([j[1] == s for j in coll_jobs])) for s in range(n_scenes)]
        manifest = {
            "format": PHOTOS_FORMAT,
            "version": VERSION,
            "map_sha256": m.meta.get("source_sha256"),
            "world_seed": int(w.seed),
            "seed": int(seed),
            "params": {"photos": int(photos), "queries": int(queries), **_params(cfg)},
            "n_photos": len(coll_jobs),
            "n_queries": len(q_jobs),
            "n_scenes": n_scenes,
            "scene_sizes": sizes,
            "scenes": [
                dict(
                    zip(
                        ("lat", "lon"),
                        map(lambda v: _r(v, 7), m.frame.to_latlon(sc.point[0], sc.point[1])),
                        strict=True,
                    )
                )
                for sc in scenes
            ],
            "world": w.info(),
        }
        (tmp / "manifest.json").write_text(
            json.dumps(manifest, indent=2, ensure_ascii=False) + "\n", encoding="utf-8"
        )
    return manifest


def _aim(
    point: NDArray[np.float64], p: NDArray[np.float64], rng: np.random.Generator, cfg: PhotosConfig
) -> float:
    return float(wrap_deg(bearing_deg(p, point) + rng.normal(0, cfg.heading_sigma_deg)))


def _scenes(
    w: World, n: int, min_views: int, rng: np.random.Generator, cfg: PhotosConfig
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
        # nudge the target 0.3 m out of the wall so the line-of-sight test hits it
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

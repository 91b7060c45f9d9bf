"""Strecha et al. multi-view sets with metric ground truth, put on the globe for evaluation.

``gt_dense_cameras/<image>.camera`` holds, one row each: ``K`` (3 rows), radial distortion
(1 row), ``R`` (3 rows, camera-to-world rotation), ``t`` (camera centre in world metres), image
``width height``; the projection is ``P = K [R^T | -R^T t]``. The world frame has +z pointing
down (image y), so ``east = x, north = -y, up = -z`` (a proper rotation), then a chosen yaw
about the vertical and a lat/lon origin place the scene on the globe.

Used by the tests and ``benchmarks/bench_photos.py``: geotagged copies of the photos with
Gaussian GPS noise, and the *floor* a perfect reconstruction reaches with those noisy tags.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from geosense.errors import DatasetError
from geosense.geo import LocalFrame, angle_diff_deg
from geosense.photos.collection import write_gps_exif
from geosense.photos.georegister import heading_from_vector, ransac_similarity

WORLD_TO_ENU = np.diag([1.0, -1.0, -1.0])
"""Strecha world (z down) -> east/north/up before the yaw."""


@dataclass(frozen=True)
class GroundTruth:
    """Metric truth of a Strecha set on the globe.

    ``names`` (N,), ``enu`` (N, 3) camera centres in metres (east, north, up) of ``frame``,
    ``heading_deg`` (N,) viewing directions projected on the ground, ``frame`` the local frame
    whose origin is the chosen lat/lon.
    """

    names: list[str]
    enu: NDArray[np.float64]
    heading_deg: NDArray[np.float64]
    frame: LocalFrame

    def latlon(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return self.frame.to_latlon(self.enu[:, 0], self.enu[:, 1])


def read_camera_file(path: str | os.PathLike[str]) -> tuple[NDArray, NDArray, NDArray]:
    """``(K (3,3), R (3,3) camera-to-world, centre (3,))`` from a ``.camera`` file."""
    try:
        rows = [
            [float(v) for v in line.split()]
            for line in Path(path).read_text(encoding="utf-8").splitlines()
            if line.strip()
        ]
        K = np.array(rows[0:3])
        R = np.array(rows[4:7])
        c = np.array(rows[7])
    except (OSError, ValueError, IndexError) as exc:
        raise DatasetError(f"bad camera file {path}: {exc}") from exc
    return K, R, c


def load_ground_truth(
    dataset: str | os.PathLike[str],
    *,
    lat0: float = 46.5191,
    lon0: float = 6.5668,
    yaw_deg: float = 30.0,
) -> GroundTruth:
    """Read every ``gt_dense_cameras/*.camera`` and place the scene at ``(lat0, lon0)``,
    rotated by ``yaw_deg`` about the vertical (default: EPFL, Lausanne, 30 deg)."""
    d = Path(dataset) / "gt_dense_cameras"
    files = sorted(d.glob("*.camera"))
    if not files:
        raise DatasetError(f"no ground-truth cameras in {d}")
    y = np.radians(yaw_deg)
    yaw = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1.0]])
    M = yaw @ WORLD_TO_ENU
    names, enu, heading = [], [], []
    for f in files:
        _K, R, c = read_camera_file(f)
        names.append(f.name.removesuffix(".camera"))
        enu.append(M @ c)
        view = M @ R[:, 2]
        heading.append(heading_from_vector(view[:2]))
    return GroundTruth(names, np.array(enu), np.array(heading), LocalFrame(lat0, lon0))


def noisy_tags(gt: GroundTruth, sigma_m: float, rng: np.random.Generator) -> NDArray[np.float64]:
    """GPS tags ``(N, 2)`` metres: true east/north plus Gaussian noise (``sigma_m`` per axis)."""
    return gt.enu[:, :2] + rng.normal(0.0, sigma_m, size=(len(gt.names), 2))


def write_tagged_copies(
    dataset: str | os.PathLike[str],
    gt: GroundTruth,
    tags_xy: NDArray[np.float64],
    out_dir: str | os.PathLike[str],
    *,
    untagged: set[str] = frozenset(),  # type: ignore[assignment]
    accuracy_m: float | None = None,
    max_size: int | None = None,
) -> Path:
    """JPEG copies of the photos in ``out_dir`` with the tags in EXIF (``untagged`` get none)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    lat, lon = gt.frame.to_latlon(tags_xy[:, 0], tags_xy[:, 1])
    for k, name in enumerate(gt.names):
        tagged = name not in untagged
        write_gps_exif(
            Path(dataset) / "images" / name,
            out / name,
            float(lat[k]) if tagged else None,
            float(lon[k]) if tagged else None,
            accuracy_m=accuracy_m,
            max_size=max_size,
        )
    return out


def floor_error(
    gt: GroundTruth,
    tags_xy: NDArray[np.float64],
    query: int,
    *,
    threshold_m: float,
    rng: np.random.Generator,
) -> tuple[float, float]:
    """The floor the tags' noise sets for photo ``query``: the *true* cameras of all the other
    photos fitted to their noisy tags by the same RANSAC + LS similarity. Returns
    ``(position error m, heading error deg)`` of the query mapped through that fit (a
    perfect reconstruction's heading error is the fit's rotation error)."""
    others = [k for k in range(len(gt.names)) if k != query]
    fit = ransac_similarity(gt.enu[others, :2], tags_xy[others], threshold_m=threshold_m, rng=rng)
    pred = fit.sim.apply(gt.enu[query, :2])
    view = np.array([np.sin(np.radians(gt.heading_deg[query])),
                     np.cos(np.radians(gt.heading_deg[query]))])  # fmt: skip
    head = heading_from_vector(fit.sim.apply_vector(view))
    return (
        float(np.linalg.norm(pred - gt.enu[query, :2])),
        heading_error_deg(head, float(gt.heading_deg[query])),
    )


def heading_error_deg(est_deg: float, true_deg: float) -> float:
    """Absolute wrapped heading difference in degrees."""
    return float(abs(angle_diff_deg(est_deg, true_deg)))
